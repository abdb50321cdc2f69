//! One time step of the particle-in-cell Stokes model (docs/design.md §2).
//!
//! ```text
//!   1. particle pass: element moments, body force, bulk compliance (assembly)
//!   2. velocity–pressure solve at the current configuration (stokes)
//!   3. probes read the solution at time t
//!   4. dt = min(courant · h_min / |v|_max, dt_max, time left); where the
//!      solve needs dt first, chosen from the last speed and the solve
//!      redone when its own speed's Courant limit is shorter
//!   5. RK2 advection of particles, tracers and moving walls (paper §4.2:
//!      boundary nodes move with the same scheme as the particles); in a
//!      viscous scene the second stage sees the velocity extrapolated to
//!      t + dt/2 from this solve and the last (second order in time)
//!   6. relocation, population control, integration weights
//! ```

use std::time::Instant;

use crate::boundary::{Boundary, Side, SideCondition};
use crate::error::{Error, Phase, Result};
use crate::geometry::{Region, material_at};
use crate::history::update_history;
use crate::material::Material;
use crate::mesh::Mesh;
use crate::nonlinear::{Anderson, NonlinearMethod};
use crate::particle_pass::gather_coefficients;
use crate::plasticity::{Plasticity, newton_tangent, yield_scales};
use crate::probe::{Probe, Tracer};
use crate::rheology::{ElasticSettings, MaterialTable, Terms};
use crate::stokes::{
    Assembled, ElementCoefficients, StokesSettings, StokesSolution, StokesSolver, StokesStats, VelocityConstraints,
};
use crate::swarm::{Population, PopulationReport, Swarm};
use crate::timing::{Stage, StageTimes};

/// Largest element aspect ratio a moving wall may make before the run stops
/// (without it a wall closing the box would shrink the Courant step forever).
pub const MAX_ASPECT_RATIO: f64 = 1e3;

/// How far a step chosen before its solve may exceed the Courant limit of
/// the speed that solve gives before the solve is redone with the shorter
/// step (10 %: the Courant number itself is a safety factor, and a step
/// after which the flow speeds up by a few per cent need not be redone).
pub const COURANT_TOLERANCE: f64 = 0.1;

/// Most solves of one step redone for the Courant limit ([`COURANT_TOLERANCE`]).
pub const MAX_REDOS: usize = 4;

/// Time control.
#[derive(Clone, Copy, Debug)]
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
    /// Elastic time control, when some material has a shear or bulk modulus.
    pub elastic: Option<ElasticSettings>,
    /// The Picard loop, used only when some material can yield.
    pub nonlinear: NonlinearSettings,
}

/// Settings of the Picard iteration on the effective viscosity (paper §5.2:
/// "iterated until the velocity solution is unchanged to within the error
/// tolerance").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NonlinearSettings {
    /// Bound on the relative velocity change of the last iteration.
    pub velocity_tolerance: f64,
    /// Bound on the relative residual of the last iterate.
    pub residual_tolerance: f64,
    pub max_iterations: usize,
    /// Stop the run when a step does not converge: its nonlinear loop, or
    /// its last pressure iteration stalled short of the divergence tolerance
    /// (else it is reported as a warning and accepted).
    pub strict: bool,
    /// Lower bound on any effective viscosity at yield.
    pub viscosity_floor: f64,
    /// Plain or Anderson-accelerated Picard ([`crate::nonlinear`]).
    pub method: NonlinearMethod,
}

impl Default for NonlinearSettings {
    fn default() -> Self {
        NonlinearSettings {
            velocity_tolerance: 1e-4,
            residual_tolerance: 1e-4,
            max_iterations: 50,
            strict: false,
            viscosity_floor: 0.0,
            method: NonlinearMethod::Picard,
        }
    }
}

/// What the nonlinear loop of a step did.
#[derive(Clone, Debug, Default)]
pub struct NonlinearStats {
    /// Relative residual of each iterate after the first (the residual
    /// history; empty without yield).
    pub residuals: Vec<f64>,
    /// Relative velocity change of each iteration after the first.
    pub changes: Vec<f64>,
    /// Newton iterations: the accepted line-search step (0: fell back to Picard).
    pub line_search: Vec<f64>,
    /// Solves in the loop (1 without yield).
    pub iterations: usize,
    /// Relative velocity change of the last iteration.
    pub velocity_change: f64,
    /// Relative residual of the last iterate.
    pub residual: f64,
    pub converged: bool,
    /// Why the loop stopped short of its tolerances (a step accepted
    /// without converging, in a scene without `strict_convergence`), with the
    /// numbers; also a stalled pressure iteration ([`StokesStats::stalled`]).
    /// The command line and the window show it as a warning.
    pub warning: Option<String>,
    /// Particles at yield after the step.
    pub yielding: usize,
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
    pub population: PopulationReport,
    pub times: StageTimes,
    /// Probe values at `time`, in the order of [`Model::probes`].
    pub probes: Vec<f64>,
    /// Analytic values, where the probe has one.
    pub analytic: Vec<Option<f64>>,
    pub max_speed: f64,
    pub nonlinear: NonlinearStats,
    /// Solves discarded because of the step length (0 when the step is
    /// chosen after the solve): where the solve needs the step first (free
    /// surface, stabilisation, elasticity without smoothing), the first step's
    /// speed-estimating solve, and each solve whose speed gave a Courant
    /// limit more than [`COURANT_TOLERANCE`] below the step it was made for.
    pub redone: usize,
}

