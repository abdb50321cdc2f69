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

mod advect;
mod boundary_terms;
mod checkpoint;
mod energy;
mod paint;
mod push;
mod solve;
mod time_step;

use std::time::Instant;

use rayon::prelude::*;

pub use advect::{MAX_ASPECT_RATIO, MIDPOINT_DECAY_LIMIT};
pub use boundary_terms::LithostaticColumn;
pub use paint::{PaintReport, Stroke};
pub use time_step::{COURANT_TOLERANCE, MAX_REDOS};

use crate::boundary::{Boundary, Side, SideCondition};
use crate::error::{Error, Phase, Result};
use crate::geometry::{Region, material_at};
use crate::history::update_history;
use crate::material::Material;
use crate::mesh::Mesh;
pub use crate::nonlinear::{NonlinearSettings, NonlinearStats};
use crate::plasticity::Plasticity;
use crate::probe::{Probe, Profile, ProfileValues, Tracer};
use crate::rheology::{ElasticSettings, MaterialTable, Terms};
use crate::stokes::{
    ElementCoefficients, PressureHistory, SolverWork, StokesSettings, StokesSolution, StokesSolver, StokesStats,
    VelocityConstraints,
};
use crate::swarm::{Population, PopulationReport, Swarm};
use crate::thermal::{Thermal, ThermalSpec};
use crate::timing::{Stage, StageTimes};

/// Time control.
#[derive(Clone, Debug)]
pub struct TimeControl {
    /// Courant number: `dt ≤ courant · h_min / |v|_max`.
    pub courant: f64,
    /// Upper bound on the step (the user's cap).
    pub dt_max: Option<f64>,
    /// End of the run in model time.
    pub end: Option<f64>,
    /// Free-surface stabilisation θ ∈ [0, 1] (0: off); see
    /// [`crate::stokes::ElementCoefficients::surface_stiffness`].
    pub stabilization: f64,
    /// Stop at steady state ([`SteadyStop`]): when the chosen probes have
    /// all changed by less than a rate per unit time over a window of
    /// steps, and the top and bottom Nusselt numbers agree where the scene
    /// asks for it.
    pub steady: Option<SteadyStop>,
}

/// The steady-state stop ([`TimeControl::steady`]).
///
/// A probe `v` is calm over the step from its last reading when its change
/// per unit of model time is under the rate,
///
/// ```text
///   |v_n − v_{n−1}| ≤ rate · |v_n| · (t_n − t_{n−1})
/// ```
///
/// (`t` the probes' output times, module docs): the change per step alone
/// shrinks with the step, so a run of short steps would pass it while the
/// state still drifts at a finite rate.
///
/// Where the scene asks for it, the top and bottom Nusselt numbers must
/// also agree. The energy equation (eq. 30) integrated over a box with
/// insulating, impermeable sides gives
///
/// ```text
///   d/dt ∫T dV = q_bottom − q_top + ∫ T ∇·u dV,
/// ```
///
/// (`∫ u·∇T = ∮ T u·n − ∫ T ∇·u`, and `u·n = 0` on the walls), so at a
/// steady state the fluxes agree only as far as the last term vanishes. The
/// Q1–P0 flow is divergence-free only on average over each element, so that
/// term is a discretisation error: measured, the fluxes agree to 1e-9 in
/// the isoviscous Blankenbach 1a at 64², but differ by 25 % in case 2a (a
/// viscosity contrast of 1000) at 16², at a steady state where ⟨T⟩ is
/// constant to 1e-10. The agreement is therefore a check that the mesh
/// resolves the heat balance, asked for per scene
/// ([`SteadyStop::nusselt`]), not part of the test for steadiness.
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyStop {
    /// Indices into [`ModelSpec::probes`] of the probes watched.
    pub probes: Vec<usize>,
    /// Largest relative change per unit model time,
    /// `|v_n − v_{n−1}| / (|v_n| (t_n − t_{n−1}))`.
    pub rate: f64,
    /// Consecutive steps every watched probe must stay under it.
    pub window: usize,
    /// The top–bottom Nusselt agreement, where the scene asks for it.
    pub nusselt: Option<NusseltBalance>,
}

