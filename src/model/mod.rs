//! The running model and one time step (docs/design.md §2).
//!
//! [`Model::step`] is the paper's algorithm (§3, with the 2003 smoothing of
//! the stress history), one method a phase:
//!
//! ```text
//!   1. plan_step               the constitutive interval: dt_e with smoothing; where the
//!                              solve needs the step first (no smoothing, free surface,
//!                              stabilisation), the step from the last solve's speed
//!   2. set_step_terms          the material table for that interval (η_eff, eqs. 13–16)
//!   3. solve_nonlinear         velocity and pressure at the configuration at t, inside the
//!                              nonlinear loop where a material can yield (nonlinear.rs);
//!                              2–3 are redone with a shorter step while the solve's own
//!                              speed gives a shorter Courant limit (time_step.rs)
//!   4. step_length             dt = min(Courant, dt_max, dt_e, next wall event, time left)
//!   5. update_stress_history   τ and p of every particle at t + dt; yield of the stored
//!                              stress by return mapping; plastic strain (history.rs)
//!   6. probes                  read at the output time (below)
//!   6b. advance_temperature    the energy equation (eq. 30) to t + dt (scenes with temperature)
//!   7. advect                  RK2: particles, tracers, walls and free surface to t + dt
//!   8. control_population      relocation, population control, integration weights
//!   9. set_particle_viscosity  η(T, d) of each particle, where a viscosity law needs it
//! ```
//!
//! With temperature ([`crate::thermal`], `energy.rs`) the solve's force has
//! the thermal buoyancy (eq. 28), and between the probes and the advection
//! the energy equation (eq. 30) takes the temperature to `t + dt` (6b).
//!
//! Output time. The solution, the probes and [`StepReport::time`] hold at
//! `t` in a viscous scene (the solve is the instantaneous flow) and at
//! `t + dt` in a visco-elastic one (its solve gives the stress at the end of
//! the step, eq. 13); the probes read the free surface at that time. After
//! the step the particles, stresses, mesh, free surface and [`Model::time`]
//! hold at `t + dt`.
//!
//! Each phase adds its wall time to its [`Stage`] ([`crate::timing`]); the
//! report carries them.
//!
//! Here: [`Model`], the step and the read accessors. `spec.rs` what a model
//! is built from, `construction.rs` [`Model::new`], `report.rs` what a step
//! did, `live.rs` the parameter changes between steps (`paint.rs`,
//! `push.rs` the window's edits), `checkpoint.rs` the stored state,
//! `drive.rs` the stepping loop its drivers share ([`Stepper`]).

mod advect;
mod boundary_terms;
mod checkpoint;
mod construction;
mod drive;
mod energy;
mod live;
mod paint;
mod push;
mod report;
mod solve;
mod spec;
mod time_step;

use std::time::Instant;

use rayon::prelude::*;

pub use advect::{MAX_ASPECT_RATIO, MIDPOINT_DECAY_LIMIT};
pub use boundary_terms::LithostaticColumn;
pub use drive::{Advance, StepWarning, Stepper, Stop};
pub use paint::{PaintReport, Stroke};
pub use report::StepReport;
pub use spec::{
    IntegrationPoints, MaterialChange, ModelSpec, NusseltBalance, ParticleSettings, SteadyStop, TimeControl,
};
pub use time_step::{COURANT_TOLERANCE, MAX_REDOS};

use crate::boundary::{Boundary, Side};
use crate::error::{Error, Phase, Result};
use crate::history::update_history;
use crate::material::Material;
use crate::mesh::Mesh;
pub use crate::nonlinear::{NonlinearSettings, NonlinearStats};
use crate::plasticity::Plasticity;
use crate::probe::{Probe, Profile, ProfileValues, Tracer};
use crate::rheology::{ElasticSettings, MaterialTable, Terms};
use crate::stokes::{
    ElementCoefficients, PressureHistory, StokesSolution, StokesSolver, StokesStats, VelocityConstraints,
};
use crate::swarm::Swarm;
use crate::thermal::Thermal;
use crate::timing::{Stage, StageTimes};

