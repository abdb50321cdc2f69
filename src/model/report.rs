//! What one [`Model::step`](super::Model::step) did, and the warnings drawn
//! from it.

use super::StepWarning;
use crate::nonlinear::NonlinearStats;
use crate::probe::ProfileValues;
use crate::stokes::{SolverWork, StokesStats};
use crate::swarm::PopulationReport;
use crate::timing::StageTimes;

/// What one step did.
#[derive(Clone, Debug, Default)]
pub struct StepReport {
    /// Number of this step (1 for the first).
    pub step: u64,
    /// Model time at which the solution (and the probes) hold.
    pub time: f64,
    /// Step taken after the solve.
    pub dt: f64,
    pub stokes: StokesStats,
    /// The step's factorisations and conjugate-gradient iterations, over
    /// all its solves (speed estimate, nonlinear iterations, redos).
    pub linear: SolverWork,
    pub population: PopulationReport,
    pub times: StageTimes,
    /// Probe values at `time`, in the order of [`Model::probes`](super::Model::probes).
    pub probes: Vec<f64>,
    /// Analytic values, where the probe has one.
    pub analytic: Vec<Option<f64>>,
    /// The profiles at `time`, in the order of [`Model::profiles`](super::Model::profiles).
    pub profiles: Vec<ProfileValues>,
    pub max_speed: f64,
    pub nonlinear: NonlinearStats,
    /// Particles whose stored deviatoric stress at the step's end exceeds
    /// their material's shear modulus, `√J₂ > μ`, counted after population
    /// control (out of the step's particles): beyond that bound the
    /// Jaumann-rate model is unstable (a shear along a principal axis
    /// unloads it, [`crate::rheology::beyond_jaumann_bound`]; a perturbation
    /// of that shape grows at up to `(√J₂/μ − 1)/dt_e`), so results there
    /// are outside the model's validity. 0 without elasticity.
    pub over_jaumann_bound: usize,
    /// Solves discarded because of the step length (0 when the step is
    /// chosen after the solve): where the solve needs the step first (free
    /// surface, stabilisation, elasticity without smoothing), the first step's
    /// speed-estimating solve, and each solve whose speed gave a Courant
    /// limit more than [`COURANT_TOLERANCE`](super::COURANT_TOLERANCE) below the step it was made for.
    pub redone: usize,
    /// The step over the Courant limit of its solve, `dt / (courant · h_min
    /// / |v|_max)`, where it exceeds it by more than [`COURANT_TOLERANCE`](super::COURANT_TOLERANCE)
    /// (None within it): a step the solve needed first whose
    /// [`MAX_REDOS`](super::MAX_REDOS) redos did not bring it within the limit, and that could
    /// not be shortened after its solve (an elastic interval `dt_e = dt`:
    /// the stress is the stress after it).
    pub over_courant: Option<f64>,
}

impl StepReport {
    /// The step's warnings, as `vepic run` prints them and the window shows
    /// them: an accepted step whose iteration did not converge
    /// ([`NonlinearStats::warning`]), a step beyond the Courant limit
    /// ([`StepReport::over_courant`]), and the Jaumann bound once each time
    /// the stress crosses it ([`StepReport::jaumann_warning`];
    /// `previous_over_jaumann_bound` is the last step's count).
    pub fn warnings(&self, particles: usize, previous_over_jaumann_bound: usize) -> Vec<StepWarning> {
        let mut warnings: Vec<StepWarning> = self
            .nonlinear
            .warning
            .iter()
            .cloned()
            .map(StepWarning::Unconverged)
            .collect();
        warnings.extend(self.courant_warning());
        if previous_over_jaumann_bound == 0 {
            warnings.extend(self.jaumann_warning(particles));
        }
        warnings
    }

    /// The warning for a step taken beyond the Courant limit of its solve
    /// ([`StepReport::over_courant`]); `None` within it.
    pub fn courant_warning(&self) -> Option<StepWarning> {
        self.over_courant
            .map(|ratio| StepWarning::OverCourant { dt: self.dt, ratio })
    }

    /// The warning for a step whose stored stress lies beyond the Jaumann
    /// bound in some particles ([`StepReport::over_jaumann_bound`]) out of
    /// `particles`; `None` where none does.
    pub fn jaumann_warning(&self, particles: usize) -> Option<StepWarning> {
        (self.over_jaumann_bound > 0).then_some(StepWarning::OverJaumann {
            over: self.over_jaumann_bound,
            particles,
        })
    }
}
