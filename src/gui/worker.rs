//! The stepper's thread: owns the [`Model`], takes [`Command`]s, publishes
//! [`PublishedFrame`]s.
//!
//! The UI never touches the model. Everything it shows comes from the
//! latest frame, which the worker replaces (one `Arc` swap under a mutex)
//! after each batch of steps or after a command changed something; the
//! colouring and packing of the particles happen here, off the UI thread.
//!
//! Here: the thread, its state and the step loop; `command.rs` the
//! window's requests, `frame.rs` what is published, `edits.rs` the paint
//! tool's edits, `experiment.rs` the Deborah-number experiment.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;

mod command;
mod edits;
mod experiment;
mod frame;

pub use command::Command;
pub use edits::Edit;
pub use experiment::{DEBORAH_NUMBERS, ExperimentRun, deborah_runs};
pub use frame::{ProbeSeries, ProfileInfo, PublishedFrame};

use super::RecorderFactory;
use super::timeline::{EarlierRun, MAX_EARLIER_RUNS, Parameters, Snapshot, Timeline};
use crate::checkpoint::{Checkpoint, RunInfo};
use crate::colour::{ColourField, Colouring};
use crate::output::StepSink;
use crate::scene::Scene;
use crate::{Model, StepReport};

struct Shared {
    latest: Mutex<Arc<PublishedFrame>>,
    ctx: Mutex<Option<eframe::egui::Context>>,
}

/// The UI's handle on the worker thread.
pub struct Worker {
    tx: Sender<Command>,
    shared: Arc<Shared>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    /// Builds the model of `scene` (here, so that a scene that cannot be
    /// built is an error for the caller) and starts the thread.
    pub fn spawn(scene: Scene, colouring: Colouring, recorder: Option<RecorderFactory>) -> anyhow::Result<Worker> {
        let mut model = Model::new(scene.spec.clone()).with_context(|| format!("building {}", scene.path.display()))?;
        model.track_reference_height();
        // The scene's own opening field first; a remembered field this scene
        // lacks (plastic strain without a yield law) falls back.
        let colouring = scene.opening_colour.map_or(colouring, Colouring::new);
        let colouring = if colouring.field.available(&model) {
            colouring
        } else {
            Colouring::new(ColourField::SqrtJ2)
        };
        let mut state = State {
            scene: Arc::new(scene),
            model,
            model_id: 0,
            branch: 0,
            timeline: Timeline::default(),
            earlier: Vec::new(),
            runs_begun: 0,
            checkpoint_note: None,
            generation: 0,
            playing: false,
            colouring,
            values: Vec::new(),
            rgba: Vec::new(),
            report: None,
            probes: Vec::new(),
            message: None,
            warning: None,
            broken: false,
            steps_per_frame: 1,
            max_rate: 0.0,
            recorder_factory: recorder,
            recorder: None,
            recorded_steps: 0,
            experiment: experiment::Experiment::default(),
            edits: Vec::new(),
            edit_note: None,
        };
        state.reset_probes();
        state.snapshot();
        let shared = Arc::new(Shared {
            latest: Mutex::new(Arc::new(state.frame())),
            ctx: Mutex::new(None),
        });
        let (tx, rx) = channel();
        let sh = shared.clone();
        let handle = std::thread::Builder::new()
            .name("vepic-stepper".into())
            .spawn(move || {
                // The stepper runs its share of each parallel pass
                // (`vepic::threads`); without its own pool it would wait on
                // the global one, as before.
                let _pool = crate::threads::stepping_pool();
                state.run(&rx, &sh)
            })
            .context("starting the stepper thread")?;
        Ok(Worker {
            tx,
            shared,
            handle: Some(handle),
        })
    }

    /// The context to wake when a frame is published.
    pub fn set_context(&self, ctx: &eframe::egui::Context) {
        if let Ok(mut c) = self.shared.ctx.lock()
            && c.is_none()
        {
            *c = Some(ctx.clone());
        }
    }

