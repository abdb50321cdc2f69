//! The velocity–pressure solve: Q1 velocity, P0 pressure eliminated element by
//! element, sparse Cholesky on the velocity system (faer's symbolic analysis
//! of a nested-dissection ordering; the numeric factorisation and the
//! substitutions on two threads, [`factorisation`] and [`substitution`]).
//!
//! # The discrete problem
//!
//! Weak form of eq. 1 with eq. 2 (paper eq. 18): find `u` such that for all `v`
//!
//! ```text
//!   ∫ τ(u) : D(v) dΩ − ∫ p div v dΩ = ∫ f · v dΩ ,
//! ```
//!
//! with `τ = 2 η_eff D̂(u) + τ_hist` (deviatoric, 2-D deviator `D̂ = D − ½ tr D I`,
//! as in the paper's eq. 21) and one pressure `p_e` per element obeying the
//! element-mean bulk law
//!
//! ```text
//!   ḋ_e(u) + c_e p_e = s_e ,     ḋ_e = (1/|Ω_e|) ∫_Ωe div u dΩ = b_e · u_e ,
//! ```
//!
//! where `c_e = 1/ξ_eff` is the element's bulk compliance (0 for an
//! incompressible material) and `s_e` the elastic pressure-history source
//! (eq. 15: `ḋ + p/ξ_eff = p^t/(K Δt)`). With `δ = D_xx − D_zz` and `γ = 2 D_xz`
//! the deviatoric energy density is `2 η D̂ : D̂ = η (δ² + γ²)`.
//!
//! # Augmented Lagrangian on the element pressures
//!
//! Each element gets a penalty `κ_e = min(1/c_e, γ_AL · η̄_e)` (η̄_e the
//! element's mean viscosity) and a keep factor `k_e = 1 − κ_e c_e ∈ [0, 1)`.
//! The iteration (Powell–Hestenes / Uzawa)
//!
//! ```text
//!   (A + Σ_e κ_e |Ω_e| b_e b_eᵀ) u^{k+1} = f + Σ_e |Ω_e| b_e (k_e p_e^k + κ_e s_e)
//!   p_e^{k+1} = k_e p_e^k − κ_e (ḋ_e(u^{k+1}) − s_e)
//! ```
//!
//! has the bulk law as its fixed point (`p (1 − k) = −κ (ḋ − s)` ⇔ `ḋ + c p = s`).
//! Compressible elements with `ξ_eff ≤ γ_AL η̄_e` have `k_e = 0`: their
//! pressure is eliminated exactly in one solve. Stiffer and incompressible
//! elements are iterated, reusing one Cholesky factor, until the
//! divergence residual `|ḋ_e + c_e p_e − s_e|` is below tolerance relative to
//! the largest strain rate. Scaling the penalty by the local viscosity keeps
//! the iteration's contraction the same across viscosity contrasts.
//!
//! The sparsity pattern and the symbolic factorisation are computed once per
//! mesh topology and boundary-condition set ([`StokesSolver::new`]). A solve
//! whose matrix is the factorised one reuses the factor; a changed matrix
//! is solved by conjugate gradients preconditioned with the old factor
//! while that costs less than a factorisation, and refactorised
//! numerically into the same buffers otherwise ([`FactorReuse`]).
//!
//! # Layout
//!
//! A solve runs its stages in this order, one file each: `ordering` (once
//! per topology: the equation numbering, the pattern, the assembly's
//! gather, the nested-dissection ordering, the symbolic factorisation),
//! `assembly` (element matrices and right-hand side, gathered),
//! `reuse` (the factor, or CG on an old one), and the pressure iteration
//! here ([`StokesSolver::solve_assembled`]); `factorisation` and
//! `substitution` are the two-thread numeric kernels, `element` the
//! element kinematics the other modules read velocities with, `solution`
//! the solution and the pressure history of the last solves.

use std::time::Instant;

use faer::Par;
use faer::dyn_stack::MemBuffer;
use faer::sparse::SymbolicSparseColMat;
use faer::sparse::linalg::cholesky::SymbolicCholesky;
use rayon::prelude::*;

use crate::mesh::Mesh;

mod assembly;
pub mod element;
mod factorisation;
mod ordering;
mod reuse;
mod solution;
mod substitution;
#[cfg(test)]
mod tests;

