//! The `vepic` command line.
//!
//! Exit status: 0 on success, 2 for bad input (the message names file, line
//! and field), 1 for a run that failed (the message names step and phase),
//! 130 for a run stopped by SIGINT, SIGTERM or SIGHUP (after the step in
//! progress, with its CSV rows and recording flushed).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Parser, Subcommand};
use vepic::checkpoint::{Checkpoint, CheckpointWriter, ModelState, RunInfo};
use vepic::output::console::StdoutFailed;
use vepic::output::{CsvWriter, StepSink, VtkWriter};
use vepic::probe::AnalyticError;
use vepic::scene::Scene;
use vepic::{Error, Model, StepReport};
use vepic::{note, say};

/// The default scene of the headless binary (and of the window's binary
/// where there is no display), shipped inside it.
const DEFAULT_SCENE: &str = include_str!("../../../scenes/compression-viscous.toml");

#[derive(Parser)]
#[command(
    name = "vepic",
    version,
    about = "Visco-elasto-plastic particle-in-cell sandbox (Moresi, Dufour & Mühlhaus 2001)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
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
struct RunArgs {
    /// Scene file (not with --resume, which runs the checkpoint's scene).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    scene: Option<PathBuf>,
    /// Stop after N steps (with --resume: after step N of the whole run,
    /// counting the steps before the checkpoint).
    #[arg(long)]
    steps: Option<u64>,
    /// Stop at model time T (overrides the scene's time.end).
    #[arg(long)]
    until: Option<f64>,
    /// Write one row per step to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the scene's profiles, every step, to this CSV file (long form:
    /// step,time,profile,s,x,z,value,analytic).
    #[arg(long)]
    profiles: Option<PathBuf>,
    /// Override a scene field by its dotted path, e.g. `--set materials.sample.eta=1e5`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    record: RecordArgs,
    #[command(flatten)]
    vtk: VtkArgs,
    #[command(flatten)]
    checkpoint: CheckpointArgs,
}

/// Checkpoint options of `run`.
#[derive(clap::Args)]
struct CheckpointArgs {
    /// Write a checkpoint (the whole model state, a NumPy .npz file) after
    /// every N-th step and the run's last (also one stopped by a signal),
    /// named by its step: DIR/checkpoint_000120.npz.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    checkpoint_every: Option<u64>,
    /// Folder of the checkpoints (made where missing).
    #[arg(
        long,
        value_name = "DIR",
        default_value = "checkpoints",
        requires = "checkpoint_every"
    )]
    checkpoint_dir: PathBuf,
    /// Let the run write into a --checkpoint-dir that holds files under the
    /// names of the steps it writes that are not its own checkpoints
    /// (another scene's, another --set's): they are deleted first.
    #[arg(long, requires = "checkpoint_every")]
    overwrite: bool,
    /// Continue the run of a checkpoint, exactly as the run would have gone
    /// on; its scene and --until hold unless given again (a --set may change
    /// only the time control, the solver, the texts, the view and the
    /// profiles: docs/outputs.md).
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
}

/// ParaView output options of `run`.
#[derive(clap::Args)]
struct VtkArgs {
    /// Write ParaView files into this folder (made where missing): mesh and
    /// particle .vtu files per output step, listed with their model times
    /// in mesh.pvd and particles.pvd (open those in ParaView).
    #[arg(long, value_name = "DIR")]
    vtk: Option<PathBuf>,
    /// Write every N-th step (and the run's last step).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "vtk",
          value_parser = clap::value_parser!(u64).range(1..))]
    vtk_every: u64,
    /// Compress the arrays with zlib (about 5.6 times smaller files, some 6 times the write time).
    #[arg(long, requires = "vtk")]
    vtk_compress: bool,
}