    pub fn send(&self, cmd: Command) {
        // A closed channel means the worker has gone; the frame says so.
        let _ = self.tx.send(cmd);
    }

    /// The latest published frame.
    pub fn latest(&self) -> Arc<PublishedFrame> {
        match self.shared.latest.lock() {
            Ok(f) => f.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }

    /// Whether the thread is still running (it stops only when dropped,
    /// or if it panicked outside a step).
    pub fn alive(&self) -> bool {
        self.handle.as_ref().is_some_and(|h| !h.is_finished())
    }

    /// Waits until the latest frame satisfies `pred` (tests, scripted runs);
    /// `None` after `timeout`.
    pub fn wait_for(&self, timeout: Duration, pred: impl Fn(&PublishedFrame) -> bool) -> Option<Arc<PublishedFrame>> {
        let t0 = Instant::now();
        loop {
            let f = self.latest();
            if pred(&f) {
                return Some(f);
            }
            if t0.elapsed() > timeout || !self.alive() {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Dropping the sender ends the thread's loop; it finishes a running
        // recording before it returns.
        let (tx, _) = channel();
        drop(std::mem::replace(&mut self.tx, tx));
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

struct State {
    scene: Arc<Scene>,
    model: Model,
    model_id: u64,
    branch: u64,
    timeline: Timeline,
    earlier: Vec<EarlierRun>,
    /// Runs archived since the last clear (numbers the earlier runs).
    runs_begun: usize,
    checkpoint_note: Option<String>,
    generation: u64,
    playing: bool,
    colouring: Colouring,
    values: Vec<f32>,
    rgba: Vec<[u8; 4]>,
    report: Option<StepReport>,
    probes: Vec<ProbeSeries>,
    message: Option<String>,
    warning: Option<String>,
    /// A step panicked: the model may be inconsistent until reset.
    broken: bool,
    steps_per_frame: u32,
    max_rate: f64,
    recorder_factory: Option<RecorderFactory>,
    recorder: Option<(PathBuf, Box<dyn StepSink>)>,
    recorded_steps: u64,
    experiment: experiment::Experiment,
    /// The paint tool's edits on this run ([`edits`]).
    edits: Vec<Edit>,
    edit_note: Option<String>,
}

impl State {
    fn run(mut self, rx: &Receiver<Command>, shared: &Shared) {
        loop {
            let mut commands = Vec::new();
            if !self.playing {
                match rx.recv() {
                    Ok(c) => commands.push(c),
                    Err(_) => break,
                }
            }
            let mut closed = false;
            loop {
                match rx.try_recv() {
                    Ok(c) => commands.push(c),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        closed = true;
                        break;
                    }
                }
            }
            let mut dirty = !commands.is_empty();
            for c in commands {
                self.handle(c);
            }
            if closed {
                break;
            }
            if self.playing {
                let t0 = Instant::now();
                for _ in 0..self.steps_per_frame.max(1) {
                    if !self.playing {
                        break;
                    }
                    self.step_once();
                }
                dirty = true;
                self.advance_experiment();
                if self.max_rate > 0.0 {
                    let budget = Duration::from_secs_f64(self.steps_per_frame.max(1) as f64 / self.max_rate);
                    if let Some(rest) = budget.checked_sub(t0.elapsed()) {
                        std::thread::sleep(rest.min(Duration::from_secs(2)));
                    }
                }
            }
            if dirty {
                self.publish(shared);
            }
        }
        self.stop_recording();
    }

    /// Keeps the running model's probe curves as an earlier run (at most
    /// [`MAX_EARLIER_RUNS`], the oldest dropped).
    fn archive_run(&mut self) {
        if self.probes.iter().all(|p| p.times.is_empty()) {
            return;
        }
        self.runs_begun += 1;
        self.earlier.push(EarlierRun {
            number: self.runs_begun,
            probes: Arc::new(self.probes.clone()),
            parameters: Parameters::of(&self.model),
            label: None,
        });
        if self.earlier.len() > MAX_EARLIER_RUNS {
            self.earlier.remove(0);
        }
    }

    /// A snapshot of the model now, for the timeline.
    fn snapshot(&mut self) {
        let len = self.probes.first().map_or(0, |p| p.times.len());
        self.timeline.push(Snapshot::of(&self.model, self.report.as_ref(), len));
    }

    /// Back to the snapshot after `step`, with the parameters it had.
    fn rewind(&mut self, step: u64) {
        let Some(s) = self.timeline.get(step) else {
            self.message = Some(format!("there is no snapshot of step {step} to go back to"));
            return;
        };
        let (state, parameters, report, len) = (s.state.clone(), s.parameters.clone(), s.report.clone(), s.probe_len);
        // The run left behind, with its parameters as they are now.
        self.archive_run();
        // Parameters first: a change drops state (the velocity history) that
        // the restore then puts back.
        let result = parameters
            .apply(&mut self.model)
            .and_then(|()| self.model.restore_state(state));
        if let Err(e) = result {
            self.message = Some(format!("could not go back to step {step}: {e}"));
            return;
        }
        if let Some((path, _)) = &self.recorder {
            self.message = Some(format!(
                "recording to {} stopped: the run went back to step {step}",
                path.display()
            ));
        }
        self.stop_recording();
        for p in &mut self.probes {
            p.times.truncate(len);
            p.values.truncate(len);
            p.analytic.truncate(len);
        }
        self.timeline.truncate_after(step);
        self.drop_edits_from(step);
        self.report = report;
        self.playing = false;
        self.broken = false;
        self.warning = None;
        self.branch += 1;
    }

    fn save_checkpoint(&mut self, path: &std::path::Path) {
        let run = RunInfo {
            scene_path: self.scene.path.clone(),
            scene_text: self.scene.text.clone(),
            overrides: Vec::new(),
            until: None,
        };
        match Checkpoint::of(&self.model, &run).write(path) {
            Ok(bytes) => {
                self.checkpoint_note = Some(format!(
                    "saved step {} to {} ({:.2} MiB)",
                    self.model.step_count(),
                    path.display(),
                    bytes as f64 / (1 << 20) as f64
                ))
            }
            Err(e) => self.message = Some(format!("could not save the checkpoint: {e}")),
        }
    }

    /// The checkpoint's scene (its text as run) and state; on failure the
    /// running model is kept.
    fn load_checkpoint(&mut self, path: &std::path::Path) {
        let loaded = (|| -> anyhow::Result<(Scene, Model)> {
            let ck = Checkpoint::read(path)?;
            let scene =
                Scene::from_text(&ck.meta.scene_path, &ck.meta.scene_text, &[]).context("the checkpoint's scene")?;
            let mut model = Model::new(scene.spec.clone()).context("building the checkpoint's scene")?;
            model.restore_state(ck.state)?;
            Ok((scene, model))
        })();
        match loaded {
            Ok((scene, model)) => {
                let same_scene = scene.text == self.scene.text;
                if same_scene {
                    self.archive_run();
                } else {
                    self.earlier.clear();
                    self.runs_begun = 0;
                }
                self.install(Arc::new(scene), model);
                self.checkpoint_note = Some(format!(
                    "loaded step {} from {}",
                    self.model.step_count(),
                    path.display()
                ));
            }
            Err(e) => {
                self.message = Some(format!(
                    "could not load the checkpoint {}; the model keeps running.\n{e:#}",
                    path.display()
                ))
            }
        }
    }

    /// A newly opened scene: its own opening colour field, if it names one
    /// (a reset keeps the user's), then [`State::replace`].
    fn open(&mut self, scene: Arc<Scene>) {
        if let Some(field) = scene.opening_colour {
            self.colouring = Colouring::new(field);
        }
        self.earlier.clear();
        self.runs_begun = 0;
        self.replace(scene);
    }

    fn replace(&mut self, scene: Arc<Scene>) {
        match Model::new(scene.spec.clone()) {
            Ok(model) => self.install(scene, model),
            Err(e) => {
                self.message = Some(format!(
                    "could not build the model of {}; the previous one keeps running.\n{e}",
                    scene.path.display()
                ))
            }
        }
    }

    /// A new model of `scene` (built or restored from a checkpoint).
    fn install(&mut self, scene: Arc<Scene>, model: Model) {
        self.stop_recording();
        self.experiment = experiment::Experiment::default();
        self.model = model;
        self.scene = scene;
        self.model_id += 1;
        self.report = None;
        self.broken = false;
        self.playing = false;
        self.message = None;
        // The displacement the view exaggerates is counted from here (a
        // checkpoint's particles, from the step it was saved at).
        self.model.track_reference_height();
        self.warning = None;
        if !self.colouring.field.available(&self.model) {
            self.colouring = Colouring::new(ColourField::SqrtJ2);
        }
        self.reset_probes();
        self.timeline.clear();
        self.edits.clear();
        self.edit_note = None;
        self.snapshot();
    }

    fn reset_probes(&mut self) {
        self.probes = self
            .model
            .probes()
            .iter()
            .map(|p| ProbeSeries {
                name: p.name.clone(),
                ..Default::default()
            })
            .collect();
    }

    fn step_once(&mut self) {
        if self.model.finished() {
            self.playing = false;
            return;
        }
        let result = catch_unwind(AssertUnwindSafe(|| self.model.step()));
        match result {
            Ok(Ok(report)) => {
                // The step's warnings, as the command line prints them
                // (StepReport::warnings): an unconverged step, a step beyond
                // the Courant limit, and (once each time the stress crosses
                // it) the Jaumann bound.
                let before = self.report.as_ref().map_or(0, |r| r.over_jaumann_bound);
                let warnings = report.warnings(self.model.swarm().len(), before);
                if !warnings.is_empty() {
                    let warnings: Vec<String> = warnings.iter().map(ToString::to_string).collect();
                    self.warning = Some(format!(
                        "step {} (t = {:.6e}): {}",
                        report.step,
                        report.time,
                        warnings.join("; ")
                    ));
                }
                for (i, s) in self.probes.iter_mut().enumerate() {
                    s.times.push(report.time);
                    s.values.push(report.probes.get(i).copied().unwrap_or(f64::NAN));
                    s.analytic.push(report.analytic.get(i).copied().flatten());
                }
                self.experiment.overlay(&mut self.probes);
                if let Some((path, rec)) = self.recorder.as_mut() {
                    match rec.write(&self.model, &report) {
                        Ok(()) => self.recorded_steps += 1,
                        Err(e) => {
                            self.message = Some(format!("recording to {} stopped: {e:#}", path.display()));
                            self.stop_recording();
                        }
                    }
                }
                self.report = Some(report);
                if self.timeline.due(self.model.step_count()) {
                    self.snapshot();
                }
            }
            Ok(Err(e)) => {
                self.playing = false;
                self.message = Some(format!("the step failed; paused.\n{e}"));
            }
            Err(panic) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                self.playing = false;
                self.broken = true;
                self.message = Some(format!("the step panicked ({what}); reset the scene (R)"));
            }
        }
    }

    fn start_recording(&mut self, path: PathBuf) {
        self.stop_recording();
        let Some(factory) = self.recorder_factory else {
            self.message = Some("this build has no recorder (cargo feature `rerun`)".into());
            return;
        };
        match factory(&path, &self.scene) {
            Ok(rec) => {
                self.recorded_steps = 0;
                self.recorder = Some((path, rec));
            }
            Err(e) => self.message = Some(format!("could not start recording to {}: {e:#}", path.display())),
        }
    }

    fn stop_recording(&mut self) {
        if let Some((path, mut rec)) = self.recorder.take()
            && let Err(e) = rec.finish()
        {
            self.message = Some(format!("finishing the recording {} failed: {e:#}", path.display()));
        }
    }
}