pub use element::{add_viscosity_moments, divergence_operator, element_stiffness, element_values};
pub use reuse::{FactorReuse, FactorState};
pub use solution::{PressureHistory, StokesSolution};

use element::{centre_strain_rate, dot8};
use factorisation::Factorisation;
use reuse::{CgBuffers, MAX_BACKOFF};
use substitution::Substitution;

/// The equation number of a fixed velocity component.
const SKIP: u32 = u32::MAX;

/// Per-node, per-component velocity constraints: `Some(value)` fixes the component.
#[derive(Clone, Debug)]
pub struct VelocityConstraints {
    /// `2 · n_nodes` entries: `[vx of node 0, vz of node 0, vx of node 1, …]`.
    pub fixed: Vec<Option<f64>>,
}

impl VelocityConstraints {
    pub fn free(mesh: &Mesh) -> Self {
        VelocityConstraints {
            fixed: vec![None; 2 * mesh.n_nodes()],
        }
    }
}

/// What the particles contribute to each element, gathered before a solve.
#[derive(Clone, Debug, Default)]
pub struct ElementCoefficients {
    /// Viscosity moments `Σ_p w_p η_p {1, ξ, η, ξ², η², ξη}` (see [`element_stiffness`]).
    pub viscosity_moments: Vec<[f64; 6]>,
    /// Element force vector `[fx0, fz0, …, fx3, fz3]`: body force and stress history.
    pub force: Vec<[f64; 8]>,
    /// Bulk compliance `c_e = 1/ξ_eff` (0 for incompressible).
    pub bulk_compliance: Vec<f64>,
    /// Bulk source `s_e` (elastic pressure history; 0 in a viscous scene).
    pub bulk_source: Vec<f64>,
    /// Mean particle density of each element.
    pub density: Vec<f64>,
    /// Free-surface stabilisation on each element's top face, `θ Δt g Δρ`
    /// (empty: none): adds `s ∫ N_a N_b dx` to the `v_z` of the two top nodes
    /// ([`crate::model::Model`]'s `add_surface_stiffness` derives it).
    pub surface_stiffness: Vec<f64>,
    /// Newton correction of each element matrix (empty: Picard);
    /// [`crate::plasticity::newton_tangent`].
    pub tangent: Vec<[f64; 64]>,
    /// The uniform-stress law of each mixed element that carries stress
    /// history ([`crate::particle_pass::gather_coefficients`]); the default (zero
    /// viscosity) marks an element under the arithmetic rule.
    pub uniform_stress: Vec<UniformStress>,
}

/// An element whose particles share one stress (the Reuss bound):
/// `τ = 2 η_H D̂ + χ_e`, and, where `uniform_pressure`, `p = p_e`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UniformStress {
    /// Harmonic-mean effective viscosity `η_H = (Σw/η)⁻¹ Σw` (0: not such an element).
    pub viscosity: f64,
    /// Element history stress `χ_e = η_H Σ w χ/η / Σ w`, `(xx, xz)`.
    pub history: [f64; 2],
    /// Share `θ ∈ [0, 1]` of the uniform-stress law in the element's law (0: arithmetic).
    pub share: f64,
    /// The element pressure is every particle's pressure (harmonic bulk law).
    pub uniform_pressure: bool,
}

impl ElementCoefficients {
    pub fn zeros(n_elements: usize) -> Self {
        ElementCoefficients {
            viscosity_moments: vec![[0.0; 6]; n_elements],
            force: vec![[0.0; 8]; n_elements],
            bulk_compliance: vec![0.0; n_elements],
            bulk_source: vec![0.0; n_elements],
            density: vec![0.0; n_elements],
            surface_stiffness: Vec::new(),
            tangent: Vec::new(),
            uniform_stress: vec![UniformStress::default(); n_elements],
        }
    }
}

/// Settings of the augmented-Lagrangian iteration.
#[derive(Clone, Copy, Debug)]
pub struct StokesSettings {
    /// Penalty relative to the element viscosity, `γ_AL`.
    pub penalty: f64,
    /// Divergence residual tolerance relative to the largest element velocity gradient.
    pub divergence_tolerance: f64,
    pub max_iterations: usize,
    /// Reuse of an old factor for a changed matrix ([`FactorReuse`]).
    pub reuse: FactorReuse,
    /// Start each step's iteration from the pressure extrapolated in time
    /// through the last three solves ([`PressureHistory`]) instead of the
    /// last one (scenes without yield; with yield the nonlinear loop's first
    /// iterate is extrapolated instead).
    pub extrapolate_pressure: bool,
}