/// Rerun recording options of `run` (a build without feature `rerun`
/// refuses `--record` with a message that says so).
#[derive(clap::Args)]
struct RecordArgs {
    /// Write a Rerun recording (.rrd, open with the rerun 0.36.3 viewer).
    #[arg(long, value_name = "FILE.rrd")]
    record: Option<PathBuf>,
    /// Log step 1 and every N-th step (everything: particles, mesh,
    /// velocity, probes and solver statistics).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "record")]
    record_every: u64,
    /// Log at most N particles (an evenly strided subset).
    #[arg(long, value_name = "N", requires = "record")]
    record_particles: Option<usize>,
    /// Colour the recorded particles by this field (sqrt_j2, yield_state,
    /// plastic_strain, material, pressure, strain_rate, speed).
    #[arg(long, value_name = "FIELD", default_value = "sqrt_j2", requires = "record")]
    record_colour: String,
    /// Also record the mesh's node lines.
    #[arg(long, requires = "record")]
    record_grid: bool,
}

/// Set by SIGINT/SIGTERM/SIGHUP: the run loop stops after the current step.
static STOP: AtomicBool = AtomicBool::new(false);

/// A run stopped by a signal (exit status 130).
#[derive(Debug, thiserror::Error)]
#[error(
    "stopped by a signal after step {step} (t = {time:.6e}); the outputs hold every step up to it (a --vtk folder every N-th and this last one)"
)]
struct Interrupted {
    step: u64,
    time: f64,
}