/// The top and bottom Nusselt probes of a steady-state stop ([`SteadyStop`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NusseltBalance {
    /// Index into [`ModelSpec::probes`] of the top's Nusselt number.
    pub top: usize,
    /// Index of the bottom's.
    pub bottom: usize,
    /// Largest relative difference `|Nu_top − Nu_bottom| / |Nu_top|`.
    pub tolerance: f64,
}

/// Particle layout and population limits.
#[derive(Clone, Copy, Debug)]
pub struct ParticleSettings {
    pub population: Population,
    /// Random displacement of the initial regular layout, in sub-cells (0 = regular).
    pub jitter: f64,
    pub seed: u64,
}

/// Everything needed to build a [`Model`].
#[derive(Clone, Debug)]
pub struct ModelSpec {
    pub mesh: Mesh,
    pub materials: Vec<Material>,
    pub regions: Vec<Region>,
    pub boundary: Boundary,
    pub gravity: [f64; 2],
    pub particles: ParticleSettings,
    pub time: TimeControl,
    pub stokes: StokesSettings,
    pub probes: Vec<Probe>,
    /// Quantities sampled along lines or the surface each step.
    pub profiles: Vec<Profile>,
    /// Elastic time control, when some material has a shear or bulk modulus.
    pub elastic: Option<ElasticSettings>,
    /// The Picard loop, used only when some material can yield.
    pub nonlinear: NonlinearSettings,
    /// Temperature and its equation (None: no temperature is modelled).
    pub thermal: Option<ThermalSpec>,
    /// A free-surface top's initial displacement at each top node (None: flat).
    pub initial_topography: Option<Vec<f64>>,
}

/// Where the element integrals are taken (paper eq. 19).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegrationPoints {
    /// Lagrangian particles, advected with the flow, carrying material and history.
    Particles,
    /// Fixed 2 × 2 Gauss points in every element: where the particles would
    /// carry nothing (one material, no history, no yield, fixed walls: open
    /// or periodic sides and a free surface lose nothing either) they
    /// are not advected, and a constant viscosity gives a constant matrix.
    Gauss,
}

impl IntegrationPoints {
    /// Gauss points where nothing is carried ([`IntegrationPoints::Gauss`]).
    pub fn for_scene(materials: &[Material], boundary: &Boundary) -> Self {
        let terms = Terms::from_materials(materials);
        let carried = materials.len() > 1 || terms.elastic || terms.bulk_elastic || terms.plastic;
        if !carried && !boundary.moves() {
            IntegrationPoints::Gauss
        } else {
            IntegrationPoints::Particles
        }
    }

    /// One line for `vepic check` and the run log.
    pub fn describe(self) -> &'static str {
        match self {
            IntegrationPoints::Particles => "Lagrangian particles as integration points (eq. 19), advected by RK2",
            IntegrationPoints::Gauss => {
                "fixed 2 × 2 Gauss points (one material, no history, no yield: nothing for particles to carry)"
            }
        }
    }
}

