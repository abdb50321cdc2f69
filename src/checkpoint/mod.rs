//! Checkpoints: the whole state of a running model in one file, from which
//! `vepic run --resume FILE` continues the run exactly (bit for bit the
//! steps the uninterrupted run would have taken).
//!
//! Format: a NumPy `.npz` archive (a zip of `.npy` arrays, stored
//! uncompressed), which `numpy.load` reads as a dictionary of arrays:
//!
//! ```text
//!   meta.toml                      format, vepic version, scene text as run, scalars
//!   mesh/xs, mesh/zs               node-line coordinates (the box is their ends)
//!   particles/x, z, material, weight, element, xi, eta
//!   particles/tau_xx, tau_xz, spin, pressure, plastic_strain, plastic_fraction
//!                                  (the history columns the scene models)
//!   cells/cell_start               particles of element e: cell_start[e] .. cell_start[e + 1]
//!   solution/velocity, pressure    the last solve (2 per node, 1 per element)
//!   previous_solution/velocity, pressure
//!   state/yield_scale, topography, velocity_history, steady_last
//!   state/topography_previous      the free surface at the last step's start
//!                                  (its step in meta.toml)
//!   state/pressure_history         the last solves' element pressures, one after
//!                                  another (their times in meta.toml)
//!   solver/factored_matrix         the matrix the solver's factor is of (lower
//!                                  triangle; empty before the first solve)
//!   tracers/x, z, inside
//!   nodes/temperature              (scenes with temperature)
//! ```
//!
//! Every zip entry carries the CRC-32 of its bytes, checked when it is
//! read, so a damaged file is refused; a file is written under a temporary
//! name in the same folder, flushed to disk and renamed, so a killed run
//! leaves either the previous checkpoints or the new one complete.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Model;
use crate::error::{Error, Result};
use crate::probe::Tracer;
use crate::stokes::{FactorState, PressureHistory, StokesSolution};
use crate::swarm::{History, Swarm};

pub mod folder;
mod npy;
mod read;
pub mod resume;
mod validate;
mod write;

pub use folder::{Claim, FolderLock};
pub use write::CheckpointWriter;

/// Version of the layout above (a reader refuses another).
pub const FORMAT: u32 = 5;
/// The vepic version that writes (a reader refuses a file of another).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// File-name extension of a checkpoint.
pub const EXTENSION: &str = "npz";

/// The model's state that a step carries to the next (everything else the
/// model holds is the scene's or rebuilt from these:
/// [`crate::Model::checkpoint_state`] lists which is which).
#[derive(Clone, Debug)]
pub struct ModelState {
    /// Node-line coordinates (the walls move).
    pub xs: Vec<f64>,
    pub zs: Vec<f64>,
    pub swarm: Swarm,
    /// Each particle's yield scale of the last nonlinear loop (empty without yield).
    pub yield_scale: Vec<f64>,
    pub solution: StokesSolution,
    /// Empty before the first step of a scene with yield.
    pub previous_solution: StokesSolution,
    pub time: f64,
    pub step_count: u64,
    pub last_max_speed: f64,
    pub stabilization_dt: f64,
    /// Time and nodal velocity of the last solve, for the advection's extrapolation.
    pub velocity_history: Option<(f64, Vec<f64>)>,
    /// The last solves' pressures, for the pressure iteration's start.
    pub pressure_history: PressureHistory,
    pub topography: Vec<f64>,
    /// The last step's length and the topography at its start (the free
    /// surface's BDF2 step).
    pub topography_previous: Option<(f64, Vec<f64>)>,
    pub tracers: Vec<Tracer>,
    /// Nodal temperature (None: no temperature).
    pub temperature: Option<Vec<f64>>,
    pub steady_steps: usize,
    pub steady_last: Vec<f64>,
    /// The output time `steady_last` holds at (None: no reading yet).
    pub steady_last_time: Option<f64>,
    /// The solver's largest element velocity gradient so far (its divergence scale).
    pub rate_reference: f64,
    /// The matrix the solver's factor is of, which preconditions the next
    /// changed matrices (`stokes::FactorReuse`), and the rest of the
    /// solver's reuse state (its back-off after CG failures, its energy scale).
    pub factored_matrix: Vec<f64>,
    pub factor_state: FactorState,
}

