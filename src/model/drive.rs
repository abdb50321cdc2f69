//! The stepping loop every driver of a model shares (`vepic run`, the
//! bench, the stability maps, the window): step, draw the step's warnings,
//! stop at the end time, the steady state or a step cap.
//!
//! [`Stepper::stop`] and [`Stepper::step`] are the loop's two halves, for a
//! caller that does more between steps (the command line checks for an
//! interrupt); [`Stepper::run`] is the whole loop.

use std::fmt;
use std::ops::ControlFlow;

use super::{MAX_REDOS, Model, StepReport};
use crate::error::Result;

/// One warning of a step, as `vepic run` prints it and the window shows it.
#[derive(Clone, Debug, PartialEq)]
pub enum StepWarning {
    /// A step accepted without its nonlinear iteration converging, or with
    /// a stalled pressure iteration ([`crate::nonlinear::NonlinearStats::warning`]).
    Unconverged(String),
    /// A step `dt` that is `ratio` times the Courant limit of its own
    /// solve ([`StepReport::over_courant`]).
    OverCourant { dt: f64, ratio: f64 },
    /// `over` of `particles` particles carry a stress beyond the Jaumann
    /// bound ([`StepReport::over_jaumann_bound`]).
    OverJaumann { over: usize, particles: usize },
}

impl fmt::Display for StepWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepWarning::Unconverged(why) => f.write_str(why),
            StepWarning::OverCourant { dt, ratio } => write!(
                f,
                "the step dt = {dt:.3e} is {ratio:.2} times the Courant limit of its own solve's speed: after \
                 {MAX_REDOS} shorter solves the limit still moved, and a step its solve was made for (an \
                 elastic interval without smoothing, yield with smoothing) cannot be shortened after it, so \
                 particles may move more than the Courant number of an element in this step (lower \
                 time.dt_max)"
            ),
            StepWarning::OverJaumann { over, particles } => write!(
                f,
                "{over} of {particles} particles carry a deviatoric stress above their shear modulus (√J₂ > μ, \
                 an elastic shear strain above 1/2): beyond it the Jaumann-rate model is unstable (a shear \
                 along a principal axis unloads it) and a perturbation of that shape can grow, at up to \
                 (√J₂/μ − 1)/dt_e, so results from here on are outside the model's validity"
            ),
        }
    }
}

/// Why a loop took no further step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The model reached its end time ([`Model::finished`]).
    EndTime,
    /// The steady-state probes stayed under their rate ([`Model::steady`]).
    Steady,
    /// The model took the stepper's most steps (counted over the whole
    /// run, a resumed one's earlier steps included).
    StepCap,
}

/// How a [`Stepper::run`] ended: at a [`Stop`], or where the caller broke
/// off with `B`.
#[derive(Clone, Debug, PartialEq)]
pub enum Advance<B> {
    Stopped(Stop),
    Broke(B),
}

/// The loop's state: its step cap, and the last step's count of particles
/// beyond the Jaumann bound (that warning is drawn once each time the
/// stress crosses the bound).
#[derive(Clone, Debug, Default)]
pub struct Stepper {
    max_steps: Option<u64>,
    over_jaumann_last: usize,
}

impl Stepper {
    /// A loop that stops at the model's end time or steady state, and after
    /// `max_steps` steps of the model where given.
    pub fn new(max_steps: Option<u64>) -> Self {
        Stepper {
            max_steps,
            over_jaumann_last: 0,
        }
    }

    /// Why `model` should take no further step; None where it should.
    pub fn stop(&self, model: &Model) -> Option<Stop> {
        if model.steady() {
            Some(Stop::Steady)
        } else if model.finished() {
            Some(Stop::EndTime)
        } else if self.max_steps.is_some_and(|n| model.step_count() >= n) {
            Some(Stop::StepCap)
        } else {
            None
        }
    }

    /// One step of `model` ([`Model::step`]) and its warnings
    /// ([`StepReport::warnings`], the Jaumann bound against this loop's
    /// last step).
    pub fn step(&mut self, model: &mut Model) -> Result<(StepReport, Vec<StepWarning>)> {
        let report = model.step()?;
        let warnings = report.warnings(model.swarm().len(), self.over_jaumann_last);
        self.over_jaumann_last = report.over_jaumann_bound;
        Ok((report, warnings))
    }

    /// Steps `model` until [`Stepper::stop`] says so or `each` (given the
    /// model after each step, its report and warnings) breaks off. Fails
    /// with the first failed step.
    pub fn run<B>(
        &mut self,
        model: &mut Model,
        mut each: impl FnMut(&Model, StepReport, Vec<StepWarning>) -> ControlFlow<B>,
    ) -> Result<Advance<B>> {
        loop {
            if let Some(stop) = self.stop(model) {
                return Ok(Advance::Stopped(stop));
            }
            let (report, warnings) = self.step(model)?;
            if let ControlFlow::Break(b) = each(model, report, warnings) {
                return Ok(Advance::Broke(b));
            }
        }
    }
}