/// A change to one material on the running model ([`Model::change_material`]);
/// `None` leaves a parameter as it is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaterialChange {
    pub viscosity: Option<f64>,
    pub shear_modulus: Option<f64>,
    pub cohesion: Option<f64>,
}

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
    /// Probe values at `time`, in the order of [`Model::probes`].
    pub probes: Vec<f64>,
    /// Analytic values, where the probe has one.
    pub analytic: Vec<Option<f64>>,
    /// The profiles at `time`, in the order of [`Model::profiles`].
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
    /// limit more than [`COURANT_TOLERANCE`] below the step it was made for.
    pub redone: usize,
    /// The step over the Courant limit of its solve, `dt / (courant · h_min
    /// / |v|_max)`, where it exceeds it by more than [`COURANT_TOLERANCE`]
    /// (None within it): a step the solve needed first whose
    /// [`MAX_REDOS`] redos did not bring it within the limit, and that could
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
    pub fn warnings(&self, particles: usize, previous_over_jaumann_bound: usize) -> Vec<String> {
        let mut warnings: Vec<String> = self.nonlinear.warning.iter().cloned().collect();
        warnings.extend(self.courant_warning());
        if previous_over_jaumann_bound == 0 {
            warnings.extend(self.jaumann_warning(particles));
        }
        warnings
    }

    /// The warning for a step taken beyond the Courant limit of its solve
    /// ([`StepReport::over_courant`]); `None` within it.
    pub fn courant_warning(&self) -> Option<String> {
        self.over_courant.map(|ratio| {
            format!(
                "the step dt = {:.3e} is {ratio:.2} times the Courant limit of its own solve's speed: after \
                 {MAX_REDOS} shorter solves the limit still moved, and a step its solve was made for (an \
                 elastic interval without smoothing, yield with smoothing) cannot be shortened after it, so \
                 particles may move more than the Courant number of an element in this step (lower \
                 time.dt_max)",
                self.dt
            )
        })
    }

    /// The warning for a step whose stored stress lies beyond the Jaumann
    /// bound in some particles ([`StepReport::over_jaumann_bound`]) out of
    /// `particles`; `None` where none does.
    pub fn jaumann_warning(&self, particles: usize) -> Option<String> {
        (self.over_jaumann_bound > 0).then(|| {
            format!(
                "{} of {particles} particles carry a deviatoric stress above their shear modulus (√J₂ > μ, \
                 an elastic shear strain above 1/2): beyond it the Jaumann-rate model is unstable (a shear \
                 along a principal axis unloads it) and a perturbation of that shape can grow, at up to \
                 (√J₂/μ − 1)/dt_e, so results from here on are outside the model's validity",
                self.over_jaumann_bound
            )
        })
    }
}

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
    /// Lays out the particles, assigns materials and prepares the solver
    /// (sparsity pattern and symbolic factorisation, once).
    pub fn new(spec: ModelSpec) -> Result<Model> {
        let ModelSpec {
            mesh,
            materials,
            regions,
            boundary,
            gravity,
            particles,
            time,
            stokes,
            probes,
            profiles,
            elastic,
            nonlinear,
            thermal,
            initial_topography,
        } = spec;
        let terms = Terms::from_materials(&materials);
        let integration = IntegrationPoints::for_scene(&materials, &boundary);
        let swarm = lay_out_particles(&mesh, &regions, &particles, &terms, integration)?;
        let thermal = thermal.map(|t| Thermal::new(&mesh, t));
        let constraints = boundary.constraints(&mesh, 0.0);
        let mut solver = StokesSolver::new(&mesh, &constraints).map_err(|e| Error::Run {
            step: 0,
            time: 0.0,
            phase: Phase::Assembly,
            message: e.to_string(),
        })?;
        solver.settings = stokes;
        let pressure_level_free = solver.constant_pressure_is_free(&mesh);
        let table = MaterialTable::viscous(&materials);
        let materials_laws = materials.iter().map(|m| m.yield_law.clone()).collect();
        let hydrostatic = lithostatic_columns(&mesh, &boundary, &regions, &materials, gravity);
        let tracers = probes
            .iter()
            .filter_map(|p| p.site.tracer_start())
            .map(Tracer::new)
            .collect();
        let solution = StokesSolution::zeros(mesh.n_nodes(), mesh.n_elements());
        let coefficients = ElementCoefficients::zeros(mesh.n_elements());
        let topography = if boundary.top == SideCondition::FreeSurface {
            initial_topography.unwrap_or_else(|| vec![0.0; mesh.nx + 1])
        } else {
            Vec::new()
        };
        Ok(Model {
            mesh,
            swarm,
            materials,
            boundary,
            gravity,
            particles,
            time_control: time,
            terms,
            elastic,
            nonlinear,
            probes,
            profiles,
            tracers,
            time: 0.0,
            step_count: 0,
            solution,
            solver,
            constraints,
            coefficients,
            table,
            last_max_speed: 0.0,
            plasticity: Plasticity {
                laws: materials_laws,
                viscosity_floor: nonlinear.viscosity_floor,
            },
            yield_scale: Vec::new(),
            hydrostatic,
            stabilization_dt: 0.0,
            previous_solution: StokesSolution::zeros(0, 0),
            pressure_history: PressureHistory::default(),
            pressure_level_free,
            topography,
            topography_previous: None,
            velocity_history: None,
            stage_times: StageTimes::default(),
            integration,
            thermal,
            particle_viscosity: Vec::new(),
            steady_steps: 0,
            steady_last: Vec::new(),
            steady_last_time: None,
        }
        .with_particle_viscosity())
    }

    fn with_particle_viscosity(mut self) -> Self {
        self.set_particle_viscosity();
        self.table = self.material_table(0.0);
        self
    }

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
    /// sliders) and keeps the coefficient table and the yield laws
    /// consistent with them, so the change acts on the next step. Which terms
    /// exist is decided when the model is built: a shear modulus or a
    /// cohesion for a material that has none is refused (that needs a new
    /// model). Values must be finite, the viscosity and modulus positive,
    /// the cohesion non-negative.
    pub fn change_material(&mut self, index: usize, change: MaterialChange) -> Result<()> {
        let bad = |message: String| Err(Error::Parameter(message));
        let Some(m) = self.materials.get(index) else {
            return bad(format!(
                "there is no material {index} ({} in the scene)",
                self.materials.len()
            ));
        };
        let name = &m.name;
        if let Some(eta) = change.viscosity
            && !(eta.is_finite() && eta > 0.0)
        {
            return bad(format!("viscosity of `{name}` must be positive and finite, not {eta}"));
        }
        if let Some(mu) = change.shear_modulus {
            if m.shear_modulus.is_none() {
                return bad(format!("`{name}` has no shear modulus: elasticity needs a new model"));
            }
            if !(mu.is_finite() && mu > 0.0) {
                return bad(format!(
                    "shear modulus of `{name}` must be positive and finite, not {mu}"
                ));
            }
        }
        if let Some(c) = change.cohesion {
            if m.yield_law.is_none() {
                return bad(format!("`{name}` has no yield law: yield needs a new model"));
            }
            if !(c.is_finite() && c >= 0.0) {
                return bad(format!("cohesion of `{name}` must be non-negative and finite, not {c}"));
            }
        }
        let m = &mut self.materials[index];
        if let Some(eta) = change.viscosity {
            m.viscosity = eta;
        }
        if let (Some(mu), Some(old)) = (change.shear_modulus, m.shear_modulus.as_mut()) {
            *old = mu;
        }
        if let (Some(c), Some(law)) = (change.cohesion, m.yield_law.as_mut()) {
            law.cohesion = c;
        }
        self.materials_changed();
        Ok(())
    }

    /// Changes the elastic observation interval `dt_e` (paper §3) between
    /// steps; refused in a scene without elasticity.
    pub fn set_dt_e(&mut self, dt_e: f64) -> Result<()> {
        let Some(e) = self.elastic.as_mut() else {
            return Err(Error::Parameter("the scene has no elasticity, so no dt_e".into()));
        };
        if !(dt_e.is_finite() && dt_e > 0.0) {
            return Err(Error::Parameter(format!(
                "dt_e must be positive and finite, not {dt_e}"
            )));
        }
        e.dt_e = dt_e;
        self.materials_changed();
        Ok(())
    }

    /// Changes the cap on the time step (None: the Courant limit alone).
    pub fn set_dt_max(&mut self, dt_max: Option<f64>) -> Result<()> {
        if let Some(dt) = dt_max
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(Error::Parameter(format!(
                "dt_max must be positive and finite, not {dt}"
            )));
        }
        self.time_control.dt_max = dt_max;
        Ok(())
    }

    /// Changes the Rayleigh number between steps (the window's slider);
    /// refused where the scene has none.
    pub fn set_rayleigh(&mut self, ra: f64) -> Result<()> {
        let Some(t) = self.thermal.as_mut() else {
            return Err(Error::Parameter(
                "the scene has no temperature, so no Rayleigh number".into(),
            ));
        };
        t.set_rayleigh(ra).map_err(Error::Parameter)?;
        self.velocity_history = None;
        self.pressure_history.clear();
        Ok(())
    }

    /// Rebuilds what depends on the materials: the coefficient table (also
    /// rebuilt every step) and the yield laws.
    fn materials_changed(&mut self) {
        self.set_particle_viscosity();
        self.table = self.material_table(self.table.interval);
        self.plasticity.laws = self.materials.iter().map(|m| m.yield_law.clone()).collect();
        // A changed parameter changes the flow at once: no extrapolation across it.
        self.velocity_history = None;
        self.pressure_history.clear();
    }

    fn run_error(&self, phase: Phase, message: String) -> Error {
        Error::Run {
            step: self.step_count + 1,
            time: self.time,
            phase,
            message,
        }
    }
}