/// Lets a signal end the run between steps, so that the outputs are
/// complete up to the last step; a second signal exits at once.
fn install_signal_handler() {
    let installed = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            note!("vepic: second signal, exiting now");
            std::process::exit(130);
        }
        note!("vepic: signal received, stopping after the current step");
    });
    if let Err(e) = installed {
        // The run still works; it just dies on a signal like any program.
        note!("warning: cannot install the signal handler ({e}); a signal ends the run without a flush");
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Headless commands step their models on this thread: as one of
    // rayon's workers it runs its share of each parallel pass instead of
    // sleeping through it (`vepic::threads`). The window steps on its own
    // thread and keeps the default pool here (no command opens the window
    // where there is a display).
    #[cfg(feature = "gui")]
    let windowed = matches!(cli.command, None | Some(Command::Gui { .. }));
    #[cfg(not(feature = "gui"))]
    let windowed = false;
    if !windowed {
        // Nothing has used rayon yet, so this cannot find a pool already
        // built; if it ever did, that pool serves as before.
        let _ = vepic::threads::join_global_pool();
    }
    let result = match cli.command {
        None => run_default(),
        #[cfg(feature = "gui")]
        Some(Command::Gui { scene, set }) => vepic::gui::run(
            vepic::gui::Startup { scene, overrides: set },
            vepic::gui::default_recorder(),
        ),
        Some(Command::Run(args)) => run(&args),
        Some(Command::Check { scene, set }) => check(&scene, &set),
        Some(Command::Bench {
            quick,
            out,
            scenes,
            in_process,
            timing,
            scene,
            resolutions,
            per_cell,
        }) => {
            if timing || scene.is_some() || resolutions.is_some() {
                vepic::bench::run_bench(quick, &out, scene.as_deref(), resolutions.as_deref(), per_cell)
            } else {
                let exe = if in_process {
                    Ok(None)
                } else {
                    std::env::current_exe()
                        .map(Some)
                        .context("locating the vepic binary for the bench's child runs")
                };
                exe.and_then(|exe| vepic::bench::run_sweep(quick, &out, scenes.as_deref(), exe.as_deref()))
            }
        }
        Some(Command::Sweep(args)) => vepic::sweep::run(&args),
        Some(Command::BenchCase { scene, set }) => vepic::bench::sweep::run_child(&scene, &set),
        Some(Command::Stability {
            quick,
            out,
            lid_regimes,
            steps,
        }) => {
            if lid_regimes {
                vepic::sweep::stability::run_lid_regimes(quick, steps, &out)
            } else {
                vepic::stability::run_stability(quick, &out)
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(StdoutFailed(io)) = e.chain().find_map(|c| c.downcast_ref::<StdoutFailed>()) {
                if io.kind() == std::io::ErrorKind::BrokenPipe {
                    return ExitCode::SUCCESS;
                }
                note!("error: {}", error_chain(&e));
                return ExitCode::FAILURE;
            }
            note!("error: {}", error_chain(&e));
            if e.chain().any(|c| c.is::<Interrupted>()) {
                return ExitCode::from(130);
            }
            let input = e
                .chain()
                .any(|c| c.downcast_ref::<Error>().is_some_and(Error::is_input_error));
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

/// The error and its causes, `: `-separated, each once: many errors (the
/// OS's, the Rerun SDK's) repeat their source in their own message, which
/// `{:#}` would print again.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if text.contains(&s) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&s);
    }
    text
}

/// Without a command: the window, in builds with it, where there is a
/// display to open it on; else the default scene headless.
#[cfg(feature = "gui")]
fn run_default() -> anyhow::Result<()> {
    let no_display = cfg!(all(unix, not(target_os = "macos")))
        && ["DISPLAY", "WAYLAND_DISPLAY"]
            .iter()
            .all(|v| std::env::var_os(v).is_none_or(|s| s.is_empty()));
    if no_display {
        note!("vepic: no display (neither DISPLAY nor WAYLAND_DISPLAY is set), so no window.");
        return run_default_headless();
    }
    vepic::gui::run(vepic::gui::Startup::default(), vepic::gui::default_recorder())
}

/// Without a command and without the window: the default scene headless.
#[cfg(not(feature = "gui"))]
fn run_default() -> anyhow::Result<()> {
    run_default_headless()
}

fn run_default_headless() -> anyhow::Result<()> {
    note!("vepic: no command given; running the default scene (the paper's §4 viscous compression test) headless.");
    note!("       `vepic --help` lists the commands.");
    let scene = Scene::from_text(Path::new("scenes/compression-viscous.toml"), DEFAULT_SCENE, &[])?;
    install_signal_handler();
    run_scene(scene, None, None, Outputs::default(), false, None)
}

fn check(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let scene = Scene::load(path, set)?;
    let spec = &scene.spec;
    say!("{}: {}", path.display(), scene.title);
    say!("units: {}", scene.units);
    say!(
        "mesh: {} × {} elements over [{}, {}] × [{}, {}], {} particles per cell ({}–{})",
        spec.mesh.nx,
        spec.mesh.nz,
        spec.mesh.x_range()[0],
        spec.mesh.x_range()[1],
        spec.mesh.z_range()[0],
        spec.mesh.z_range()[1],
        spec.particles.population.target,
        spec.particles.population.min,
        spec.particles.population.max
    );
    say!("models:");
    for line in vepic::rheology::Terms::from_materials(&spec.materials).describe(spec.elastic.as_ref()) {
        say!("  - {line}");
    }
    for line in vepic::thermal::describe(spec.thermal.as_ref(), &spec.materials) {
        say!("  - {line}");
    }
    say!(
        "  - {}",
        vepic::model::IntegrationPoints::for_scene(&spec.materials, &spec.boundary).describe()
    );
    say!("materials:");
    for m in &spec.materials {
        let bulk = m
            .bulk_viscosity
            .map_or("incompressible".to_string(), |xi| format!("ξ = {xi:e}"));
        say!("  - {}: ρ = {:e}, η = {:e}, {bulk}", m.name, m.density, m.viscosity);
    }
    say!("probes:");
    for p in &spec.probes {
        say!(
            "  - {} ({}){}",
            p.name,
            p.quantity.name(),
            match (&p.analytic, p.reference) {
                (Some(_), _) => " with analytic value".to_string(),
                (None, Some(r)) => format!(" against the published {r}"),
                (None, None) => String::new(),
            }
        );
    }
    for w in &scene.warnings {
        say!("warning: {w}");
    }
    say!("ok");
    Ok(())
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let (scene, resume, overrides) = match (&args.checkpoint.resume, &args.scene) {
        (Some(file), _) => {
            let start = std::time::Instant::now();
            vepic::checkpoint::resume::check_overrides(file, &args.set)?;
            let ck = Checkpoint::read(file)?;
            let read_s = start.elapsed().as_secs_f64();
            let scene = resumed_scene(file, &ck, &args.set)?;
            if !args.quiet {
                note!(
                    "vepic: resuming {} from {} at step {} (t = {:.6e}; read in {:.1} ms)",
                    ck.meta.scene_path.display(),
                    file.display(),
                    ck.meta.step,
                    ck.meta.time,
                    1e3 * read_s
                );
            }
            let overrides = ck.meta.overrides.iter().chain(&args.set).cloned().collect();
            let until = args.until.or(ck.meta.until);
            (scene, Some((ck.state, until)), overrides)
        }
        (None, Some(path)) => (Scene::load(path, &args.set)?, None, args.set.clone()),
        (None, None) => unreachable!("clap requires a scene or --resume"),
    };
    let scene_path = scene.path.clone();
    let until = match &resume {
        Some((_, until)) => *until,
        None => args.until,
    };
    let record = record_plan(&args.record)?;
    let outputs: Vec<(&str, &Path)> = [
        ("--csv", args.csv.as_deref()),
        ("--profiles", args.profiles.as_deref()),
        ("--record", record.as_ref().map(|r| r.path.as_path())),
    ]
    .into_iter()
    .filter_map(|(flag, p)| p.map(|p| (flag, p)))
    .collect();
    let mut inputs: Vec<(&str, &Path)> = vec![("the scene file being run", &scene_path)];
    if let Some(file) = &args.checkpoint.resume {
        inputs.push(("the checkpoint being resumed", file));
    }
    vepic::output::check_outputs(&inputs, &outputs)?;
    if let (Some(file), Some(_), Some((state, _))) =
        (&args.checkpoint.resume, args.checkpoint.checkpoint_every, &resume)
    {
        check_resumed_outside_checkpoints(file, &args.checkpoint.checkpoint_dir, state.step_count)?;
    }
    let vtk = match &args.vtk.vtk {
        Some(dir) => {
            vepic::output::check_vtk_dir(dir, &inputs, &outputs)?;
            Some(VtkWriter::create(dir, args.vtk.vtk_every, args.vtk.vtk_compress)?)
        }
        None => None,
    };
    let checkpoints = match args.checkpoint.checkpoint_every {
        Some(every) => {
            let run = RunInfo {
                scene_path: scene_path.clone(),
                scene_text: scene.text.clone(),
                overrides,
                until,
            };
            let mut written = outputs.clone();
            if let Some(dir) = &args.vtk.vtk {
                written.push(("--vtk", dir));
            }
            let claim = vepic::checkpoint::Claim {
                start_step: resume.as_ref().map_or(0, |(state, _)| state.step_count),
                overwrite: args.checkpoint.overwrite,
                outputs: &written,
                quiet: args.quiet,
            };
            Some(CheckpointWriter::create(
                &args.checkpoint.checkpoint_dir,
                every,
                run,
                claim,
            )?)
        }
        None => None,
    };
    install_signal_handler();
    let outputs = Outputs {
        csv: args.csv.as_deref(),
        profiles: args.profiles.as_deref(),
        record,
        vtk,
        checkpoints,
    };
    let resume = resume
        .zip(args.checkpoint.resume.as_deref())
        .map(|((s, _), file)| (s, file));
    run_scene(scene, args.steps, until, outputs, args.quiet, resume)
}

/// Refuses a resume whose checkpoint lies in `--checkpoint-dir` under the
/// name of a step after its own, which the resumed run would write over (a
/// checkpoint file renamed, or one of a longer run copied there). The
/// writer renames each new file into place, so only the file's own path
/// counts: another link to it keeps its bytes.
fn check_resumed_outside_checkpoints(file: &Path, dir: &Path, step: u64) -> anyhow::Result<()> {
    let (Ok(file_c), Ok(dir_c)) = (std::fs::canonicalize(file), std::fs::canonicalize(dir)) else {
        return Ok(());
    };
    let name = file_c
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let later = name
        .strip_prefix("checkpoint_")
        .and_then(|n| n.strip_suffix(&format!(".{}", vepic::checkpoint::EXTENSION)))
        .and_then(|n| n.parse::<u64>().ok())
        .is_some_and(|n| n > step && vepic::checkpoint::file_name(n) == name);
    if file_c.parent() == Some(dir_c.as_path()) && later {
        return Err(Error::Output {
            path: file.to_path_buf(),
            message: format!(
                "the checkpoint being resumed (step {step}) lies in --checkpoint-dir under the name of a later step's checkpoint; it would be overwritten"
            ),
        }
        .into());
    }
    Ok(())
}

/// The first `field: value` of two `{:?}` texts that differs, as `was → now`.
fn first_difference(was: &str, now: &str) -> String {
    let split = |s: &str| -> Vec<String> {
        s.split([',', '{', '}', '(', ')', '[', ']'])
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty())
            .collect()
    };
    let (a, b) = (split(was), split(now));
    match a.iter().zip(&b).find(|(x, y)| x != y) {
        Some((x, y)) => format!("{x} → {y}"),
        None => format!("{} → {} entries", a.len(), b.len()),
    }
}

/// The scene of a checkpoint, with `--set` overrides that must leave the
/// model's layout as it was (mesh, materials, regions, particles, whether
/// there is a temperature): the stored state only fits that.
fn resumed_scene(file: &Path, ck: &Checkpoint, set: &[String]) -> anyhow::Result<Scene> {
    let path = &ck.meta.scene_path;
    let stored = Scene::from_text(path, &ck.meta.scene_text, &[])
        .with_context(|| format!("the scene stored in {}", file.display()))?;
    let scene = Scene::from_text(path, &ck.meta.scene_text, set)?;
    let (a, b) = (&stored.spec, &scene.spec);
    let mut differs: Vec<String> = Vec::new();
    let mut compare = |field: String, was: String, now: String| {
        if was != now {
            differs.push(format!("{field} ({})", first_difference(&was, &now)));
        }
    };
    compare("mesh".into(), format!("{:?}", a.mesh), format!("{:?}", b.mesh));
    compare(
        "materials".into(),
        format!("{} materials", a.materials.len()),
        format!("{} materials", b.materials.len()),
    );
    for (m, n) in a.materials.iter().zip(&b.materials) {
        compare(format!("materials.{}", m.name), format!("{m:?}"), format!("{n:?}"));
    }
    compare(
        "geometry".into(),
        format!("{:?}", a.regions),
        format!("{:?}", b.regions),
    );
    compare(
        "particles".into(),
        format!("{:?}", a.particles),
        format!("{:?}", b.particles),
    );
    compare(
        "temperature".into(),
        format!("temperature: {}", a.thermal.is_some()),
        format!("temperature: {}", b.thermal.is_some()),
    );
    if !differs.is_empty() {
        return Err(Error::Output {
            path: file.to_path_buf(),
            message: format!(
                "--resume with --set that changes {} of the checkpoint's scene: its state fits only the scene it was written from",
                differs.join(", ")
            ),
        }
        .into());
    }
    Ok(scene)
}

/// Creates a sink for the scene (before the first step).
type OpenSink = Box<dyn FnOnce(&Scene) -> vepic::Result<Box<dyn StepSink>>>;

/// Where `--record` writes, and how to open its sink.
struct RecordPlan {
    path: PathBuf,
    open: OpenSink,
}

/// The one place that knows whether this build records: the recorder of
/// `--record` with its options checked, or, in a build without feature
/// `rerun`, an error that says so (bad input, exit status 2).
fn record_plan(r: &RecordArgs) -> anyhow::Result<Option<RecordPlan>> {
    let Some(path) = r.record.clone() else {
        return Ok(None);
    };
    #[cfg(feature = "rerun")]
    {
        use vepic::colour::{ColourField, Colouring};
        use vepic::record::{RecordError, RecordOptions, Recorder};
        let field = ColourField::parse(&r.record_colour).ok_or_else(|| {
            Error::from(RecordError::Options {
                path: path.clone(),
                message: format!(
                    "--record-colour: unknown field `{}` (one of {})",
                    r.record_colour,
                    ColourField::ALL.map(|f| f.name()).join(", ")
                ),
            })
        })?;
        let options = RecordOptions {
            every: r.record_every,
            max_particles: r.record_particles,
            colouring: Colouring::new(field),
            grid: r.record_grid,
            ..Default::default()
        };
        let file = path.clone();
        let open = move |scene: &Scene| -> vepic::Result<Box<dyn StepSink>> {
            Ok(Box::new(Recorder::create(&file, scene, options)?))
        };
        Ok(Some(RecordPlan {
            path,
            open: Box::new(open),
        }))
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (r.record_every, r.record_particles, &r.record_colour, r.record_grid);
        Err(Error::Output {
            path,
            message: "--record: this build has no recorder (rebuild with cargo feature `rerun`)".into(),
        }
        .into())
    }
}

/// One probe's comparison with its analytic value over a run.
#[derive(Clone, Default)]
struct ProbeError {
    /// Over the steps where the probe could be read.
    run: AnalyticError,
    /// The same before the first yielding step (analytic solutions have no yield).
    before_yield: AnalyticError,
    /// The first step at which the probe read NaN, and why.
    nan_from: Option<(u64, String)>,
}

/// The command line's own sink: the progress bar, the warnings of each
/// step, and each probe's error against its analytic value for the summary.
struct Progress {
    bar: indicatif::ProgressBar,
    time_unit: String,
    /// None of the analytic solutions has yield (the scene warns): with a
    /// yield law their errors are split at the first yielding step.
    scene_yields: bool,
    first_yield: Option<u64>,
    /// The first step beyond the Jaumann bound (step, time), the most
    /// particles beyond it in a step, and the last step's count.
    jaumann_from: Option<(u64, f64)>,
    jaumann_most: usize,
    jaumann_last: usize,
    probes: Vec<ProbeError>,
}

impl Progress {
    fn new(model: &Model, scene: &Scene, steps: Option<u64>, quiet: bool) -> Progress {
        let bar = if quiet {
            indicatif::ProgressBar::hidden()
        } else {
            let len = steps.unwrap_or(0);
            let b = indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::stderr());
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} step {pos} {msg} [{elapsed_precise}]")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            );
            b
        };
        Progress {
            bar,
            time_unit: scene.time_unit.clone(),
            scene_yields: model.terms().plastic,
            first_yield: None,
            jaumann_from: None,
            jaumann_most: 0,
            jaumann_last: 0,
            probes: vec![ProbeError::default(); model.probes().len()],
        }
    }

    /// The summary lines of the probes, after the last step `r`.
    fn summary(&self, model: &Model, r: &StepReport) -> Vec<String> {
        let mut lines = Vec::new();
        for (k, p) in model.probes().iter().enumerate() {
            let e = &self.probes[k];
            let mut line = match r.analytic[k] {
                // A published steady state: the error that counts is the last step's.
                Some(a) if p.analytic.is_none() => format!(
                    "  {} = {:.6e} (reference {a:.6e}); relative error {:+.4} %{}",
                    p.name,
                    r.probes[k],
                    100.0 * (r.probes[k] / a - 1.0),
                    if model.steady() {
                        " at steady state"
                    } else {
                        " (not steady yet)"
                    }
                ),
                Some(a) => {
                    let over = if e.nan_from.is_some() {
                        "the steps it could be read"
                    } else {
                        "the run"
                    };
                    format!(
                        "  {} = {:.6e} (analytic {a:.6e}); max relative error over {over} {:.3} %",
                        p.name,
                        r.probes[k],
                        100.0 * e.run.max_relative()
                    )
                }
                None => format!("  {} = {:.6e}", p.name, r.probes[k]),
            };
            let zeros = e.run.undefined_relative();
            if zeros > 0 {
                line.push_str(&format!(
                    " (without the {zeros} steps whose analytic value is 0, where it is undefined)"
                ));
            }
            if r.analytic[k].is_some() && self.scene_yields {
                line.push_str(&match self.first_yield {
                    Some(s) => format!(
                        "; the analytic solution has no yield: {:.3} % before the first yield at step {s}",
                        100.0 * e.before_yield.max_relative()
                    ),
                    None => "; the analytic solution has no yield (nothing yielded)".to_string(),
                });
            }
            if let Some((s, why)) = &e.nan_from {
                line.push_str(&format!("; NaN from step {s} on: {why}"));
            }
            lines.push(line);
        }
        if let Some((step, time)) = self.jaumann_from {
            lines.push(format!(
                "  beyond the Jaumann bound (√J₂ > μ) from step {step} (t = {time:.6e} {}) on, in up to {} particles: \
                 the Jaumann-rate model is unstable there",
                self.time_unit, self.jaumann_most
            ));
        }
        lines
    }
}

