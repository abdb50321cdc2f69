//! Collecting a sweep: `results.csv`, one row per cell, and `map.md`, the
//! table the stability modes draw (rows × columns of two swept keys, one
//! table per combination of the others).
//!
//! A row holds the cell's index and swept values, its status, the
//! classification's columns (for `classify = "lid-regimes"`: the max speed
//! over its reference, the mobility's mean, min and max over the last third
//! of the steps, the regime, all as `vepic stability --lid-regimes`
//! reports them), then the cell's last CSV row as `vepic run --csv` wrote
//! it, less its wall-time columns, and the run's error message. Nothing in
//! it depends on the machine or the executor, so a sweep run locally, on
//! Slurm, or continued after a stop merges to the same file.

use anyhow::Context;

use super::spec::Classify;
use super::{Plan, local};
use crate::stability::{
    LID_EPISODIC_RATIO, LID_MOBILE, LID_REFERENCE_STEPS, LID_SPEED_FACTOR, LID_STAGNANT, lid_regime, lid_verdict,
};
use crate::timing::Stage;

/// The merged table: a header and one row of fields per cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Merged {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Merged {
    /// The field `name` of row `r` (empty where the cell has none).
    pub fn field(&self, r: usize, name: &str) -> &str {
        self.header
            .iter()
            .position(|h| h == name)
            .and_then(|i| self.rows[r].get(i))
            .map_or("", String::as_str)
    }

    /// The CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = self.header.join(",");
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.join(","));
            s.push('\n');
        }
        s
    }
}

/// The lid-regime columns.
const LID_COLUMNS: [&str; 5] = [
    "max_speed_over_reference",
    "mobility_mean",
    "mobility_min",
    "mobility_max",
    "regime",
];

/// A cell's per-step CSV: header and rows of fields.
struct Steps {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn read_steps(path: &std::path::Path) -> anyhow::Result<Option<Steps>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    Ok(Some(Steps { header, rows }))
}

/// Each name of a header with the count of its earlier occurrences.
fn occurrences(header: &[String]) -> impl Iterator<Item = (String, usize)> + '_ {
    header
        .iter()
        .enumerate()
        .map(|(k, h)| (h.clone(), header[..k].iter().filter(|x| *x == h).count()))
}

/// Whether a per-step column is a wall time (differs run to run).
fn is_timing(name: &str) -> bool {
    name == "wall_s" || Stage::ALL.iter().any(|s| format!("{}_s", s.name()) == name)
}

