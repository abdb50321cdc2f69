//! The scene file as serde reads it. Unknown fields are denied, and every
//! rule that concerns one field alone lives in that field's type: a
//! validated newtype of [`super::checked`] (`Positive<Viscosity>`,
//! `Interval`, `ElementCount`, …) whose `TryFrom` refuses a bad value while
//! the file is read, so that `toml`'s error carries the value's span and the
//! message names the file, line, column and field. String choices are enums
//! read the same way, from their spellings.
//!
//! Inside internally tagged tables (`[[geometry]]` entries, boundary sides
//! given as tables, `[analytic]`) serde reads through a buffer that has no
//! positions, so the values there stay plain numbers and the section rules
//! in [`super::validate`] check them against their dotted field.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::Result;
use crate::stokes::StokesSettings;

use super::checked::{
    BulkModulus, BulkViscosity, Cohesion, ColourName, Courant, Density, DtMax, ElasticStep, ElementCount, EndTime,
    Exact, FinitePair, FrictionAngle, Interval, Iterations, Jitter, MethodName, NonNegative, ParticlesPerCell, Penalty,
    Positive, ProbeName, QuantityName, SchemeName, ShearModulus, Stabilization, Tolerance, Viscosity, ViscosityFloor,
};
use super::locate::{locate, scene_error};

mod thermal;

pub use thermal::{SteadyFile, TemperatureFile, ThermalSideFile, ViscosityLawFile};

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
    #[serde(default)]
    pub view: ViewFile,
    /// Temperature and the energy equation (absent: no temperature).
    pub temperature: Option<TemperatureFile>,
    /// Quantities sampled along a line or the surface each step.
    #[serde(default)]
    pub profiles: Vec<ProfileFile>,
    /// What the scene teaches, with its "try this" steps (the window's Lesson panel).
    pub lesson: Option<super::lesson::LessonFile>,
}

/// A profile: one quantity along a line (`line`) or along the top
/// (`surface = true`, or `surface_range = [x0, x1]`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileFile {
    pub name: ProbeName,
    pub quantity: QuantityName,
    pub line: Option<LineFile>,
    #[serde(default)]
    pub surface: bool,
    pub surface_range: Option<Interval>,
    #[serde(default)]
    pub analytic: bool,
}

/// A straight line of `points` samples, ends included.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineFile {
    #[serde(deserialize_with = "pair")]
    pub from: [f64; 2],
    #[serde(deserialize_with = "pair")]
    pub to: [f64; 2],
    #[serde(default = "default_points")]
    pub points: Iterations,
}

fn default_points() -> Iterations {
    Iterations(64)
}

