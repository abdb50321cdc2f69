//! The sweep file: which scene, which `--set` keys over which values, and
//! how the map is drawn. Every field is checked where it is declared, and a
//! bad one is reported as [`Error::Scene`] at the sweep file's line and
//! column with its dotted field (exit status 2), as scene files report
//! theirs.
//!
//! ```toml
//! scene = "../scenes/lid-regimes.toml"   # relative to this file
//! steps = 600                            # or `until = 0.5`, or neither (the scene's time.end)
//! set = ["mesh.nx=32"]                   # overrides common to every cell
//! mode = "grid"                          # every combination (default), or "list": the i-th values together
//!
//! [[parameters]]
//! key = "materials.mantle.yield.cohesion"
//! values = [0.1, 1.0, 10.0]
//!
//! [[parameters]]
//! key = "materials.mantle.shear_modulus"
//! values = [10.0, 1e4]
//!
//! [map]
//! rows = "materials.mantle.yield.cohesion"
//! columns = "materials.mantle.shear_modulus"
//! classify = "lid-regimes"               # or "status" (default), with `value = "COLUMN"` shown
//! ```

use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result, SceneLocation};
use crate::scene::Scene;

/// How the parameters' values combine into cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Every combination, the first parameter outermost.
    Grid,
    /// The i-th value of every parameter together (equal lengths).
    List,
}

/// How a cell is classified in the merged results and the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Classify {
    /// stable (the run finished), unstable (a value turned non-finite) or error.
    Status,
    /// As `vepic stability --lid-regimes` (`crate::stability::LID_SCENE`):
    /// the blow-up bound on the max speed and the regime of the `mobility` probe.
    LidRegimes,
}

/// One swept `--set` key and its values, each as the `--set` text.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub key: String,
    pub values: Vec<String>,
    /// Byte spans of the values in the sweep file (for messages).
    spans: Vec<Option<Range<usize>>>,
}

/// The map picture: a table of `rows` × `columns`, one per combination of
/// the other parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct MapSpec {
    /// Indices into [`SweepSpec::parameters`]; `columns` is None with one parameter.
    pub rows: usize,
    pub columns: Option<usize>,
    pub classify: Classify,
    /// A column of the cells' last CSV row to show next to the status.
    pub value: Option<String>,
}

/// A checked sweep file.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    /// The sweep file itself.
    pub path: PathBuf,
    /// The scene, resolved against the sweep file's folder.
    pub scene: PathBuf,
    pub steps: Option<u64>,
    pub until: Option<f64>,
    pub set: Vec<String>,
    pub mode: Mode,
    pub parameters: Vec<Parameter>,
    pub map: MapSpec,
}

/// One run of the sweep: the index of each parameter's value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cell {
    pub index: usize,
    pub choice: Vec<usize>,
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text.as_bytes()[..offset.min(text.len())];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let column = before.len() - before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// Builds the located errors of one sweep file.
struct At<'a> {
    path: &'a Path,
    text: &'a str,
}

impl At<'_> {
    fn error(&self, span: Option<Range<usize>>, field: &str, message: impl Into<String>) -> Error {
        let (line, column) = span.map(|s| line_col(self.text, s.start)).unzip();
        Error::Scene {
            location: SceneLocation {
                file: self.path.to_path_buf(),
                line,
                column,
                field: (!field.is_empty()).then(|| field.to_string()),
            },
            message: message.into(),
        }
    }
}

/// A value as `--set` takes it: its TOML text as written in the file,
/// without the spacing and comments around it (`1e4`, `"exponential"`, `true`).
fn set_text(text: &str, v: &toml_edit::Value) -> String {
    match v.span().and_then(|s| text.get(s)) {
        Some(raw) => raw.trim().to_string(),
        None => {
            let mut v = v.clone();
            v.decor_mut().clear();
            v.to_string()
        }
    }
}

fn key_span(t: &toml_edit::Table, key: &str) -> Option<Range<usize>> {
    t.get_key_value(key).and_then(|(k, v)| k.span().or(v.span()))
}

