//! The window's requests of the worker ([`Command`]) and how the worker
//! carries each out between steps.

use std::path::PathBuf;
use std::sync::Arc;

use super::{ExperimentRun, State};
use crate::colour::Colouring;
use crate::model::MaterialChange;
use crate::scene::Scene;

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
    /// prescribed velocity scaled with it ([`Model::set_push_speed`](crate::Model::set_push_speed)),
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
    /// materials) between steps: an event of the timeline ([`Edit`](super::Edit)).
    Paint {
        stroke: crate::model::Stroke,
        material: usize,
    },
    /// "Save as scene…": the TOML (before the first step, the edits as
    /// `[[geometry]]`; later, with a checkpoint `.npz` beside it).
    SaveScene(PathBuf),
}

impl State {
    pub(super) fn handle(&mut self, cmd: Command) {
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
                self.experiment = super::experiment::Experiment::default();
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
}
