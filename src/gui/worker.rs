//! The stepper's thread: owns the [`Model`], takes [`Command`]s, publishes
//! [`PublishedFrame`]s.
//!
//! The UI never touches the model. Everything it shows comes from the
//! latest frame, which the worker replaces (one `Arc` swap under a mutex)
//! after each batch of steps or after a command changed something; the
//! colouring and packing of the particles happen here, off the UI thread.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;

mod experiment;

pub use experiment::{DEBORAH_NUMBERS, ExperimentRun, deborah_runs};
mod edits;
pub use edits::Edit;

use super::RecorderFactory;
use super::particles::{Instance, lattice_spacing};
use super::timeline::{EarlierRun, MAX_EARLIER_RUNS, Parameters, RunCurves, Snapshot, Timeline};
use crate::checkpoint::{Checkpoint, RunInfo};
use crate::colour::{ColourField, Colouring, Range};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::model::MaterialChange;
use crate::output::StepSink;
use crate::probe::AnalyticError;
use crate::rheology::ElasticSettings;
use crate::scene::Scene;
use crate::swarm::Swarm;
use crate::thermal::Thermal;
use crate::{Model, StepReport};

/// What the UI asks of the worker.
pub enum Command {
    Play(bool),
    /// One step now (also while playing).
    Step,
    /// Rebuild the model from the current scene (parameter changes are lost).
    Reset,
    /// Load a scene file; on failure the running scene is kept.
    Load {
        path: PathBuf,
        overrides: Vec<String>,
    },
    /// Replace the scene with one already parsed.
    LoadScene(Box<Scene>),
    /// New parameters for material `index`, acting from the next step.
    SetMaterial {
        index: usize,
        viscosity: f64,
        shear_modulus: Option<f64>,
        cohesion: Option<f64>,
    },
    /// A new Rayleigh number (scenes whose buoyancy is `Buoyancy::Rayleigh`),
    /// acting from the next step.
    SetRayleigh(f64),
    /// Cap on the time step (`None`: Courant and elastic limits only).
    SetDtMax(Option<f64>),
    SetDtE(f64),
    /// The boundary's push: the largest speed a side prescribes, every
    /// prescribed velocity scaled with it ([`Model::set_push_speed`]),
    /// acting from the next step.
    SetPush(f64),
    /// Run each of these from step 0 as a branch, one after the other, and
    /// keep each as an earlier run under its label (`experiment`).
    RunExperiment(Vec<ExperimentRun>),
    SetColouring(Colouring),
    /// Steps per published frame, and a cap on steps per second (0: none).
    SetPacing {
        steps_per_frame: u32,
        max_rate: f64,
    },
    StartRecording(PathBuf),
    StopRecording,
    /// Drop the message of the last failure.
    ClearMessage,
    /// Drop the last step warning.
    ClearWarning,
    /// Snapshot interval (steps) and memory budget (bytes) of the timeline.
    SetTimeline {
        every: u64,
        budget: usize,
    },
    /// Go back to the snapshot after `step` and carry on from there (a
    /// branch: the later snapshots are dropped, the run left is kept as an
    /// earlier run on the probe plot).
    Rewind {
        step: u64,
    },
    /// Forget the earlier runs' curves.
    ClearRuns,
    /// Write a checkpoint of the running model (the `.npz` of `vepic run
    /// --checkpoint-every`).
    SaveCheckpoint(PathBuf),
    /// Replace the model by a checkpoint's (its scene and state).
    LoadCheckpoint(PathBuf),
    /// Paint `stroke` with material `material` (an index into the scene's
    /// materials) between steps: an event of the timeline ([`Edit`]).
    Paint {
        stroke: crate::model::Stroke,
        material: usize,
    },
    /// "Save as scene…": the TOML (before the first step, the edits as
    /// `[[geometry]]`; later, with a checkpoint `.npz` beside it).
    SaveScene(PathBuf),
}

/// One probe's history.
#[derive(Clone, Debug, Default)]
pub struct ProbeSeries {
    pub name: String,
    pub times: Vec<f64>,
    pub values: Vec<f64>,
    pub analytic: Vec<Option<f64>>,
}

impl ProbeSeries {
    /// Largest error against the analytic curve so far, and the last one,
    /// relative to the curve's largest magnitude ([`AnalyticError::peak_relative`]).
    pub fn errors(&self) -> Option<(f64, f64)> {
        let e: AnalyticError = self
            .values
            .iter()
            .zip(&self.analytic)
            .filter_map(|(&v, a)| a.map(|a| (v, a)))
            .collect();
        e.peak_relative().zip(e.last_peak_relative())
    }
}