impl StepSink for Progress {
    /// Prints the step's warnings (even with `-q`), accumulates the probe
    /// errors, advances the bar; never fails.
    fn write(&mut self, model: &Model, r: &StepReport) -> vepic::Result<()> {
        let bar = &self.bar;
        // Shown even with --quiet: an accepted step that did not converge, a
        // step beyond the Courant limit, and once each time the stress
        // crosses it, the Jaumann bound (StepReport::warnings, as the window).
        for w in r.warnings(model.swarm().len(), self.jaumann_last) {
            bar.suspend(|| note!("warning: step {} (t = {:.6e}): {w}", r.step, r.time));
        }
        if r.over_jaumann_bound > 0 && self.jaumann_from.is_none() {
            self.jaumann_from = Some((r.step, r.time));
        }
        self.jaumann_most = self.jaumann_most.max(r.over_jaumann_bound);
        self.jaumann_last = r.over_jaumann_bound;
        if self.scene_yields && self.first_yield.is_none() && r.nonlinear.yielding > 0 {
            self.first_yield = Some(r.step);
        }
        for (k, e) in self.probes.iter_mut().enumerate() {
            let v = r.probes[k];
            if v.is_nan() && e.nan_from.is_none() {
                // Once, when it starts: the CSV column reads NaN from here.
                let why = vepic::probe::unreadable(model, &model.probes()[k]).unwrap_or_else(|| "it reads NaN".into());
                bar.suspend(|| {
                    note!(
                        "warning: step {} (t = {:.6e}): probe `{}` cannot be read from this step on: {why}",
                        r.step,
                        r.time,
                        model.probes()[k].name
                    )
                });
                e.nan_from = Some((r.step, why));
            }
            if let Some(a) = r.analytic[k] {
                // An unreadable probe is kept out of the maximum and reported on its own.
                e.run.add(v, a);
                if self.first_yield.is_none() {
                    e.before_yield.add(v, a);
                }
            }
        }
        bar.set_position(r.step);
        bar.set_message(format!("t = {:.4e} {} dt = {:.3e}", model.time(), self.time_unit, r.dt));
        Ok(())
    }