/// What a checkpoint says about itself and the run (`meta.toml`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Meta {
    pub format: u32,
    pub version: String,
    /// The scene file of the run (for messages; the text below is what counts).
    pub scene_path: PathBuf,
    /// The scene text as run: the file with the `--set` overrides applied.
    pub scene_text: String,
    /// The `--set` overrides of the run (and of the runs it resumed).
    pub overrides: Vec<String>,
    /// The run's `--until`, which a resumed run keeps unless given another.
    pub until: Option<f64>,
    pub step: u64,
    pub time: f64,
    pub last_max_speed: f64,
    pub stabilization_dt: f64,
    pub rate_reference: f64,
    pub factor_state: FactorState,
    pub steady_steps: u64,
    /// The output time of `state/steady_last` (absent in older files: the
    /// steady-state count then starts again from the next step).
    #[serde(default)]
    pub steady_last_time: Option<f64>,
    pub velocity_history_time: Option<f64>,
    /// Model times of the points of `state/pressure_history`.
    #[serde(default)]
    pub pressure_history_times: Vec<f64>,
    /// The step of `state/topography_previous`.
    #[serde(default)]
    pub topography_previous_dt: Option<f64>,
}

/// A checkpoint: its metadata and the model state.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub meta: Meta,
    pub state: ModelState,
}

/// The file name of the checkpoint after `step`.
pub fn file_name(step: u64) -> String {
    format!("checkpoint_{step:06}.{EXTENSION}")
}

/// The largest `meta.toml` read: the scene text it holds (at most
/// [`crate::scene::MAX_SCENE_BYTES`], perhaps escaped) and a few scalars.
pub const MAX_META_BYTES: u64 = 2 * crate::scene::MAX_SCENE_BYTES + (1 << 20);

/// The largest step count a checkpoint may hold: 2⁵³, below which every
/// count is exact as a double (a million steps a second would take 285
/// years to reach it).
pub const MAX_STEP: u64 = 1 << 53;

fn history_columns(h: &History) -> [(&'static str, &Vec<f64>); 6] {
    [
        ("tau_xx", &h.tau_xx),
        ("tau_xz", &h.tau_xz),
        ("spin", &h.spin),
        ("pressure", &h.pressure),
        ("plastic_strain", &h.plastic_strain),
        ("plastic_fraction", &h.plastic_fraction),
    ]
}

fn history_columns_mut(h: &mut History) -> [(&'static str, &mut Vec<f64>); 6] {
    [
        ("tau_xx", &mut h.tau_xx),
        ("tau_xz", &mut h.tau_xz),
        ("spin", &mut h.spin),
        ("pressure", &mut h.pressure),
        ("plastic_strain", &mut h.plastic_strain),
        ("plastic_fraction", &mut h.plastic_fraction),
    ]
}

/// Checks the `--checkpoint-dir` folder before the first step (made where
/// missing; a file there, or a folder that cannot be written, is bad input).
pub fn check_dir(dir: &Path) -> Result<()> {
    if let Ok(m) = std::fs::metadata(dir)
        && !m.is_dir()
    {
        return Err(Error::Output {
            path: dir.to_path_buf(),
            message: "--checkpoint-dir names an existing file; it must be a folder".into(),
        });
    }
    let create = |source| Error::Create {
        path: dir.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(create)?;
    let probe = dir.join(format!(".vepic-checkpoint-check.{}.tmp", std::process::id()));
    std::fs::File::create(&probe).map_err(create)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// What a run stores besides the model state (the [`Meta`] fields that are
/// not the model's).
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub scene_path: PathBuf,
    pub scene_text: String,
    pub overrides: Vec<String>,
    pub until: Option<f64>,
}

impl Checkpoint {
    /// The checkpoint of a model at a step's end.
    pub fn of(model: &Model, run: &RunInfo) -> Checkpoint {
        let state = model.checkpoint_state();
        let meta = Meta {
            format: FORMAT,
            version: VERSION.to_string(),
            scene_path: run.scene_path.clone(),
            scene_text: run.scene_text.clone(),
            overrides: run.overrides.clone(),
            until: run.until,
            step: state.step_count,
            time: state.time,
            last_max_speed: state.last_max_speed,
            stabilization_dt: state.stabilization_dt,
            rate_reference: state.rate_reference,
            factor_state: state.factor_state,
            steady_steps: state.steady_steps as u64,
            steady_last_time: state.steady_last_time,
            velocity_history_time: state.velocity_history.as_ref().map(|(t, _)| *t),
            pressure_history_times: state.pressure_history.points.iter().map(|(t, _)| *t).collect(),
            topography_previous_dt: state.topography_previous.as_ref().map(|(dt, _)| *dt),
        };
        Checkpoint { meta, state }
    }
}