/// What the window shows, as the worker last published it.
pub struct PublishedFrame {
    /// Increases with every published frame.
    pub generation: u64,
    /// Increases whenever the model is rebuilt (load, reset): the UI then
    /// re-reads parameters from [`PublishedFrame::materials`].
    pub model_id: u64,
    /// Increases whenever the model goes back to a snapshot: the UI then
    /// re-reads parameters, as for a new model, but keeps its view.
    pub branch: u64,
    pub scene: Arc<Scene>,
    pub step: u64,
    pub time: f64,
    pub report: Option<StepReport>,
    pub playing: bool,
    pub finished: bool,
    /// Positions and colours of every particle, in the GPU's layout.
    pub instances: Vec<Instance>,
    pub range: Range,
    pub colouring: Colouring,
    /// Fields this scene has.
    pub available: Vec<ColourField>,
    /// Mesh lines (the mesh is rectilinear).
    pub mesh_xs: Vec<f64>,
    pub mesh_zs: Vec<f64>,
    /// Nodal velocities, `[x, z, vx, vz]`, on a subsampled grid of nodes.
    pub arrows: Vec<[f32; 4]>,
    pub max_speed: f64,
    /// Nodal temperature where the scene has one, node `(i, j)` at
    /// `i + (mesh_xs.len()) · j` (x fastest, as the mesh numbers them).
    pub temperature: Option<Vec<f64>>,
    /// The limits the isotherms are spaced between: the smallest and largest
    /// fixed side temperature where two sides differ, else the field's range.
    pub temperature_limits: Option<(f64, f64)>,
    /// The running model's Rayleigh number, where its buoyancy has one.
    pub rayleigh: Option<f64>,
    /// The running model's materials and time control (after slider edits).
    pub materials: Vec<Material>,
    pub elastic: Option<ElasticSettings>,
    pub dt_max: Option<f64>,
    /// The boundary's push ([`Model::push_speed`]; None: no side prescribes a velocity).
    pub push: Option<f64>,
    /// The experiment run under way (`"De = 0.1"`), where one is.
    pub experiment: Option<String>,
    pub probes: Vec<ProbeSeries>,
    /// The last failure (scene load, step, recorder), shown until cleared.
    pub message: Option<String>,
    /// The last step's warnings ([`crate::model::StepReport::warnings`]:
    /// nonlinear iteration not converged, pressure iteration stalled, a step
    /// beyond the Courant limit, the Jaumann bound), with its step and time
    /// as the command line prints it; shown until cleared or the model is
    /// rebuilt.
    pub warning: Option<String>,
    pub recording: Option<PathBuf>,
    /// Steps the recorder has taken.
    pub recorded_steps: u64,
    /// Seconds spent colouring and packing the particles for this frame.
    pub colour_seconds: f64,
    /// Each snapshot's step and time, oldest first.
    pub snapshots: Vec<(u64, f64)>,
    /// Bytes the snapshots take, of the budget; the newest one's size.
    pub snapshot_bytes: usize,
    pub snapshot_budget: usize,
    pub snapshot_last_bytes: usize,
    /// Steps between snapshots.
    pub snapshot_every: u64,
    /// The runs left by resets and rewinds (oldest first), for the plot.
    pub earlier_runs: Vec<RunCurves>,
    /// The last checkpoint saved or loaded from the window, as a sentence.
    pub checkpoint_note: Option<String>,
    /// The free surface's displacement at each top node (empty without a
    /// free surface).
    pub topography: Vec<f64>,
    /// The scene's profiles, in the order of the report's values.
    pub profiles: Vec<ProfileInfo>,
    /// Each particle's material, in the order of [`PublishedFrame::instances`].
    pub particle_materials: Vec<u16>,
    /// The edits of the run as it stands (a rewind drops those after it).
    pub edits: Vec<Edit>,
    /// The last edit, as a sentence.
    pub edit_note: Option<String>,
}