impl Default for StokesSettings {
    fn default() -> Self {
        StokesSettings {
            penalty: 1e4,
            divergence_tolerance: 1e-8,
            max_iterations: 60,
            reuse: FactorReuse::default(),
            extrapolate_pressure: true,
        }
    }
}

/// When the matrix of a solve differs from the one factorised, the old
/// How far above the divergence tolerance a stalled pressure iteration is
/// still accepted (as stalled, not converged; see [`StokesStats::stalled`]).
pub const STALL_FACTOR: f64 = 1e3;

/// Statistics of one solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct StokesStats {
    pub pressure_iterations: usize,
    /// Final max |ḋ_e + c_e p_e − s_e| over the strain-rate scale.
    pub divergence_residual: f64,
    /// The residual reached the tolerance.
    pub converged: bool,
    /// The iteration stopped short of the tolerance because the residual no
    /// longer fell (an iteration reduced it by less than half) while within
    /// [`STALL_FACTOR`] × the tolerance: the solution is accepted, but not
    /// as converged. [`crate::model::Model::step`] warns about it, and a
    /// scene with `strict_convergence` stops.
    pub stalled: bool,
    pub assembly_s: f64,
    pub factorisation_s: f64,
    pub solve_s: f64,
    /// Conjugate-gradient iterations with the old factor ([`FactorReuse`];
    /// 0: every velocity solve was direct).
    pub cg_iterations: usize,
}

/// An assembled system ([`StokesSolver::assemble`]): element penalties and
/// keep factors, and the right-hand side without the pressure term; the
/// matrix values live in the solver until the next assembly.
pub struct Assembled {
    kappa: Vec<f64>,
    keep: Vec<f64>,
    rhs_base: Vec<f64>,
}

/// The velocity system for one mesh topology and constraint pattern.
pub struct StokesSolver {
    /// Equation number of each (node, component), or `SKIP` when fixed.
    equation: Vec<u32>,
    n_equations: usize,
    /// Lower-triangle CSC pattern of the velocity system.
    pattern: SymbolicSparseColMat<u32>,
    /// The assembly as a gather: the kept element-matrix entries
    /// `gather[gather_start[k]..gather_start[k + 1]]` (`kept_per_element · e + slot`,
    /// [`kept_entries`]), in element order, sum to `values[k]`.
    gather_start: Vec<u32>,
    gather: Vec<u32>,
    /// Slots per element in `element_entries`: the most entries any
    /// element's matrix contributes (36 of 64, the lower triangle, where
    /// all eight components are free and distinct).
    kept_per_element: usize,
    /// For each element, the equations of its eight local velocity components (or `SKIP`).
    element_eqs: Vec<[u32; 8]>,
    symbolic: SymbolicCholesky<u32>,
    values: Vec<f64>,
    l_values: Vec<f64>,
    workspace: MemBuffer,
    par: Par,
    pub settings: StokesSettings,
    /// Largest element velocity gradient of any solve so far.
    rate_reference: f64,
    /// The kept entries of the element matrices of the last assembly and
    /// each element's right-hand side with the prescribed velocities moved
    /// over (buffers reused between assemblies).
    element_entries: Vec<f64>,
    element_rhs: Vec<[f64; 8]>,
    /// The matrix values `l_values` is the factor of (empty: none yet): an
    /// assembly that gives the same values bit for bit (a constant
    /// viscosity at fixed integration points, a linear scene's steps)
    /// reuses the factor instead of refactorising.
    factored_values: Vec<f64>,
    /// Changed matrices still to be factorised without trying CG, and the
    /// CG failures in a row that set it ([`FactorReuse`]).
    skip_reuse: u32,
    failures: u32,
    /// CG solves the current factor has served ([`FactorState::served`]).
    served: u32,
    /// Largest solution energy `bᵀx` of a CG solve so far (its tolerance's floor).
    energy_reference: f64,
    /// CG iterations one Stokes solve may spend ([`StokesSolver::reuse_budget`]).
    reuse_budget: usize,
    /// Work buffers of the conjugate gradients.
    cg: CgBuffers,
    /// The parallel substitution with the supernodal factor ([`substitution`]).
    substitution: Option<Substitution>,
    /// The parallel numeric factorisation into the supernodal factor ([`factorisation`]).
    factorisation: Option<Factorisation>,
    work: SolverWork,
}