/// Whether a scene error's `field` is the swept `key` or lies inside it; a
/// key whose last segment is one of the paper's symbols (`materials.rock.eta`)
/// matches the field written out in full (`materials.rock.viscosity`).
fn names_key(key: &str, field: &str) -> bool {
    field == key
        || field.starts_with(&format!("{key}."))
        || key
            .rsplit_once('.')
            .zip(field.rsplit_once('.'))
            .is_some_and(|((kh, _), (fh, _))| kh == fh && kh.starts_with("materials."))
}

/// The table-like entries of `item` with unknown keys refused.
fn check_keys(at: &At, prefix: &str, t: &toml_edit::Table, known: &[&str]) -> Result<()> {
    for (k, _) in t.iter() {
        if !known.contains(&k) {
            let field = if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            };
            return Err(at.error(
                key_span(t, k),
                &field,
                format!("unknown field `{k}` (known: {})", known.join(", ")),
            ));
        }
    }
    Ok(())
}

fn string(at: &At, field: &str, item: &toml_edit::Item) -> Result<String> {
    item.as_str()
        .map(str::to_string)
        .ok_or_else(|| at.error(item.span(), field, format!("`{field}` must be a string")))
}

impl SweepSpec {
    /// Reads and checks a sweep file, and loads the scene of every cell
    /// (so a value the scene refuses is reported at the value, before
    /// anything runs).
    pub fn load(path: &Path) -> Result<SweepSpec> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_text(path, &text)
    }

    /// As [`SweepSpec::load`], from text (`path` is used in messages and
    /// to resolve `scene`).
    pub fn from_text(path: &Path, text: &str) -> Result<SweepSpec> {
        let at = At { path, text };
        let doc = toml_edit::Document::parse(text.to_string()).map_err(|e| {
            let message = e.message().trim().to_string();
            at.error(e.span(), "", message)
        })?;
        let top = doc.as_table();
        check_keys(
            &at,
            "",
            top,
            &["scene", "steps", "until", "set", "mode", "parameters", "map"],
        )?;

        let scene_item = top.get("scene").ok_or_else(|| {
            at.error(
                None,
                "scene",
                "the sweep names no `scene` (a scene file, relative to the sweep file)",
            )
        })?;
        let scene_rel = string(&at, "scene", scene_item)?;
        let scene = path.parent().unwrap_or(Path::new("")).join(&scene_rel);
        if !scene.is_file() {
            return Err(at.error(
                scene_item.span(),
                "scene",
                format!(
                    "no scene file {} (resolved against the sweep file's folder)",
                    scene.display()
                ),
            ));
        }
        // Absolute, so a cell's record names the same scene from any folder.
        let scene = std::fs::canonicalize(&scene).unwrap_or(scene);

        let steps = match top.get("steps") {
            None => None,
            Some(item) => match item.as_integer() {
                Some(n) if n >= 1 => Some(n as u64),
                _ => return Err(at.error(item.span(), "steps", "`steps` must be a positive integer")),
            },
        };
        let until = match top.get("until") {
            None => None,
            Some(item) => match item.as_float().or(item.as_integer().map(|i| i as f64)) {
                Some(t) if t.is_finite() && t > 0.0 => Some(t),
                _ => return Err(at.error(item.span(), "until", "`until` must be a positive model time")),
            },
        };

        let mut set = Vec::new();
        if let Some(item) = top.get("set") {
            let arr = item
                .as_array()
                .ok_or_else(|| at.error(item.span(), "set", "`set` must be an array of \"KEY=VALUE\" strings"))?;
            for (i, v) in arr.iter().enumerate() {
                match v.as_str() {
                    Some(s) if s.split_once('=').is_some_and(|(k, _)| !k.trim().is_empty()) => set.push(s.to_string()),
                    _ => {
                        return Err(at.error(
                            v.span(),
                            &format!("set.{i}"),
                            "each `set` entry must be a \"KEY=VALUE\" string",
                        ));
                    }
                }
            }
        }

        let mode = match top.get("mode") {
            None => Mode::Grid,
            Some(item) => match item.as_str() {
                Some("grid") => Mode::Grid,
                Some("list") => Mode::List,
                _ => return Err(at.error(item.span(), "mode", "`mode` must be \"grid\" or \"list\"")),
            },
        };

        let parameters = Self::parameters(&at, top, mode)?;
        let map = Self::map(&at, top, &parameters)?;
        let spec = SweepSpec {
            path: path.to_path_buf(),
            scene,
            steps,
            until,
            set,
            mode,
            parameters,
            map,
        };
        spec.check_cells(&at, top)?;
        Ok(spec)
    }

    fn parameters(at: &At, top: &toml_edit::Table, mode: Mode) -> Result<Vec<Parameter>> {
        let item = top.get("parameters").ok_or_else(|| {
            at.error(
                None,
                "parameters",
                "the sweep has no [[parameters]] (each a `key` and its `values`)",
            )
        })?;
        let tables = item.as_array_of_tables().ok_or_else(|| {
            at.error(
                item.span(),
                "parameters",
                "`parameters` must be an array of tables ([[parameters]])",
            )
        })?;
        let mut out: Vec<Parameter> = Vec::new();
        for (i, t) in tables.iter().enumerate() {
            let field = format!("parameters.{i}");
            check_keys(at, &field, t, &["key", "values"])?;
            let key_item = t
                .get("key")
                .ok_or_else(|| at.error(t.span(), &format!("{field}.key"), "the parameter has no `key`"))?;
            let key = string(at, &format!("{field}.key"), key_item)?.trim().to_string();
            if key.is_empty() || key.split('.').any(str::is_empty) {
                return Err(at.error(
                    key_item.span(),
                    &format!("{field}.key"),
                    format!("`{key}` is not a dotted field path of the scene"),
                ));
            }
            if out.iter().any(|p| p.key == key) {
                return Err(at.error(
                    key_item.span(),
                    &format!("{field}.key"),
                    format!("`{key}` is swept twice"),
                ));
            }
            let values_item = t.get("values").ok_or_else(|| {
                at.error(
                    key_item.span(),
                    &format!("{field}.values"),
                    "the parameter has no `values`",
                )
            })?;
            let arr = values_item.as_array().filter(|a| !a.is_empty()).ok_or_else(|| {
                at.error(
                    values_item.span(),
                    &format!("{field}.values"),
                    "`values` must be a non-empty array",
                )
            })?;
            out.push(Parameter {
                key,
                values: arr.iter().map(|v| set_text(at.text, v)).collect(),
                spans: arr.iter().map(|v| v.span()).collect(),
            });
            if mode == Mode::List && out[0].values.len() != arr.len() {
                return Err(at.error(
                    values_item.span(),
                    &format!("{field}.values"),
                    format!(
                        "mode = \"list\" takes the i-th values together: {} values here, {} for `{}`",
                        arr.len(),
                        out[0].values.len(),
                        out[0].key
                    ),
                ));
            }
        }
        if out.is_empty() {
            return Err(at.error(item.span(), "parameters", "the sweep has no parameters"));
        }
        Ok(out)
    }

    fn map(at: &At, top: &toml_edit::Table, parameters: &[Parameter]) -> Result<MapSpec> {
        let mut map = MapSpec {
            rows: 0,
            columns: (parameters.len() > 1).then_some(1),
            classify: Classify::Status,
            value: None,
        };
        let Some(item) = top.get("map") else {
            return Ok(map);
        };
        let t = item
            .as_table()
            .ok_or_else(|| at.error(item.span(), "map", "`map` must be a table ([map])"))?;
        check_keys(at, "map", t, &["rows", "columns", "classify", "value"])?;
        let find = |name: &str| -> Result<Option<usize>> {
            let Some(item) = t.get(name) else { return Ok(None) };
            let field = format!("map.{name}");
            let key = string(at, &field, item)?;
            parameters.iter().position(|p| p.key == key).map(Some).ok_or_else(|| {
                at.error(
                    item.span(),
                    &field,
                    format!(
                        "`{key}` is not one of the swept keys ({})",
                        parameters.iter().map(|p| p.key.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                )
            })
        };
        if let Some(r) = find("rows")? {
            map.rows = r;
            map.columns = (0..parameters.len()).find(|&k| k != r);
        }
        if let Some(c) = find("columns")? {
            if c == map.rows {
                return Err(at.error(
                    t.get("columns").and_then(|i| i.span()),
                    "map.columns",
                    "`columns` is the same key as `rows`",
                ));
            }
            map.columns = Some(c);
        }
        if let Some(item) = t.get("classify") {
            map.classify = match item.as_str() {
                Some("status") => Classify::Status,
                Some("lid-regimes") => Classify::LidRegimes,
                _ => {
                    return Err(at.error(
                        item.span(),
                        "map.classify",
                        "`classify` must be \"status\" or \"lid-regimes\"",
                    ));
                }
            };
        }
        if let Some(item) = t.get("value") {
            map.value = Some(string(at, "map.value", item)?);
        }
        Ok(map)
    }

    /// Loads the scene of every cell; a refused value is reported at the
    /// swept value the scene's error names, else at the `set` entry, else
    /// at `scene`.
    fn check_cells(&self, at: &At, top: &toml_edit::Table) -> Result<()> {
        let text = std::fs::read_to_string(&self.scene).map_err(|source| Error::Io {
            path: self.scene.clone(),
            source,
        })?;
        for cell in self.cells() {
            let overrides = self.overrides(&cell);
            let scene = match Scene::from_text(&self.scene, &text, &overrides) {
                Ok(s) => s,
                Err(e) => {
                    let named = match &e {
                        Error::Scene { location, .. } => location.field.clone(),
                        _ => None,
                    };
                    let hit = named
                        .as_deref()
                        .and_then(|f| self.parameters.iter().position(|p| names_key(&p.key, f)));
                    let (span, field) = match hit {
                        Some(k) => {
                            let v = cell.choice[k];
                            (
                                self.parameters[k].spans[v].clone(),
                                format!("parameters.{k}.values.{v}"),
                            )
                        }
                        None => (top.get("scene").and_then(|i| i.span()), "scene".to_string()),
                    };
                    return Err(at.error(
                        span,
                        &field,
                        format!("cell {} ({}): {e}", cell.index, self.label(&cell)),
                    ));
                }
            };
            if scene.spec.time.end.is_none() && self.steps.is_none() && self.until.is_none() {
                return Err(at.error(
                    top.get("scene").and_then(|i| i.span()),
                    "steps",
                    format!(
                        "the scene {} has no time.end: give the sweep `steps` or `until`",
                        self.scene.display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The cells, in order: the first parameter outermost in a grid.
    pub fn cells(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        match self.mode {
            Mode::List => {
                for i in 0..self.parameters[0].values.len() {
                    cells.push(Cell {
                        index: i,
                        choice: vec![i; self.parameters.len()],
                    });
                }
            }
            Mode::Grid => {
                let lens: Vec<usize> = self.parameters.iter().map(|p| p.values.len()).collect();
                let total: usize = lens.iter().product();
                for index in 0..total {
                    let mut rest = index;
                    let mut choice = vec![0; lens.len()];
                    for (k, &n) in lens.iter().enumerate().rev() {
                        choice[k] = rest % n;
                        rest /= n;
                    }
                    cells.push(Cell { index, choice });
                }
            }
        }
        cells
    }

    /// The cell's value of each parameter, as `--set` text.
    pub fn values<'a>(&'a self, cell: &Cell) -> Vec<&'a str> {
        self.parameters
            .iter()
            .zip(&cell.choice)
            .map(|(p, &v)| p.values[v].as_str())
            .collect()
    }

    /// The `--set` overrides of a cell: the common ones, then the swept values.
    pub fn overrides(&self, cell: &Cell) -> Vec<String> {
        let mut o = self.set.clone();
        for (p, v) in self.parameters.iter().zip(self.values(cell)) {
            o.push(format!("{}={v}", p.key));
        }
        o
    }

    /// `key=value, …` of a cell, for messages.
    pub fn label(&self, cell: &Cell) -> String {
        self.parameters
            .iter()
            .zip(self.values(cell))
            .map(|(p, v)| format!("{}={v}", p.key))
            .collect::<Vec<_>>()
            .join(", ")
    }
}