/// The lid-regime classification of a finished cell's steps (as
/// `crate::stability::run_lid_cell`): a status change where the max speed
/// or a value is out of bounds, and the five [`LID_COLUMNS`].
fn lid_columns(steps: &Steps) -> (Option<(&'static str, String)>, Vec<String>) {
    let col = |name: &str| steps.header.iter().position(|h| h == name);
    let mut rows: Vec<&Vec<String>> = steps.rows.iter().collect();
    // The end-state row repeats the last step's number: not a step.
    if rows.len() >= 2 && rows[rows.len() - 1].first() == rows[rows.len() - 2].first() {
        rows.pop();
    }
    let num = |r: &Vec<String>, k: usize| r.get(k).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    let empty = vec![String::new(); LID_COLUMNS.len()];
    let (Some(speed), Some(mob)) = (col("max_speed"), col("mobility")) else {
        return (Some(("error", "the scene has no probe named mobility".into())), empty);
    };
    // The probes follow the wall-time columns; with the max speed they are
    // what the lid map checks for a non-finite value.
    let probes = steps.header.iter().rposition(|h| is_timing(h)).map_or(0, |k| k + 1);
    let checked: Vec<usize> = std::iter::once(speed).chain(probes..steps.header.len()).collect();
    for r in &rows {
        let bad = checked
            .iter()
            .copied()
            .find(|&k| r.get(k).is_some_and(|v| !v.is_empty()) && !num(r, k).is_finite());
        if let Some(k) = bad {
            let step = r.first().map_or("", String::as_str);
            return (
                Some(("unstable", format!("`{}` is {} at step {step}", steps.header[k], r[k]))),
                empty,
            );
        }
    }
    let speeds: Vec<f64> = rows.iter().map(|r| num(r, speed)).collect();
    let mobility: Vec<f64> = rows.iter().map(|r| num(r, mob)).collect();
    let verdict = lid_verdict(&speeds, &mobility);
    let ratio = format!("{:.3e}", verdict.speed_ratio);
    if let Some(message) = verdict.unstable {
        let mut c = empty;
        c[0] = ratio;
        return (Some(("unstable", message)), c);
    }
    let Some((mean, min, max)) = verdict.mobility else {
        return (None, empty);
    };
    (
        None,
        vec![
            ratio,
            format!("{mean:.4e}"),
            format!("{min:.4e}"),
            format!("{max:.4e}"),
            lid_regime(mean, min, max).to_string(),
        ],
    )
}

/// Reads every cell's record and CSV into the merged table (every cell must be finished).
pub fn merge(plan: &Plan) -> anyhow::Result<Merged> {
    let mut cells = Vec::new();
    // The per-step columns by name and occurrence (a probe may share a
    // name with a solver column: `yielding`).
    let mut last_header: Vec<(String, usize)> = Vec::new();
    for cell in &plan.cells {
        let record = local::finished(plan, cell)
            .with_context(|| format!("cell {} ({}) has no result", cell.index, plan.spec.label(cell)))?;
        let steps = read_steps(&local::steps_path(plan, cell.index))?;
        if let Some(s) = &steps {
            for key in occurrences(&s.header) {
                if !is_timing(&key.0) && !last_header.contains(&key) {
                    last_header.push(key);
                }
            }
        }
        cells.push((cell, record, steps));
    }
    let lid = plan.spec.map.classify == Classify::LidRegimes;
    let mut header = vec!["cell".to_string()];
    header.extend(plan.spec.parameters.iter().map(|p| p.key.clone()));
    header.push("status".into());
    if lid {
        header.extend(LID_COLUMNS.iter().map(|s| s.to_string()));
    }
    header.extend(last_header.iter().map(|(h, _)| h.clone()));
    header.push("message".into());
    let mut rows = Vec::new();
    for (cell, record, steps) in cells {
        let mut status = match record.exit_code {
            0 => "stable",
            _ if record.message.contains("not finite") => "unstable",
            _ => "error",
        };
        let mut message = record.message.clone();
        let mut extra = vec![String::new(); if lid { LID_COLUMNS.len() } else { 0 }];
        if let (true, "stable", Some(s)) = (lid, status, &steps) {
            let (change, columns) = lid_columns(s);
            extra = columns;
            if let Some((st, m)) = change {
                (status, message) = (st, m);
            }
        }
        let mut row = vec![cell.index.to_string()];
        row.extend(plan.spec.values(cell).iter().map(|v| v.replace(',', ";")));
        row.push(status.to_string());
        row.extend(extra);
        for h in &last_header {
            let v = steps.as_ref().and_then(|s| {
                let k = occurrences(&s.header).position(|x| &x == h)?;
                s.rows.last()?.get(k).cloned()
            });
            row.push(v.unwrap_or_default());
        }
        row.push(format!("\"{}\"", message.replace('"', "'").replace('\n', " ")));
        rows.push(row);
    }
    Ok(Merged { header, rows })
}

/// Writes `results.csv` (whole or not at all).
pub fn write(plan: &Plan, merged: &Merged) -> anyhow::Result<()> {
    local::write_atomic(&plan.out.join("results.csv"), merged.to_csv().as_bytes())
}

/// The map: one markdown table of the `rows` key against the `columns` key
/// for each combination of the other swept values.
pub fn map_markdown(plan: &Plan, merged: &Merged) -> String {
    let spec = &plan.spec;
    let map = &spec.map;
    let mut md = match map.classify {
        Classify::LidRegimes => format!(
            "Lid regimes of {}{}: status, regime and mean mobility over the last third of the steps \
             (stagnant < {LID_STAGNANT}, mobile > {LID_MOBILE}, episodic where max/min > {LID_EPISODIC_RATIO} and max ≥ {LID_STAGNANT}; \
             stable: finite, and max speed within {LID_SPEED_FACTOR}× its first-{LID_REFERENCE_STEPS}-step median).\n",
            spec.scene
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
            spec.steps.map_or(String::new(), |n| format!(" after {n} steps")),
        ),
        Classify::Status => format!(
            "Each cell of {}: stable (the run finished), unstable (a value turned non-finite) or error{}.\n",
            spec.scene
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
            map.value
                .as_ref()
                .map_or(String::new(), |v| format!(", and `{v}` at the run's end")),
        ),
    };
    let others: Vec<usize> = (0..spec.parameters.len())
        .filter(|&k| k != map.rows && Some(k) != map.columns)
        .collect();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for cell in &plan.cells {
        let g: Vec<usize> = others.iter().map(|&k| cell.choice[k]).collect();
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let rows = &spec.parameters[map.rows];
    let columns = map.columns.map(|c| &spec.parameters[c]);
    for g in groups {
        if !others.is_empty() {
            let title: Vec<String> = others
                .iter()
                .zip(&g)
                .map(|(&k, &v)| format!("{} = {}", spec.parameters[k].key, spec.parameters[k].values[v]))
                .collect();
            md.push_str(&format!("\n**{}**\n", title.join(", ")));
        }
        let column_values: Vec<&str> =
            columns.map_or(vec!["result"], |c| c.values.iter().map(String::as_str).collect());
        md.push_str(&format!(
            "\n| {} \\ {} |",
            rows.key,
            columns.map_or("", |c| c.key.as_str())
        ));
        for v in &column_values {
            md.push_str(&format!(" {v} |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(column_values.len()));
        md.push('\n');
        for (ri, rv) in rows.values.iter().enumerate() {
            md.push_str(&format!("| {rv} |"));
            for ci in 0..column_values.len() {
                let found = plan.cells.iter().position(|c| {
                    c.choice[map.rows] == ri
                        && map.columns.is_none_or(|k| c.choice[k] == ci)
                        && others.iter().zip(&g).all(|(&k, &v)| c.choice[k] == v)
                });
                let text = found.map_or(String::new(), |r| cell_text(plan, merged, r));
                md.push_str(&format!(" {text} |"));
            }
            md.push('\n');
        }
    }
    md
}

/// One cell of the map.
fn cell_text(plan: &Plan, merged: &Merged, r: usize) -> String {
    let status = merged.field(r, "status");
    match plan.spec.map.classify {
        Classify::LidRegimes => match merged.field(r, "mobility_mean").parse::<f64>() {
            Ok(mean) => format!("{status}, {}, {mean:.3}", merged.field(r, "regime")),
            Err(_) => format!("{status} (step {})", merged.field(r, "step")),
        },
        Classify::Status => match plan.spec.map.value.as_deref().map(|v| merged.field(r, v)) {
            Some(v) if !v.is_empty() => format!("{status}, {v}"),
            _ => status.to_string(),
        },
    }
}
