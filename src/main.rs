//! The `vepic` command line.
//!
//! Exit status: 0 on success, 2 for bad input (the message names file, line
//! and field), 1 for a run that failed (the message names step and phase).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use vepic::scene::Scene;
use vepic::{Error, Model};

/// The default scene of the headless binary, shipped inside it.
#[cfg(not(feature = "gui"))]
const DEFAULT_SCENE: &str = include_str!("../scenes/compression-viscous.toml");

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
    Run(RunArgs),
    /// Validate a scene and print what it will model.
    Check {
        scene: PathBuf,
        /// Override a scene field by its dotted path, e.g. `--set mesh.nx=32`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Stability map of the stress-history schemes over dt_e/α and Courant numbers.
    Stability {
        /// A 3 × 2 subset of the grid.
        #[arg(long)]
        quick: bool,
        /// Directory for stability.csv and stability.md.
        #[arg(long, default_value = "stability-out")]
        out: PathBuf,
    },
    /// Time steps of the compression scene over resolutions, split into phases.
    Bench {
        /// Fewer resolutions and steps (finishes in about a minute).
        #[arg(long)]
        quick: bool,
        /// Directory for bench.csv and bench.md.
        #[arg(long, default_value = "bench-out")]
        out: PathBuf,
        /// Scene to time (default: the shipped compression scene).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Resolutions (elements per side), e.g. `--resolutions 16,32,64`.
        #[arg(long, value_delimiter = ',')]
        resolutions: Option<Vec<usize>>,
        /// Particles per cell.
        #[arg(long, default_value_t = 16)]
        per_cell: usize,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    scene: PathBuf,
    /// Stop after N steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Stop at model time T (overrides the scene's time.end).
    #[arg(long)]
    until: Option<f64>,
    /// Write one row per step to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Override a scene field by its dotted path, e.g. `--set materials.sample.eta=1e5`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run_default(),
        #[cfg(feature = "gui")]
        Some(Command::Gui { scene, set }) => vepic::gui::run(vepic::gui::Startup { scene, overrides: set }, None),
        Some(Command::Run(args)) => run(&args),
        Some(Command::Check { scene, set }) => check(&scene, &set),
        Some(Command::Bench {
            quick,
            out,
            scene,
            resolutions,
            per_cell,
        }) => vepic::bench::run_bench(quick, &out, scene.as_deref(), resolutions.as_deref(), per_cell),
        Some(Command::Stability { quick, out }) => vepic::stability::run_stability(quick, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let input = e
                .chain()
                .any(|c| c.downcast_ref::<Error>().is_some_and(Error::is_input_error));
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

/// Without a command: the window, in builds with it.
#[cfg(feature = "gui")]
fn run_default() -> anyhow::Result<()> {
    vepic::gui::run(vepic::gui::Startup::default(), None)
}

/// Without a command and without the window: the default scene headless.
#[cfg(not(feature = "gui"))]
fn run_default() -> anyhow::Result<()> {
    eprintln!("vepic: no command given; running the default scene (the paper's §4 viscous compression test) headless.");
    eprintln!("       `vepic --help` lists the commands.");
    let scene = Scene::from_text(Path::new("scenes/compression-viscous.toml"), DEFAULT_SCENE, &[])?;
    run_scene(scene, None, None, None, false)
}

fn check(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let scene = Scene::load(path, set)?;
    let spec = &scene.spec;
    println!("{}: {}", path.display(), scene.title);
    println!("units: {}", scene.units);
    println!(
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
    println!("models:");
    for line in vepic::rheology::Terms::from_materials(&spec.materials).describe(spec.elastic.as_ref()) {
        println!("  - {line}");
    }
    println!("materials:");
    for m in &spec.materials {
        let bulk = m
            .bulk_viscosity
            .map_or("incompressible".to_string(), |xi| format!("ξ = {xi:e}"));
        println!("  - {}: ρ = {:e}, η = {:e}, {bulk}", m.name, m.density, m.viscosity);
    }
    println!("probes:");
    for p in &spec.probes {
        println!(
            "  - {} ({}){}",
            p.name,
            p.quantity.name(),
            if p.analytic.is_some() {
                " with analytic value"
            } else {
                ""
            }
        );
    }
    for w in &scene.warnings {
        println!("warning: {w}");
    }
    println!("ok");
    Ok(())
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let scene = Scene::load(&args.scene, &args.set)?;
    run_scene(scene, args.steps, args.until, args.csv.as_deref(), args.quiet)
}

fn run_scene(
    scene: Scene,
    steps: Option<u64>,
    until: Option<f64>,
    csv: Option<&Path>,
    quiet: bool,
) -> anyhow::Result<()> {
    for w in &scene.warnings {
        eprintln!("warning: {w}");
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
    let mut writer = match csv {
        Some(p) => Some(vepic::output::CsvWriter::create(p, &model)?),
        None => None,
    };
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
    let mut errors = vec![(0.0f64, 0.0f64); model.probes.len()];
    let mut last = None;
    let t0 = std::time::Instant::now();
    loop {
        if model.finished() || steps.is_some_and(|n| model.step_count >= n) {
            break;
        }
        let r = model
            .step()
            .with_context(|| format!("running {}", scene.path.display()))?;
        for (k, e) in errors.iter_mut().enumerate() {
            if let Some(a) = r.analytic[k] {
                let err = (r.probes[k] - a).abs();
                e.0 = e.0.max(err);
                e.1 = e.1.max(if a != 0.0 { err / a.abs() } else { err });
            }
        }
        if let Some(w) = writer.as_mut() {
            w.write(&model, &r)?;
        }
        bar.set_position(r.step);
        bar.set_message(format!("t = {:.4e} {} dt = {:.3e}", model.time, scene.time_unit, r.dt));
        last = Some(r);
    }
    bar.finish_and_clear();
    if !quiet {
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{}: {} steps to t = {:.6e} {} in {:.2} s ({:.2} ms per step)",
            scene.title,
            model.step_count,
            model.time,
            scene.time_unit,
            wall,
            1e3 * wall / model.step_count.max(1) as f64
        );
        if let Some(r) = last {
            for (k, p) in model.probes.iter().enumerate() {
                match r.analytic[k] {
                    Some(a) => println!(
                        "  {} = {:.6e} (analytic {:.6e}); max relative error over the run {:.3} %",
                        p.name,
                        r.probes[k],
                        a,
                        100.0 * errors[k].1
                    ),
                    None => println!("  {} = {:.6e}", p.name, r.probes[k]),
                }
            }
        }
    }
    Ok(())
}