/// The running model.
pub struct Model {
    mesh: Mesh,
    swarm: Swarm,
    materials: Vec<Material>,
    boundary: Boundary,
    gravity: [f64; 2],
    particles: ParticleSettings,
    time_control: TimeControl,
    terms: Terms,
    elastic: Option<ElasticSettings>,
    nonlinear: NonlinearSettings,
    probes: Vec<Probe>,
    profiles: Vec<Profile>,
    tracers: Vec<Tracer>,
    /// Model time.
    time: f64,
    /// Steps taken.
    step_count: u64,
    /// The last solution (velocity at nodes, pressure per element).
    solution: StokesSolution,
    solver: StokesSolver,
    constraints: VelocityConstraints,
    coefficients: ElementCoefficients,
    table: MaterialTable,
    /// Largest nodal speed of the last solve (the next step's Courant
    /// estimate when the solve needs the step length first).
    last_max_speed: f64,
    /// Yield laws and the viscosity floor.
    plasticity: Plasticity,
    /// Each particle's yield scale `λ` in the nonlinear loop (empty without yield).
    yield_scale: Vec<f64>,
    /// Lithostatic reference pressure of the open-hydrostatic sides.
    hydrostatic: Vec<(Side, LithostaticColumn)>,
    /// The step length the free-surface stabilisation anticipates (0: none).
    stabilization_dt: f64,
    /// The previous step's solution (with yield: the extrapolation's second point).
    previous_solution: StokesSolution,
    /// The last solves' pressures and times (without yield: the points the
    /// next pressure iteration's start is extrapolated from).
    pressure_history: PressureHistory,
    /// Whether the boundary leaves the pressure's constant free
    /// ([`StokesSolver::constant_pressure_is_free`]; fixed for the run).
    pressure_level_free: bool,
    /// Displacement `h` of the free surface above the top line at each top
    /// node (empty without a free-surface top).
    topography: Vec<f64>,
    /// The last step's length and the topography at its start, `(Δt_{n−1},
    /// h_{n−1})`: the second point of the surface's BDF2 step
    /// ([`Model::surface_step`]; None: the next step is backward Euler).
    topography_previous: Option<(f64, Vec<f64>)>,
    /// The last step's solve time and nodal velocity, from which the
    /// advection's mid-step velocity is extrapolated (None: none to use).
    velocity_history: Option<(f64, Vec<f64>)>,
    /// Wall time of each stage of the step under way (rapier's pipeline
    /// counters: each phase adds to its own stage).
    stage_times: StageTimes,
    /// Particles or fixed Gauss points.
    integration: IntegrationPoints,
    /// The temperature field (None: the scene has no temperature).
    thermal: Option<Thermal>,
    /// Each particle's viscous `η(T, d)` where some material has a viscosity
    /// law (empty otherwise), set at the start of each step.
    particle_viscosity: Vec<f64>,
    /// Steps in a row over which the steady-state probes stayed under the
    /// rate, their last values and the output time they hold at.
    steady_steps: usize,
    steady_last: Vec<f64>,
    steady_last_time: Option<f64>,
}

impl Model {
    /// Particle `p`'s viscous `η` (its material's, times its viscosity law
    /// at its temperature and depth where it has one).
    pub fn particle_viscosity(&self, p: usize) -> f64 {
        match self.particle_viscosity.get(p) {
            Some(&eta) => eta,
            None => self.materials[self.swarm.material[p] as usize].viscosity,
        }
    }

