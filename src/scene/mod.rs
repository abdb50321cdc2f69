//! Scene files (TOML): geometry, materials, boundary conditions, time
//! control, probes and the analytic solution a scene is compared with.
//!
//! Loading is three steps: overrides (`--set a.b.c=v`) are applied to the
//! document with `toml_edit`, which keeps the layout and so the line numbers;
//! the text is deserialised with unknown fields denied (`toml` reports line
//! and column); the result is validated, and every problem names the file,
//! the line and the dotted field. The format is documented in
//! `scenes/README.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::analytic::{Analytic, Compression};
use crate::boundary::{Boundary, Side, SideCondition};
use crate::error::{Error, Result, SceneLocation};
use crate::geometry::{Region, Shape, material_at};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::nonlinear::NonlinearMethod;
use crate::probe::{Probe, Quantity, Site};
use crate::rheology::{ElasticSettings, HistoryScheme};
use crate::stepper::{ModelSpec, NonlinearSettings, ParticleSettings, TimeControl};
use crate::stokes::StokesSettings;
use crate::swarm::Population;

// ---------------------------------------------------------------------------
// The file format (serde).

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub title: String,
    #[serde(default)]
    pub description: String,
    /// Units, stated in words (e.g. "SI: m, s, Pa, Pa·s" or "nondimensional").
    pub units: String,
    /// Label of the model-time unit in outputs (e.g. "s", "Myr", "" for none).
    #[serde(default)]
    pub time_unit: String,
    pub mesh: MeshFile,
    #[serde(default)]
    pub particles: ParticlesFile,
    #[serde(default)]
    pub physics: PhysicsFile,
    pub materials: BTreeMap<String, MaterialFile>,
    pub geometry: Vec<GeometryFile>,
    pub boundary: BoundaryFile,
    #[serde(default)]
    pub time: TimeFile,
    #[serde(default)]
    pub solver: SolverFile,
    pub elasticity: Option<ElasticityFile>,
    #[serde(default)]
    pub probes: Vec<ProbeFile>,
    pub analytic: Option<AnalyticFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    #[serde(deserialize_with = "pair")]
    pub x: [f64; 2],
    #[serde(deserialize_with = "pair")]
    pub z: [f64; 2],
    pub nx: i64,
    pub nz: i64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesFile {
    #[serde(default = "default_per_cell")]
    pub per_cell: i64,
    pub min_per_cell: Option<i64>,
    pub max_per_cell: Option<i64>,
    #[serde(default)]
    pub jitter: f64,
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_per_cell() -> i64 {
    16
}
fn default_seed() -> u64 {
    1
}

impl Default for ParticlesFile {
    fn default() -> Self {
        ParticlesFile {
            per_cell: 16,
            min_per_cell: None,
            max_per_cell: None,
            jitter: 0.0,
            seed: 1,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsFile {
    /// Gravity vector `(g_x, g_z)`; the Earth's is `[0, -9.81]` (z up).
    #[serde(default, deserialize_with = "pair")]
    pub gravity: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    #[serde(alias = "rho", default)]
    pub density: f64,
    #[serde(alias = "eta")]
    pub viscosity: f64,
    #[serde(alias = "xi")]
    pub bulk_viscosity: Option<f64>,
    #[serde(alias = "mu")]
    pub shear_modulus: Option<f64>,
    #[serde(alias = "K")]
    pub bulk_modulus: Option<f64>,
    #[serde(rename = "yield")]
    pub yield_law: Option<YieldFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YieldFile {
    /// Cohesion C (the von Mises τ_yield).
    #[serde(alias = "tau_yield")]
    pub cohesion: f64,
    /// Friction angle in degrees (0: von Mises).
    #[serde(default)]
    pub friction_angle: f64,
    pub softening: Option<SofteningFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SofteningFile {
    pub start: f64,
    pub end: f64,
    pub factor: f64,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum GeometryFile {
    Everywhere {
        material: String,
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
    Layer {
        material: String,
        #[serde(deserialize_with = "pair")]
        z: [f64; 2],
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
    Rectangle {
        material: String,
        #[serde(deserialize_with = "pair")]
        x: [f64; 2],
        #[serde(deserialize_with = "pair")]
        z: [f64; 2],
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
    Circle {
        material: String,
        #[serde(deserialize_with = "pair")]
        centre: [f64; 2],
        radius: f64,
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
    Polygon {
        material: String,
        #[serde(deserialize_with = "pairs")]
        vertices: Vec<[f64; 2]>,
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
    BelowCosine {
        material: String,
        z0: f64,
        amplitude: f64,
        wavelength: f64,
        #[serde(default, deserialize_with = "optional_pair")]
        stress: Option<[f64; 2]>,
    },
}

impl GeometryFile {
    /// The initial deviatoric stress `[τ_xx, τ_xz]` the entry gives its particles.
    pub fn stress(&self) -> Option<[f64; 2]> {
        match self {
            GeometryFile::Everywhere { stress, .. }
            | GeometryFile::Layer { stress, .. }
            | GeometryFile::Rectangle { stress, .. }
            | GeometryFile::Circle { stress, .. }
            | GeometryFile::Polygon { stress, .. }
            | GeometryFile::BelowCosine { stress, .. } => *stress,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryFile {
    pub left: SideFile,
    pub right: SideFile,
    pub bottom: SideFile,
    pub top: SideFile,
}

/// A side: a plain name (`"free_slip"`, `"no_slip"`, `"open"`, `"periodic"`)
/// or a table with `type` (`velocity`, `moving_wall`, `flow` and the plain names).
#[derive(Debug, Clone, PartialEq)]
pub enum SideFile {
    FreeSlip,
    NoSlip,
    Open,
    OpenHydrostatic {
        column_x: Option<f64>,
    },
    FreeSurface,
    Periodic,
    Velocity {
        vx: f64,
        vz: f64,
        until: Option<f64>,
    },
    MovingWall {
        vx: Option<f64>,
        vz: Option<f64>,
        until: Option<f64>,
    },
    Flow {
        gradient: [[f64; 2]; 2],
        centre: [f64; 2],
    },
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum SideTable {
    FreeSlip,
    NoSlip,
    Open,
    OpenHydrostatic {
        column_x: Option<f64>,
    },
    FreeSurface,
    Periodic,
    Velocity {
        #[serde(default)]
        vx: f64,
        #[serde(default)]
        vz: f64,
        until: Option<f64>,
    },
    MovingWall {
        vx: Option<f64>,
        vz: Option<f64>,
        until: Option<f64>,
    },
    Flow {
        #[serde(deserialize_with = "matrix")]
        gradient: [[f64; 2]; 2],
        #[serde(default, deserialize_with = "pair")]
        centre: [f64; 2],
    },
}

impl<'de> Deserialize<'de> for SideFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = SideFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "\"free_slip\", \"no_slip\", \"open\", \"periodic\", or a table such as { type = \"moving_wall\", vz = -1.0 } or { type = \"velocity\", vx = 1.0, vz = 0.0 }",
                )
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<SideFile, E> {
                match s {
                    "free_slip" => Ok(SideFile::FreeSlip),
                    "no_slip" => Ok(SideFile::NoSlip),
                    "open" => Ok(SideFile::Open),
                    "open_hydrostatic" => Ok(SideFile::OpenHydrostatic { column_x: None }),
                    "free_surface" => Ok(SideFile::FreeSurface),
                    "periodic" => Ok(SideFile::Periodic),
                    other => Err(E::unknown_variant(
                        other,
                        &[
                            "free_slip",
                            "no_slip",
                            "open",
                            "open_hydrostatic",
                            "free_surface",
                            "periodic",
                        ],
                    )),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> std::result::Result<SideFile, A::Error> {
                let t = SideTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(match t {
                    SideTable::FreeSlip => SideFile::FreeSlip,
                    SideTable::NoSlip => SideFile::NoSlip,
                    SideTable::Open => SideFile::Open,
                    SideTable::OpenHydrostatic { column_x } => SideFile::OpenHydrostatic { column_x },
                    SideTable::FreeSurface => SideFile::FreeSurface,
                    SideTable::Periodic => SideFile::Periodic,
                    SideTable::Velocity { vx, vz, until } => SideFile::Velocity { vx, vz, until },
                    SideTable::MovingWall { vx, vz, until } => SideFile::MovingWall { vx, vz, until },
                    SideTable::Flow { gradient, centre } => SideFile::Flow { gradient, centre },
                })
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeFile {
    pub end: Option<f64>,
    pub dt_max: Option<f64>,
    #[serde(default = "default_courant")]
    pub courant: f64,
    /// Free-surface stabilisation θ (Kaus, Mühlhaus & May 2010); 0 or absent: off.
    pub stabilization: Option<f64>,
}

fn default_courant() -> f64 {
    0.5
}

impl Default for TimeFile {
    fn default() -> Self {
        TimeFile {
            end: None,
            dt_max: None,
            courant: 0.5,
            stabilization: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticityFile {
    /// The elastic step; default `dt_e_fraction` × the shortest relaxation time.
    pub dt_e: Option<f64>,
    pub dt_e_fraction: Option<f64>,
    /// "exponential" (default) or "first_order".
    pub scheme: Option<String>,
    /// Smooth the history over dt_e (default true); false: the interval is dt.
    pub smoothing: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverFile {
    #[serde(default = "default_penalty")]
    pub penalty: f64,
    #[serde(default = "default_div_tol")]
    pub divergence_tolerance: f64,
    #[serde(default = "default_max_it")]
    pub max_pressure_iterations: i64,
    /// Picard loop (only with yield): tolerance on the relative velocity change and residual.
    pub nonlinear_tolerance: Option<f64>,
    pub max_nonlinear_iterations: Option<i64>,
    /// Stop the run when a step's nonlinear loop does not converge or its
    /// pressure iteration stalls short of the divergence tolerance.
    #[serde(default)]
    pub strict_convergence: bool,
    /// Lower bound on effective viscosities at yield (default 1e-3 × the smallest viscosity).
    pub viscosity_floor: Option<f64>,
    /// "picard", "anderson" (Anderson-accelerated Picard) or "newton"
    /// (Picard–Newton with a backtracking line search).
    pub nonlinear_method: Option<String>,
    /// Previous iterates Anderson mixes (default 5).
    pub anderson_depth: Option<i64>,
}

fn default_penalty() -> f64 {
    StokesSettings::default().penalty
}
fn default_div_tol() -> f64 {
    StokesSettings::default().divergence_tolerance
}
fn default_max_it() -> i64 {
    StokesSettings::default().max_iterations as i64
}

impl Default for SolverFile {
    fn default() -> Self {
        SolverFile {
            penalty: default_penalty(),
            divergence_tolerance: default_div_tol(),
            max_pressure_iterations: default_max_it(),
            nonlinear_tolerance: None,
            max_nonlinear_iterations: None,
            strict_convergence: false,
            viscosity_floor: None,
            nonlinear_method: None,
            anderson_depth: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeFile {
    pub name: String,
    pub quantity: String,
    #[serde(default, deserialize_with = "optional_pair")]
    pub point: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "optional_pair")]
    pub tracer: Option<[f64; 2]>,
    pub region: Option<RegionFile>,
    #[serde(default)]
    pub domain: bool,
    /// A point `x` of the free surface (topography).
    pub surface_x: Option<f64>,
    /// A stretch `[x0, x1]` of the free surface (topography_max, topography_argmax).
    #[serde(default, deserialize_with = "optional_pair")]
    pub surface_range: Option<[f64; 2]>,
    #[serde(default)]
    pub analytic: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionFile {
    #[serde(deserialize_with = "pair")]
    pub x: [f64; 2],
    #[serde(deserialize_with = "pair")]
    pub z: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum AnalyticFile {
    /// The paper's §4 compression test; `material` names the sample.
    Compression { material: String },
    /// Simple shear of a Maxwell layer (Farrington et al. 2014).
    MaxwellShear { material: String },
    /// Build-up under pure shear at a constant strain rate.
    StressBuildup { material: String },
    /// Relaxation of the initial stress of `material`.
    Relaxation { material: String },
    /// Thin elastic plate `material` of `thickness` on the fluid `mantle`
    /// under a line `load` (per unit length, the whole load: twice what the
    /// box holds when the load sits on its mirror side) at `x_load`.
    Flexure {
        material: String,
        mantle: String,
        thickness: f64,
        load: f64,
        #[serde(default)]
        x_load: f64,
        #[serde(default)]
        broken: bool,
    },
}

// Fixed-length arrays. serde's `[f64; N]` reads N elements and toml drops
// the rest without a word, so `x = [0, 1, 2]` would quietly be `[0, 1]`:
// these read the whole array and refuse any other length (toml puts the
// array's line and column on the error).

/// An array of exactly `N` numbers.
struct Exact<const N: usize>([f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let len = v.len();
        let expected = format!("an array of {N} numbers");
        v.try_into()
            .map(Exact)
            .map_err(|_| serde::de::Error::invalid_length(len, &expected.as_str()))
    }
}

fn pair<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<[f64; 2], D::Error> {
    Exact::<2>::deserialize(d).map(|e| e.0)
}

fn optional_pair<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Option<[f64; 2]>, D::Error> {
    Ok(Option::<Exact<2>>::deserialize(d)?.map(|e| e.0))
}

fn pairs<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<[f64; 2]>, D::Error> {
    Ok(Vec::<Exact<2>>::deserialize(d)?.into_iter().map(|e| e.0).collect())
}

/// A 2 × 2 matrix `[[a, b], [c, d]]`.
fn matrix<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<[[f64; 2]; 2], D::Error> {
    let rows = Vec::<Exact<2>>::deserialize(d)?;
    let len = rows.len();
    match rows.as_slice() {
        [a, b] => Ok([a.0, b.0]),
        _ => Err(serde::de::Error::invalid_length(
            len,
            &"a 2 × 2 matrix [[a, b], [c, d]]",
        )),
    }
}

// ---------------------------------------------------------------------------
// The validated scene.

/// A validated scene: the model specification plus what the outputs need.
#[derive(Clone, Debug)]
pub struct Scene {
    pub path: PathBuf,
    pub title: String,
    pub description: String,
    pub units: String,
    pub time_unit: String,
    pub spec: ModelSpec,
    /// Warnings found while validating (shown by `vepic check` and the run log).
    pub warnings: Vec<String>,
    /// The scene text after overrides (what was run).
    pub text: String,
}

/// Memory the machine can give a run, in bytes (MemAvailable, else 8 GiB).
pub fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(8 << 30)
}

/// Estimated peak memory of a run: particles, mesh fields, the matrix and its
/// Cholesky factor. The factor estimate `nnz(L) ≈ 9 n log2 n` was fitted to
/// faer's AMD factors of these meshes (measured at 64², 128², 256²) with a
/// margin.
pub fn estimated_memory(nx: u64, nz: u64, per_cell: u64) -> u64 {
    let elements = nx.saturating_mul(nz);
    let particles = elements.saturating_mul(per_cell) as f64;
    let dofs = (2 * (nx + 1) * (nz + 1)) as f64;
    let factor = 9.0 * dofs * dofs.max(2.0).log2();
    let bytes = particles * 160.0 + dofs * 18.0 * 12.0 + factor * 8.0 * 1.5 + elements as f64 * (512.0 + 256.0 + 200.0);
    bytes.min(u64::MAX as f64) as u64
}

impl Scene {
    /// Reads, overrides and validates a scene file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene> {
        let text = read_scene_text(path)?;
        Self::from_text(path, &text, overrides)
    }

    /// As [`Scene::load`], from text (`path` is used in messages).
    pub fn from_text(path: &Path, text: &str, overrides: &[String]) -> Result<Scene> {
        let (text, overridden) = apply_overrides(path, text, overrides)?;
        check_tagged_array_lengths(path, &text, &overridden)?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| {
            let at = e.span().map(|s| line_col(&text, s.start)).unzip();
            let field = e.span().and_then(|s| field_at(&text, s.start));
            scene_error(path, &overridden, at, field, e.message().trim().to_string())
        })?;
        let mut v = Validator {
            path,
            text: &text,
            overridden: &overridden,
            warnings: Vec::new(),
        };
        let spec = v.build(&file)?;
        let warnings = v.warnings;
        Ok(Scene {
            path: path.to_path_buf(),
            title: file.title,
            description: file.description,
            units: file.units,
            time_unit: file.time_unit,
            spec,
            warnings,
            text,
        })
    }
}

/// The largest scene file read, in bytes. Scenes are a few kB of TOML;
/// the limit keeps `vepic check /dev/zero` (or a large file named by
/// mistake) from reading until memory runs out.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;

/// Reads a scene file of at most [`MAX_SCENE_BYTES`] (also from a device
/// or a pipe, which have no length to check first).
fn read_scene_text(path: &Path) -> Result<String> {
    use std::io::Read;
    let io = |e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_SCENE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_SCENE_BYTES {
        return Err(Error::Scene {
            location: SceneLocation {
                file: path.to_path_buf(),
                line: None,
                column: None,
                field: None,
            },
            message: format!(
                "the file is larger than {} MiB: not a scene (scenes are a few kB of TOML)",
                MAX_SCENE_BYTES >> 20
            ),
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        let (line, column) = line_col_bytes(e.as_bytes(), e.utf8_error().valid_up_to());
        Error::Scene {
            location: SceneLocation {
                file: path.to_path_buf(),
                line: Some(line),
                column: Some(column),
                field: None,
            },
            message: "the file is not UTF-8 text".into(),
        }
    })
}

/// 1-based line and byte column of a byte offset into raw bytes (the
/// file before it is known to be UTF-8).
fn line_col_bytes(bytes: &[u8], offset: usize) -> (usize, usize) {
    let before = &bytes[..offset.min(bytes.len())];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let column = before.len() - before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// The lengths of the arrays inside geometry entries and boundary tables.
/// Those are internally tagged (`shape = …`, `type = …`), which serde
/// reads through a buffer without toml's positions, so a wrong length found
/// there would be reported without its line: checked here first, on the
/// document, with the field and the line.
fn check_tagged_array_lengths(path: &Path, text: &str, overridden: &[String]) -> Result<()> {
    let Ok(doc) = toml_edit::Document::parse(text.to_string()) else {
        return Ok(()); // toml reports the syntax error with its position
    };
    let len = |v: &toml_edit::Value| v.as_array().map(toml_edit::Array::len);
    let bad =
        |field: String, message: String| scene_error(path, overridden, locate(text, &field), Some(field), message);
    let pair_len = |field: String, v: &toml_edit::Value| -> Result<()> {
        match len(v) {
            Some(n) if n != 2 => Err(bad(
                field,
                format!("invalid length {n}, expected an array of 2 numbers"),
            )),
            _ => Ok(()),
        }
    };
    if let Some(entries) = doc.get("geometry").and_then(toml_edit::Item::as_array_of_tables) {
        for (k, t) in entries.iter().enumerate() {
            for key in ["x", "z", "centre", "stress"] {
                if let Some(v) = t.get(key).and_then(toml_edit::Item::as_value) {
                    pair_len(format!("geometry.{k}.{key}"), v)?;
                }
            }
            if let Some(vs) = t.get("vertices").and_then(toml_edit::Item::as_array) {
                for (i, v) in vs.iter().enumerate() {
                    if let Some(n) = len(v).filter(|&n| n != 2) {
                        return Err(bad(
                            format!("geometry.{k}.vertices"),
                            format!("vertex {} has {n} coordinates, expected 2: [x, z]", i + 1),
                        ));
                    }
                }
            }
        }
    }
    if let Some(b) = doc.get("boundary").and_then(toml_edit::Item::as_table_like) {
        for side in ["left", "right", "bottom", "top"] {
            let Some(t) = b.get(side).and_then(toml_edit::Item::as_table_like) else {
                continue;
            };
            if let Some(v) = t.get("centre").and_then(toml_edit::Item::as_value) {
                pair_len(format!("boundary.{side}.centre"), v)?;
            }
            if let Some(g) = t.get("gradient").and_then(toml_edit::Item::as_array) {
                let got = match g.len() {
                    2 => g
                        .iter()
                        .find_map(|r| len(r).filter(|&n| n != 2))
                        .map(|n| format!("a row of {n} numbers")),
                    rows => Some(format!("{rows} rows")),
                };
                if let Some(got) = got {
                    return Err(bad(
                        format!("boundary.{side}.gradient"),
                        format!("expected a 2 × 2 matrix [[a, b], [c, d]], got {got}"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    line_col_bytes(text.as_bytes(), offset)
}

/// The dotted key whose value spans `offset`, found in the parsed document.
fn field_at(text: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::Document::parse(text.to_string()).ok()?;
    fn walk(item: &toml_edit::Item, offset: usize, path: &mut Vec<String>) -> bool {
        let contains = |span: Option<std::ops::Range<usize>>| span.is_some_and(|s| s.contains(&offset));
        match item {
            toml_edit::Item::Table(t) => {
                for (k, v) in t.iter() {
                    path.push(k.to_string());
                    if walk(v, offset, path) {
                        return true;
                    }
                    path.pop();
                }
                false
            }
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    path.push(i.to_string());
                    for (k, v) in t.iter() {
                        path.push(k.to_string());
                        if walk(v, offset, path) {
                            return true;
                        }
                        path.pop();
                    }
                    path.pop();
                }
                false
            }
            toml_edit::Item::Value(v) => {
                if let toml_edit::Value::InlineTable(t) = v {
                    for (k, v) in t.iter() {
                        path.push(k.to_string());
                        if contains(v.span()) {
                            return true;
                        }
                        path.pop();
                    }
                }
                contains(v.span())
            }
            toml_edit::Item::None => false,
        }
    }
    let mut path = Vec::new();
    walk(doc.as_item(), offset, &mut path).then(|| path.join("."))
}

/// Span (line, column) of the value at a dotted path, if present in the text.
fn locate(text: &str, field: &str) -> (Option<usize>, Option<usize>) {
    let Ok(doc) = toml_edit::Document::parse(text.to_string()) else {
        return (None, None);
    };
    let mut item = doc.as_item();
    // An entry of an array of tables, to look the next segment up in.
    let mut entry: Option<&toml_edit::Table> = None;
    let mut span = None;
    for seg in field.split('.') {
        if let Some(t) = entry.take() {
            let Some(i) = t.get(seg) else { break };
            if i.span().is_some() {
                span = i.span();
            }
            item = i;
            continue;
        }
        let next = match (item, seg.parse::<usize>()) {
            (toml_edit::Item::ArrayOfTables(a), Ok(i)) => {
                let Some(t) = a.get(i) else { break };
                if t.span().is_some() {
                    span = t.span();
                }
                entry = Some(t);
                continue;
            }
            (toml_edit::Item::Value(toml_edit::Value::Array(a)), Ok(i)) => a.get(i).map(|v| (None, v.span())),
            (toml_edit::Item::Value(toml_edit::Value::InlineTable(t)), _) => t.get(seg).map(|v| (None, v.span())),
            (it, _) => it.get(seg).map(|i| (Some(i), i.span())),
        };
        let Some((next_item, next_span)) = next else { break };
        if next_span.is_some() {
            span = next_span;
        }
        match next_item {
            Some(i) => item = i,
            None => break,
        }
    }
    match span {
        Some(s) => {
            let (l, c) = line_col(text, s.start);
            (Some(l), Some(c))
        }
        None => (None, None),
    }
}

/// Symbol aliases accepted by `--set` for material fields (the paper's letters).
const ALIASES: &[(&str, &str)] = &[
    ("eta", "viscosity"),
    ("xi", "bulk_viscosity"),
    ("rho", "density"),
    ("mu", "shear_modulus"),
    ("K", "bulk_modulus"),
    ("tau_yield", "cohesion"),
];

/// Applies `key.path=value` overrides; values are TOML (`1e5`, `"open"`,
/// `[0, 1]`, `{ type = "moving_wall", vz = -1 }`), bare words are strings.
fn apply_overrides(path: &Path, text: &str, overrides: &[String]) -> Result<(String, Vec<String>)> {
    if overrides.is_empty() {
        return Ok((text.to_string(), Vec::new()));
    }
    let bad = |field: Option<String>, message: String| Error::Scene {
        location: SceneLocation {
            file: path.to_path_buf(),
            line: None,
            column: None,
            field,
        },
        message,
    };
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        let (line, column) = e.span().map(|s| line_col(text, s.start)).unzip();
        Error::Scene {
            location: SceneLocation {
                file: path.to_path_buf(),
                line,
                column,
                field: None,
            },
            message: e.message().to_string(),
        }
    })?;
    let mut done = Vec::new();
    for o in overrides {
        let Some((key, raw)) = o.split_once('=') else {
            return Err(bad(None, format!("--set expects KEY=VALUE, got `{o}`")));
        };
        let key = key.trim();
        let raw = raw.trim();
        let value: toml_edit::Value = raw.parse().unwrap_or_else(|_| raw.into());
        let segs: Vec<&str> = key.split('.').collect();
        if segs.iter().any(|s| s.is_empty()) {
            return Err(bad(
                Some(key.into()),
                format!("--set: `{key}` is not a dotted field path"),
            ));
        }
        set_path(doc.as_item_mut(), &segs, value).map_err(|m| bad(Some(key.into()), format!("--set {key}: {m}")))?;
        done.push(key.to_string());
    }
    Ok((doc.to_string(), done))
}

/// Sets the value at `segs` below `item`: table keys (created when
/// missing), numeric indices into arrays of tables, and the paper's symbols
/// for a last segment that names an existing field by its alias.
fn set_path(item: &mut toml_edit::Item, segs: &[&str], value: toml_edit::Value) -> std::result::Result<(), String> {
    let (seg, rest) = segs.split_first().ok_or("empty path")?;
    if let Some(arr) = item.as_array_of_tables_mut() {
        let idx: usize = seg
            .parse()
            .map_err(|_| format!("`{seg}` is not an index into an array of tables"))?;
        let len = arr.len();
        let t = arr
            .get_mut(idx)
            .ok_or(format!("index {idx} is past the {len} entries"))?;
        if rest.is_empty() {
            return Err("cannot replace a whole table".into());
        }
        let mut inner = toml_edit::Item::Table(std::mem::take(t));
        let r = set_path(&mut inner, rest, value);
        if let toml_edit::Item::Table(back) = inner {
            *t = back;
        }
        return r;
    }
    let t = item
        .as_table_like_mut()
        .ok_or(format!("`{seg}` is not inside a table"))?;
    if rest.is_empty() {
        let key = ALIASES
            .iter()
            .find(|(alias, full)| alias == seg && t.contains_key(full))
            .map_or(*seg, |(_, full)| *full);
        t.insert(key, toml_edit::Item::Value(value));
        return Ok(());
    }
    if t.get(seg).is_none() {
        t.insert(seg, toml_edit::Item::Table(toml_edit::Table::new()));
    }
    set_path(t.get_mut(seg).ok_or("unreachable")?, rest, value)
}

/// Whether `field` (a dotted path) is, or lies inside, one set by an
/// override (the overrides' aliases resolved).
fn set_by_override(overridden: &[String], field: &str) -> bool {
    let resolved = |o: &String| -> String {
        match o.rsplit_once('.') {
            Some((head, last)) => match ALIASES.iter().find(|(a, _)| *a == last) {
                Some((_, full)) => format!("{head}.{full}"),
                None => o.clone(),
            },
            None => o.clone(),
        }
    };
    overridden
        .iter()
        .map(resolved)
        .any(|o| o == field || field.starts_with(&format!("{o}.")))
}

/// A scene error at `(line, column)` of `path`, for `field`, noting when an
/// override set the value there.
fn scene_error(
    path: &Path,
    overridden: &[String],
    (line, column): (Option<usize>, Option<usize>),
    field: Option<String>,
    mut message: String,
) -> Error {
    if field.as_deref().is_some_and(|f| set_by_override(overridden, f)) {
        message.push_str(" (value set with --set)");
    }
    Error::Scene {
        location: SceneLocation {
            file: path.to_path_buf(),
            line,
            column,
            field,
        },
        message,
    }
}

struct Validator<'a> {
    path: &'a Path,
    text: &'a str,
    overridden: &'a [String],
    warnings: Vec<String>,
}

impl Validator<'_> {
    fn err(&self, field: &str, message: impl Into<String>) -> Error {
        scene_error(
            self.path,
            self.overridden,
            locate(self.text, field),
            Some(field.to_string()),
            message.into(),
        )
    }

    fn positive(&self, field: &str, v: f64, what: &str) -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("{what} must be positive and finite, got {v}")))
        }
    }

    fn finite(&self, field: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be finite, got {v}")))
        }
    }

    fn range(&self, field: &str, r: [f64; 2]) -> Result<[f64; 2]> {
        self.finite(field, r[0])?;
        self.finite(field, r[1])?;
        if r[1] > r[0] {
            Ok(r)
        } else {
            Err(self.err(
                field,
                format!("must be an increasing pair [min, max], got [{}, {}]", r[0], r[1]),
            ))
        }
    }

    fn build(&mut self, f: &SceneFile) -> Result<ModelSpec> {
        // Mesh and resolution.
        let mx = self.range("mesh.x", f.mesh.x)?;
        let mz = self.range("mesh.z", f.mesh.z)?;
        for (field, n) in [("mesh.nx", f.mesh.nx), ("mesh.nz", f.mesh.nz)] {
            if n < 1 {
                return Err(self.err(field, format!("the number of elements must be at least 1, got {n}")));
            }
            if n > 1 << 15 {
                return Err(self.err(
                    field,
                    format!("{n} elements along one side is beyond what vepic can index; use at most 32768"),
                ));
            }
        }
        let (nx, nz) = (f.mesh.nx as usize, f.mesh.nz as usize);

        // Particles.
        let p = &f.particles;
        if p.per_cell < 1 || p.per_cell > 1024 {
            return Err(self.err(
                "particles.per_cell",
                format!("must be between 1 and 1024, got {}", p.per_cell),
            ));
        }
        let target = p.per_cell as usize;
        let min = p.min_per_cell.unwrap_or(((target as i64) / 2).max(1));
        let max = p
            .max_per_cell
            .unwrap_or(((target as i64 * 5 + 1) / 2).max(target as i64 + 1));
        if min < 1 || min > target as i64 {
            return Err(self.err(
                "particles.min_per_cell",
                format!("must be between 1 and per_cell = {target}, got {min}"),
            ));
        }
        if max < target as i64 {
            return Err(self.err(
                "particles.max_per_cell",
                format!("must be at least per_cell = {target}, got {max}"),
            ));
        }
        if !(0.0..=1.0).contains(&p.jitter) {
            return Err(self.err(
                "particles.jitter",
                format!("must be in [0, 1] (sub-cells), got {}", p.jitter),
            ));
        }
        let need = estimated_memory(nx as u64, nz as u64, max as u64);
        let have = available_memory();
        if need > have {
            return Err(self.err(
                "mesh.nx",
                format!(
                    "{nx} × {nz} elements with up to {max} particles per cell need about {:.1} GiB, more than the {:.1} GiB this machine has free",
                    need as f64 / (1u64 << 30) as f64,
                    have as f64 / (1u64 << 30) as f64
                ),
            ));
        }

        // Materials.
        if f.materials.is_empty() {
            return Err(self.err("materials", "the scene defines no material"));
        }
        if f.materials.len() >= u16::MAX as usize {
            return Err(self.err("materials", "too many materials"));
        }
        let mut materials = Vec::new();
        let mut index = BTreeMap::new();
        for (name, m) in &f.materials {
            let base = format!("materials.{name}");
            let density = m.density;
            if !density.is_finite() || density < 0.0 {
                return Err(self.err(
                    &format!("{base}.density"),
                    format!("density must be zero or positive and finite, got {density}"),
                ));
            }
            let viscosity = self.positive(&format!("{base}.viscosity"), m.viscosity, "viscosity")?;
            let bulk = match m.bulk_viscosity {
                Some(xi) => Some(self.positive(&format!("{base}.bulk_viscosity"), xi, "bulk viscosity")?),
                None => None,
            };
            index.insert(name.clone(), materials.len() as u16);
            let modulus = |key: &str, v: Option<f64>, what: &str| -> Result<Option<f64>> {
                v.map(|v| self.positive(&format!("{base}.{key}"), v, what)).transpose()
            };
            let shear_modulus = modulus("shear_modulus", m.shear_modulus, "the shear modulus")?;
            let bulk_modulus = modulus("bulk_modulus", m.bulk_modulus, "the bulk modulus")?;
            let yield_law = match &m.yield_law {
                None => None,
                Some(y) => {
                    let cohesion = self.positive(&format!("{base}.yield.cohesion"), y.cohesion, "the cohesion")?;
                    if !(0.0..90.0).contains(&y.friction_angle) {
                        return Err(self.err(
                            &format!("{base}.yield.friction_angle"),
                            format!(
                                "the friction angle must be in [0, 90) degrees, got {}",
                                y.friction_angle
                            ),
                        ));
                    }
                    let softening = match &y.softening {
                        None => None,
                        Some(sf) => {
                            let f = format!("{base}.yield.softening");
                            if !(sf.start >= 0.0 && sf.end > sf.start && sf.end.is_finite()) {
                                return Err(self.err(&f, "softening needs 0 ≤ start < end (plastic strains)"));
                            }
                            if !(sf.factor > 0.0 && sf.factor <= 1.0) {
                                return Err(
                                    self.err(&f, format!("the softening factor must be in (0, 1], got {}", sf.factor))
                                );
                            }
                            Some(crate::material::Softening {
                                start: sf.start,
                                end: sf.end,
                                factor: sf.factor,
                            })
                        }
                    };
                    Some(crate::material::YieldLaw {
                        cohesion,
                        friction_angle: y.friction_angle.to_radians(),
                        softening,
                    })
                }
            };
            materials.push(Material {
                name: name.clone(),
                density,
                viscosity,
                bulk_viscosity: bulk,
                shear_modulus,
                bulk_modulus,
                yield_law,
            });
        }
        let elastic = self.elasticity(f.elasticity.as_ref(), &materials)?;

        // Boundary.
        let sides = [
            (Side::Left, &f.boundary.left),
            (Side::Right, &f.boundary.right),
            (Side::Bottom, &f.boundary.bottom),
            (Side::Top, &f.boundary.top),
        ];
        let mut conds = [SideCondition::FreeSlip; 4];
        for (k, (side, s)) in sides.iter().enumerate() {
            let field = format!("boundary.{}", side.name());
            conds[k] = self.side(&field, *side, s, f.mesh.x)?;
        }
        let boundary = Boundary {
            left: conds[0],
            right: conds[1],
            bottom: conds[2],
            top: conds[3],
        };
        let per_l = boundary.left == SideCondition::Periodic;
        let per_r = boundary.right == SideCondition::Periodic;
        if per_l != per_r {
            return Err(self.err(
                if per_l { "boundary.right" } else { "boundary.left" },
                "periodic x needs both left and right to be \"periodic\"",
            ));
        }
        if boundary.bottom == SideCondition::Periodic || boundary.top == SideCondition::Periodic {
            return Err(self.err("boundary", "only x can be periodic (left and right)"));
        }
        if per_l && nx < 2 {
            return Err(self.err("mesh.nx", "a periodic mesh needs at least 2 elements in x"));
        }
        if let Some(why) = boundary.undetermined_motion() {
            return Err(self.err("boundary", format!("the velocity is undetermined: {why}")));
        }

        let mesh = Mesh::uniform(nx, nz, mx, mz, per_l);

        // Geometry.
        if f.geometry.is_empty() {
            return Err(self.err(
                "geometry",
                "the scene assigns no material: add at least one [[geometry]] entry",
            ));
        }
        let mut regions = Vec::new();
        for (k, g) in f.geometry.iter().enumerate() {
            regions.push(self.region(&format!("geometry.{k}"), g, &index, &materials)?);
        }
        // Every particle must get a material; every entry must own some particle.
        let swarm = crate::swarm::Swarm::regular(&mesh, target, p.jitter, p.seed);
        let mut owned = vec![0usize; regions.len()];
        for q in 0..swarm.len() {
            match regions.iter().rposition(|r| r.shape.contains(swarm.x[q], swarm.z[q])) {
                Some(k) => owned[k] += 1,
                None => {
                    return Err(self.err(
                        "geometry",
                        format!(
                            "no geometry entry covers the point ({:.4e}, {:.4e}); start with shape = \"everywhere\" or a layer covering the box",
                            swarm.x[q], swarm.z[q]
                        ),
                    ));
                }
            }
        }
        if let Some(k) = owned.iter().position(|&c| c == 0) {
            return Err(self.err(
                &format!("geometry.{k}"),
                "this entry assigns its material to no particle (it lies outside the box, is too small for the resolution, or later entries cover it)",
            ));
        }

        // Time control.
        let courant = self.positive("time.courant", f.time.courant, "the Courant number")?;
        let stabilization = match f.time.stabilization {
            None => 0.0,
            Some(t) if t.is_finite() && (0.0..=1.0).contains(&t) => t,
            Some(t) => return Err(self.err("time.stabilization", format!("θ must lie in [0, 1], got {t}"))),
        };
        if courant > 1.0 {
            self.warnings.push(format!(
                "time.courant = {courant} exceeds 1: particles may cross more than one element per step"
            ));
        }
        let dt_max = match f.time.dt_max {
            Some(v) => Some(self.positive("time.dt_max", v, "dt_max")?),
            None => None,
        };
        let end = match f.time.end {
            Some(v) => Some(self.positive("time.end", v, "the end time")?),
            None => None,
        };
        if let (Some(e), Some(end)) = (&elastic, end)
            && e.dt_e > end
        {
            let given = f.elasticity.as_ref().and_then(|e| e.dt_e).is_some();
            let source = if given {
                "dt_e".to_string()
            } else {
                let frac = f.elasticity.as_ref().and_then(|e| e.dt_e_fraction).unwrap_or(0.1);
                format!("the default dt_e ({frac} × the shortest relaxation time)")
            };
            self.warnings.push(format!(
                "{source} = {:e} is longer than the whole run (time.end = {end:e}): the whole run is less than one elastic \
                 interval (the solve's effective viscosity is that of a step longer than the run); set elasticity.dt_e \
                 to a fraction of time.end",
                e.dt_e
            ));
        }
        let gravity = [
            self.finite("physics.gravity", f.physics.gravity[0])?,
            self.finite("physics.gravity", f.physics.gravity[1])?,
        ];

        // Solver.
        let stokes = StokesSettings {
            penalty: self.positive("solver.penalty", f.solver.penalty, "the penalty")?,
            divergence_tolerance: self.positive(
                "solver.divergence_tolerance",
                f.solver.divergence_tolerance,
                "the tolerance",
            )?,
            max_iterations: if f.solver.max_pressure_iterations >= 1 {
                f.solver.max_pressure_iterations as usize
            } else {
                return Err(self.err("solver.max_pressure_iterations", "must be at least 1"));
            },
        };

        // Nonlinear loop (used only with yield).
        let min_visc = materials.iter().map(|m| m.viscosity).fold(f64::INFINITY, f64::min);
        let tol = match f.solver.nonlinear_tolerance {
            Some(t) => self.positive("solver.nonlinear_tolerance", t, "the tolerance")?,
            None => NonlinearSettings::default().velocity_tolerance,
        };
        let nonlinear = NonlinearSettings {
            velocity_tolerance: tol,
            residual_tolerance: tol,
            max_iterations: match f.solver.max_nonlinear_iterations {
                Some(n) if n >= 1 => n as usize,
                Some(_) => return Err(self.err("solver.max_nonlinear_iterations", "must be at least 1")),
                None => NonlinearSettings::default().max_iterations,
            },
            strict: f.solver.strict_convergence,
            viscosity_floor: match f.solver.viscosity_floor {
                Some(v) => self.positive("solver.viscosity_floor", v, "the viscosity floor")?,
                None => 1e-3 * min_visc,
            },
            method: match (f.solver.nonlinear_method.as_deref(), f.solver.anderson_depth) {
                (None | Some("picard"), None) => NonlinearMethod::Picard,
                (Some("picard"), Some(_)) => {
                    self.warnings
                        .push("solver.anderson_depth is ignored: nonlinear_method is \"picard\"".into());
                    NonlinearMethod::Picard
                }
                (Some("newton"), _) => NonlinearMethod::Newton,
                (Some("anderson"), d) | (None, d @ Some(_)) => NonlinearMethod::Anderson {
                    depth: match d {
                        None => 5,
                        Some(d) if (1..=50).contains(&d) => d as usize,
                        Some(d) => {
                            return Err(self.err("solver.anderson_depth", format!("must be between 1 and 50, got {d}")));
                        }
                    },
                },
                (Some(other), _) => {
                    return Err(self.err(
                        "solver.nonlinear_method",
                        format!("unknown method `{other}`; known: picard, anderson, newton"),
                    ));
                }
            },
        };
        if !materials.iter().any(|m| m.yield_law.is_some())
            && (f.solver.nonlinear_tolerance.is_some() || f.solver.max_nonlinear_iterations.is_some())
        {
            self.warnings
                .push("solver.nonlinear_* is set but no material can yield: the scene runs no nonlinear loop".into());
        }

        // Analytic solution.
        let analytic = match &f.analytic {
            None => None,
            Some(a) => Some(self.analytic(a, &boundary, &mesh, &materials, &regions, &index, gravity)?),
        };
        if let Some(a) = &analytic {
            // No analytic solution here has yield: with a yield law the
            // column is the response without failure (a probe could read a
            // 37 % "error" that is the yield itself).
            let yielding: Vec<String> = materials
                .iter()
                .filter(|m| m.yield_law.is_some())
                .map(|m| format!("`{}`", m.name))
                .collect();
            if !yielding.is_empty() {
                self.warnings.push(format!(
                    "the {} solution has no yield but {} can yield: the `_analytic` values are the response without failure, exact only until a particle yields (the run's closing errors are split there)",
                    a.name(),
                    yielding.join(", ")
                ));
            }
        }

        // Probes.
        let mut probes = Vec::new();
        let mut names = std::collections::BTreeSet::new();
        let mut n_tracers = 0;
        for (k, pf) in f.probes.iter().enumerate() {
            let base = format!("probes.{k}");
            if pf.name.is_empty() || pf.name.contains([',', '"', '\n']) {
                return Err(self.err(
                    &format!("{base}.name"),
                    "a probe name must be non-empty and contain no comma, quote or newline (it becomes a CSV column)",
                ));
            }
            if !names.insert(pf.name.clone()) {
                return Err(self.err(
                    &format!("{base}.name"),
                    format!("probe name `{}` is used twice", pf.name),
                ));
            }
            let quantity = Quantity::parse(&pf.quantity).ok_or_else(|| {
                let known: Vec<&str> = Quantity::ALL.iter().map(|(n, _)| *n).collect();
                self.err(
                    &format!("{base}.quantity"),
                    format!("unknown quantity `{}`; known: {}", pf.quantity, known.join(", ")),
                )
            })?;
            let n_sites = pf.point.is_some() as u8
                + pf.tracer.is_some() as u8
                + pf.region.is_some() as u8
                + pf.domain as u8
                + pf.surface_x.is_some() as u8
                + pf.surface_range.is_some() as u8;
            if n_sites > 1 {
                return Err(self.err(
                    &base,
                    "give one of point, tracer, region, domain, surface_x or surface_range",
                ));
            }
            let on_surface = matches!(
                quantity,
                Quantity::Topography | Quantity::TopographyMax | Quantity::TopographyArgmax
            );
            if on_surface && boundary.top != SideCondition::FreeSurface {
                return Err(self.err(
                    &format!("{base}.quantity"),
                    "topography needs a free-surface top (boundary.top = \"free_surface\")",
                ));
            }
            let wants = if quantity == Quantity::Topography {
                (
                    pf.surface_x.is_some(),
                    "topography is read at a point of the surface: give surface_x = x",
                )
            } else {
                (
                    pf.surface_range.is_some(),
                    "topography_max and topography_argmax are read over a stretch of the surface: give surface_range = [x0, x1]",
                )
            };
            if on_surface != (pf.surface_x.is_some() || pf.surface_range.is_some()) || (on_surface && !wants.0) {
                return Err(self.err(
                    &base,
                    if on_surface {
                        wants.1
                    } else {
                        "surface_x and surface_range are for the topography quantities"
                    },
                ));
            }
            let inside = |q: [f64; 2]| q[0] >= mx[0] && q[0] <= mx[1] && q[1] >= mz[0] && q[1] <= mz[1];
            let site = if let Some(x) = pf.surface_x {
                if !(x.is_finite() && x >= mx[0] && x <= mx[1]) {
                    return Err(self.err(&format!("{base}.surface_x"), "the point lies outside the box"));
                }
                Site::Surface { x0: x, x1: x }
            } else if let Some(r) = pf.surface_range {
                let r = self.range(&format!("{base}.surface_range"), r)?;
                Site::Surface { x0: r[0], x1: r[1] }
            } else if let Some(pt) = pf.point {
                if !inside(pt) {
                    return Err(self.err(&format!("{base}.point"), "the point lies outside the box"));
                }
                Site::Point { x: pt[0], z: pt[1] }
            } else if let Some(pt) = pf.tracer {
                if !inside(pt) {
                    return Err(self.err(&format!("{base}.tracer"), "the tracer starts outside the box"));
                }
                n_tracers += 1;
                Site::Tracer {
                    x: pt[0],
                    z: pt[1],
                    index: n_tracers - 1,
                }
            } else if let Some(r) = &pf.region {
                let x = self.range(&format!("{base}.region.x"), r.x)?;
                let z = self.range(&format!("{base}.region.z"), r.z)?;
                // The probe is a mean over the particles inside: a region
                // that holds none at the start would read NaN every step.
                if swarm.in_rectangle(x, z).next().is_none() {
                    let outside = x[1] < mx[0] || x[0] > mx[1] || z[1] < mz[0] || z[0] > mz[1];
                    return Err(self.err(
                        &format!("{base}.region"),
                        if outside {
                            format!(
                                "the region lies outside the box [{}, {}] × [{}, {}]",
                                mx[0], mx[1], mz[0], mz[1]
                            )
                        } else {
                            format!(
                                "the region holds no particle at the start: it is smaller than the particle spacing (about {:.3e} × {:.3e}); enlarge it or raise particles.per_cell",
                                (mx[1] - mx[0]) / (nx as f64 * (target as f64).sqrt()),
                                (mz[1] - mz[0]) / (nz as f64 * (target as f64).sqrt())
                            )
                        },
                    ));
                }
                Site::Region { x, z }
            } else {
                Site::Domain
            };
            if quantity == Quantity::Vrms && site != Site::Domain {
                return Err(self.err(
                    &format!("{base}.quantity"),
                    "vrms is a whole-box quantity: use it without point, tracer or region",
                ));
            }
            let probe_analytic = if pf.analytic {
                let Some(a) = &analytic else {
                    return Err(self.err(
                        &format!("{base}.analytic"),
                        "the probe asks for an analytic value but the scene has no [analytic] section",
                    ));
                };
                if !a.provides().contains(&quantity) {
                    return Err(self.err(
                        &format!("{base}.quantity"),
                        format!("the {} solution does not give `{}`", a.name(), pf.quantity),
                    ));
                }
                let point = match site {
                    Site::Point { x, z } | Site::Tracer { x, z, .. } => Some((x, z)),
                    _ => None,
                };
                if let (Analytic::Compression(_), Some(AnalyticFile::Compression { material })) = (a, &f.analytic) {
                    let Some((x, z)) = point else {
                        return Err(self.err(
                            &base,
                            "the compression solution varies in space: its probes need a point or tracer",
                        ));
                    };
                    let here = material_at(&regions, x, z).map(|m| materials[m as usize].name.as_str());
                    // The analytic field holds in the sample and, when the far side is
                    // open, in the background too; pressure and stress only in the sample.
                    if matches!(
                        quantity,
                        Quantity::Pressure | Quantity::TauXx | Quantity::SqrtJ2 | Quantity::StrainRate
                    ) && here != Some(material.as_str())
                    {
                        return Err(self.err(&base, format!("the compression solution's pressure and stress hold inside the sample `{material}`; this probe starts in `{}`", here.unwrap_or("nothing"))));
                    }
                }
                Some(a.clone())
            } else {
                None
            };
            probes.push(Probe {
                name: pf.name.clone(),
                quantity,
                site,
                analytic: probe_analytic,
            });
        }

        Ok(ModelSpec {
            mesh,
            materials,
            regions,
            boundary,
            gravity,
            particles: ParticleSettings {
                population: Population {
                    target,
                    min: min as usize,
                    max: max as usize,
                },
                jitter: p.jitter,
                seed: p.seed,
            },
            time: TimeControl {
                courant,
                dt_max,
                end,
                stabilization,
            },
            stokes,
            probes,
            elastic,
            nonlinear,
        })
    }

    /// The elastic time control: present exactly when some material has a
    /// shear or bulk modulus.
    fn elasticity(&mut self, e: Option<&ElasticityFile>, materials: &[Material]) -> Result<Option<ElasticSettings>> {
        let shortest = materials
            .iter()
            .flat_map(|m| [m.relaxation_time(), m.bulk_relaxation_time()])
            .flatten()
            .fold(f64::INFINITY, f64::min);
        let any = materials
            .iter()
            .any(|m| m.shear_modulus.is_some() || m.bulk_modulus.is_some());
        if !any {
            if e.is_some() {
                return Err(self.err(
                    "elasticity",
                    "the scene sets [elasticity] but no material has a shear or bulk modulus; a viscous scene carries no elastic terms",
                ));
            }
            return Ok(None);
        }
        let dt_e = match e.and_then(|e| e.dt_e) {
            Some(v) => self.positive("elasticity.dt_e", v, "dt_e")?,
            None => {
                let frac = e.and_then(|e| e.dt_e_fraction).unwrap_or(0.1);
                let frac = self.positive("elasticity.dt_e_fraction", frac, "dt_e_fraction")?;
                if !shortest.is_finite() {
                    return Err(self.err(
                        "elasticity.dt_e",
                        "no material has a finite relaxation time (elastic bulk without bulk viscosity): give dt_e",
                    ));
                }
                frac * shortest
            }
        };
        let scheme = match e.and_then(|e| e.scheme.as_deref()).unwrap_or("exponential") {
            "exponential" => HistoryScheme::Exponential,
            "first_order" => HistoryScheme::FirstOrder,
            other => {
                return Err(self.err(
                    "elasticity.scheme",
                    format!("unknown history scheme `{other}`; known: exponential, first_order"),
                ));
            }
        };
        let smoothing = e.and_then(|e| e.smoothing).unwrap_or(true);
        if shortest.is_finite() && dt_e > 0.2 * shortest {
            self.warnings.push(format!(
                "dt_e = {dt_e:e} exceeds 0.2 × the shortest relaxation time ({shortest:e}): the elastic history is under-resolved"
            ));
        }
        Ok(Some(ElasticSettings {
            dt_e,
            scheme,
            smoothing,
        }))
    }

    fn side(&self, field: &str, side: Side, s: &SideFile, x_range: [f64; 2]) -> Result<SideCondition> {
        let until = |u: Option<f64>| -> Result<Option<f64>> {
            match u {
                Some(v) if !(v.is_finite() && v >= 0.0) => {
                    Err(self.err(&format!("{field}.until"), format!("must be a time ≥ 0, got {v}")))
                }
                u => Ok(u),
            }
        };
        Ok(match s {
            SideFile::FreeSlip => SideCondition::FreeSlip,
            SideFile::NoSlip => SideCondition::NoSlip,
            SideFile::Open => SideCondition::Open,
            SideFile::OpenHydrostatic { column_x } => {
                if side == Side::Top {
                    return Err(self.err(
                        field,
                        "open_hydrostatic is for the left, right and bottom sides (a top carries no column; use \"open\")",
                    ));
                }
                if column_x.is_some() && side != Side::Bottom {
                    return Err(self.err(
                        &format!("{field}.column_x"),
                        "only the bottom takes column_x (a side's column is the one at that side)",
                    ));
                }
                if let Some(x) = column_x {
                    let [x0, x1] = x_range;
                    if !(x.is_finite() && *x >= x0 && *x <= x1) {
                        return Err(self.err(
                            &format!("{field}.column_x"),
                            format!("must lie in the box, {x0} ≤ x ≤ {x1}, got {x}"),
                        ));
                    }
                }
                SideCondition::OpenHydrostatic { column_x: *column_x }
            }
            SideFile::FreeSurface => {
                if side != Side::Top {
                    return Err(self.err(field, "free_surface is for the top side"));
                }
                SideCondition::FreeSurface
            }
            SideFile::Periodic => SideCondition::Periodic,
            SideFile::Velocity { vx, vz, until: u } => SideCondition::Velocity {
                vx: self.finite(&format!("{field}.vx"), *vx)?,
                vz: self.finite(&format!("{field}.vz"), *vz)?,
                until: until(*u)?,
            },
            SideFile::MovingWall { vx, vz, until: u } => {
                let (normal, wrong, key) = match side.normal_component() {
                    0 => (vx, vz, "vx"),
                    _ => (vz, vx, "vz"),
                };
                if wrong.is_some() {
                    return Err(self.err(field, format!("a moving {} wall moves along its normal: give `{key}` only (its tangential velocity is free)", side.name())));
                }
                let Some(v) = normal else {
                    return Err(self.err(
                        field,
                        format!("a moving {} wall needs its normal velocity `{key}`", side.name()),
                    ));
                };
                SideCondition::MovingWall {
                    normal_velocity: self.finite(&format!("{field}.{key}"), *v)?,
                    until: until(*u)?,
                }
            }
            SideFile::Flow { gradient, centre } => {
                for v in gradient.iter().flatten() {
                    self.finite(&format!("{field}.gradient"), *v)?;
                }
                self.finite(&format!("{field}.centre"), centre[0])?;
                self.finite(&format!("{field}.centre"), centre[1])?;
                SideCondition::Flow {
                    gradient: *gradient,
                    centre: *centre,
                }
            }
        })
    }

    fn region(
        &self,
        base: &str,
        g: &GeometryFile,
        index: &BTreeMap<String, u16>,
        materials: &[Material],
    ) -> Result<Region> {
        let (material, shape) = match g {
            GeometryFile::Everywhere { material, .. } => (material, Shape::Everywhere),
            GeometryFile::Layer { material, z, .. } => (
                material,
                Shape::Layer {
                    z: self.range(&format!("{base}.z"), *z)?,
                },
            ),
            GeometryFile::Rectangle { material, x, z, .. } => (
                material,
                Shape::Rectangle {
                    x: self.range(&format!("{base}.x"), *x)?,
                    z: self.range(&format!("{base}.z"), *z)?,
                },
            ),
            GeometryFile::Circle {
                material,
                centre,
                radius,
                ..
            } => {
                self.finite(&format!("{base}.centre"), centre[0])?;
                self.finite(&format!("{base}.centre"), centre[1])?;
                (
                    material,
                    Shape::Circle {
                        centre: *centre,
                        radius: self.positive(&format!("{base}.radius"), *radius, "the radius")?,
                    },
                )
            }
            GeometryFile::Polygon { material, vertices, .. } => {
                if vertices.len() < 3 {
                    return Err(self.err(&format!("{base}.vertices"), "a polygon needs at least 3 vertices"));
                }
                for v in vertices {
                    self.finite(&format!("{base}.vertices"), v[0])?;
                    self.finite(&format!("{base}.vertices"), v[1])?;
                }
                let shape = Shape::Polygon {
                    vertices: vertices.clone(),
                };
                if shape.area().unwrap_or(0.0) <= 0.0 {
                    return Err(self.err(&format!("{base}.vertices"), "the polygon has zero area"));
                }
                (material, shape)
            }
            GeometryFile::BelowCosine {
                material,
                z0,
                amplitude,
                wavelength,
                ..
            } => (
                material,
                Shape::BelowCosine {
                    z0: self.finite(&format!("{base}.z0"), *z0)?,
                    amplitude: self.finite(&format!("{base}.amplitude"), *amplitude)?,
                    wavelength: self.positive(&format!("{base}.wavelength"), *wavelength, "the wavelength")?,
                },
            ),
        };
        let Some(&m) = index.get(material) else {
            let known: Vec<&str> = index.keys().map(String::as_str).collect();
            return Err(self.err(
                &format!("{base}.material"),
                format!("unknown material `{material}`; the scene defines: {}", known.join(", ")),
            ));
        };
        let initial_stress = match g.stress() {
            Some(st) => {
                self.finite(&format!("{base}.stress"), st[0])?;
                self.finite(&format!("{base}.stress"), st[1])?;
                if materials[m as usize].shear_modulus.is_none() {
                    return Err(self.err(
                        &format!("{base}.stress"),
                        format!("material `{material}` has no shear modulus, so it keeps no stress: an initial stress needs an elastic material"),
                    ));
                }
                Some(st)
            }
            None => None,
        };
        Ok(Region {
            shape,
            material: m,
            initial_stress,
        })
    }

    // The analytic solutions read every part of the validated scene.
    #[allow(clippy::too_many_arguments)]
    fn analytic(
        &mut self,
        a: &AnalyticFile,
        boundary: &Boundary,
        mesh: &Mesh,
        materials: &[Material],
        regions: &[Region],
        index: &BTreeMap<String, u16>,
        gravity: [f64; 2],
    ) -> Result<Analytic> {
        match a {
            AnalyticFile::Flexure {
                material,
                mantle,
                thickness,
                load,
                x_load,
                broken,
            } => {
                let m = self.elastic_material(material, materials, index)?;
                let Some(&k) = index.get(mantle) else {
                    return Err(self.err("analytic.mantle", format!("unknown material `{mantle}`")));
                };
                let rho = materials[k as usize].density;
                let h = self.positive("analytic.thickness", *thickness, "the plate thickness")?;
                let v0 = self.positive("analytic.load", *load, "the line load")?;
                let g = -gravity[1];
                if g <= 0.0 || gravity[0] != 0.0 {
                    return Err(self.err("physics.gravity", "the flexure solution needs gravity straight down"));
                }
                if boundary.top != SideCondition::FreeSurface {
                    return Err(self.err(
                        "analytic",
                        "the flexure solution is the deflection of a free surface: set boundary.top = \"free_surface\"",
                    ));
                }
                let mu = m.shear_modulus.unwrap_or(f64::INFINITY);
                Ok(Analytic::Flexure(crate::analytic::Flexure::new(
                    mu, h, rho, g, v0, *x_load, *broken,
                )))
            }
            AnalyticFile::Compression { material } => {
                let Some(&m) = index.get(material) else {
                    return Err(self.err("analytic.material", format!("unknown material `{material}`")));
                };
                let m = &materials[m as usize];
                let speed = match boundary.top {
                    SideCondition::MovingWall {
                        normal_velocity,
                        until: None,
                    } if normal_velocity < 0.0 => -normal_velocity,
                    _ => {
                        return Err(self.err(
                            "analytic",
                            "the compression solution needs the top to be a moving wall going down at a constant speed: top = { type = \"moving_wall\", vz = -V }",
                        ));
                    }
                };
                if boundary.bottom != SideCondition::FreeSlip || boundary.left != SideCondition::FreeSlip {
                    return Err(self.err(
                        "analytic",
                        "the compression solution needs a free-slip base (bottom) and a free-slip symmetry axis (left)",
                    ));
                }
                if boundary.right != SideCondition::Open {
                    self.warnings.push(
                        "the compression solution assumes a traction-free far side; a closed right wall adds a confining pressure from the background".into(),
                    );
                }
                Ok(Analytic::Compression(Compression {
                    speed,
                    h0: mesh.height(),
                    z_base: mesh.z_range()[0],
                    x_axis: mesh.x_range()[0],
                    viscosity: m.viscosity,
                    bulk_viscosity: m.bulk_viscosity,
                    shear_modulus: m.shear_modulus,
                    bulk_modulus: m.bulk_modulus,
                }))
            }
            AnalyticFile::MaxwellShear { material } => {
                let m = self.elastic_material(material, materials, index)?;
                let (
                    SideCondition::Velocity {
                        vx,
                        vz: 0.0,
                        until: Some(until),
                    },
                    SideCondition::NoSlip,
                ) = (boundary.top, boundary.bottom)
                else {
                    return Err(self.err(
                        "analytic",
                        "the maxwell_shear solution needs a no-slip base and a top moving sideways until a time: top = { type = \"velocity\", vx = V, vz = 0.0, until = T }",
                    ));
                };
                if !boundary.periodic_x() {
                    return Err(self.err(
                        "analytic",
                        "the maxwell_shear solution needs periodic left and right sides",
                    ));
                }
                Ok(Analytic::MaxwellShear(crate::analytic::MaxwellShear {
                    speed: vx,
                    height: mesh.height(),
                    until,
                    viscosity: m.viscosity,
                    shear_modulus: m.shear_modulus.unwrap_or(f64::INFINITY),
                }))
            }
            AnalyticFile::StressBuildup { material } => {
                let m = self.elastic_material(material, materials, index)?;
                let sides = [boundary.left, boundary.right, boundary.bottom, boundary.top];
                let SideCondition::Flow { gradient: g, .. } = sides[0] else {
                    return Err(self.err("analytic", "the stress_buildup solution needs a pure-shear flow on every side: { type = \"flow\", gradient = [[e, 0], [0, -e]] }"));
                };
                if sides.iter().any(|s| *s != sides[0]) || g[0][1] != 0.0 || g[1][0] != 0.0 || g[0][0] != -g[1][1] {
                    return Err(self.err("analytic", "the stress_buildup solution needs the same pure-shear flow gradient [[e, 0], [0, -e]] on every side"));
                }
                Ok(Analytic::StressBuildup(crate::analytic::StressBuildup {
                    strain_rate: g[0][0],
                    viscosity: m.viscosity,
                    shear_modulus: m.shear_modulus.unwrap_or(f64::INFINITY),
                }))
            }
            AnalyticFile::Relaxation { material } => {
                let m = self.elastic_material(material, materials, index)?;
                let k = index[material.as_str()];
                let initial = regions
                    .iter()
                    .rev()
                    .find(|r| r.material == k)
                    .and_then(|r| r.initial_stress);
                let Some(initial) = initial else {
                    return Err(self.err("analytic", format!("the relaxation solution needs an initial stress on `{material}`'s geometry entry (stress = [τ_xx, τ_xz])")));
                };
                if regions.iter().any(|r| r.material != k) {
                    return Err(self.err(
                        "analytic",
                        format!("the relaxation solution needs `{material}` to fill the box"),
                    ));
                }
                Ok(Analytic::Relaxation(crate::analytic::Relaxation {
                    initial,
                    relaxation_time: m.relaxation_time().unwrap_or(f64::INFINITY),
                }))
            }
        }
    }

    fn elastic_material<'m>(
        &self,
        name: &str,
        materials: &'m [Material],
        index: &BTreeMap<String, u16>,
    ) -> Result<&'m Material> {
        let Some(&k) = index.get(name) else {
            return Err(self.err("analytic.material", format!("unknown material `{name}`")));
        };
        let m = &materials[k as usize];
        if m.shear_modulus.is_none() {
            return Err(self.err(
                "analytic.material",
                format!("material `{name}` has no shear modulus: this solution is for a Maxwell material"),
            ));
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column() {
        assert_eq!(line_col("a\nbc\nd", 4), (2, 3));
    }
}