    fn finish(&mut self) -> vepic::Result<()> {
        self.bar.finish_and_clear();
        Ok(())
    }
}

/// The file outputs of a run (each checked already).
#[derive(Default)]
struct Outputs<'a> {
    csv: Option<&'a Path>,
    profiles: Option<&'a Path>,
    record: Option<RecordPlan>,
    vtk: Option<VtkWriter>,
    checkpoints: Option<CheckpointWriter>,
}

fn run_scene(
    scene: Scene,
    steps: Option<u64>,
    until: Option<f64>,
    outputs: Outputs,
    quiet: bool,
    resume: Option<(ModelState, &Path)>,
) -> anyhow::Result<()> {
    let Outputs {
        csv,
        profiles,
        record,
        vtk,
        checkpoints,
    } = outputs;
    for w in &scene.warnings {
        note!("warning: {w}");
    }
    let mut spec = scene.spec.clone();
    if let Some(t) = until {
        anyhow::ensure!(
            t.is_finite() && t > 0.0,
            Error::Scene {
                location: vepic::error::SceneLocation {
                    file: scene.path.clone(),
                    line: None,
                    column: None,
                    field: Some("--until".into())
                },
                message: format!("--until must be a positive time, got {t}"),
            }
        );
        spec.time.end = Some(t);
    }
    if spec.time.end.is_none() && steps.is_none() {
        return Err(Error::Scene {
            location: vepic::error::SceneLocation {
                file: scene.path.clone(),
                line: None,
                column: None,
                field: Some("time.end".into()),
            },
            message: "the scene has no time.end: give --steps N or --until T".into(),
        }
        .into());
    }
    let mut model = Model::new(spec).with_context(|| format!("setting up {}", scene.path.display()))?;
    if let Some((state, file)) = resume {
        model
            .restore_state(state)
            .with_context(|| format!("resuming {} (of {})", file.display(), scene.path.display()))?;
        if let Some(n) = steps.filter(|&n| model.step_count() >= n) {
            return Err(Error::Output {
                path: file.to_path_buf(),
                message: format!(
                    "--steps {n}: the checkpoint is at step {} already, so there is nothing to run (with --resume, --steps counts the whole run's steps)",
                    model.step_count()
                ),
            }
            .into());
        }
        if model.finished() {
            return Err(Error::Output {
                path: file.to_path_buf(),
                message: format!(
                    "the checkpoint (step {}, t = {:.6e}) is at the run's end already (time.end or --until), so there is nothing to run: give a later --until",
                    model.step_count(),
                    model.time()
                ),
            }
            .into());
        }
    }
    let mut progress = Progress::new(&model, &scene, steps, quiet);
    // Created before the first step, so an unwritable path is bad input
    // (exit status 2) and costs no run time.
    let mut sinks: Vec<Box<dyn StepSink>> = Vec::new();
    if let Some(p) = csv {
        sinks.push(Box::new(CsvWriter::create(p, &model)?));
    }
    if let Some(p) = profiles {
        sinks.push(Box::new(vepic::output::ProfileWriter::create(p)?));
    }
    if let Some(plan) = record {
        sinks.push((plan.open)(&scene)?);
    }
    if let Some(w) = vtk {
        sinks.push(Box::new(w));
    }
    if let Some(w) = checkpoints {
        sinks.push(Box::new(w));
    }
    let mut last = None;
    let t0 = std::time::Instant::now();
    // A failed step or output ends the loop with the error kept, so the
    // outputs are closed properly before it is reported.
    let mut failure: Option<anyhow::Error> = None;
    loop {
        if model.finished() || steps.is_some_and(|n| model.step_count() >= n) {
            break;
        }
        if STOP.load(Ordering::SeqCst) {
            failure = Some(
                Interrupted {
                    step: model.step_count(),
                    time: model.time(),
                }
                .into(),
            );
            break;
        }
        let r = match model.step() {
            Ok(r) => r,
            Err(e) => {
                failure = Some(anyhow::Error::from(e).context(format!("running {}", scene.path.display())));
                break;
            }
        };
        let written = progress
            .write(&model, &r)
            .and_then(|()| sinks.iter_mut().try_for_each(|s| s.write(&model, &r)));
        if let Err(e) = written {
            failure = Some(anyhow::Error::from(e).context(format!("writing the outputs of step {}", r.step)));
            break;
        }
        last = Some(r);
    }
    // The last step goes to the sinks that write only some (not after a
    // failed step: the model is not at a step's end).
    let stopped = failure.as_ref().is_none_or(|e| e.is::<Interrupted>());
    // A viscous scene's rows hold at each step's start: the end time's
    // outputs come from one more solve (the model is put back after it).
    if let (true, true, Some(r)) = (stopped, csv.is_some(), &last) {
        let written = match model.end_state() {
            Ok(Some(end)) => sinks.iter_mut().try_for_each(|s| s.end_state(&model, &end)),
            Ok(None) => Ok(()),
            Err(e) => {
                note!(
                    "warning: the flow at the end time could not be solved, so the CSV ends with the last step's start: {e}"
                );
                Ok(())
            }
        };
        if let Err(e) = written {
            failure = Some(anyhow::Error::from(e).context(format!("writing the end state after step {}", r.step)));
        }
    }
    if let (true, Some(r)) = (stopped, &last) {
        let written = sinks.iter_mut().try_for_each(|s| s.last_step(&model, r));
        if let Err(e) = written {
            failure = Some(anyhow::Error::from(e).context(format!("writing the outputs of step {}", r.step)));
        }
    }
    // Every sink is closed, also after a failure; the first error of a
    // closing is reported where the run itself did not fail.
    let mut closed = progress.finish();
    for s in &mut sinks {
        let c = s.finish();
        closed = closed.and(c);
    }
    drop(sinks);
    if let Some(e) = failure {
        return Err(e);
    }
    closed.context("closing the outputs")?;
    if !quiet {
        let wall = t0.elapsed().as_secs_f64();
        say!(
            "{}: {} steps to t = {:.6e} {} in {:.2} s ({:.2} ms per step)",
            scene.title,
            model.step_count(),
            model.time(),
            scene.time_unit,
            wall,
            1e3 * wall / model.step_count().max(1) as f64
        );
        if let Some(r) = last {
            for line in progress.summary(&model, &r) {
                say!("{line}");
            }
        }
    }
    Ok(())
}