/// The running model.
pub struct Model {
    pub mesh: Mesh,
    pub swarm: Swarm,
    pub materials: Vec<Material>,
    pub boundary: Boundary,
    pub gravity: [f64; 2],
    pub particles: ParticleSettings,
    pub time_control: TimeControl,
    pub terms: Terms,
    pub elastic: Option<ElasticSettings>,
    pub nonlinear: NonlinearSettings,
    pub probes: Vec<Probe>,
    pub tracers: Vec<Tracer>,
    /// Model time.
    pub time: f64,
    /// Steps taken.
    pub step_count: u64,
    /// The last solution (velocity at nodes, pressure per element).
    pub solution: StokesSolution,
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
    /// Displacement `h` of the free surface above the top line at each top
    /// node (empty without a free-surface top).
    pub topography: Vec<f64>,
    /// The last step's solve time and nodal velocity, from which
    /// [`Model::midpoint_velocity`] extrapolates (None: none to use).
    velocity_history: Option<(f64, Vec<f64>)>,
}

/// The lithostatic pressure `p(z) = ∫_z^{z_top} ρ |g_z| dz'` of the initial
/// material column at one side, sampled evenly in z.
#[derive(Clone, Debug)]
pub struct LithostaticColumn {
    z0: f64,
    dz: f64,
    p: Vec<f64>,
}