/// The linear-algebra work of a solver so far (counts only: a step's is
/// the difference of two readings, [`SolverWork::since`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverWork {
    /// Numeric factorisations.
    pub factorisations: u64,
    /// Conjugate-gradient iterations with an old factor ([`FactorReuse`]).
    pub cg_iterations: u64,
    /// Passes over the factor: forward (`L y = b`) and back (`Lᵀ x = y`)
    /// substitutions. Two for a direct solve and for each CG preconditioner
    /// application, except where CG stops after a forward pass (it has
    /// converged or spent its budget: one pass,
    /// [`StokesSolver::precondition_forward`]); a simplicial factor (faer's
    /// solve) always counts two.
    pub factor_passes: u64,
}

impl SolverWork {
    /// The work done between `earlier` and this reading.
    pub fn since(self, earlier: SolverWork) -> SolverWork {
        SolverWork {
            factorisations: self.factorisations - earlier.factorisations,
            cg_iterations: self.cg_iterations - earlier.cg_iterations,
            factor_passes: self.factor_passes - earlier.factor_passes,
        }
    }
}

/// Error from the linear algebra.
#[derive(Debug, thiserror::Error)]
pub enum StokesError {
    #[error("the velocity system has no free degree of freedom")]
    NoUnknowns,
    #[error(
        "the velocity system is not positive definite (a viscosity is zero, negative or NaN, or the boundary conditions leave a rigid motion free)"
    )]
    NotPositiveDefinite,
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
    #[error("out of memory for the factorisation workspace")]
    OutOfMemory,
}

impl StokesSolver {
    /// Solves for velocity and pressure. `pressure` is the initial guess of the
    /// element pressures (the previous step's, for a warm start) and holds the
    /// result on return, like `velocity`.
    pub fn solve(
        &mut self,
        mesh: &Mesh,
        constraints: &VelocityConstraints,
        coeffs: &ElementCoefficients,
        solution: &mut StokesSolution,
    ) -> Result<StokesStats, StokesError> {
        let t0 = Instant::now();
        let asm = self.assemble(mesh, constraints, coeffs);
        let assembly_s = t0.elapsed().as_secs_f64();
        let mut stats = self.solve_assembled(mesh, constraints, coeffs, &asm, solution)?;
        stats.assembly_s = assembly_s;
        Ok(stats)
    }

