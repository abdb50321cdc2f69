//! `vepic run` and the default run: the scene, its outputs and checkpoints
//! set up from the flags, then the step loop with its stop on a signal.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use vepic::checkpoint::{Checkpoint, CheckpointWriter, ModelState, RunInfo};
use vepic::model::Stepper;
use vepic::output::{CsvWriter, StepSink, VtkWriter};
use vepic::scene::Scene;
use vepic::{Error, Model, note, say};

use crate::console::Progress;
use crate::flags::{RecordArgs, RunArgs};

/// The default scene of the headless binary (and of the window's binary
/// where there is no display), shipped inside it.
const DEFAULT_SCENE: &str = include_str!("../../../scenes/compression-viscous.toml");

/// Set by SIGINT/SIGTERM/SIGHUP: the run loop stops after the current step.
static STOP: AtomicBool = AtomicBool::new(false);

/// A run stopped by a signal (exit status 130).
#[derive(Debug, thiserror::Error)]
#[error(
    "stopped by a signal after step {step} (t = {time:.6e}); the outputs hold every step up to it (a --vtk folder every N-th and this last one)"
)]
pub(crate) struct Interrupted {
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

/// Without a command: the window, in builds with it, where there is a
/// display to open it on; else the default scene headless.
#[cfg(feature = "gui")]
pub(crate) fn run_default() -> anyhow::Result<()> {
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
pub(crate) fn run_default() -> anyhow::Result<()> {
    run_default_headless()
}

fn run_default_headless() -> anyhow::Result<()> {
    note!("vepic: no command given; running the default scene (the paper's §4 viscous compression test) headless.");
    note!("       `vepic --help` lists the commands.");
    let scene = Scene::from_text(Path::new("scenes/compression-viscous.toml"), DEFAULT_SCENE, &[])?;
    install_signal_handler();
    run_scene(scene, None, None, Outputs::default(), false, None)
}

pub(crate) fn run(args: &RunArgs) -> anyhow::Result<()> {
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
    let mut stepper = Stepper::new(steps);
    loop {
        if stepper.stop(&model).is_some() {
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
        let r = match stepper.step(&mut model) {
            Ok((r, warnings)) => {
                progress.warn(&r, &warnings);
                r
            }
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