/// What the profile plot needs to know of a profile besides its values.
#[derive(Clone, Debug)]
pub struct ProfileInfo {
    pub name: String,
    /// The quantity's name (`topography`, `sqrt_j2`…).
    pub quantity: String,
    /// Along the top (plotted against x) rather than a line (against s).
    pub surface: bool,
}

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

    fn handle(&mut self, cmd: Command) {
        match cmd {
            Command::Play(p) => {
                self.playing = p && !self.broken;
                if p && self.broken {
                    self.message = Some("the model is broken by a failed step: reset it (R)".into());
                }
            }
            Command::Step => {
                if !self.broken {
                    self.step_once();
                }
            }
            Command::Reset => {
                let scene = self.scene.clone();
                self.archive_run();
                self.replace(scene);
            }
            Command::Load { path, overrides } => match Scene::load(&path, &overrides) {
                Ok(scene) => self.open(Arc::new(scene)),
                Err(e) => {
                    self.message = Some(format!(
                        "could not load the scene; the previous one keeps running.\n{e}"
                    ))
                }
            },
            Command::LoadScene(scene) => self.open(Arc::new(*scene)),
            Command::SetMaterial {
                index,
                viscosity,
                shear_modulus,
                cohesion,
            } => {
                let change = MaterialChange {
                    viscosity: Some(viscosity),
                    shear_modulus,
                    cohesion,
                };
                if let Err(e) = self.model.change_material(index, change) {
                    self.message = Some(format!("the change was not applied: {e}"));
                }
            }
            Command::SetRayleigh(ra) => {
                if let Err(e) = self.model.set_rayleigh(ra) {
                    self.message = Some(format!("the change was not applied: {e}"));
                }
            }
            Command::SetDtMax(dt) => {
                if let Err(e) = self.model.set_dt_max(dt) {
                    self.message = Some(format!("the change was not applied: {e}"));
                }
            }
            Command::SetDtE(dt_e) => {
                if let Err(e) = self.model.set_dt_e(dt_e) {
                    self.message = Some(format!("the change was not applied: {e}"));
                }
            }
            Command::SetPush(speed) => {
                if let Err(e) = self.model.set_push_speed(speed) {
                    self.message = Some(format!("the change was not applied: {e}"));
                }
            }
            Command::RunExperiment(runs) => self.start_experiment(runs),
            Command::SetColouring(c) => {
                if c.field.available(&self.model) {
                    self.colouring = c;
                }
            }
            Command::SetPacing {
                steps_per_frame,
                max_rate,
            } => {
                self.steps_per_frame = steps_per_frame.clamp(1, 1000);
                self.max_rate = if max_rate.is_finite() { max_rate.max(0.0) } else { 0.0 };
            }
            Command::StartRecording(path) => self.start_recording(path),
            Command::StopRecording => self.stop_recording(),
            Command::ClearMessage => self.message = None,
            Command::ClearWarning => self.warning = None,
            Command::SetTimeline { every, budget } => {
                self.timeline.every = every.clamp(1, 1_000_000);
                self.timeline.budget = budget;
                self.timeline.trim();
            }
            Command::Rewind { step } => {
                self.experiment = experiment::Experiment::default();
                self.rewind(step);
            }
            Command::ClearRuns => {
                self.earlier.clear();
                self.runs_begun = 0;
            }
            Command::SaveCheckpoint(path) => self.save_checkpoint(&path),
            Command::LoadCheckpoint(path) => self.load_checkpoint(&path),
            Command::Paint { stroke, material } => self.paint(stroke, material),
            Command::SaveScene(path) => self.save_scene(&path),
        }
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

    fn publish(&mut self, shared: &Shared) {
        let f = Arc::new(self.frame());
        match shared.latest.lock() {
            Ok(mut l) => *l = f,
            Err(p) => *p.into_inner() = f,
        }
        if let Ok(c) = shared.ctx.lock()
            && let Some(ctx) = c.as_ref()
        {
            ctx.request_repaint();
        }
    }

    fn frame(&mut self) -> PublishedFrame {
        self.generation += 1;
        let t0 = Instant::now();
        let range = self.colouring.apply(&self.model, &mut self.values, &mut self.rgba);
        let instances = instances(self.model.mesh(), self.model.swarm(), &self.rgba);
        let colour_seconds = t0.elapsed().as_secs_f64();
        let mesh = &self.model.mesh();
        let v = &self.model.solution().velocity;
        let every = |n: usize| (n / 24).max(1);
        let (si, sj) = (every(mesh.nx), every(mesh.nz));
        let mut arrows = Vec::new();
        for j in (0..=mesh.nz).step_by(sj) {
            for i in (0..=mesh.nx).step_by(si) {
                let n = mesh.node(i, j);
                let (x, z) = mesh.node_position(n);
                let (vx, vz) = (
                    v.get(2 * n).copied().unwrap_or(0.0),
                    v.get(2 * n + 1).copied().unwrap_or(0.0),
                );
                arrows.push([x as f32, z as f32, vx as f32, vz as f32]);
            }
        }
        let thermal = self.model.thermal();
        let temperature = thermal.map(|t| {
            let values = t.temperature();
            (0..=mesh.nz)
                .flat_map(|j| (0..=mesh.nx).map(move |i| (i, j)))
                .map(|(i, j)| values.get(mesh.node(i, j)).copied().unwrap_or(f64::NAN))
                .collect()
        });
        let temperature_limits = thermal.map(Thermal::limits);
        let rayleigh = thermal.and_then(Thermal::rayleigh);
        PublishedFrame {
            generation: self.generation,
            model_id: self.model_id,
            branch: self.branch,
            scene: self.scene.clone(),
            step: self.model.step_count(),
            time: self.model.time(),
            report: self.report.clone(),
            playing: self.playing,
            finished: self.model.finished(),
            instances,
            range,
            colouring: self.colouring,
            available: ColourField::ALL
                .into_iter()
                .filter(|f| f.available(&self.model))
                .collect(),
            mesh_xs: mesh.xs.clone(),
            mesh_zs: mesh.zs.clone(),
            arrows,
            max_speed: self.model.max_speed(),
            temperature,
            temperature_limits,
            rayleigh,
            materials: self.model.materials().to_vec(),
            elastic: self.model.elastic(),
            dt_max: self.model.time_control().dt_max,
            push: self.model.push_speed(),
            experiment: self.experiment.running(),
            probes: self.probes.clone(),
            message: self.message.clone(),
            warning: self.warning.clone(),
            recording: self.recorder.as_ref().map(|(p, _)| p.clone()),
            recorded_steps: self.recorded_steps,
            colour_seconds,
            snapshots: self.timeline.marks(),
            snapshot_bytes: self.timeline.used(),
            snapshot_budget: self.timeline.budget,
            snapshot_last_bytes: self.timeline.last_bytes(),
            snapshot_every: self.timeline.every,
            earlier_runs: {
                let now = Parameters::of(&self.model);
                self.earlier.iter().map(|r| r.curves(&now)).collect()
            },
            checkpoint_note: self.checkpoint_note.clone(),
            topography: self.model.topography().to_vec(),
            profiles: self
                .model
                .profiles()
                .iter()
                .map(|p| ProfileInfo {
                    name: p.name.clone(),
                    quantity: p.quantity.name().to_string(),
                    surface: matches!(p.path, crate::probe::ProfilePath::Surface { .. }),
                })
                .collect(),
            particle_materials: self.model.swarm().material.clone(),
            edits: self.edits.clone(),
            edit_note: self.edit_note.clone(),
        }
    }
}