/// How the window and recordings first show the scene.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewFile {
    /// The colour field the scene opens with (e.g. `"material"` where the
    /// stress is still zero at t = 0); the window's default otherwise.
    pub colour: Option<ColourName>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    pub x: Interval,
    pub z: Interval,
    pub nx: ElementCount,
    pub nz: ElementCount,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesFile {
    #[serde(default)]
    pub per_cell: ParticlesPerCell,
    /// Population control bounds; checked against `per_cell` by the particle rules.
    pub min_per_cell: Option<i64>,
    pub max_per_cell: Option<i64>,
    #[serde(default)]
    pub jitter: Jitter,
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

impl Default for ParticlesFile {
    fn default() -> Self {
        ParticlesFile {
            per_cell: ParticlesPerCell::default(),
            min_per_cell: None,
            max_per_cell: None,
            jitter: Jitter::default(),
            seed: 1,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsFile {
    /// Gravity vector `(g_x, g_z)`; the Earth's is `[0, -9.81]` (z up).
    #[serde(default)]
    pub gravity: FinitePair,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    #[serde(alias = "rho", default)]
    pub density: NonNegative<Density>,
    #[serde(alias = "eta")]
    pub viscosity: Positive<Viscosity>,
    #[serde(alias = "xi")]
    pub bulk_viscosity: Option<Positive<BulkViscosity>>,
    #[serde(alias = "mu")]
    pub shear_modulus: Option<Positive<ShearModulus>>,
    #[serde(alias = "K")]
    pub bulk_modulus: Option<Positive<BulkModulus>>,
    #[serde(rename = "yield")]
    pub yield_law: Option<YieldFile>,
    /// Dependence on temperature and depth (needs a `[temperature]` table).
    pub viscosity_law: Option<ViscosityLawFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YieldFile {
    /// Cohesion C (the von Mises τ_yield).
    #[serde(alias = "tau_yield")]
    pub cohesion: Positive<Cohesion>,
    /// Friction angle in degrees (0: von Mises).
    #[serde(default)]
    pub friction_angle: FrictionAngle,
    pub softening: Option<SofteningFile>,
    /// Tosi et al. (2015)'s composite form with this η* (viscous materials):
    /// `η = 2 (1/η + 1/(η* + σ_y/ε̇))⁻¹` instead of a stress cap.
    pub composite_viscosity: Option<Positive<Viscosity>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// Strain softening; its bounds are checked together by the material rules.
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
    /// The band `width` wide along the segment `from → to` (flat ends).
    Band {
        material: String,
        #[serde(deserialize_with = "pair")]
        from: [f64; 2],
        #[serde(deserialize_with = "pair")]
        to: [f64; 2],
        width: f64,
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
            | GeometryFile::Band { stress, .. }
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
    /// `topography`: the initial displacement `h(x)`, a formula in `x`.
    FreeSurface {
        topography: Option<String>,
    },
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
    FreeSurface {
        topography: Option<String>,
    },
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
                    "free_surface" => Ok(SideFile::FreeSurface { topography: None }),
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
                    SideTable::FreeSurface { topography } => SideFile::FreeSurface { topography },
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
    pub end: Option<Positive<EndTime>>,
    pub dt_max: Option<Positive<DtMax>>,
    #[serde(default = "default_courant")]
    pub courant: Positive<Courant>,
    /// Free-surface stabilisation θ (Kaus, Mühlhaus & May 2010); 0 or absent: off.
    pub stabilization: Option<Stabilization>,
    /// Stop at steady state (the chosen probes stop changing).
    pub steady: Option<SteadyFile>,
}

fn default_courant() -> Positive<Courant> {
    Positive::new(0.5)
}

impl Default for TimeFile {
    fn default() -> Self {
        TimeFile {
            end: None,
            dt_max: None,
            courant: default_courant(),
            stabilization: None,
            steady: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticityFile {
    /// The elastic step; default `dt_e_fraction` × the shortest relaxation time.
    pub dt_e: Option<Positive<ElasticStep>>,
    /// Checked only where it is used (no `dt_e` given).
    pub dt_e_fraction: Option<f64>,
    /// "exponential" (default) or "first_order".
    pub scheme: Option<SchemeName>,
    /// Smooth the history over dt_e (default true); false: the interval is dt.
    pub smoothing: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverFile {
    #[serde(default = "default_penalty")]
    pub penalty: Positive<Penalty>,
    #[serde(default = "default_div_tol")]
    pub divergence_tolerance: Positive<Tolerance>,
    #[serde(default = "default_max_it")]
    pub max_pressure_iterations: Iterations,
    /// Picard loop (only with yield): tolerance on the relative velocity change and residual.
    pub nonlinear_tolerance: Option<Positive<Tolerance>>,
    pub max_nonlinear_iterations: Option<Iterations>,
    /// Stop the run when a step's nonlinear loop does not converge or its
    /// pressure iteration stalls short of the divergence tolerance.
    #[serde(default)]
    pub strict_convergence: bool,
    /// Lower bound on effective viscosities at yield (default 1e-3 × the smallest viscosity).
    pub viscosity_floor: Option<Positive<ViscosityFloor>>,
    /// "picard", "anderson" (Anderson-accelerated Picard) or "newton"
    /// (Picard–Newton with a backtracking line search).
    pub nonlinear_method: Option<MethodName>,
    /// Previous iterates Anderson mixes (default 5); checked only where it is used.
    pub anderson_depth: Option<i64>,
    /// Solve a changed velocity matrix by conjugate gradients preconditioned
    /// with the last factor, refactorising only when they would take too
    /// long (`stokes::FactorReuse`); false factorises every changed matrix.
    #[serde(default = "default_true")]
    pub reuse_factor: bool,
    /// Start each step's pressure iteration from the pressure extrapolated
    /// in time through the last three solves (`stokes::PressureHistory`;
    /// scenes without yield); false starts from the last step's pressure.
    #[serde(default = "default_true")]
    pub extrapolate_pressure: bool,
}

fn default_true() -> bool {
    true
}

fn default_penalty() -> Positive<Penalty> {
    Positive::new(StokesSettings::default().penalty)
}
fn default_div_tol() -> Positive<Tolerance> {
    Positive::new(StokesSettings::default().divergence_tolerance)
}
fn default_max_it() -> Iterations {
    Iterations(StokesSettings::default().max_iterations)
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
            reuse_factor: true,
            extrapolate_pressure: true,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeFile {
    pub name: ProbeName,
    pub quantity: QuantityName,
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
    pub surface_range: Option<Interval>,
    #[serde(default)]
    pub analytic: bool,
    /// A published value the probe is compared with (its `_analytic` column),
    /// e.g. a benchmark's steady-state Nusselt number.
    pub reference: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionFile {
    pub x: Interval,
    pub z: Interval,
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
    /// Build-up under pure shear in horizontal layers, each its own Maxwell
    /// material (the layers come from the geometry).
    LayeredBuildup {},
    /// One-dimensional conduction through the depth (the conductive
    /// geotherm; everything comes from `[temperature]`).
    Conduction {},
    /// A cosine topography `amplitude · cos(2π(x − crest)/wavelength)` on a
    /// free-surface top relaxing over the scene's horizontal viscous layers
    /// (the layers, their base and the density come from the scene).
    TopographyRelaxation {
        amplitude: f64,
        wavelength: f64,
        #[serde(default)]
        crest: f64,
    },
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

/// Those are internally tagged (`shape = …`, `type = …`), which serde
/// reads through a buffer without toml's positions, so a wrong length found
/// there would be reported without its line: checked here first, on the
/// document, with the field and the line.
pub(super) fn check_tagged_array_lengths(path: &Path, text: &str, overridden: &[String]) -> Result<()> {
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
            for key in ["x", "z", "centre", "from", "to", "stress"] {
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