/// The initial particle layout (regular, jittered by `particles.jitter`
/// sub-cells), each particle's material from the geometry (every particle
/// needs one), the integration weights, the history columns the scene's
/// terms need and the regions' initial stresses.
fn lay_out_particles(
    mesh: &Mesh,
    regions: &[Region],
    particles: &ParticleSettings,
    terms: &Terms,
    integration: IntegrationPoints,
) -> Result<Swarm> {
    let mut swarm = match integration {
        IntegrationPoints::Particles => {
            Swarm::regular(mesh, particles.population.target, particles.jitter, particles.seed)
        }
        IntegrationPoints::Gauss => Swarm::gauss_points(mesh),
    };
    for p in 0..swarm.len() {
        swarm.material[p] = material_at(regions, swarm.x[p], swarm.z[p]).unwrap_or(u16::MAX);
    }
    if let Some(p) = swarm.material.iter().position(|&m| m == u16::MAX) {
        return Err(Error::Scene {
            location: crate::error::SceneLocation {
                file: Default::default(),
                line: None,
                column: None,
                field: Some("geometry".into()),
            },
            message: format!(
                "no geometry region covers the point ({:.4e}, {:.4e}): every particle needs a material (start with shape = \"everywhere\")",
                swarm.x[p], swarm.z[p]
            ),
        });
    }
    swarm.compute_weights(mesh);
    swarm.enable_history(terms.elastic, terms.bulk_elastic, terms.plastic);
    if terms.elastic {
        for p in 0..swarm.len() {
            if let Some(r) = regions.iter().rev().find(|r| r.shape.contains(swarm.x[p], swarm.z[p]))
                && let Some([txx, txz]) = r.initial_stress
            {
                let h = &mut swarm.history;
                (h.tau_xx[p], h.tau_xz[p]) = (txx, txz);
            }
        }
    }
    Ok(swarm)
}