    /// One full step (module docs: the phases in order).
    pub fn step(&mut self) -> Result<StepReport> {
        let start = Instant::now();
        let work = self.solver.work();
        self.stage_times = StageTimes::default();
        let (plan, stokes, nonlinear, max_speed) = self.planned_solve()?; // 1.–3.
        let dt = self.step_length(&plan, max_speed)?; // 4. dt
        let over_courant = self.over_courant(dt, max_speed);
        self.update_stress_history(dt)?; // 5. stress history at t + dt
        let (time, surface_dt) = self.output_time(dt);
        let (probes, analytic) = crate::probe::evaluate_all(self, time, surface_dt); // 6. probes
        let profiles = self.evaluate_profiles(time, surface_dt);
        self.watch_steady_state(time, &probes);
        self.advance_temperature(dt)?; // 6b. energy equation to t + dt (eq. 30)
        self.advect(dt)?; // 7. advection to t + dt
        let population = self.control_population()?; // 8. population
        let over_jaumann_bound = self.over_jaumann_bound();
        self.set_particle_viscosity(); // 9. η(T, depth) of each particle at t + dt
        self.end_step(dt);
        let mut times = self.stage_times;
        times.total = start.elapsed().as_secs_f64();
        Ok(StepReport {
            step: self.step_count,
            time,
            dt,
            stokes,
            linear: self.solver.work().since(work),
            population,
            times,
            probes,
            analytic,
            profiles,
            max_speed,
            nonlinear,
            over_jaumann_bound,
            redone: plan.redone,
            over_courant,
        })
    }

    /// Phases 1–3 of a step: the constitutive interval, the material table
    /// and the solve, redone while the Courant limit of the solve's speed
    /// is shorter than the planned step. Returns the plan, the solver and
    /// nonlinear statistics and the solve's largest speed.
    fn planned_solve(&mut self) -> Result<(time_step::StepPlan, StokesStats, NonlinearStats, f64)> {
        let mut plan = self.plan_step()?; // 1. constitutive interval
        self.initial_guess(&plan);
        loop {
            self.set_step_terms(&plan); // 2. material table
            let (stokes, nonlinear) = self.solve_nonlinear()?; // 3. solve
            let max_speed = self.max_speed();
            if !self.redo_for_courant(&mut plan, max_speed)? {
                return Ok((plan, stokes, nonlinear, max_speed));
            }
        }
    }

    /// The outputs after the last step, where a step's own hold at its
    /// start (a viscous scene, module docs "Output time"): the flow is
    /// solved in the configuration at [`Model::time`] as the next step
    /// would solve it (phases 1–3, with its planned step where the solve
    /// needs one first), the probes and profiles are read at that time, and
    /// the model is put back as it was ([`Model::checkpoint_state`]), so a
    /// run continued or resumed after it takes the same steps. The report's
    /// `step` is the last step's number and its `dt` is 0 (no step starts
    /// from it). None before the first step and where the outputs already
    /// hold at each step's end (a visco-elastic scene).
    pub fn end_state(&mut self) -> Result<Option<StepReport>> {
        if self.elastic.is_some() || self.step_count == 0 {
            return Ok(None);
        }
        let start = Instant::now();
        let work = self.solver.work();
        let saved = self.checkpoint_state();
        self.stage_times = StageTimes::default();
        let solved = self.planned_solve();
        let report = solved.map(|(plan, stokes, nonlinear, max_speed)| {
            let (probes, analytic) = crate::probe::evaluate_all(self, self.time, 0.0);
            let profiles = self.evaluate_profiles(self.time, 0.0);
            let mut times = self.stage_times;
            times.total = start.elapsed().as_secs_f64();
            StepReport {
                step: self.step_count,
                time: self.time,
                dt: 0.0,
                stokes,
                linear: self.solver.work().since(work),
                times,
                probes,
                analytic,
                profiles,
                max_speed,
                nonlinear,
                redone: plan.redone,
                ..StepReport::default()
            }
        });
        self.restore_state(saved)?;
        report.map(Some)
    }