    /// As [`StokesSolver::solve`], for a system just assembled with the same
    /// coefficients (the matrix values are the solver's current ones).
    pub fn solve_assembled(
        &mut self,
        mesh: &Mesh,
        constraints: &VelocityConstraints,
        coeffs: &ElementCoefficients,
        asm: &Assembled,
        solution: &mut StokesSolution,
    ) -> Result<StokesStats, StokesError> {
        let mut stats = StokesStats::default();
        let Assembled { kappa, keep, .. } = asm;

        // The matrix the factor is of: the same bit for bit (reused
        // directly), a nearby one (reused as CG's preconditioner,
        // [`FactorReuse`]), or none (factorised now).
        let reuse = self.settings.reuse;
        let exact = self.factored_values == self.values;
        let mut preconditioned = !exact && reuse.enabled && self.skip_reuse == 0 && !self.factored_values.is_empty();
        if !exact && !preconditioned {
            self.skip_reuse = self.skip_reuse.saturating_sub(1);
            self.factorise(&mut stats)?;
        }
        let (tried, served_before) = (preconditioned, self.served);
        let mut failed = false;

        // Augmented-Lagrangian iterations on the element pressures.
        let t2 = Instant::now();
        let factorised_before = stats.factorisation_s;
        let iterated = keep.iter().any(|&k| k > 0.0);
        let mut rhs = Vec::with_capacity(self.n_equations);
        let mut max_iterations = self.settings.max_iterations.max(1);
        let (mut it, mut first_compared) = (0, 0);
        while it < max_iterations {
            self.pressure_rhs(mesh, coeffs, asm, &solution.pressure, &mut rhs);
            if preconditioned {
                let left = self.reuse_budget.saturating_sub(stats.cg_iterations);
                let (iterations, converged) = self.conjugate_gradients(&rhs, &solution.velocity, left, it > 0);
                stats.cg_iterations += iterations;
                if converged {
                    std::mem::swap(&mut rhs, &mut self.cg.x);
                } else {
                    // Over the budget: this matrix is factorised and
                    // serves the rest of the solve directly.
                    preconditioned = false;
                    failed = true;
                    first_compared = it;
                    self.factorise(&mut stats)?;
                }
            }
            if !preconditioned {
                self.solve_with_factor(&mut rhs);
            }
            self.scatter_velocity(mesh, constraints, &rhs, &mut solution.velocity);
            // Pressure update and divergence residual, element by element.
            let velocity = &solution.velocity;
            let (worst, rate_scale) = solution
                .pressure
                .par_iter_mut()
                .enumerate()
                .map(|(e, p)| {
                    let (hx, hz) = mesh.element_size(e);
                    let ue = element_values(mesh, velocity, e);
                    let div = dot8(&divergence_operator(hx, hz), &ue);
                    let p_new = keep[e] * *p - kappa[e] * (div - coeffs.bulk_source[e]);
                    *p = p_new;
                    let r = if keep[e] > 0.0 {
                        (div + coeffs.bulk_compliance[e] * p_new - coeffs.bulk_source[e]).abs()
                    } else {
                        0.0
                    };
                    (r, centre_strain_rate(hx, hz, &ue))
                })
                .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
            stats.pressure_iterations = it + 1;
            let previous = stats.divergence_residual;
            // The scale is the largest velocity gradient, but no less than a
            // millionth of the largest this solver has seen: once a flow has
            // relaxed to almost nothing, its divergence is judged against the
            // flow it had, not against round-off.
            self.rate_reference = self.rate_reference.max(rate_scale);
            let scale = rate_scale.max(1e-6 * self.rate_reference);
            stats.divergence_residual = if scale > 0.0 { worst / scale } else { worst };
            if !iterated || stats.divergence_residual <= self.settings.divergence_tolerance {
                stats.converged = true;
                break;
            }
            // At the round-off floor: when the flow has all but stopped
            // (relaxation after unloading) the residual relative to a tiny
            // velocity gradient cannot fall further. Stop when an iteration
            // no longer halves it and it is within STALL_FACTOR × tolerance,
            // and say so: the solution is accepted as stalled, not converged.
            let stalling = it > first_compared
                && stats.divergence_residual > 0.5 * previous
                && stats.divergence_residual <= STALL_FACTOR * self.settings.divergence_tolerance;
            it += 1;
            // With inexact (CG) velocity solves a stall or the iteration
            // limit may be the inner solves' error, not the round-off floor:
            // the matrix is factorised and the iteration goes on from these
            // pressures with exact solves, for up to the limit again.
            if preconditioned && (stalling || it == max_iterations) {
                preconditioned = false;
                failed = true;
                self.factorise(&mut stats)?;
                max_iterations = it + self.settings.max_iterations.max(1);
                // The exact solves' residuals are compared among themselves.
                first_compared = it;
                continue;
            }
            if stalling {
                stats.stalled = true;
                break;
            }
            if !stats.divergence_residual.is_finite() {
                break;
            }
        }
        stats.solve_s = t2.elapsed().as_secs_f64() - (stats.factorisation_s - factorised_before);
        if failed && served_before > 0 {
            // A factor that served CG solves has drifted too far from the
            // matrix: the one just factorised serves the next ones.
            self.failures = 0;
        } else if failed {
            // The first matrix after a factorisation was already too far
            // from it (yield scales that move between Picard iterations):
            // back off.
            self.failures += 1;
            self.skip_reuse = ((1u32 << self.failures.min(6)) - 1).min(MAX_BACKOFF);
        } else if tried {
            self.failures = 0;
            self.served += 1;
        }
        self.work.cg_iterations += stats.cg_iterations as u64;
        Ok(stats)
    }

    /// The work this solver has done so far.
    pub fn work(&self) -> SolverWork {
        self.work
    }

    /// Largest element velocity gradient of any solve so far (the scale of
    /// the divergence tolerance): with [`StokesSolver::factor_state`], the
    /// solver's state across solves that checkpoints store
    /// ([`crate::checkpoint`]); the rest is the mesh's pattern and the
    /// factor, rebuilt.
    pub fn rate_reference(&self) -> f64 {
        self.rate_reference
    }
    pub fn set_rate_reference(&mut self, rate: f64) {
        self.rate_reference = rate;
    }
}