impl LithostaticColumn {
    fn new(regions: &[Region], materials: &[Material], x: f64, z: [f64; 2], g: f64, samples: usize) -> Self {
        let dz = (z[1] - z[0]) / samples as f64;
        let mut p = vec![0.0; samples + 1];
        for k in (0..samples).rev() {
            let zm = z[0] + (k as f64 + 0.5) * dz;
            let rho = material_at(regions, x, zm).map_or(0.0, |m| materials[m as usize].density);
            p[k] = p[k + 1] + rho * g * dz;
        }
        LithostaticColumn { z0: z[0], dz, p }
    }
    /// Pressure at height `z` (linear between samples, clamped to the column).
    pub fn pressure(&self, z: f64) -> f64 {
        let t = ((z - self.z0) / self.dz).clamp(0.0, (self.p.len() - 1) as f64);
        let k = (t as usize).min(self.p.len() - 2);
        let f = t - k as f64;
        self.p[k] * (1.0 - f) + self.p[k + 1] * f
    }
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
            elastic,
            nonlinear,
        } = spec;
        let mut swarm = Swarm::regular(&mesh, particles.population.target, particles.jitter, particles.seed);
        for p in 0..swarm.len() {
            swarm.material[p] = material_at(&regions, swarm.x[p], swarm.z[p]).unwrap_or(u16::MAX);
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
        swarm.compute_weights(&mesh);
        let terms = Terms::from_materials(&materials);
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
        let constraints = boundary.constraints(&mesh, 0.0);
        let mut solver = StokesSolver::new(&mesh, &constraints).map_err(|e| Error::Run {
            step: 0,
            time: 0.0,
            phase: Phase::Assembly,
            message: e.to_string(),
        })?;
        solver.settings = stokes;
        let table = MaterialTable::viscous(&materials);
        let materials_laws = materials.iter().map(|m| m.yield_law.clone()).collect();
        let [bx0, bx1] = mesh.x_range();
        let eps = 1e-9 * mesh.width();
        let hydrostatic = [Side::Left, Side::Right, Side::Bottom]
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
                    LithostaticColumn::new(&regions, &materials, x, mesh.z_range(), -gravity[1], 64 * mesh.nz),
                )
            })
            .collect();
        let tracers = probes
            .iter()
            .filter_map(|p| p.site.tracer_start())
            .map(Tracer::new)
            .collect();
        let solution = StokesSolution {
            velocity: vec![0.0; 2 * mesh.n_nodes()],
            pressure: vec![0.0; mesh.n_elements()],
        };
        let coefficients = ElementCoefficients::zeros(mesh.n_elements());
        let topography = if boundary.top == SideCondition::FreeSurface {
            vec![0.0; mesh.nx + 1]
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
            previous_solution: StokesSolution {
                velocity: Vec::new(),
                pressure: Vec::new(),
            },
            topography,
            velocity_history: None,
        })
    }

    /// Whether the run has reached its end time.
    pub fn finished(&self) -> bool {
        self.time_control
            .end
            .is_some_and(|end| self.time >= end * (1.0 - 1e-12))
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

    /// Rebuilds what depends on the materials: the coefficient table (also
    /// rebuilt every step) and the yield laws.
    fn materials_changed(&mut self) {
        self.table = MaterialTable::for_step(&self.materials, self.elastic.as_ref(), self.table.interval);
        self.plasticity.laws = self.materials.iter().map(|m| m.yield_law.clone()).collect();
        // A changed parameter changes the flow at once: no extrapolation across it.
        self.velocity_history = None;
    }

    fn run_error(&self, phase: Phase, message: String) -> Error {
        Error::Run {
            step: self.step_count + 1,
            time: self.time,
            phase,
            message,
        }
    }

    /// Solves at the current configuration without moving anything; returns
    /// the solver statistics and the phase times of the solve.
    pub fn solve(&mut self) -> Result<(StokesStats, StageTimes)> {
        self.solve_nonlinear().map(|(s, t, _)| (s, t))
    }

    /// The solve, inside the Picard loop when some material can yield: each
    /// iteration takes every particle's yield scale from the last velocity
    /// (the previous step's for the first), assembles, checks the residual
    /// of the last iterate in the new system, and solves again until the
    /// velocity change and the residual are below tolerance.
    pub fn solve_nonlinear(&mut self) -> Result<(StokesStats, StageTimes, NonlinearStats)> {
        let mut times = StageTimes::default();
        let mut nl = NonlinearStats::default();
        let plastic = self.terms.plastic;
        self.constraints = self.boundary.constraints(&self.mesh, self.time);
        let mut scale = std::mem::take(&mut self.yield_scale);
        let mut stats = StokesStats::default();
        let max_it = if plastic {
            self.nonlinear.max_iterations.max(1)
        } else {
            1
        };
        let mut previous: Vec<f64> = Vec::new();
        let n_vel = self.solution.velocity.len();
        let mut anderson = match self.nonlinear.method {
            NonlinearMethod::Anderson { depth } if plastic => Some(Anderson::new(depth, n_vel)),
            _ => None,
        };
        let newton = plastic && self.nonlinear.method == NonlinearMethod::Newton;
        let mut state: Vec<f64> = Vec::new();
        let mut asm = self.prepare_system(plastic, &mut scale, &mut times);
        for it in 0..max_it {
            let mut r_k = f64::NAN;
            if plastic && it > 0 {
                // The residual of the last iterate in the system its own
                // yield scales give: the same assembly the next solve uses.
                nl.residual = self
                    .solver
                    .residual(&self.mesh, &self.coefficients, &asm, &self.solution);
                nl.residuals.push(nl.residual);
                r_k = nl.residual;
                if nl.velocity_change <= self.nonlinear.velocity_tolerance
                    && nl.residual <= self.nonlinear.residual_tolerance
                {
                    nl.converged = true;
                    break;
                }
            }
            if plastic {
                previous.clone_from(&self.solution.velocity);
            }
            if anderson.is_some() || newton {
                state.clear();
                state.extend_from_slice(&self.solution.velocity);
                state.extend_from_slice(&self.solution.pressure);
            }
            let mut picard = true;
            if newton && it > 0 {
                // Newton step from the current iterate, then a backtracking
                // line search on the residual (each trial costs a particle
                // pass and an assembly, no factorisation).
                let t0 = Instant::now();
                newton_tangent(
                    &self.mesh,
                    &self.swarm,
                    &self.table,
                    &self.plasticity,
                    &self.solution,
                    &mut self.coefficients,
                );
                times.add_since(Stage::ParticlePass, t0);
                let t1 = Instant::now();
                let asm_n = self.solver.assemble(&self.mesh, &self.constraints, &self.coefficients);
                times.add_since(Stage::Assembly, t1);
                self.coefficients.tangent.clear();
                stats = self.solve_step(&asm_n, &mut times)?;
                let full: Vec<f64> = self
                    .solution
                    .velocity
                    .iter()
                    .chain(&self.solution.pressure)
                    .copied()
                    .collect();
                let mut alpha = 1.0;
                loop {
                    for (i, (v, x0)) in full.iter().zip(&state).enumerate() {
                        let x = x0 + alpha * (v - x0);
                        if i < n_vel {
                            self.solution.velocity[i] = x;
                        } else {
                            self.solution.pressure[i - n_vel] = x;
                        }
                    }
                    asm = self.prepare_system(plastic, &mut scale, &mut times);
                    let r = self
                        .solver
                        .residual(&self.mesh, &self.coefficients, &asm, &self.solution);
                    if r <= (1.0 - 1e-4 * alpha) * r_k {
                        picard = false;
                        break;
                    }
                    if alpha < 0.1 {
                        break;
                    }
                    alpha *= 0.5;
                }
                nl.line_search.push(if picard { 0.0 } else { alpha });
                if picard {
                    // No decrease along the Newton direction: a Picard step.
                    self.solution.velocity.copy_from_slice(&state[..n_vel]);
                    self.solution.pressure.copy_from_slice(&state[n_vel..]);
                    asm = self.prepare_system(plastic, &mut scale, &mut times);
                }
            }
            if picard {
                stats = self.solve_step(&asm, &mut times)?;
                if let Some(aa) = anderson.as_mut() {
                    let mut g = Vec::with_capacity(state.len());
                    g.extend_from_slice(&self.solution.velocity);
                    g.extend_from_slice(&self.solution.pressure);
                    let next = aa.next(&state, &g);
                    self.solution.velocity.copy_from_slice(&next[..n_vel]);
                    self.solution.pressure.copy_from_slice(&next[n_vel..]);
                }
                if plastic && it + 1 < max_it {
                    asm = self.prepare_system(plastic, &mut scale, &mut times);
                }
            }
            nl.iterations = it + 1;
            if plastic {
                let norm = self.solution.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
                let diff = self
                    .solution
                    .velocity
                    .iter()
                    .zip(&previous)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                nl.velocity_change = if norm > 0.0 { diff / norm } else { diff };
                if it > 0 {
                    nl.changes.push(nl.velocity_change);
                }
            } else {
                nl.converged = true;
            }
        }
        if plastic {
            nl.yielding = scale.iter().filter(|&&l| l < 1.0).count();
        }
        self.yield_scale = scale;
        if plastic && !nl.converged {
            let msg = format!(
                "the nonlinear iteration did not converge in {} iterations (velocity change {:.3e}, residual {:.3e}; tolerances {:.1e}, {:.1e})",
                nl.iterations,
                nl.velocity_change,
                nl.residual,
                self.nonlinear.velocity_tolerance,
                self.nonlinear.residual_tolerance
            );
            if self.nonlinear.strict {
                return Err(self.run_error(Phase::Solve, msg));
            }
            nl.warning = Some(msg);
        }
        if stats.stalled {
            // The last solve's pressure iteration stopped on a stalled
            // residual above the tolerance: accepted (it is within
            // STALL_FACTOR × tolerance), but reported, and fatal when strict.
            let msg = format!(
                "the pressure iteration stalled after {} iterations at divergence residual {:.3e} (tolerance {:.1e})",
                stats.pressure_iterations, stats.divergence_residual, self.solver.settings.divergence_tolerance
            );
            if self.nonlinear.strict {
                return Err(self.run_error(Phase::Solve, msg));
            }
            nl.warning = Some(match nl.warning.take() {
                Some(w) => format!("{w}; {msg}"),
                None => msg,
            });
        }
        Ok((stats, times, nl))
    }

    /// The yield scales of the current solution (with yield), the particle
    /// pass, the boundary terms and the assembly of the system they give.
    fn prepare_system(&mut self, plastic: bool, scale: &mut Vec<f64>, times: &mut StageTimes) -> Assembled {
        let t0 = Instant::now();
        if plastic {
            yield_scales(
                &self.mesh,
                &self.swarm,
                &self.table,
                &self.plasticity,
                &self.solution,
                scale,
            );
        }
        gather_coefficients(
            &self.mesh,
            &self.swarm,
            &self.table,
            self.gravity,
            scale,
            &mut self.coefficients,
        );
        self.add_hydrostatic_tractions();
        self.add_surface_stiffness();
        times.add_since(Stage::ParticlePass, t0);
        let t1 = Instant::now();
        let asm = self.solver.assemble(&self.mesh, &self.constraints, &self.coefficients);
        times.add_since(Stage::Assembly, t1);
        asm
    }

    /// One linear solve of the assembled system into `self.solution`.
    fn solve_step(&mut self, asm: &Assembled, times: &mut StageTimes) -> Result<StokesStats> {
        let stats = self
            .solver
            .solve_assembled(
                &self.mesh,
                &self.constraints,
                &self.coefficients,
                asm,
                &mut self.solution,
            )
            .map_err(|e| self.run_error(Phase::Solve, e.to_string()))?;
        times.add(Stage::Factorisation, stats.factorisation_s);
        times.add(Stage::Solve, stats.solve_s);
        self.check_solution(&stats)?;
        Ok(stats)
    }

    /// Adds `∫ N_a t ds` of the lithostatic traction `t = −p_ref n` on each
    /// open-hydrostatic side to the element force vectors. The traction is
    /// constant on each boundary edge, at the lithostatic pressure of the
    /// element's centre height: that is how the P0 pressure represents a
    /// hydrostatic state inside, so the boundary balances it exactly (the
    /// exact linear p_ref(z) on the edge drove a slow spurious inflow).
    ///
    /// On the bottom the traction is `+p_ref(z_bottom)` upwards, uniform
    /// along the edge: the exact weight of the reference column. That is what
    /// balances the P0 hydrostatic state there: the bottom node of a column of
    /// elements at rest carries `p₁ Δx/2` from the bottom element's pressure
    /// (its centre value) and `−ρ g Δx Δz/4` of body force, so the traction
    /// must supply `(p₁ + ρ g Δz/2) Δx/2`, the pressure at the bottom edge.
    fn add_hydrostatic_tractions(&mut self) {
        for (side, column) in &self.hydrostatic {
            if *side == Side::Bottom {
                let p = column.pressure(self.mesh.z_range()[0]);
                for i in 0..self.mesh.nx {
                    let e = self.mesh.element(i, 0);
                    let (x0, x1) = (self.mesh.xs[i], self.mesh.xs[i + 1]);
                    let f = p * 0.5 * (x1 - x0);
                    // Local nodes 0 and 1 are the element's bottom edge; the
                    // outward normal is −z, so t = −p n = +p ẑ.
                    self.coefficients.force[e][1] += f;
                    self.coefficients.force[e][3] += f;
                }
                continue;
            }
            let (i, normal, lower, upper) = match side {
                Side::Left => (0, -1.0, 0, 3),
                _ => (self.mesh.nx - 1, 1.0, 1, 2),
            };
            for j in 0..self.mesh.nz {
                let e = self.mesh.element(i, j);
                let (z0, z1) = (self.mesh.zs[j], self.mesh.zs[j + 1]);
                let f = -column.pressure(0.5 * (z0 + z1)) * normal * 0.5 * (z1 - z0);
                self.coefficients.force[e][2 * lower] += f;
                self.coefficients.force[e][2 * upper] += f;
            }
        }
    }

    /// Free-surface stabilisation (Kaus, Mühlhaus & May 2010, FSSA).
    ///
    /// Buoyancy is explicit in time: the solve sees the density field at the
    /// start of the step, so a density interface that moves by `v Δt` in a step
    /// longer than its isostatic relaxation time overshoots, and the next step
    /// overshoots back (the "drunken sailor"). The remedy anticipates the body
    /// force at the end of the step, `ρ(x − θ Δt v) g ≈ ρ g − θ Δt (v·∇ρ) g`.
    /// With `g = −g ẑ` and the density's vertical jump `Δρ = ρ_below − ρ_above`
    /// on a horizontal face, `∂ρ/∂z = −Δρ δ(z − z_f)`, the correction to the
    /// vertical force is `−θ Δt g Δρ v_z` on the face: moved to the left side,
    /// the symmetric face mass matrix `θ Δt g Δρ ∫ N_a N_b dx` on the `v_z` of
    /// the face's two nodes (`Δx/6 · [2 1; 1 2]`).
    ///
    /// The density is each element's particle mean, so an interface inside an
    /// element is represented by the jumps on the faces around it (their sum
    /// over a column is the total jump). Only stable jumps (`Δρ > 0`, dense
    /// below) are corrected: an unstable one is a physical instability, and a
    /// negative term could make the matrix indefinite. The horizontal part
    /// `v_x ∂ρ/∂x`, which would make the matrix unsymmetric, is left out, as
    /// its contribution is small for near-horizontal interfaces.
    ///
    /// A free-surface top (see [`SideCondition::FreeSurface`]) adds, on each
    /// top edge, the weight of its topography, `t_z = −ρ_s g h` integrated
    /// against the edge's shape functions, `−ρ_s g Δx/6 (2 h_a + h_b)`, and
    /// the same face term with `θ = 1` and `Δρ = ρ_s` (the surface against
    /// nothing above it).
    fn add_surface_stiffness(&mut self) {
        let c = &mut self.coefficients;
        c.surface_stiffness.clear();
        if self.stabilization_dt <= 0.0 || self.gravity[1] >= 0.0 {
            return;
        }
        let g = -self.gravity[1];
        let s = self.time_control.stabilization * self.stabilization_dt * g;
        let (nx, nz) = (self.mesh.nx, self.mesh.nz);
        c.surface_stiffness.resize(nx * nz, 0.0);
        if s > 0.0 {
            for j in 0..nz.saturating_sub(1) {
                for i in 0..nx {
                    let (below, above) = (self.mesh.element(i, j), self.mesh.element(i, j + 1));
                    let jump = c.density[below] - c.density[above];
                    if jump > 0.0 {
                        c.surface_stiffness[below] = s * jump;
                    }
                }
            }
        }
        if !self.topography.is_empty() {
            for i in 0..nx {
                let e = self.mesh.element(i, nz - 1);
                let rho = c.density[e].max(0.0);
                c.surface_stiffness[e] = self.stabilization_dt * g * rho;
                let dx = self.mesh.xs[i + 1] - self.mesh.xs[i];
                let (hl, hr) = (self.topography[i], self.topography[i + 1]);
                // Local node 3 is top-left, 2 top-right.
                c.force[e][7] -= rho * g * dx / 6.0 * (2.0 * hl + hr);
                c.force[e][5] -= rho * g * dx / 6.0 * (2.0 * hr + hl);
            }
        }
    }

    /// Integrates the free surface's displacement over the step, `h += v_z Δt`.
    fn advance_topography(&mut self, dt: f64) {
        if self.topography.is_empty() {
            return;
        }
        let nz = self.mesh.nz;
        for (i, h) in self.topography.iter_mut().enumerate() {
            let node = self.mesh.node(i, nz);
            *h += self.solution.velocity[2 * node + 1] * dt;
        }
    }

    fn check_solution(&self, stats: &StokesStats) -> Result<()> {
        if let Some(k) = self.solution.velocity.iter().position(|v| !v.is_finite()) {
            return Err(self.run_error(
                Phase::Solve,
                format!(
                    "velocity is not finite at node {} (component {})",
                    k / 2,
                    ["vx", "vz"][k % 2]
                ),
            ));
        }
        if let Some(e) = self.solution.pressure.iter().position(|v| !v.is_finite()) {
            return Err(self.run_error(Phase::Solve, format!("pressure is not finite in element {e}")));
        }
        if !stats.converged && !stats.stalled {
            return Err(self.run_error(
                Phase::Solve,
                format!(
                    "the pressure iteration did not converge in {} iterations (divergence residual {:.3e}, tolerance {:.1e})",
                    stats.pressure_iterations, stats.divergence_residual, self.solver.settings.divergence_tolerance
                ),
            ));
        }
        Ok(())
    }

    /// Largest nodal speed of the current solution.
    pub fn max_speed(&self) -> f64 {
        self.solution
            .velocity
            .chunks_exact(2)
            // hypot: `sqrt(vx² + vz²)` overflows to infinity above 1.3e154.
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max)
    }

    /// The Courant limit `courant · h_min / v_max` (infinite at rest).
    pub fn courant_limit(&self, v_max: f64) -> f64 {
        if v_max > 0.0 {
            self.time_control.courant * self.mesh.min_spacing() / v_max
        } else {
            f64::INFINITY
        }
    }

    /// The step the time control allows after the current solve.
    pub fn choose_dt(&self, v_max: f64) -> Result<f64> {
        let tc = &self.time_control;
        let mut dt = self.courant_limit(v_max);
        if let Some(cap) = tc.dt_max {
            dt = dt.min(cap);
        }
        if let Some(e) = &self.elastic {
            dt = dt.min(e.dt_e);
        }
        if let Some(ev) = self.boundary.next_event(self.time) {
            // Land on the time a wall stops, so no step straddles it.
            dt = dt.min(ev - self.time);
        }
        if let Some(end) = tc.end {
            // Land on the end time without a sliver of a last step: split
            // what is left into two equal steps when it is under two steps.
            let left = end - self.time;
            if left > 0.0 && dt >= left * (1.0 - 1e-9) {
                dt = left;
            } else if left > 0.0 && dt > 0.5 * left {
                dt = 0.5 * left;
            }
        }
        if !dt.is_finite() || dt <= 0.0 {
            return Err(self.run_error(
                Phase::Advection,
                "the velocity is zero and the scene sets no time.dt_max, so no time step can be chosen".into(),
            ));
        }
        Ok(dt)
    }

    /// One full step (module docs).
    pub fn step(&mut self) -> Result<StepReport> {
        let t_start = Instant::now();
        let elastic = self.elastic;
        // The constitutive interval: dt_e with smoothing (then the solve does
        // not depend on dt), or dt itself, then chosen before the solve from
        // the previous step's speed.
        let stabilized = self.time_control.stabilization > 0.0 || !self.topography.is_empty();
        let needs_dt_before = match &elastic {
            Some(e) if e.needs_dt_before_solve() => true,
            _ => stabilized,
        };
        let mut redone = 0;
        // The step the solve anticipates, when it needs one: from the last
        // solve's speed, or, when no speed is known (the first step, or a
        // flow that was at rest), from a first solve without the
        // dt-dependent terms (no stabilisation; the elastic interval at the
        // longest step the caps allow), which only estimates the speed.
        let mut dt_before = None;
        // The history rotation uses the spin of the previous solve; the
        // first step has none, so it is predicted with one extra solve.
        let mut spin_pending = self.step_count == 0 && self.swarm.history.has_stress();
        if needs_dt_before {
            dt_before = Some(if self.last_max_speed > 0.0 {
                self.choose_dt(self.last_max_speed)?
            } else {
                let cap = self.choose_dt(0.0).unwrap_or(f64::INFINITY);
                self.set_step_terms(false, Some(cap.min(elastic.map_or(f64::INFINITY, |e| e.dt_e))));
                let before = self.solution.clone();
                let estimate = self.solve();
                if estimate.is_err() {
                    self.solution = before;
                }
                if estimate.is_ok() && spin_pending {
                    self.store_spin();
                    spin_pending = false;
                }
                redone += 1;
                match estimate {
                    Ok(_) => self.choose_dt(self.max_speed())?,
                    // A floating box (free surface over an open base) has a
                    // rigid vertical mode that only the surface's weight over
                    // the step resists: without it the system is singular.
                    // Then the step starts at the longest the caps allow, and
                    // the Courant check after the solve shortens it.
                    Err(_) if cap.is_finite() => cap,
                    Err(e) => return Err(e),
                }
            });
        }
        // With yield, the nonlinear loop starts from the solution extrapolated
        // linearly in time, `2 x_n − x_{n−1}` (measured on the subduction scene:
        // 4.86 → 4.31 Picard iterations per step on average over 30 steps).
        if spin_pending {
            self.set_step_terms(stabilized, dt_before);
            self.solve()?;
            self.store_spin();
        }
        let extrapolate = self.terms.plastic;
        let current = if extrapolate {
            self.solution.clone()
        } else {
            StokesSolution {
                velocity: Vec::new(),
                pressure: Vec::new(),
            }
        };
        let mut first_pass = redone == 0;
        // Phase times of the solves redone, added to the one kept.
        let mut discarded = StageTimes::default();
        let (stokes, mut times, nonlinear, max_speed) = loop {
            self.set_step_terms(stabilized, dt_before);
            if extrapolate && first_pass && !self.previous_solution.velocity.is_empty() {
                for (v, p) in self.solution.velocity.iter_mut().zip(&self.previous_solution.velocity) {
                    *v = 2.0 * *v - p;
                }
                for (v, p) in self.solution.pressure.iter_mut().zip(&self.previous_solution.pressure) {
                    *v = 2.0 * *v - p;
                }
            }
            let (stokes, mut times, nonlinear) = self.solve_nonlinear()?;
            times.accumulate(&discarded);
            let max_speed = self.max_speed();
            // A step chosen before the solve is checked against the Courant
            // limit of the speed the solve gives, and the solve redone with
            // the shorter step when it exceeds that by more than
            // COURANT_TOLERANCE: the stabilisation and the elastic interval
            // depend on the step, so it cannot just be shortened.
            if let Some(dt) = dt_before
                && redone < MAX_REDOS
                && dt > (1.0 + COURANT_TOLERANCE) * self.courant_limit(max_speed)
            {
                dt_before = Some(self.choose_dt(max_speed)?);
                redone += 1;
                first_pass = false;
                discarded = times;
                continue;
            }
            break (stokes, times, nonlinear, max_speed);
        };
        if extrapolate {
            self.previous_solution = current;
        }
        self.last_max_speed = max_speed;
        let dt = match dt_before {
            // The redos did not bring the step within the Courant limit (a
            // floating box's rigid mode moves `v dt ≈` its isostatic offset
            // whatever the step, so shortening the step speeds it up): take
            // the shorter step with this solve. Its stabilisation and surface
            // weight anticipated the longer step, so they damp more than
            // needed (stable). An elastic interval cannot be shortened after
            // the solve (the stress is the stress after it), so there the
            // step stays.
            Some(dt)
                if !elastic.is_some_and(|e| e.needs_dt_before_solve())
                    && dt > (1.0 + COURANT_TOLERANCE) * self.courant_limit(max_speed) =>
            {
                self.choose_dt(max_speed)?
            }
            Some(dt) => dt,
            None => self.choose_dt(max_speed)?,
        };

        let t_hist = Instant::now();
        let h = &self.swarm.history;
        if h.has_stress() || h.has_pressure() || h.has_plastic() {
            let weights = crate::rheology::SmoothingWeights::new(&self.materials, elastic.as_ref(), dt);
            update_history(
                &self.mesh,
                &mut self.swarm,
                &self.table,
                &weights,
                &self.plasticity,
                &self.solution,
                &self.coefficients.uniform_stress,
            );
            if let Some(p) = self
                .swarm
                .history
                .tau_xx
                .iter()
                .chain(&self.swarm.history.tau_xz)
                .position(|v| !v.is_finite())
            {
                return Err(self.run_error(
                    Phase::Solve,
                    format!("the stress of particle {} is not finite", p % self.swarm.len()),
                ));
            }
        }
        times.add_since(Stage::History, t_hist);
        // A visco-elastic solve gives the stress at the end of the step.
        let report_time = if elastic.is_some() { self.time + dt } else { self.time };
        if elastic.is_some() {
            // The topography at the end of the step, with the stress.
            self.advance_topography(dt);
        }
        let (probes, analytic) = crate::probe::evaluate_all(self, report_time);

        let t_adv = Instant::now();
        if elastic.is_none() {
            self.advance_topography(dt);
        }
        let mid = self.midpoint_velocity(dt);
        self.advect(dt, mid.as_deref())?;
        times.add_since(Stage::Advection, t_adv);

        let t_pop = Instant::now();
        let left = self.swarm.relocate(&self.mesh);
        let mut population = self.swarm.control_population(&self.mesh, self.particles.population);
        population.left_domain = left;
        self.swarm.compute_weights(&self.mesh);
        times.add_since(Stage::Population, t_pop);
        if self.swarm.is_empty() {
            return Err(self.run_error(Phase::Population, "every particle has left the box".into()));
        }

        let report = StepReport {
            step: self.step_count + 1,
            time: report_time,
            dt,
            stokes,
            population,
            times: {
                times.total = t_start.elapsed().as_secs_f64();
                times
            },
            probes,
            analytic,
            max_speed,
            nonlinear,
            redone,
        };
        self.time += dt;
        if let Some(ev) = self.boundary.next_event(self.time - dt)
            && (self.time - ev).abs() <= 1e-9 * ev.abs()
        {
            self.time = ev; // exactly, so the switch takes effect at the next step
        }
        self.step_count += 1;
        Ok(report)
    }

    /// The step-dependent terms of the solve for a step `dt_before` chosen
    /// before it (None: the step comes after the solve): the stabilisation's
    /// anticipated step and the constitutive interval (dt_e with smoothing).
    fn set_step_terms(&mut self, stabilized: bool, dt_before: Option<f64>) {
        let elastic = self.elastic;
        self.stabilization_dt = if stabilized { dt_before.unwrap_or(0.0) } else { 0.0 };
        let h = elastic.map_or(0.0, |e| e.interval(dt_before.unwrap_or(e.dt_e)));
        self.table = MaterialTable::for_step(&self.materials, elastic.as_ref(), h);
    }

    /// The velocity field at the middle of the step, `t + dt/2`, for the
    /// second stage of the RK2 advection, extrapolated linearly in time
    /// from this step's solve `u_n` (at `t_n`) and the previous one's
    /// `u_{n−1}` (at `t_{n−1}`):
    ///
    /// ```text
    ///   u(t_n + dt/2) ≈ u_n + (dt/2) (u_n − u_{n−1}) / (t_n − t_{n−1})
    /// ```
    ///
    /// Why: the flow is the Stokes solution of the configuration, so the
    /// particles obey `ẋ = u(x, t)` with `u` changing as they move. The
    /// midpoint rule `x_{n+1} = x_n + dt u(x_n + dt/2 u_n(x_n), t_n + dt/2)`
    /// is second order only if its second stage sees the field at
    /// `t_n + dt/2` to `O(dt²)`; the frozen field `u_n` misses it by
    /// `(dt/2) ∂u/∂t`, a local error `O(dt²)` and a first-order scheme (the
    /// buoyancy is explicit). For a growing mode `u ∝ e^{λt}` the frozen
    /// field gives the growth `1 + λdt` per step, a growth rate short by
    /// `λdt/2`, so the Rayleigh–Taylor peak came late by an amount ∝ dt
    /// (3.9 % at 64², 1.9 % at a quarter of the step); the extrapolated field
    /// gives `1 + λdt + (λdt)²/2`, the exponential to `O(dt³)` (0.8 %, the
    /// rest is the mesh's). The nodes move with the walls, so on a moving
    /// mesh the extrapolation follows the nodes, as the mid-step mesh does.
    ///
    /// For a decaying mode the pair of steps is Adams–Bashforth 2, stable
    /// for `|λ| dt < 1` where the frozen field is for `< 2`; that is why it
    /// is left out where relaxation is fast and the step is chosen for it
    /// (free surface, stabilisation), and where the velocity is not the
    /// instantaneous viscous solution (elasticity: the step's mean; yield:
    /// an iterate). It is also `None` (the frozen field) on the first
    /// step, across a wall's `until` event, and after a material change.
    /// Records this step's field for the next step.
    fn midpoint_velocity(&mut self, dt: f64) -> Option<Vec<f64>> {
        let eligible = self.elastic.is_none()
            && !self.terms.plastic
            && self.time_control.stabilization <= 0.0
            && self.topography.is_empty();
        if !eligible {
            self.velocity_history = None;
            return None;
        }
        let velocity = &self.solution.velocity;
        let (mid, mut kept) = match self.velocity_history.take() {
            Some((t_prev, prev))
                if t_prev < self.time
                    && prev.len() == velocity.len()
                    && self.boundary.next_event(t_prev).is_none_or(|ev| ev > self.time) =>
            {
                let f = 0.5 * dt / (self.time - t_prev);
                let mid = velocity.iter().zip(&prev).map(|(v, p)| v + f * (v - p)).collect();
                (Some(mid), prev)
            }
            Some((_, prev)) => (None, prev),
            None => (None, Vec::new()),
        };
        // This step's field, kept in the last one's buffer.
        kept.clear();
        kept.extend_from_slice(velocity);
        self.velocity_history = Some((self.time, kept));
        mid
    }

    /// Stores the spin of the current solution on the particles.
    fn store_spin(&mut self) {
        use rayon::prelude::*;
        let (mesh, vel) = (&self.mesh, &self.solution.velocity);
        let s = &mut self.swarm;
        let (element, xi, eta) = (&s.element, &s.xi, &s.eta);
        s.history.spin.par_iter_mut().enumerate().for_each(|(p, w)| {
            let loc = crate::mesh::Location {
                element: element[p] as usize,
                xi: xi[p],
                eta: eta[p],
            };
            *w = crate::rheology::strain_rate(mesh.velocity_gradient(vel, loc)).3;
        });
    }

    /// The box after `dt` of wall motion at the current wall velocities.
    fn moved_box(&self, dt: f64) -> ([f64; 2], [f64; 2]) {
        let t = self.time;
        let b = &self.boundary;
        let [x0, x1] = self.mesh.x_range();
        let [z0, z1] = self.mesh.z_range();
        (
            [
                x0 + dt * b.wall_velocity(Side::Left, t),
                x1 + dt * b.wall_velocity(Side::Right, t),
            ],
            [
                z0 + dt * b.wall_velocity(Side::Bottom, t),
                z1 + dt * b.wall_velocity(Side::Top, t),
            ],
        )
    }

    /// RK2 (midpoint) advection of particles and tracers, with the mesh
    /// moving with its walls: the first stage uses the solve's nodal
    /// velocity, the second `mid_velocity` (the field extrapolated to
    /// `t + dt/2`, [`Model::midpoint_velocity`]) or, without it, the same
    /// frozen field. The midpoint velocity is interpolated on the mesh at
    /// `t + dt/2`, so a particle on a moving wall moves exactly with it
    /// (paper §4.2).
    fn advect(&mut self, dt: f64, mid_velocity: Option<&[f64]>) -> Result<()> {
        use rayon::prelude::*;
        let moving = self.boundary.moves();
        let (nx, nz) = self.moved_box(dt);
        if nx[1] <= nx[0] || nz[1] <= nz[0] {
            return Err(self.run_error(Phase::Advection, "the moving walls have closed the box".into()));
        }
        let mut mid_mesh = self.mesh.clone();
        let (mx, mz) = self.moved_box(0.5 * dt);
        if moving {
            mid_mesh.set_box(mx, mz);
        }
        let mut new_mesh = self.mesh.clone();
        if moving {
            new_mesh.set_box(nx, nz);
        }
        let aspect = new_mesh.max_aspect_ratio();
        if aspect > MAX_ASPECT_RATIO {
            return Err(self.run_error(
                Phase::Advection,
                format!(
                    "the moving walls have squeezed the elements to an aspect ratio of {aspect:.0} (limit {MAX_ASPECT_RATIO:.0}): the mesh is degenerate"
                ),
            ));
        }
        let vel = &self.solution.velocity;
        let vel_mid = mid_velocity.unwrap_or(vel);
        let mesh = &self.mesh;
        let clamp = Clamp::new(&self.boundary, &new_mesh);
        let advect_point = |x: f64, z: f64| -> (f64, f64) {
            let v1 = mesh.interpolate_vector(vel, mesh.locate_clamped(x, z));
            let xm = x + 0.5 * dt * v1.0;
            let zm = z + 0.5 * dt * v1.1;
            let v2 = mid_mesh.interpolate_vector(vel_mid, mid_mesh.locate_clamped(xm, zm));
            clamp.apply(x + dt * v2.0, z + dt * v2.1)
        };
        self.swarm
            .x
            .par_iter_mut()
            .zip(self.swarm.z.par_iter_mut())
            .for_each(|(x, z)| {
                let (a, b) = advect_point(*x, *z);
                *x = a;
                *z = b;
            });
        for t in self.tracers.iter_mut().filter(|t| t.inside) {
            let (a, b) = advect_point(t.x, t.z);
            t.x = new_mesh.wrap_x(a);
            t.z = b;
            t.inside = new_mesh.contains(t.x, t.z);
        }
        if let Some(p) = self
            .swarm
            .x
            .iter()
            .zip(&self.swarm.z)
            .position(|(x, z)| !x.is_finite() || !z.is_finite())
        {
            return Err(self.run_error(Phase::Advection, format!("particle {p} moved to a non-finite position")));
        }
        self.mesh = new_mesh;
        Ok(())
    }
}

/// Clamps advected points back through closed walls (open sides let them out).
struct Clamp {
    x: [Option<f64>; 2],
    z: [Option<f64>; 2],
}

impl Clamp {
    fn new(b: &Boundary, mesh: &Mesh) -> Self {
        let closed = |c: SideCondition| !c.lets_material_through();
        let [x0, x1] = mesh.x_range();
        let [z0, z1] = mesh.z_range();
        Clamp {
            x: [closed(b.left).then_some(x0), closed(b.right).then_some(x1)],
            z: [closed(b.bottom).then_some(z0), closed(b.top).then_some(z1)],
        }
    }
    #[inline]
    fn apply(&self, mut x: f64, mut z: f64) -> (f64, f64) {
        if let Some(l) = self.x[0] {
            x = x.max(l);
        }
        if let Some(r) = self.x[1] {
            x = x.min(r);
        }
        if let Some(b) = self.z[0] {
            z = z.max(b);
        }
        if let Some(t) = self.z[1] {
            z = z.min(t);
        }
        (x, z)
    }
}
