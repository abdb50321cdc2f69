//! The command line's flags: the commands and their options (clap).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "vepic",
    version,
    about = "Visco-elasto-plastic particle-in-cell sandbox (Moresi, Dufour & Mühlhaus 2001)"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Open the window (the default without a command when built with feature `gui`).
    #[cfg(feature = "gui")]
    Gui {
        /// Scene file (default: the last one opened, else subduction initiation).
        scene: Option<PathBuf>,
        /// Override a scene field by its dotted path, e.g. `--set mesh.nx=32`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a scene headless.
    Run(Box<RunArgs>),
    /// Validate a scene and print what it will model.
    Check {
        scene: PathBuf,
        /// Override a scene field by its dotted path, e.g. `--set mesh.nx=32`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Stability map of the stress-history schemes over dt_e/α and Courant numbers;
    /// with `--lid-regimes`, the lid-regime map of scenes/lid-regimes.toml over
    /// yield stress and shear modulus.
    Stability {
        /// A 3 × 2 subset of the grid.
        #[arg(long)]
        quick: bool,
        /// Directory for stability.csv and stability.md (lid-regimes.csv and lid-regimes.md).
        #[arg(long, default_value = "stability-out")]
        out: PathBuf,
        /// The lid-regime map: τ_yield ∈ {0.1 … 100} × μ ∈ {10 … 10⁴}, stable or not
        /// and stagnant, episodic or mobile lid.
        #[arg(long)]
        lid_regimes: bool,
        /// Steps per cell of the lid-regime map.
        #[arg(long, default_value_t = vepic::stability::LID_STEPS, requires = "lid_regimes",
              value_parser = clap::value_parser!(u64).range(1..))]
        steps: u64,
    },
    /// Speed against error over the benchmark scenes (resolution, particles per
    /// cell and time-step sweeps); with `--timing`, `--scene` or `--resolutions`,
    /// per-resolution timing of one scene split into phases.
    Bench {
        /// Small resolutions and short model times (a few minutes).
        #[arg(long)]
        quick: bool,
        /// Directory for bench.csv, bench.md and the plots.
        #[arg(long, default_value = "bench-out")]
        out: PathBuf,
        /// Sweep only these benchmark scenes, e.g. `--scenes maxwell-shear,stress-buildup`.
        #[arg(long, value_delimiter = ',')]
        scenes: Option<Vec<String>>,
        /// Run every case in this process (faster to start; no per-run peak RSS).
        #[arg(long)]
        in_process: bool,
        /// Per-resolution timing of one scene instead of the sweep.
        #[arg(long)]
        timing: bool,
        /// Scene to time (default: the shipped compression scene); implies `--timing`.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Resolutions (elements per side), e.g. `--resolutions 16,32,64`; implies `--timing`.
        #[arg(long, value_delimiter = ',')]
        resolutions: Option<Vec<usize>>,
        /// Particles per cell of the timing mode.
        #[arg(long, default_value_t = 16)]
        per_cell: usize,
    },
    /// Run a scene over a grid (or list) of `--set` values, each cell its own
    /// run, on this machine's cores or as a Slurm job array; merged into
    /// results.csv and map.md.
    Sweep(Box<vepic::sweep::SweepArgs>),
    /// One case of the bench sweep, run by `vepic bench` in a child process
    /// so its peak memory is its own.
    #[command(hide = true)]
    BenchCase {
        scene: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// Scene file (not with --resume, which runs the checkpoint's scene).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    pub(crate) scene: Option<PathBuf>,
    /// Stop after N steps (with --resume: after step N of the whole run,
    /// counting the steps before the checkpoint).
    #[arg(long)]
    pub(crate) steps: Option<u64>,
    /// Stop at model time T (overrides the scene's time.end).
    #[arg(long)]
    pub(crate) until: Option<f64>,
    /// Write one row per step to this CSV file.
    #[arg(long)]
    pub(crate) csv: Option<PathBuf>,
    /// Write the scene's profiles, every step, to this CSV file (long form:
    /// step,time,profile,s,x,z,value,analytic).
    #[arg(long)]
    pub(crate) profiles: Option<PathBuf>,
    /// Override a scene field by its dotted path, e.g. `--set materials.sample.eta=1e5`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) set: Vec<String>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub(crate) quiet: bool,
    #[command(flatten)]
    pub(crate) record: RecordArgs,
    #[command(flatten)]
    pub(crate) vtk: VtkArgs,
    #[command(flatten)]
    pub(crate) checkpoint: CheckpointArgs,
}

/// Checkpoint options of `run`.
#[derive(clap::Args)]
pub(crate) struct CheckpointArgs {
    /// Write a checkpoint (the whole model state, a NumPy .npz file) after
    /// every N-th step and the run's last (also one stopped by a signal),
    /// named by its step: DIR/checkpoint_000120.npz.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) checkpoint_every: Option<u64>,
    /// Folder of the checkpoints (made where missing).
    #[arg(
        long,
        value_name = "DIR",
        default_value = "checkpoints",
        requires = "checkpoint_every"
    )]
    pub(crate) checkpoint_dir: PathBuf,
    /// Let the run write into a --checkpoint-dir that holds files under the
    /// names of the steps it writes that are not its own checkpoints
    /// (another scene's, another --set's): they are deleted first.
    #[arg(long, requires = "checkpoint_every")]
    pub(crate) overwrite: bool,
    /// Continue the run of a checkpoint, exactly as the run would have gone
    /// on; its scene and --until hold unless given again (a --set may change
    /// only the time control, the solver, the texts, the view and the
    /// profiles: docs/outputs.md).
    #[arg(long, value_name = "FILE")]
    pub(crate) resume: Option<PathBuf>,
}

/// ParaView output options of `run`.
#[derive(clap::Args)]
pub(crate) struct VtkArgs {
    /// Write ParaView files into this folder (made where missing): mesh and
    /// particle .vtu files per output step, listed with their model times
    /// in mesh.pvd and particles.pvd (open those in ParaView).
    #[arg(long, value_name = "DIR")]
    pub(crate) vtk: Option<PathBuf>,
    /// Write every N-th step (and the run's last step).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "vtk",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) vtk_every: u64,
    /// Compress the arrays with zlib (about 5.6 times smaller files, some 6 times the write time).
    #[arg(long, requires = "vtk")]
    pub(crate) vtk_compress: bool,
}

/// Rerun recording options of `run` (a build without feature `rerun`
/// refuses `--record` with a message that says so).
#[derive(clap::Args)]
pub(crate) struct RecordArgs {
    /// Write a Rerun recording (.rrd, open with the rerun 0.36.3 viewer).
    #[arg(long, value_name = "FILE.rrd")]
    pub(crate) record: Option<PathBuf>,
    /// Log step 1 and every N-th step (everything: particles, mesh,
    /// velocity, probes and solver statistics).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "record")]
    pub(crate) record_every: u64,
    /// Log at most N particles (an evenly strided subset).
    #[arg(long, value_name = "N", requires = "record")]
    pub(crate) record_particles: Option<usize>,
    /// Colour the recorded particles by this field (sqrt_j2, yield_state,
    /// plastic_strain, material, pressure, strain_rate, speed).
    #[arg(long, value_name = "FIELD", default_value = "sqrt_j2", requires = "record")]
    pub(crate) record_colour: String,
    /// Also record the mesh's node lines.
    #[arg(long, requires = "record")]
    pub(crate) record_grid: bool,
}