    /// Phase 5: each particle's stress and pressure at `t + dt` from the
    /// solve ([`update_history`]: eqs. 13–16 with the 2003 smoothing, yield
    /// of the stored stress, plastic strain); nothing in a scene without a
    /// history. Fails where a particle's stress is not finite.
    fn update_stress_history(&mut self, dt: f64) -> Result<()> {
        let history = &self.swarm.history;
        if !(history.has_stress() || history.has_pressure() || history.has_plastic()) {
            return Ok(());
        }
        let start = Instant::now();
        let weights = self.smoothing_weights(dt);
        update_history(
            &self.mesh,
            &mut self.swarm,
            &self.table,
            &weights,
            &self.plasticity,
            &self.solution,
            &self.coefficients.uniform_stress,
        );
        let history = &self.swarm.history;
        // Without a stress history the columns are empty.
        let not_finite = history
            .tau_xx
            .par_iter()
            .zip(&history.tau_xz)
            .position_any(|(txx, txz)| !(txx.is_finite() && txz.is_finite()));
        self.stage_times.add_since(Stage::History, start);
        if let Some(p) = not_finite {
            return Err(self.run_error(Phase::Solve, format!("the stress of particle {p} is not finite")));
        }
        Ok(())
    }

    /// How many particles' stored stress lies beyond the Jaumann bound
    /// ([`StepReport::over_jaumann_bound`]; ∞ for materials without a shear
    /// modulus). Counted on the swarm at the end of the step, after
    /// population control, so the count is out of the particles the step
    /// reports (each particle once).
    fn over_jaumann_bound(&self) -> usize {
        let history = &self.swarm.history;
        let modulus: Vec<f64> = self
            .materials
            .iter()
            .map(|m| m.shear_modulus.unwrap_or(f64::INFINITY))
            .collect();
        let material = &self.swarm.material;
        history
            .tau_xx
            .par_iter()
            .zip(&history.tau_xz)
            .zip(material)
            .filter(|((txx, txz), m)| crate::rheology::beyond_jaumann_bound(**txx, **txz, modulus[**m as usize]))
            .count()
    }

    /// The time at which this step's outputs hold (module docs), and how far
    /// after the model's time the free surface is read for them.
    fn output_time(&self, dt: f64) -> (f64, f64) {
        if self.elastic.is_some() {
            (self.time + dt, dt)
        } else {
            (self.time, 0.0)
        }
    }

    /// The model time after the step (exactly on a wall's `until` event
    /// when the step ends there, so the switch takes effect at the next one).
    fn end_step(&mut self, dt: f64) {
        let start = self.time;
        self.record_pressure(start);
        self.time += dt;
        if let Some(ev) = self.boundary.next_event(start)
            && (self.time - ev).abs() <= 1e-9 * ev.abs()
        {
            self.time = ev;
        }
        self.step_count += 1;
    }

    /// The profiles at the output time (phase 6, with the probes).
    fn evaluate_profiles(&self, time: f64, surface_dt: f64) -> Vec<ProfileValues> {
        if self.profiles.is_empty() {
            return Vec::new();
        }
        let surface = self.topography_after(surface_dt);
        self.profiles.iter().map(|p| p.evaluate(self, &surface, time)).collect()
    }

    /// Whether the run has reached its end time, or its steady state.
    pub fn finished(&self) -> bool {
        self.time_control
            .end
            .is_some_and(|end| self.time >= end * (1.0 - 1e-12))
            || self.steady()
    }

    /// Whether the scene's steady-state probes have stayed under their
    /// rate over the whole window ([`SteadyStop`]).
    pub fn steady(&self) -> bool {
        self.time_control
            .steady
            .as_ref()
            .is_some_and(|s| self.steady_steps >= s.window)
    }

    /// Counts the steps in a row over which each watched probe changed by
    /// less than the rate per unit time (relative) and the top and bottom
    /// Nusselt numbers agreed ([`SteadyStop`]); `time` is the output time
    /// the probes hold at.
    fn watch_steady_state(&mut self, time: f64, probes: &[f64]) {
        let Some(stop) = &self.time_control.steady else {
            return;
        };
        let now: Vec<f64> = stop.probes.iter().map(|&k| probes[k]).collect();
        let calm = match self.steady_last_time {
            Some(last_time) if time > last_time && self.steady_last.len() == now.len() => {
                let elapsed = time - last_time;
                now.iter()
                    .zip(&self.steady_last)
                    .all(|(v, last)| v.is_finite() && (v - last).abs() <= stop.rate * elapsed * v.abs())
            }
            _ => false,
        };
        let balanced = stop.nusselt.is_none_or(|n| {
            let (top, bottom) = (probes[n.top], probes[n.bottom]);
            (top - bottom).abs() <= n.tolerance * top.abs()
        });
        self.steady_steps = if calm && balanced { self.steady_steps + 1 } else { 0 };
        self.steady_last = now;
        self.steady_last_time = Some(time);
    }