/// The particles in the GPU's layout: position, colour, the quad of the
/// lattice its element holds ([`lattice_spacing`]) and its displacement from
/// its reference height (0 where the swarm has none).
fn instances(mesh: &Mesh, sw: &Swarm, rgba: &[[u8; 4]]) -> Vec<Instance> {
    let z0 = &sw.history.reference_z;
    let mut out = Vec::with_capacity(sw.len());
    for (e, cell) in sw.cell_start.windows(2).enumerate() {
        let (hx, hz) = mesh.element_size(e);
        let r = cell[0]..cell[1].min(sw.len());
        let (dx, dz) = lattice_spacing(&sw.xi[r.clone()], &sw.eta[r.clone()], hx, hz);
        let half = [(0.5 * dx) as f32, (0.5 * dz) as f32];
        let stretch = vertical_strain(&sw.z[r.clone()], z0.get(r.clone()).unwrap_or(&[])) as f32;
        for p in r {
            out.push(Instance {
                pos: [sw.x[p] as f32, sw.z[p] as f32],
                half,
                dz: z0.get(p).map_or(0.0, |&z0| (sw.z[p] - z0) as f32),
                stretch,
                colour: rgba.get(p).copied().unwrap_or([0, 0, 0, 255]),
            });
        }
    }
    out
}

/// The least-squares slope of the displacement `z − z₀` against `z` over
/// one element's particles (0 without reference heights, or with all the
/// particles at one height).
fn vertical_strain(z: &[f64], z0: &[f64]) -> f64 {
    let n = z.len().min(z0.len());
    if n < 2 {
        return 0.0;
    }
    let mz = z[..n].iter().sum::<f64>() / n as f64;
    let md = (0..n).map(|p| z[p] - z0[p]).sum::<f64>() / n as f64;
    let (mut cov, mut var) = (0.0, 0.0);
    for p in 0..n {
        let a = z[p] - mz;
        cov += a * (z[p] - z0[p] - md);
        var += a * a;
    }
    let s = cov / var;
    if s.is_finite() { s } else { 0.0 }
}
