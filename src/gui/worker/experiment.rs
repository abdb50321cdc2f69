//! An experiment in one click: a list of runs from step 0, each a branch
//! of the timeline with its own parameters, run to the scene's end and kept
//! as an earlier run (named by the experiment, with its own analytic curve)
//! so the plot overlays them all. The Deborah experiment is the one the
//! window offers: De = 0.1, 1 and 10 on a Maxwell-shear scene.
//!
//! It uses the timeline's own machinery: each run starts by going back to
//! the snapshot of step 0 (with the parameters it had), then changes the
//! material and `dt_e`, then plays; when the model finishes, its curves
//! become an earlier run and the next run starts. After the last, the model
//! is back at step 0 with the scene's parameters, paused.

use std::collections::VecDeque;
use std::sync::Arc;

use super::{ProbeSeries, State};
use crate::analytic::{Analytic, MaxwellShear};
use crate::gui::timeline::{EarlierRun, MAX_EARLIER_RUNS, Parameters};
use crate::model::MaterialChange;
use crate::scene::Scene;

/// The Deborah numbers of the experiment: viscous, balanced, elastic.
pub const DEBORAH_NUMBERS: [f64; 3] = [0.1, 1.0, 10.0];

/// One run of an experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentRun {
    /// Its name on the plot (`"De = 0.1"`).
    pub label: String,
    /// The material changed, and how.
    pub material: usize,
    pub change: MaterialChange,
    /// The elastic step of the run, where it changes.
    pub dt_e: Option<f64>,
    /// The probe whose analytic curve the run replaces (its index in the
    /// scene's probes) and the solution with the run's parameters.
    pub analytic: Option<(usize, MaxwellShear)>,
}

impl ExperimentRun {
    /// The run's analytic values on `probes`' series (the scene's curve is
    /// that of the scene's parameters).
    fn overlay(&self, probes: &mut [ProbeSeries]) {
        let Some((i, solution)) = &self.analytic else {
            return;
        };
        if let Some(p) = probes.get_mut(*i) {
            p.analytic = p.times.iter().map(|&t| Some(solution.tau_xz(t))).collect();
        }
    }
}

/// The Deborah experiment of a Maxwell-shear scene (`[analytic] kind =
/// "maxwell_shear"`; None for any other): De = α/T with α = η/μ and T the
/// loading time (the top's `until`), set through μ = η/(De T) with η as the
/// scene has it. Each run's `dt_e` keeps the scene's ratio `dt_e/α` where α
/// is shorter than the scene's (De below the scene's), and the scene's
/// `dt_e` otherwise, so every run resolves its relaxation as the scene does.
pub fn deborah_runs(scene: &Scene) -> Option<Vec<ExperimentRun>> {
    let (probe, shear) = scene
        .spec
        .probes
        .iter()
        .enumerate()
        .find_map(|(i, p)| match &p.analytic {
            Some(Analytic::MaxwellShear(m)) => Some((i, m.clone())),
            _ => None,
        })?;
    let material = scene
        .spec
        .materials
        .iter()
        .position(|m| m.viscosity == shear.viscosity && m.shear_modulus == Some(shear.shear_modulus))?;
    let alpha0 = shear.viscosity / shear.shear_modulus;
    let dt_e0 = scene.spec.elastic.map(|e| e.dt_e);
    Some(
        DEBORAH_NUMBERS
            .iter()
            .map(|&de| {
                let mu = shear.viscosity / (de * shear.until);
                let alpha = shear.viscosity / mu;
                ExperimentRun {
                    label: format!("De = {}", crate::gui::number(de, 1).trim_end_matches(".0")),
                    material,
                    change: MaterialChange {
                        shear_modulus: Some(mu),
                        ..MaterialChange::default()
                    },
                    dt_e: dt_e0.map(|d| d * (alpha / alpha0).min(1.0)),
                    analytic: Some((
                        probe,
                        MaxwellShear {
                            shear_modulus: mu,
                            ..shear.clone()
                        },
                    )),
                }
            })
            .collect(),
    )
}

/// The runs of an experiment still to come, and the one under way.
#[derive(Default)]
pub(super) struct Experiment {
    queue: VecDeque<ExperimentRun>,
    current: Option<ExperimentRun>,
}

impl Experiment {
    /// The label of the run under way.
    pub(super) fn running(&self) -> Option<String> {
        self.current.as_ref().map(|r| r.label.clone())
    }

    /// The run under way's analytic values on the running probes.
    pub(super) fn overlay(&self, probes: &mut [ProbeSeries]) {
        if let Some(r) = &self.current {
            r.overlay(probes);
        }
    }
}

impl State {
    /// Starts an experiment's runs (module docs); refused, with a message,
    /// where the timeline has no snapshot of step 0 to start them from.
    pub(super) fn start_experiment(&mut self, runs: Vec<ExperimentRun>) {
        if self.timeline.get(0).is_none() {
            self.message = Some("the experiment starts from step 0, whose snapshot the timeline no longer has: reset the scene (R) first".into());
            return;
        }
        self.experiment = Experiment {
            queue: runs.into(),
            current: None,
        };
        self.next_experiment_run();
    }

    /// After a batch of steps: the run under way, finished, becomes an
    /// earlier run and the next starts.
    pub(super) fn advance_experiment(&mut self) {
        if self.experiment.current.is_some() && self.model.finished() {
            self.next_experiment_run();
        }
    }

    /// Keeps the run under way (if any) as an earlier run under its label,
    /// then goes back to step 0 and starts the next, or stays there, paused,
    /// after the last.
    fn next_experiment_run(&mut self) {
        if let Some(done) = self.experiment.current.take() {
            done.overlay(&mut self.probes);
            self.runs_begun += 1;
            self.earlier.push(EarlierRun {
                number: self.runs_begun,
                probes: Arc::new(self.probes.clone()),
                parameters: Parameters::of(&self.model),
                label: Some(done.label),
            });
            if self.earlier.len() > MAX_EARLIER_RUNS {
                self.earlier.remove(0);
            }
            // Kept: the rewind has nothing more to archive.
            for p in &mut self.probes {
                p.times.clear();
                p.values.clear();
                p.analytic.clear();
            }
        }
        self.rewind(0);
        let Some(run) = self.experiment.queue.pop_front() else {
            return;
        };
        let changed = self
            .model
            .change_material(run.material, run.change)
            .and_then(|()| run.dt_e.map_or(Ok(()), |d| self.model.set_dt_e(d)));
        if let Err(e) = changed {
            self.message = Some(format!("the experiment's run {} could not start: {e}", run.label));
            self.experiment = Experiment::default();
            return;
        }
        self.experiment.current = Some(run);
        self.playing = true;
    }
}