/// The lithostatic reference column of each open-hydrostatic side, from the
/// initial material column at (just inside) that side, or at `column_x` for
/// the bottom.
fn lithostatic_columns(
    mesh: &Mesh,
    boundary: &Boundary,
    regions: &[Region],
    materials: &[Material],
    gravity: [f64; 2],
) -> Vec<(Side, LithostaticColumn)> {
    let [bx0, bx1] = mesh.x_range();
    let eps = 1e-9 * mesh.width();
    [Side::Left, Side::Right, Side::Bottom]
        .into_iter()
        .filter_map(|s| match (s, boundary.side(s)) {
            (Side::Left, SideCondition::OpenHydrostatic { .. }) => Some((s, bx0 + eps)),
            (Side::Right, SideCondition::OpenHydrostatic { .. }) => Some((s, bx1 - eps)),
            (Side::Bottom, SideCondition::OpenHydrostatic { column_x }) => {
                Some((s, column_x.unwrap_or(0.5 * (bx0 + bx1)).clamp(bx0 + eps, bx1 - eps)))
            }
            _ => None,
        })
        .map(|(s, x)| {
            (
                s,
                LithostaticColumn::new(regions, materials, x, mesh.z_range(), -gravity[1], 64 * mesh.nz),
            )
        })
        .collect()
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