    /// Equations in the velocity system and non-zeros of its Cholesky factor.
    pub fn system_size(&self) -> (usize, usize, usize) {
        (
            self.solver.n_equations(),
            self.solver.matrix_nnz(),
            self.solver.factor_nnz(),
        )
    }

    /// Flops of one numeric factorisation of the velocity system.
    pub fn factor_flops(&self) -> f64 {
        self.solver.factor_flops()
    }

    /// Changes one material's parameters between steps (the window's
    fn run_error(&self, phase: Phase, message: String) -> Error {
        Error::Run {
            step: self.step_count + 1,
            time: self.time,
            phase,
            message,
        }
    }
}

/// Read access to the model's state; it changes only through [`Model::step`]
/// and the parameter setters ([`Model::change_material`], [`Model::set_dt_e`],
/// [`Model::set_dt_max`]), which keep the derived tables consistent.
impl Model {
    /// The mesh at the current time (it moves with its walls).
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    /// The particles with their history columns.
    pub fn swarm(&self) -> &Swarm {
        &self.swarm
    }
    /// Starts the particles' reference heights (`History::reference_z`:
    /// the window's vertical exaggeration draws the displacement from
    /// them) at their present heights, where they are not kept already.
    pub fn track_reference_height(&mut self) {
        self.swarm.enable_reference_height();
    }
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }
    pub fn boundary(&self) -> &Boundary {
        &self.boundary
    }
    pub fn gravity(&self) -> [f64; 2] {
        self.gravity
    }
    pub fn particles(&self) -> &ParticleSettings {
        &self.particles
    }
    pub fn time_control(&self) -> &TimeControl {
        &self.time_control
    }
    /// Which terms the scene models (elasticity, bulk elasticity, yield).
    pub fn terms(&self) -> &Terms {
        &self.terms
    }
    pub fn elastic(&self) -> Option<ElasticSettings> {
        self.elastic
    }
    pub fn nonlinear(&self) -> &NonlinearSettings {
        &self.nonlinear
    }
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }
    /// The scene's profiles (quantities along lines or the surface).
    pub fn profiles(&self) -> &[Profile] {
        &self.profiles
    }
    pub fn tracers(&self) -> &[Tracer] {
        &self.tracers
    }
    /// Model time.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step_count
    }
    /// The last solution (velocity at nodes, pressure per element).
    pub fn solution(&self) -> &StokesSolution {
        &self.solution
    }
    /// The last solves' pressures and times, from which the next step's
    /// pressure iteration starts ([`PressureHistory`]; empty with yield).
    pub fn pressure_history(&self) -> &PressureHistory {
        &self.pressure_history
    }
    /// Displacement `h` of the free surface above the top line at each top
    /// node (empty without a free-surface top).
    pub fn topography(&self) -> &[f64] {
        &self.topography
    }
    /// The temperature field, where the scene has one.
    pub fn thermal(&self) -> Option<&Thermal> {
        self.thermal.as_ref()
    }
    /// Particles or fixed Gauss points.
    pub fn integration(&self) -> IntegrationPoints {
        self.integration
    }
    /// Mean effective viscosity of element `e` as the last solve assembled
    /// it: the particles' weighted `λ η_eff` (yield scale times the
    /// visco-elastic viscosity) over the element's area (the weights
    /// integrate constants exactly, so they sum to the area; the area is
    /// the current one, which the step's advection may have changed by a
    /// strain of order `Δt ε̇`). 0 before the first solve.
    pub fn element_viscosity(&self, e: usize) -> f64 {
        let Some(m) = self.coefficients.viscosity_moments.get(e) else {
            return 0.0;
        };
        let (hx, hz) = self.mesh.element_size(e);
        m[0] / (hx * hz)
    }
}
