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

use std::time::Instant;

use serde::{Deserialize, Serialize};

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

use crate::mesh::{LOCAL_NODES, Mesh};

mod factorisation;
mod substitution;
use factorisation::Factorisation;
use substitution::Substitution;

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
/// factor `L Lᵀ = K₀` preconditions conjugate gradients on the new
/// `K = K₀ + ΔK` instead of a new factorisation.
///
/// Why it works: the preconditioned operator is `L⁻¹ K L⁻ᵀ = I + L⁻¹ ΔK L⁻ᵀ`.
/// Between steps the particles drift a little (their viscosity moments
/// change, their mean does not), so `ΔK` is small and CG converges in one
/// to three iterations, each one matrix product and one substitution (a
/// forward and a back pass over the factor).
///
/// When it pays: a direct solve costs a factorisation `F` (flops, `Σ c_j²`)
/// plus one substitution (two passes) per pressure iteration; a CG solve of
/// `k` iterations costs `2k + 1` passes and `k + 1` products, since it stops
/// on `rᵀK₀⁻¹r = ‖L⁻¹Pr‖²` after the forward pass of its last
/// preconditioner application ([`StokesSolver::precondition_forward`]). So
/// CG wins while its iterations over one Stokes solve cost less than `F`.
/// A pass reads the factor once (`8 B` per entry) and runs at memory speed,
/// a factorisation at the sparse flop rate; measured here,
/// a factorisation costs about four CG iterations up to 256², more beyond
/// (its flops grow faster than the factor), so the budget is 4 up to 256²
/// and `F / (40 nnz(L))` beyond ([`StokesSolver::reuse_budget`]: 8 at
/// 512², 14 at 1024²). A solve that would go over it
/// factorises there and then, and the factor serves the following solves.
///
/// A factor that has served CG solves and then fails has drifted (the
/// mesh and the particles move every step): the matrix just factorised
/// serves the next solves. Where the matrix moves a lot between solves
/// (Picard iterations of a yielding scene), CG fails on the first matrix
/// after a factorisation and its iterations are wasted: after such a
/// failure the next `2^k − 1` changed matrices (k such failures in a row,
/// up to 63) are factorised without trying. The decisions depend only on
/// iteration counts, never on timings, so a run and its restart from a
/// checkpoint make the same ones.
#[derive(Clone, Copy, Debug)]
pub struct FactorReuse {
    /// Whether a changed matrix may be solved with the old factor.
    pub enabled: bool,
    /// CG stops at `‖r‖_{K₀⁻¹} ≤ tolerance · ‖x‖_K` (the error in the
    /// energy norm relative to the solution's); in the pressure iteration's
    /// later solves, only once it has also reduced the start's residual
    /// `‖r₀‖_{K₀⁻¹}` by `reduction`.
    pub tolerance: f64,
    pub reduction: f64,
}

impl Default for FactorReuse {
    fn default() -> Self {
        FactorReuse {
            enabled: true,
            tolerance: 1e-12,
            reduction: 1e-6,
        }
    }
}

/// The fewest CG iterations a Stokes solve may spend on the old factor
/// ([`FactorReuse`], [`StokesSolver::reuse_budget`]): what a factorisation
/// costs in CG iterations (one substitution, [`substitution`], and one
/// matrix product) up to 256². Measured on this machine with both on two
/// threads ([`factorisation`]), best of five alternating rounds: 32² 0.47
/// against 0.098 ms (4.8 iterations), 64² 2.5 against 0.52 (4.9), 128 × 64
/// 5.6 against 1.19 (4.7), 128² 16.1 against 4.1 (3.9), 256² 97 against
/// 27 (3.6): the factorisation runs faster on the larger fronts while the
/// substitution falls to memory speed, and the two grow alike.
const MIN_CG_BUDGET: usize = 4;

/// Beyond 256² both run at their machine rates (the dense flop rate, the
/// memory bandwidth), and the factorisation's flops `F` outgrow the
/// factor's entries (`F / nnz(L) ∝ √N` on a 2-D grid): the budget is
/// `F / (40 nnz(L))` where that is more than [`MIN_CG_BUDGET`]. Measured
/// in `vepic bench --timing`: a factorisation costs 12 CG iterations at
/// 512² (`F / nnz(L)` = 340) and 18 at 1024² (599).
const CG_FLOPS_PER_FACTOR_ENTRY: f64 = 40.0;

/// The most CG iterations a Stokes solve may spend on the old factor.
const MAX_CG_BUDGET: usize = 16;

/// Most changed matrices factorised without trying CG after failures.
const MAX_BACKOFF: u32 = 63;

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

/// The solution: nodal velocity and element pressure.
#[derive(Clone, Debug)]
pub struct StokesSolution {
    /// `2 · n_nodes` entries (periodic copies hold the same values as their originals).
    pub velocity: Vec<f64>,
    /// One pressure per element.
    pub pressure: Vec<f64>,
}

impl StokesSolution {
    /// A solution of zeros for `n_nodes` nodes and `n_elements` elements.
    pub fn zeros(n_nodes: usize, n_elements: usize) -> Self {
        StokesSolution {
            velocity: vec![0.0; 2 * n_nodes],
            pressure: vec![0.0; n_elements],
        }
    }

    /// The state vector `x = [velocity; pressure]` of the nonlinear
    /// iteration ([`crate::nonlinear`]), written into `out`.
    pub fn pack_into(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&self.velocity);
        out.extend_from_slice(&self.pressure);
    }

    /// [`StokesSolution::pack_into`] into a new vector.
    pub fn packed(&self) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.velocity.len() + self.pressure.len());
        self.pack_into(&mut x);
        x
    }

    /// Sets the solution from a packed state `x = [velocity; pressure]`.
    pub fn unpack(&mut self, x: &[f64]) {
        let (v, p) = x.split_at(self.velocity.len());
        self.velocity.copy_from_slice(v);
        self.pressure.copy_from_slice(p);
    }

    /// Sets the solution to the point `x0 + α (x1 − x0)` between two packed
    /// states (the line search of Picard–Newton).
    pub fn unpack_between(&mut self, x0: &[f64], x1: &[f64], alpha: f64) {
        let n = self.velocity.len();
        for (i, (a, b)) in x0.iter().zip(x1).enumerate() {
            let x = a + alpha * (b - a);
            if i < n {
                self.velocity[i] = x;
            } else {
                self.pressure[i - n] = x;
            }
        }
    }

    /// Relative change `|u − u_prev| / |u|` of the velocity from `previous`
    /// (the absolute change where `u = 0`).
    pub fn velocity_change(&self, previous: &[f64]) -> f64 {
        let norm = self.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        let diff = self
            .velocity
            .iter()
            .zip(previous)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        if norm > 0.0 { diff / norm } else { diff }
    }

    /// Linear extrapolation in time from the previous step's solution,
    /// `x ← 2 x − x_prev`, with `previous` left holding this step's `x`
    /// (the next step's second point). Where `previous` is empty (no earlier
    /// step) or `extrapolate` is false, `previous` just takes `x`.
    pub fn extrapolate_from(&mut self, previous: &mut StokesSolution, extrapolate: bool) {
        if !extrapolate || previous.velocity.len() != self.velocity.len() {
            previous.clone_from(self);
            return;
        }
        for (x, prev) in self
            .velocity
            .iter_mut()
            .zip(&mut previous.velocity)
            .chain(self.pressure.iter_mut().zip(&mut previous.pressure))
        {
            let now = *x;
            *x = 2.0 * now - *prev;
            *prev = now;
        }
    }
}

/// The element pressures of the last solves with their model times: the
/// points from which the next solve's first pressure is extrapolated in
/// time ([`PressureHistory::extrapolate`]), oldest first, at most
/// [`PressureHistory::POINTS`].
///
/// Why: the augmented-Lagrangian iteration starts from a pressure `p₀` and
/// each iteration cuts its error by about `1/γ_AL` (the penalty against
/// the element viscosity; `10⁻⁴` by default). Its first velocity solve
/// leaves a divergence `|ḋ| ≈ |p* − p₀| / κ_e` in each element, and the
/// iteration stops there only when that is below the divergence tolerance
/// (`10⁻⁸` of the largest strain rate). Starting from the last step's
/// pressure, `p* − p₀ = O(Δt)`; in the viscous compression at 128² that
/// left `2–4 × 10⁻⁵` after the first solve, so every step took a second
/// one. Extrapolated through the last three solves (quadratic Lagrange
/// extrapolation, exact for a pressure quadratic in time) the error is
/// `O(Δt³)` and the first solve leaves about `10⁻¹⁰` on a smooth step:
/// one pressure iteration, so one CG solve instead of two.
///
/// Where an element's pressure jumps (a material front has just entered
/// it, particle noise, a wall that stops) the extrapolation multiplies the
/// jump: a jump `J` in the last step puts the quadratic guess `2J` off and
/// the last pressure not at all, and the step after it `J` off against
/// nothing. So each element is extrapolated only where its last two rates
/// of change agree in sign and within a factor of two (a smooth history),
/// and keeps its last pressure elsewhere. The converged pressure is the
/// same to the tolerance either way; only the iterations differ.
///
/// Except for its constant where the equations leave that free (a closed
/// box of incompressible material, [`StokesSolver::constant_pressure_is_free`]):
/// there no iteration corrects a constant, and a guess extrapolated in
/// some elements only would shift the level for good (measured before
/// this was handled: the mean pressure of Rayleigh–Taylor at 64² moved by
/// 6.7e-4 in 60 steps, against 7e-15 from the last pressure). Such a guess
/// is shifted back to the last pressure's area-weighted mean.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PressureHistory {
    /// `(time, element pressures)` of the last solves, oldest first.
    pub points: Vec<(f64, Vec<f64>)>,
}

impl PressureHistory {
    /// Points kept: three, for a quadratic in time.
    pub const POINTS: usize = 3;

    /// Largest ratio of an element's last two rates of change (either way)
    /// that still counts as a smooth history ([`PressureHistory`]).
    pub const SMOOTH_RATIO: f64 = 2.0;

    /// Adds the pressure of a solve at model time `time` (dropping the
    /// oldest point beyond [`PressureHistory::POINTS`], whose buffer it reuses).
    pub fn record(&mut self, time: f64, pressure: &[f64]) {
        let mut buffer = if self.points.len() >= Self::POINTS {
            self.points.remove(0).1
        } else {
            Vec::new()
        };
        buffer.clear();
        buffer.extend_from_slice(pressure);
        self.points.push((time, buffer));
    }

    /// Forgets every point (a changed parameter, a restart of the flow).
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Keeps only the points at or after `time` (the flow changed then).
    pub fn keep_from(&mut self, time: f64) {
        self.points.retain(|(t, _)| *t >= time);
    }

    /// The first pressure of a solve at model time `time`, written into
    /// `pressure`: in each element with a smooth history, the quadratic
    /// through the three kept points evaluated at `time`; elsewhere the
    /// last point's pressure. Returns whether it wrote: with fewer than
    /// three points, a length that does not match, or times that do not
    /// increase up to `time`, `pressure` is left as it is.
    ///
    /// The weights (Lagrange): for points `t_j`,
    /// `p(t) = Σ_j p_j Π_{k≠j} (t − t_k)/(t_j − t_k)`; with equal steps `h`
    /// and `t = t₂ + h` they are `(1, −3, 3)`. The history is smooth where
    /// the rates `s₁ = (p₁ − p₀)/(t₁ − t₀)` and `s₂ = (p₂ − p₁)/(t₂ − t₁)`
    /// satisfy `1/R ≤ s₂/s₁ ≤ R`, `R` = [`PressureHistory::SMOOTH_RATIO`].
    ///
    /// With `level` (the mesh of a pressure whose constant is free), the
    /// guess is shifted to the area-weighted mean of the last point.
    pub fn extrapolate(&self, time: f64, pressure: &mut [f64], level: Option<&Mesh>) -> bool {
        let [(t0, p0), (t1, p1), (t2, p2)] = self.points.as_slice() else {
            return false;
        };
        let (t0, t1, t2) = (*t0, *t1, *t2);
        if [p0, p1, p2].iter().any(|p| p.len() != pressure.len()) || !(t0 < t1 && t1 < t2 && t2 < time) {
            return false;
        }
        let w0 = (time - t1) * (time - t2) / ((t0 - t1) * (t0 - t2));
        let w1 = (time - t0) * (time - t2) / ((t1 - t0) * (t1 - t2));
        let w2 = (time - t0) * (time - t1) / ((t2 - t0) * (t2 - t1));
        let r = Self::SMOOTH_RATIO;
        pressure.par_iter_mut().enumerate().for_each(|(e, p)| {
            let s1 = (p1[e] - p0[e]) / (t1 - t0);
            let s2 = (p2[e] - p1[e]) / (t2 - t1);
            let smooth = s1 * s2 > 0.0 && (1.0 / r..=r).contains(&(s2 / s1));
            *p = if smooth {
                w0 * p0[e] + w1 * p1[e] + w2 * p2[e]
            } else {
                p2[e]
            };
        });
        if let Some(mesh) = level {
            let (mut shift, mut area) = (0.0, 0.0);
            for (e, (p, last)) in pressure.iter().zip(p2).enumerate() {
                let (hx, hz) = mesh.element_size(e);
                shift += hx * hz * (p - last);
                area += hx * hz;
            }
            let shift = shift / area;
            pressure.par_iter_mut().for_each(|p| *p -= shift);
        }
        true
    }
}

const SKIP: u32 = u32::MAX;

/// The entries `8 i + j` of an element matrix that the assembly keeps, in
/// that order: the lower triangle in the equation numbering (`q_i ≥ q_j`,
/// both free), the only ones the gather reads (the factorisation takes the
/// lower triangle); 36 of the 64 where the eight components are free and
/// distinct.
fn kept_entries(q: &[u32; 8]) -> impl Iterator<Item = usize> + '_ {
    (0..64).filter(move |&f| {
        let (r, c) = (q[f / 8], q[f % 8]);
        r != SKIP && c != SKIP && r >= c
    })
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

/// What decides a solver's next reuse decisions besides its factor
/// ([`FactorReuse`]; stored in checkpoints).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FactorState {
    /// Changed matrices still to be factorised without trying CG.
    pub skip_reuse: u32,
    /// CG failures in a row of factors that served no CG solve.
    pub failures: u32,
    /// CG solves the current factor has served.
    pub served: u32,
    /// Largest solution energy of a CG solve so far.
    pub energy_reference: f64,
}

/// Vectors of the preconditioned conjugate gradients (kept between solves).
#[derive(Clone, Debug, Default)]
struct CgBuffers {
    x: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// The second half's partial product of [`multiply_lower`].
    half: Vec<f64>,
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
    /// Numbers the free velocity components, builds the sparsity pattern and
    /// computes the symbolic factorisation (AMD ordering) once.
    pub fn new(mesh: &Mesh, constraints: &VelocityConstraints) -> Result<Self, StokesError> {
        let n_nodes = mesh.n_nodes();
        let mut equation = vec![SKIP; 2 * n_nodes];
        let mut n_eq = 0u32;
        for n in 0..n_nodes {
            let k = mesh.periodic_node(n);
            if k != n {
                continue; // numbered with its periodic original
            }
            for c in 0..2 {
                if constraints.fixed[2 * n + c].is_none() {
                    equation[2 * n + c] = n_eq;
                    n_eq += 1;
                }
            }
        }
        // Periodic copies share their original's equations.
        for n in 0..n_nodes {
            let k = mesh.periodic_node(n);
            if k != n {
                equation[2 * n] = equation[2 * k];
                equation[2 * n + 1] = equation[2 * k + 1];
            }
        }
        let n_equations = n_eq as usize;
        if n_equations == 0 {
            return Err(StokesError::NoUnknowns);
        }

        // Column lists of the lower triangle.
        let n_el = mesh.n_elements();
        let element_eqs: Vec<[u32; 8]> = (0..n_el)
            .map(|e| {
                let nodes = mesh.element_nodes(e);
                let mut q = [SKIP; 8];
                for a in 0..4 {
                    q[2 * a] = equation[2 * nodes[a]];
                    q[2 * a + 1] = equation[2 * nodes[a] + 1];
                }
                q
            })
            .collect();
        let mut cols: Vec<Vec<u32>> = vec![Vec::with_capacity(18); n_equations];
        for q in &element_eqs {
            for &r in q {
                if r == SKIP {
                    continue;
                }
                for &c in q {
                    if c != SKIP && r >= c {
                        cols[c as usize].push(r);
                    }
                }
            }
        }
        let mut col_ptr = Vec::with_capacity(n_equations + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0u32);
        for col in cols.iter_mut() {
            col.sort_unstable();
            col.dedup();
            row_idx.extend_from_slice(col);
            col_ptr.push(row_idx.len() as u32);
        }
        let position = |r: u32, c: u32| -> u32 {
            let (r, c) = if r >= c { (r, c) } else { (c, r) };
            let start = col_ptr[c as usize] as usize;
            let end = col_ptr[c as usize + 1] as usize;
            let k = row_idx[start..end].binary_search(&r).expect("entry in pattern");
            (start + k) as u32
        };
        // Each element's kept entries and the matrix entry each adds to.
        let kept_per_element = element_eqs.iter().map(|q| kept_entries(q).count()).max().unwrap_or(0);
        let mut scatter = vec![SKIP; n_el * kept_per_element];
        for (q, s) in element_eqs
            .iter()
            .zip(scatter.chunks_exact_mut(kept_per_element.max(1)))
        {
            for (slot, flat) in kept_entries(q).enumerate() {
                s[slot] = position(q[flat / 8], q[flat % 8]);
            }
        }
        let nnz = row_idx.len();
        // The scatter inverted: for each matrix entry, the element-matrix
        // entries that add up to it, in element order and within an element
        // in the order `8 i + j` (the order of the serial scatter, so the
        // sums are the same to the bit).
        let mut gather_start = vec![0u32; nnz + 1];
        for &pos in &scatter {
            if pos != SKIP {
                gather_start[pos as usize + 1] += 1;
            }
        }
        for k in 0..nnz {
            gather_start[k + 1] += gather_start[k];
        }
        let mut next = gather_start.clone();
        let mut gather = vec![0u32; gather_start[nnz] as usize];
        for (flat, &pos) in scatter.iter().enumerate() {
            if pos != SKIP {
                gather[next[pos as usize] as usize] = u32::try_from(flat).map_err(|_| {
                    StokesError::Factorisation("the assembly would keep more than 2³² element-matrix entries".into())
                })?;
                next[pos as usize] += 1;
            }
        }
        drop(scatter);
        let pattern = SymbolicSparseColMat::new_checked(n_equations, n_equations, col_ptr, None, row_idx);
        let (fwd, inv) = nested_dissection(mesh, &equation, n_equations);
        let perm = faer::perm::PermRef::new_checked(&fwd, &inv, n_equations);
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(perm),
            // Always supernodal: faer picks the simplicial (column by
            // column) factorisation below a flop-per-entry ratio that the
            // grids up to 32² fall under, where it ran at 2 GFLOP/s; the
            // supernodal one factorises those grids 2.0–2.3× faster
            // (16²: 0.24 → 0.12 ms, 32²: 1.80 → 0.79 ms, compression
            // scene) and chooses itself from 64² up. Larger relaxed
            // supernodes (more explicit zeros for denser blocks) were
            // measured too and were no faster at any size.
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .map_err(|e| StokesError::Factorisation(format!("{e:?}")))?;
        // faer's own factorisation and solve (the fallback where
        // `Factorisation::new` declines, and the tests' reference) run
        // sequentially: its parallel factorisation only
        // splits the small dense kernels and was slower at every size
        // measured (64²: 9.2 ms against 4.8 ms). The supernodal factor is
        // factorised and substituted on two threads by `factorisation` and
        // `substitution` instead, split along the elimination tree.
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, par),
        ]);
        let workspace = MemBuffer::try_new(req).map_err(|_| StokesError::OutOfMemory)?;
        let l_values = vec![0.0; symbolic.len_val()];
        crate::memory::advise_huge_pages(&l_values);
        let substitution = Substitution::new(&symbolic);
        let mut solver = StokesSolver {
            equation,
            n_equations,
            pattern,
            gather_start,
            gather,
            element_eqs,
            symbolic,
            values: vec![0.0; nnz],
            l_values,
            workspace,
            par,
            settings: StokesSettings::default(),
            rate_reference: 0.0,
            kept_per_element,
            element_entries: Vec::new(),
            element_rhs: Vec::new(),
            factored_values: Vec::new(),
            skip_reuse: 0,
            failures: 0,
            served: 0,
            energy_reference: 0.0,
            reuse_budget: MIN_CG_BUDGET,
            cg: CgBuffers::default(),
            substitution,
            factorisation: None,
            work: SolverWork::default(),
        };
        solver.factorisation = Factorisation::new(&solver.symbolic, &solver.pattern, solver.factor_flops());
        solver.reuse_budget = solver.reuse_budget();
        Ok(solver)
    }

    /// CG iterations one Stokes solve may spend, less than a factorisation
    /// costs ([`FactorReuse`]): `F / (40 nnz(L))`, from [`MIN_CG_BUDGET`]
    /// to [`MAX_CG_BUDGET`].
    pub fn reuse_budget(&self) -> usize {
        let per_iteration = CG_FLOPS_PER_FACTOR_ENTRY * self.factor_nnz() as f64;
        ((self.factor_flops() / per_iteration) as usize).clamp(MIN_CG_BUDGET, MAX_CG_BUDGET)
    }

    /// Whether adding a constant to every element pressure leaves the
    /// momentum equations unchanged, so that nothing fixes the pressure's
    /// level but its start: the discrete gradient of a constant,
    /// `G·1 = Σ_e A_e b_e` over the free velocity equations, vanishes. That
    /// is so where every boundary node's normal velocity is prescribed
    /// (closed walls, periodic sides): inside, the four elements around a
    /// node cancel. (The bulk law of a compressible element fixes the level
    /// too; the caller checks the compliances.)
    pub fn constant_pressure_is_free(&self, mesh: &Mesh) -> bool {
        let mut gradient = vec![0.0; self.n_equations];
        let mut scale: f64 = 0.0;
        for (e, eqs) in self.element_eqs.iter().enumerate() {
            let (hx, hz) = mesh.element_size(e);
            for (&q, b) in eqs.iter().zip(divergence_operator(hx, hz)) {
                scale = scale.max((hx * hz * b).abs());
                if q != SKIP {
                    gradient[q as usize] += hx * hz * b;
                }
            }
        }
        gradient.iter().all(|g| g.abs() <= 1e-10 * scale)
    }

    /// The matrix the current factor is of (empty: none yet) and the rest
    /// of the reuse state ([`FactorState`]): the solver's state
    /// that decides its next solves ([`FactorReuse`]), for a checkpoint.
    pub fn factor_state(&self) -> (&[f64], FactorState) {
        (
            &self.factored_values,
            FactorState {
                skip_reuse: self.skip_reuse,
                failures: self.failures,
                served: self.served,
                energy_reference: self.energy_reference,
            },
        )
    }

    /// Puts back a [`StokesSolver::factor_state`]: factorises the stored
    /// matrix, so that a resumed run preconditions with the factor the
    /// interrupted one had.
    pub fn restore_factor_state(&mut self, matrix: &[f64], state: FactorState) -> Result<(), StokesError> {
        if !matrix.is_empty() {
            if matrix.len() != self.values.len() {
                return Err(StokesError::Factorisation(format!(
                    "the stored matrix has {} entries, the velocity system {}",
                    matrix.len(),
                    self.values.len()
                )));
            }
            self.values.copy_from_slice(matrix);
            // Not work of the run's steps: the counters stay as they were.
            let work = self.work;
            self.factorise(&mut StokesStats::default())?;
            self.work = work;
        }
        self.skip_reuse = state.skip_reuse;
        self.failures = state.failures;
        self.served = state.served;
        self.energy_reference = state.energy_reference;
        Ok(())
    }

    /// The work this solver has done so far.
    pub fn work(&self) -> SolverWork {
        self.work
    }

    pub fn n_equations(&self) -> usize {
        self.n_equations
    }
    /// Non-zeros of the lower triangle of the velocity matrix.
    pub fn matrix_nnz(&self) -> usize {
        self.values.len()
    }
    /// Non-zeros of the Cholesky factor.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Floating-point operations of one numeric factorisation, `Σ_j c_j²`
    /// over the column counts `c_j` of the factor (the cost-model floor).
    pub fn factor_flops(&self) -> f64 {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => s.col_ptr().windows(2).map(|w| ((w[1] - w[0]) as f64).powi(2)).sum(),
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let rows = s.col_ptr_for_row_idx();
                (0..s.n_supernodes())
                    .map(|k| {
                        let ncols = (end[k] - begin[k]) as f64;
                        let below = (rows[k + 1] - rows[k]) as f64;
                        // column j (0-based in the supernode) has ncols − j + below entries
                        (0..ncols as usize)
                            .map(|j| (ncols - j as f64 + below).powi(2))
                            .sum::<f64>()
                    })
                    .sum()
            }
        }
    }

    /// Solves for velocity and pressure. `pressure` is the initial guess of the
    /// element pressures (the previous step's, for a warm start) and holds the
    /// result on return, like `velocity`.
    /// Element penalties, the matrix values and the right-hand side without
    /// the pressure term, for the given coefficients.
    pub fn assemble(
        &mut self,
        mesh: &Mesh,
        constraints: &VelocityConstraints,
        coeffs: &ElementCoefficients,
    ) -> Assembled {
        let n_el = mesh.n_elements();
        let gamma = self.settings.penalty;

        // Element penalties κ_e and keep factors k_e.
        let (kappa, keep): (Vec<f64>, Vec<f64>) = (0..n_el)
            .into_par_iter()
            .map(|e| {
                let (hx, hz) = mesh.element_size(e);
                let eta_mean = coeffs.viscosity_moments[e][0] / (hx * hz);
                let c = coeffs.bulk_compliance[e];
                let stiff = gamma * eta_mean;
                if c > 0.0 && 1.0 / c <= stiff {
                    (1.0 / c, 0.0)
                } else {
                    (stiff, 1.0 - stiff * c)
                }
            })
            .unzip();

        // Element matrices (viscous part from particle moments plus the
        // penalty), each element in parallel. Only the entries the gather
        // reads are stored ([`kept_entries`]: 288 of 512 bytes an element;
        // at 256² the buffer is 19 MB, written here and read back below,
        // where the whole matrices were 34 MB), and the element's
        // right-hand side with the prescribed velocities moved over, which
        // needs the rest, is formed here too. The buffers are kept between
        // assemblies (allocating them each Picard iteration cost page
        // faults).
        let kept = self.kept_per_element.max(1);
        let mut entries = std::mem::take(&mut self.element_entries);
        entries.resize(n_el * kept, 0.0);
        let mut element_rhs = std::mem::take(&mut self.element_rhs);
        element_rhs.resize(n_el, [0.0; 8]);
        let (equation, element_eqs) = (&self.equation, &self.element_eqs);
        entries
            .par_chunks_exact_mut(kept)
            .zip(element_rhs.par_iter_mut())
            .enumerate()
            .for_each(|(e, (out, rhs))| {
                let (hx, hz) = mesh.element_size(e);
                let mut k = element_stiffness(hx, hz, &coeffs.viscosity_moments[e]);
                let b = divergence_operator(hx, hz);
                let s = kappa[e] * hx * hz;
                for i in 0..8 {
                    for j in 0..8 {
                        k[8 * i + j] += s * b[i] * b[j];
                    }
                }
                if let Some(t) = coeffs.tangent.get(e) {
                    for (kv, tv) in k.iter_mut().zip(t) {
                        *kv += tv;
                    }
                }
                if let Some(&st) = coeffs.surface_stiffness.get(e)
                    && st > 0.0
                {
                    // v_z of the top-right (local 2) and top-left (local 3) nodes.
                    let (a, b) = (5, 7);
                    let d = st * hx / 3.0;
                    k[8 * a + a] += d;
                    k[8 * b + b] += d;
                    k[8 * a + b] += 0.5 * d;
                    k[8 * b + a] += 0.5 * d;
                }
                let q = &element_eqs[e];
                for (o, f) in out.iter_mut().zip(kept_entries(q)) {
                    *o = k[f];
                }
                // Right-hand side without the pressure term: body force and
                // the prescribed values moved to the right.
                let nodes = mesh.element_nodes(e);
                let mut fixed_local = [0.0f64; 8];
                let mut any_fixed = false;
                for a in 0..4 {
                    for c in 0..2 {
                        let g = 2 * nodes[a] + c;
                        let v = constraints.fixed[2 * mesh.periodic_node(nodes[a]) + c].or(constraints.fixed[g]);
                        fixed_local[2 * a + c] = match (equation[g], v) {
                            (SKIP, Some(v)) => {
                                any_fixed |= v != 0.0;
                                v
                            }
                            _ => 0.0,
                        };
                    }
                }
                let f = &coeffs.force[e];
                for i in 0..8 {
                    let mut r = f[i];
                    if any_fixed {
                        for j in 0..8 {
                            r -= k[8 * i + j] * fixed_local[j];
                        }
                    }
                    rhs[i] = r;
                }
            });
        // Each matrix entry gathers its element contributions: in parallel,
        // and summed in element order as a serial scatter would.
        let (start, gather) = (&self.gather_start, &self.gather);
        self.values.par_iter_mut().enumerate().for_each(|(k, v)| {
            let sources = &gather[start[k] as usize..start[k + 1] as usize];
            *v = sources.iter().fold(0.0, |acc, &f| acc + entries[f as usize]);
        });
        // The elements' right-hand sides summed into the equations, in
        // element order.
        let mut rhs_base = vec![0.0; self.n_equations];
        for (q, r) in element_eqs.iter().zip(&element_rhs) {
            for (&qi, &ri) in q.iter().zip(r) {
                if qi != SKIP {
                    rhs_base[qi as usize] += ri;
                }
            }
        }
        self.element_entries = entries;
        self.element_rhs = element_rhs;
        Assembled { kappa, keep, rhs_base }
    }

    /// Relative residual `|K u − b| / |b|` of the current solution in the
    /// system the coefficients give (the nonlinear residual of a Picard
    /// iterate when the coefficients were computed from it).
    pub fn residual(
        &self,
        mesh: &Mesh,
        coeffs: &ElementCoefficients,
        asm: &Assembled,
        solution: &StokesSolution,
    ) -> f64 {
        let mut rhs = Vec::new();
        self.pressure_rhs(mesh, coeffs, asm, &solution.pressure, &mut rhs);
        let mut x = vec![0.0; self.n_equations];
        self.free_components(&solution.velocity, &mut x);
        let mut y = vec![0.0; self.n_equations];
        self.multiply(&x, &mut y, &mut Vec::new());
        let num: f64 = y.iter().zip(&rhs).map(|(a, b)| (a - b) * (a - b)).sum();
        let den: f64 = rhs.iter().map(|b| b * b).sum();
        if den > 0.0 { (num / den).sqrt() } else { num.sqrt() }
    }

    /// `y = K x` with the current matrix, stored as its lower triangle
    /// (`half`: [`multiply_lower`]'s work vector).
    fn multiply(&self, x: &[f64], y: &mut [f64], half: &mut Vec<f64>) {
        multiply_lower(self.pattern.col_ptr(), self.pattern.row_idx(), &self.values, x, y, half);
    }

    /// The right-hand side with the pressure term of the AL system for
    /// pressures `p`, written into `rhs` (reused across iterations).
    fn pressure_rhs(&self, mesh: &Mesh, coeffs: &ElementCoefficients, asm: &Assembled, p: &[f64], rhs: &mut Vec<f64>) {
        rhs.clone_from(&asm.rhs_base);
        for (e, eqs) in self.element_eqs.iter().enumerate() {
            let (hx, hz) = mesh.element_size(e);
            let g = hx * hz * (asm.keep[e] * p[e] + asm.kappa[e] * coeffs.bulk_source[e]);
            if g == 0.0 {
                continue;
            }
            for (&q, bi) in eqs.iter().zip(divergence_operator(hx, hz)) {
                if q != SKIP {
                    rhs[q as usize] += g * bi;
                }
            }
        }
    }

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

    /// Numeric factorisation of the current matrix into the buffers of the
    /// symbolic analysis; its time is added to `stats`.
    fn factorise(&mut self, stats: &mut StokesStats) -> Result<(), StokesError> {
        let t = Instant::now();
        self.factored_values.clear();
        match &mut self.factorisation {
            Some(f) => f.factorise(&self.symbolic, &self.values, &mut self.l_values)?,
            None => self.factorise_with_faer()?,
        }
        self.factored_values.clone_from(&self.values);
        self.served = 0;
        self.work.factorisations += 1;
        stats.factorisation_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// `v ← K₀⁻¹ v` with the factor: the two-part substitution
    /// ([`substitution`]), or faer's solve for a simplicial factor.
    fn solve_with_factor(&mut self, v: &mut [f64]) {
        self.work.factor_passes += 2;
        match &mut self.substitution {
            Some(sub) => sub.solve_in_place(&self.symbolic, &self.l_values, v),
            None => self.solve_with_faer(v),
        }
    }

    /// The forward half of CG's preconditioner `z = K₀⁻¹ r`, `y = L⁻¹ P r`
    /// ([`Substitution::forward_in_place`]); returns `rᵀ z = ‖y‖²`. CG stops
    /// on that number, so the solve's last backward half, whose `z` only
    /// the next iteration would use, is never read. For a simplicial
    /// factor (faer's solve, not split) the whole `z` is computed here, into
    /// `z`, and [`StokesSolver::precondition_backward`] has nothing left to do.
    fn precondition_forward(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        match &mut self.substitution {
            Some(sub) => {
                self.work.factor_passes += 1;
                sub.forward_in_place(&self.symbolic, &self.l_values, r)
            }
            None => {
                z.copy_from_slice(r);
                self.solve_with_factor(z);
                dot(r, z)
            }
        }
    }

    /// `z = K₀⁻¹ r` for the `r` of the last [`StokesSolver::precondition_forward`]
    /// (given the same `z`).
    fn precondition_backward(&mut self, z: &mut [f64]) {
        if let Some(sub) = &mut self.substitution {
            self.work.factor_passes += 1;
            sub.backward_into(&self.symbolic, &self.l_values, z);
        }
    }

    /// faer's own numeric factorisation of the current matrix into the
    /// factor's buffers: the fallback where [`Factorisation::new`]
    /// declines, and the tests' reference.
    fn factorise_with_faer(&mut self) -> Result<(), StokesError> {
        let a = SparseColMatRef::new(self.pattern.as_ref(), &self.values);
        let stack = MemStack::new(&mut self.workspace);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Lower,
                Default::default(),
                self.par,
                stack,
                Default::default(),
            )
            .map(|_| ())
            .map_err(|_| StokesError::NotPositiveDefinite)
    }

    /// `v ← K₀⁻¹ v` by faer's own (sequential) solve: the fallback for a
    /// simplicial factor, and the tests' reference.
    fn solve_with_faer(&mut self, v: &mut [f64]) {
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        let stack = MemStack::new(&mut self.workspace);
        let mat = MatMut::from_column_major_slice_mut(v, self.n_equations, 1);
        llt.solve_in_place_with_conj(Conj::No, mat, self.par, stack);
    }

    /// Solves `K x = b` by conjugate gradients preconditioned with the
    /// factor of an earlier matrix ([`FactorReuse`]), from the free
    /// components of `start` (the last velocity: the previous iterate or
    /// step; `correction`: a later solve of the pressure iteration). The
    /// solution is left in `self.cg.x`; returns the iterations and whether
    /// they reached the tolerance within `max_iterations`.
    ///
    /// The stopping test uses the preconditioned residual
    /// `rᵀz = rᵀ K₀⁻¹ r`, which for `K₀ ≈ K` is the squared energy norm of
    /// the error, against `bᵀ x = xᵀ K x` at the iterate, the squared energy
    /// norm of the solution: a relative error in the norm the problem
    /// minimises.
    fn conjugate_gradients(
        &mut self,
        b: &[f64],
        start: &[f64],
        max_iterations: usize,
        correction: bool,
    ) -> (usize, bool) {
        let n = self.n_equations;
        let mut cg = std::mem::take(&mut self.cg);
        for v in [&mut cg.x, &mut cg.r, &mut cg.z, &mut cg.p, &mut cg.q] {
            v.resize(n, 0.0);
        }
        self.free_components(start, &mut cg.x);
        // r = b − K x, z = K₀⁻¹ r, p = z.
        self.multiply(&cg.x, &mut cg.q, &mut cg.half);
        for ((r, &bi), &kx) in cg.r.iter_mut().zip(b).zip(&cg.q) {
            *r = bi - kx;
        }
        let mut rz = self.precondition_forward(&cg.r, &mut cg.z);
        // Converged when the error is small against the solution, in the
        // energy norm (`xᵀ K x = bᵀ x` at the iterate: no extra triangular
        // solve), and, for a `correction` (the pressure iteration's later
        // solves, which change the velocity by little), against the
        // start's too: a test against the solution alone would accept the
        // start there and stall the iteration. A first solve whose start
        // already passes (a matrix changed by round-off) takes no iteration.
        //
        // The solution's energy is judged against no less than a millionth
        // of the largest this solver has seen (a thousandth of its norm):
        // once a flow has stopped (unloading, relaxation at rest) its
        // velocity is round-off, which no tolerance relative to itself
        // can resolve, as the divergence scale does in the pressure
        // iteration.
        let reuse = self.settings.reuse;
        let (tol2, rz0) = (reuse.tolerance.powi(2), rz);
        let reduction2 = if correction {
            reuse.reduction.powi(2)
        } else {
            f64::INFINITY
        };
        let floor = 1e-6 * self.energy_reference;
        let converged = |rz: f64, x: &[f64]| rz <= tol2 * dot(b, x).max(floor) && rz <= reduction2 * rz0;
        let mut result = None;
        if rz == 0.0 || (!correction && converged(rz, &cg.x)) {
            result = Some(0); // the start solves it (or b = 0)
        } else {
            self.precondition_backward(&mut cg.z);
            cg.p.copy_from_slice(&cg.z);
        }
        let mut k = 0;
        while result.is_none() && k < max_iterations {
            k += 1;
            self.multiply(&cg.p, &mut cg.q, &mut cg.half);
            let pq = dot(&cg.p, &cg.q);
            if pq.is_nan() || pq <= 0.0 {
                break; // not positive definite along p: let the factorisation judge
            }
            let alpha = rz / pq;
            for i in 0..n {
                cg.x[i] += alpha * cg.p[i];
                cg.r[i] -= alpha * cg.q[i];
            }
            let rz_new = self.precondition_forward(&cg.r, &mut cg.z);
            if converged(rz_new, &cg.x) {
                result = Some(k);
                break;
            }
            if k == max_iterations {
                break; // over the budget: the next direction is not needed
            }
            self.precondition_backward(&mut cg.z);
            let beta = rz_new / rz;
            rz = rz_new;
            for (p, &z) in cg.p.iter_mut().zip(&cg.z) {
                *p = z + beta * *p;
            }
        }
        self.energy_reference = self.energy_reference.max(dot(b, &cg.x));
        self.cg = cg;
        match result {
            Some(iterations) => (iterations, true),
            None => (k, false),
        }
    }

    /// The free components of a nodal field, in equation order (the
    /// inverse of [`StokesSolver::scatter_velocity`] on them).
    fn free_components(&self, velocity: &[f64], x: &mut [f64]) {
        for (g, &q) in self.equation.iter().enumerate() {
            if q != SKIP {
                x[q as usize] = velocity[g];
            }
        }
    }

    /// Writes the solution vector and the prescribed values into the nodal field.
    fn scatter_velocity(&self, mesh: &Mesh, constraints: &VelocityConstraints, x: &[f64], velocity: &mut [f64]) {
        for n in 0..mesh.n_nodes() {
            let k = mesh.periodic_node(n);
            for c in 0..2 {
                let q = self.equation[2 * n + c];
                velocity[2 * n + c] = if q != SKIP {
                    x[q as usize]
                } else {
                    constraints.fixed[2 * k + c]
                        .or(constraints.fixed[2 * n + c])
                        .unwrap_or(0.0)
                };
            }
        }
    }
}

/// `y = K x` for `K` stored as its lower triangle (CSC): column `c` adds
/// `K[r][c] x[c]` to `y[r]` and `K[r][c] x[r]` to `y[c]` for `r > c`.
///
/// The columns are cut in two at half the entries; each half accumulates
/// into its own vector (`y` and `half`, kept by the caller between
/// products; on two threads from [`PARALLEL_PRODUCT_ENTRIES`] entries), and
/// `y` is their sum. The cut depends on the pattern alone, so
/// the result is the same on one thread or two. At 128² a product is read
/// some nine times a step in CG's iterations and residuals.
fn multiply_lower(col_ptr: &[u32], row_idx: &[u32], values: &[f64], x: &[f64], y: &mut [f64], half: &mut Vec<f64>) {
    let n = x.len();
    let nnz = col_ptr[n] as usize;
    let cut = col_ptr.partition_point(|&p| (p as usize) < nnz / 2).min(n);
    let columns = |range: std::ops::Range<usize>, y: &mut [f64]| {
        y.iter_mut().for_each(|v| *v = 0.0);
        for c in range {
            let range = col_ptr[c] as usize..col_ptr[c + 1] as usize;
            let (xc, mut yc) = (x[c], 0.0);
            for (&r, &v) in row_idx[range.clone()].iter().zip(&values[range]) {
                let r = r as usize;
                if r != c {
                    y[r] += v * xc;
                    yc += v * x[r];
                } else {
                    yc += v * xc;
                }
            }
            y[c] += yc;
        }
    };
    half.resize(n, 0.0);
    if nnz >= PARALLEL_PRODUCT_ENTRIES {
        rayon::join(|| columns(0..cut, y), || columns(cut..n, half));
    } else {
        columns(0..cut, y);
        columns(cut..n, half);
    }
    for (a, b) in y.iter_mut().zip(half.iter()) {
        *a += b;
    }
}

/// Lower-triangle entries from which [`multiply_lower`] uses two threads.
const PARALLEL_PRODUCT_ENTRIES: usize = 50_000;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Geometric nested dissection of the node grid (George 1973): split the
/// longer side of a node box at its middle node line, order the two halves
/// recursively, then the separator. On a 2-D grid of `n` nodes this gives
/// `O(n log n)` fill and `O(n^1.5)` factorisation flops, the optimum for
/// direct solvers, and measured here it beats AMD (see the README's
/// performance section). With periodic x, node column 0 (which touches
/// both ends) is the first separator. Returns `(fwd, inv)` over equations:
/// `fwd[new] = old`.
fn nested_dissection(mesh: &Mesh, equation: &[u32], n_equations: usize) -> (Vec<u32>, Vec<u32>) {
    fn split(i0: usize, i1: usize, j0: usize, j1: usize, out: &mut Vec<(usize, usize)>) {
        let (w, h) = (i1 - i0, j1 - j0);
        if w == 0 || h == 0 {
            return;
        }
        if w * h <= 16 {
            for j in j0..j1 {
                for i in i0..i1 {
                    out.push((i, j));
                }
            }
            return;
        }
        if w >= h {
            let m = i0 + w / 2;
            split(i0, m, j0, j1, out);
            split(m + 1, i1, j0, j1, out);
            for j in j0..j1 {
                out.push((m, j));
            }
        } else {
            let m = j0 + h / 2;
            split(i0, i1, j0, m, out);
            split(i0, i1, m + 1, j1, out);
            for i in i0..i1 {
                out.push((i, m));
            }
        }
    }
    let mut order = Vec::with_capacity(mesh.n_nodes());
    if mesh.periodic_x {
        split(1, mesh.nx, 0, mesh.nz + 1, &mut order);
        for j in 0..=mesh.nz {
            order.push((0, j));
        }
    } else {
        split(0, mesh.nx + 1, 0, mesh.nz + 1, &mut order);
    }
    let mut fwd = Vec::with_capacity(n_equations);
    for (i, j) in order {
        let n = mesh.node(i, j);
        for c in 0..2 {
            let q = equation[2 * n + c];
            if q != SKIP {
                fwd.push(q);
            }
        }
    }
    debug_assert_eq!(fwd.len(), n_equations);
    let mut inv = vec![0u32; n_equations];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old as usize] = new as u32;
    }
    (fwd, inv)
}

/// The element's nodal velocities `[u0, w0, …, u3, w3]`.
#[inline]
pub fn element_values(mesh: &Mesh, velocity: &[f64], e: usize) -> [f64; 8] {
    let nodes = mesh.element_field_nodes(e);
    let mut u = [0.0; 8];
    for a in 0..4 {
        let k = nodes[a];
        u[2 * a] = velocity[2 * k];
        u[2 * a + 1] = velocity[2 * k + 1];
    }
    u
}

#[inline]
fn dot8(a: &[f64; 8], b: &[f64; 8]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Element-mean divergence operator `b` with `ḋ_e = b · u_e`:
/// `(1/|Ω|) ∫ ∂N_a/∂x dΩ = ξ_a/(2 h_x)` and `(1/|Ω|) ∫ ∂N_a/∂z dΩ = η_a/(2 h_z)`.
#[inline]
pub fn divergence_operator(hx: f64, hz: f64) -> [f64; 8] {
    let mut b = [0.0; 8];
    for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
        b[2 * a] = xa / (2.0 * hx);
        b[2 * a + 1] = ea / (2.0 * hz);
    }
    b
}

/// Velocity-gradient magnitude `|∇u|` at the element centre: the scale of
/// the divergence tolerance. It includes the spin, so a rigid rotation
/// (zero strain rate) still has a scale.
#[inline]
fn centre_strain_rate(hx: f64, hz: f64, u: &[f64; 8]) -> f64 {
    let (mut dudx, mut dudz, mut dwdx, mut dwdz) = (0.0, 0.0, 0.0, 0.0);
    for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
        let dx = xa / (2.0 * hx);
        let dz = ea / (2.0 * hz);
        dudx += dx * u[2 * a];
        dudz += dz * u[2 * a];
        dwdx += dx * u[2 * a + 1];
        dwdz += dz * u[2 * a + 1];
    }
    (dudx * dudx + dudz * dudz + dwdx * dwdx + dwdz * dwdz).sqrt()
}

/// Adds one particle's weighted viscosity `w η` at local `(ξ, η)` to the
/// element moments `{1, ξ, η, ξ², η², ξη}` of [`element_stiffness`].
#[inline]
pub fn add_viscosity_moments(m: &mut [f64; 6], w_eta: f64, xi: f64, eta: f64) {
    m[0] += w_eta;
    m[1] += w_eta * xi;
    m[2] += w_eta * eta;
    m[3] += w_eta * xi * xi;
    m[4] += w_eta * eta * eta;
    m[5] += w_eta * xi * eta;
}

/// The viscous element matrix from the particle moments
/// `M = Σ_p w_p η_p {1, ξ, η, ξ², η², ξη}`.
///
/// Derivation. On a rectangle `∂N_a/∂x = X_a(η) = ξ_a (1 + η_a η)/(2 h_x)` and
/// `∂N_a/∂z = Z_a(ξ) = η_a (1 + ξ_a ξ)/(2 h_z)`. With `δ = D_xx − D_zz`,
/// `γ = 2 D_xz`, the bilinear form `∫ 2η D̂(u):D̂(v) = ∫ η (δ_u δ_v + γ_u γ_v)`
/// has blocks
///
/// ```text
///   K[(a,x),(b,x)] = K[(a,z),(b,z)] = Σ w η (X_a X_b + Z_a Z_b)
///   K[(a,x),(b,z)] = Σ w η (Z_a X_b − X_a Z_b)
/// ```
///
/// and `Σ w η X_a X_b = ξ_a ξ_b/(4h_x²) (M_1 + (η_a+η_b) M_η + η_a η_b M_ηη)`,
/// `Σ w η Z_a Z_b = η_a η_b/(4h_z²) (M_1 + (ξ_a+ξ_b) M_ξ + ξ_a ξ_b M_ξξ)`,
/// `Σ w η X_a Z_b = ξ_a η_b/(4h_x h_z) (M_1 + η_a M_η + ξ_b M_ξ + η_a ξ_b M_ξη)`.
/// So the particle pass only accumulates six numbers per element (docs/design.md §4).
pub fn element_stiffness(hx: f64, hz: f64, m: &[f64; 6]) -> [f64; 64] {
    let [m1, mx, me, mxx, mee, mxe] = *m;
    let mut xx = [[0.0; 4]; 4];
    let mut zz = [[0.0; 4]; 4];
    let mut xz = [[0.0; 4]; 4];
    for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
        for (b, &(xb, eb)) in LOCAL_NODES.iter().enumerate() {
            xx[a][b] = xa * xb / (4.0 * hx * hx) * (m1 + (ea + eb) * me + ea * eb * mee);
            zz[a][b] = ea * eb / (4.0 * hz * hz) * (m1 + (xa + xb) * mx + xa * xb * mxx);
            xz[a][b] = xa * eb / (4.0 * hx * hz) * (m1 + ea * me + xb * mx + ea * xb * mxe);
        }
    }
    let mut k = [0.0; 64];
    for a in 0..4 {
        for b in 0..4 {
            let s = xx[a][b] + zz[a][b];
            k[8 * (2 * a) + 2 * b] = s;
            k[8 * (2 * a + 1) + 2 * b + 1] = s;
            // (a,x),(b,z): Σ w η (Z_a X_b − X_a Z_b) = xz[b][a] − xz[a][b]
            let c = xz[b][a] - xz[a][b];
            k[8 * (2 * a) + 2 * b + 1] = c;
            k[8 * (2 * b + 1) + 2 * a] = c;
        }
    }
    k
}

/// The solver's one piece of state across solves, for checkpoints
/// ([`crate::checkpoint`]); the rest is the mesh's pattern and the factor,
/// rebuilt.
impl StokesSolver {
    /// Largest element velocity gradient of any solve so far (the scale of
    /// the divergence tolerance).
    pub fn rate_reference(&self) -> f64 {
        self.rate_reference
    }
    pub fn set_rate_reference(&mut self, rate: f64) {
        self.rate_reference = rate;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant pressure is free in a closed box (every boundary node's
    /// normal velocity fixed), with or without periodic sides, and is not
    /// once one side is open.
    #[test]
    fn a_constant_pressure_is_free_only_in_a_closed_box() {
        let closed = |periodic: bool, open_right: bool| {
            let (nx, nz) = (8, 6);
            let mesh = Mesh::uniform(nx, nz, [0.0, 2.0], [0.0, 1.0], periodic);
            let mut constraints = VelocityConstraints::free(&mesh);
            for j in 0..=nz {
                for i in 0..=nx {
                    let node = mesh.node(i, j);
                    if !periodic && (i == 0 || (i == nx && !open_right)) {
                        constraints.fixed[2 * node] = Some(0.0);
                    }
                    if j == 0 || j == nz {
                        constraints.fixed[2 * node + 1] = Some(0.0);
                    }
                }
            }
            let solver = StokesSolver::new(&mesh, &constraints).expect("solver");
            solver.constant_pressure_is_free(&mesh)
        };
        assert!(closed(false, false));
        assert!(closed(true, false));
        assert!(!closed(false, true));
    }

    /// The guess against the closed form: a pressure quadratic in time,
    /// `p(t) = 1 + 2t + t²/2`, at unequal times 0, 0.1, 0.3 is
    /// extrapolated to t = 0.35 exactly (1.76125; its rates 2.05 and 2.2
    /// are within a factor of two); an element that jumped in the last
    /// step, one whose rates differ in sign, one whose rate fell by more
    /// than half, and one that did not change keep their last pressure.
    #[test]
    fn pressure_history_extrapolates_smooth_elements_only() {
        let p = |t: f64| 1.0 + 2.0 * t + 0.5 * t * t;
        let mut history = PressureHistory::default();
        for (t, values) in [
            (0.0, [p(0.0), 0.0, 0.0, 0.0, 3.0]),
            (0.1, [p(0.1), 0.0, 1.0, 1.0, 3.0]),
            (0.3, [p(0.3), 1.0, 0.0, 1.1, 3.0]),
        ] {
            history.record(t, &values);
        }
        let mut guess = [9.0; 5];
        assert!(history.extrapolate(0.35, &mut guess, None));
        assert!((guess[0] - 1.76125).abs() < 1e-14, "{}", guess[0]);
        assert_eq!(&guess[1..], &[1.0, 0.0, 1.1, 3.0]);

        // Not at a later time, or of another length: nothing written.
        let mut untouched = [9.0; 5];
        assert!(!history.extrapolate(0.3, &mut untouched, None));
        assert!(!history.extrapolate(0.35, &mut [9.0; 4], None));
        assert_eq!(untouched, [9.0; 5]);

        // A fourth point drops the first; an event drops those before it.
        history.record(0.4, &[p(0.4), 1.0, 0.0, 1.1, 3.0]);
        let times: Vec<f64> = history.points.iter().map(|(t, _)| *t).collect();
        assert_eq!(times, [0.1, 0.3, 0.4]);
        history.keep_from(0.3);
        assert_eq!(history.points.len(), 2);
        assert!(!history.extrapolate(0.5, &mut untouched, None), "two points: no guess");
        assert_eq!(untouched, [9.0; 5]);
    }

    /// The moment form equals direct particle quadrature of `Bᵀ C B`.
    #[test]
    fn moments_match_direct_quadrature() {
        let (hx, hz) = (0.3, 0.7);
        let pts = [
            (-0.3, 0.2, 1.5, 2.0),
            (0.5, -0.6, 0.7, 1.0),
            (0.9, 0.9, 0.2, 5.0),
            (-0.8, -0.1, 0.4, 0.3),
        ];
        let mut m = [0.0; 6];
        let mut direct = [0.0; 64];
        for &(xi, et, w, eta) in &pts {
            let we = w * eta;
            add_viscosity_moments(&mut m, we, xi, et);
            // rows of B for (δ, γ): δ = Σ X_a u_a − Z_a w_a, γ = Σ Z_a u_a + X_a w_a
            let mut bd = [0.0; 8];
            let mut bg = [0.0; 8];
            for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                let x = xa * (1.0 + ea * et) / (2.0 * hx);
                let z = ea * (1.0 + xa * xi) / (2.0 * hz);
                bd[2 * a] = x;
                bd[2 * a + 1] = -z;
                bg[2 * a] = z;
                bg[2 * a + 1] = x;
            }
            for i in 0..8 {
                for j in 0..8 {
                    direct[8 * i + j] += we * (bd[i] * bd[j] + bg[i] * bg[j]);
                }
            }
        }
        let k = element_stiffness(hx, hz, &m);
        for i in 0..64 {
            assert!(
                (k[i] - direct[i]).abs() < 1e-12 * (1.0 + direct[i].abs()),
                "{i}: {} {}",
                k[i],
                direct[i]
            );
        }
    }

    /// A solver for an `nx × nz` box (free slip, or periodic in x with a
    /// fixed base and top), its matrix assembled from a viscosity that
    /// varies by `contrast` between elements, and factorised.
    fn factorised_box(nx: usize, nz: usize, periodic: bool, contrast: f64) -> StokesSolver {
        let mesh = Mesh::uniform(nx, nz, [0.0, 2.0], [0.0, 1.0], periodic);
        let mut constraints = VelocityConstraints::free(&mesh);
        for j in 0..=nz {
            for i in 0..=nx {
                let node = mesh.node(i, j);
                if !periodic && (i == 0 || i == nx) {
                    constraints.fixed[2 * node] = Some(0.0);
                }
                if j == 0 || j == nz {
                    constraints.fixed[2 * node + 1] = Some(0.0);
                    if periodic && j == 0 {
                        constraints.fixed[2 * node] = Some(0.0);
                    }
                }
            }
        }
        let mut coeffs = ElementCoefficients::zeros(mesh.n_elements());
        for e in 0..mesh.n_elements() {
            let (hx, hz) = mesh.element_size(e);
            let eta = contrast.powf(((e * 7919) % 101) as f64 / 100.0);
            add_viscosity_moments(&mut coeffs.viscosity_moments[e], hx * hz * eta, 0.2, -0.1);
        }
        let mut solver = StokesSolver::new(&mesh, &constraints).expect("solver");
        solver.assemble(&mesh, &constraints, &coeffs);
        solver.factorise(&mut StokesStats::default()).expect("factor");
        solver
    }

    /// The grids the factorisation and the substitution are checked on
    /// against faer: `(nx, nz, periodic, viscosity contrast)`: free slip,
    /// periodic, a long box, contrasts to 1e6, and one too small to split.
    const GRIDS: &[(usize, usize, bool, f64)] = &[
        (2, 1, false, 1.0),
        (8, 6, false, 1e3),
        (40, 24, false, 1e6),
        (32, 8, true, 1e2),
        (96, 12, false, 1.0),
    ];

    /// `max |K (K₀⁻¹ b) − b|`: the residual of a solve with the solver's
    /// factor, in its current matrix.
    fn solve_residual(solver: &mut StokesSolver, b: &[f64]) -> f64 {
        let mut x = b.to_vec();
        solver.solve_with_factor(&mut x);
        let mut kx = vec![0.0; b.len()];
        solver.multiply(&x, &mut kx, &mut Vec::new());
        kx.iter().zip(b).fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
    }

    /// The entries of the solver's supernodal factor: each supernode's
    /// lower-triangular diagonal block and the rows below it (not the
    /// diagonal block's strict upper part, which neither factorisation uses).
    fn factor_entries(solver: &StokesSolver) -> Vec<f64> {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        let SymbolicCholeskyRaw::Supernodal(sn) = solver.symbolic.raw() else {
            panic!("supernodal");
        };
        let mut out = Vec::new();
        for s in 0..sn.n_supernodes() {
            let substitution::Supernode { w, pattern, block, .. } = substitution::supernode(sn, &solver.l_values, s);
            let ld = w + pattern.len();
            for j in 0..w {
                out.extend_from_slice(&block[j * ld + j..(j + 1) * ld]);
            }
        }
        out
    }

    /// The two-part factorisation computes faer's factor: entry by entry to
    /// round-off, on grids whose tree it splits (free slip, periodic, a long
    /// box, contrasts to 1e6, one with supernodes wide enough for the
    /// blocked kernels) and on one too small to, on one thread and on two.
    #[test]
    fn factorisation_matches_faer() {
        let pool = crate::threads::stepping_pool().expect("pool");
        for &(nx, nz, periodic, contrast) in GRIDS.iter().chain(&[(64, 64, false, 1e4)]) {
            let mut solver = factorised_box(nx, nz, periodic, contrast);
            // Two threads whatever the size (the default runs small factors on one).
            let f = solver.factorisation.as_mut().expect("supernodal");
            f.parallel_flops = 0.0;
            if nx * nz >= 64 {
                assert!(f.is_split(), "{nx}×{nz}: the tree was not split");
            }
            solver.factorise(&mut StokesStats::default()).expect("factor");
            let ours = factor_entries(&solver);
            solver.factorise_with_faer().expect("faer factorisation");
            let theirs = factor_entries(&solver);
            let scale = theirs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let d = ours.iter().zip(&theirs).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            // measured: 1.1e-15 (2 × 1) to 3.0e-13 (40 × 24, contrast 1e6)
            // of the largest entry: the penalty makes the matrix stiff, and
            // the two sum the updates in different orders
            assert!(d <= 1e-12 * scale, "{nx}×{nz}: {d:e} of {scale:e}");
            // As accurate: the residual of a solve with either factor.
            let m = solver.n_equations;
            let b: Vec<f64> = (0..m).map(|i| ((i * 53) % 97) as f64 / 97.0 - 0.5).collect();
            let with_faer = solve_residual(&mut solver, &b);
            solver.factorise(&mut StokesStats::default()).expect("factor");
            let with_ours = solve_residual(&mut solver, &b);
            // measured: 0.5 to 1.15 × faer's
            assert!(
                with_ours <= 2.5 * with_faer,
                "{nx}×{nz}: residual {with_ours:e} against faer's {with_faer:e}"
            );
            // One thread gives the same factor to the bit.
            let f = solver.factorisation.as_mut().expect("supernodal");
            f.parallel_flops = f64::INFINITY;
            solver.factorise(&mut StokesStats::default()).expect("factor");
            assert!(ours == factor_entries(&solver), "{nx}×{nz}: one thread and two differ");
        }
        assert!(pool.current_num_threads() >= 1);
    }

    /// The two-part substitution solves the factorised system: its result
    /// equals faer's sequential solve to round-off, on grids whose tree it
    /// splits (free slip, periodic, a long box) and on one too small to.
    #[test]
    fn substitution_matches_faer_solve() {
        for &(nx, nz, periodic, contrast) in GRIDS {
            let mut solver = factorised_box(nx, nz, periodic, contrast);
            let split = solver.substitution.as_ref().expect("supernodal").is_split();
            if nx * nz >= 64 {
                assert!(split, "{nx}×{nz}: the tree was not split");
            }
            let m = solver.n_equations;
            let b: Vec<f64> = (0..m).map(|i| ((i * 37) % 101) as f64 / 101.0 - 0.3).collect();
            let mut ours = b.clone();
            solver.solve_with_factor(&mut ours);
            let mut theirs = b.clone();
            solver.solve_with_faer(&mut theirs);
            let scale = theirs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let diff = ours.iter().zip(&theirs).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            // measured: 3.2e-16 to 3.2e-15 of the largest component (the
            // most at 96 × 12)
            assert!(diff <= 1e-14 * scale, "{nx}×{nz}: {diff:e} of {scale:e}");
            // The forward half alone gives CG's stopping number
            // `bᵀ K⁻¹ b = ‖L⁻¹ P b‖²`, here against `bᵀ` faer's full solve.
            // measured: 0 to 1.05e-15 relative (the most at 40 × 24)
            let energy = solver.precondition_forward(&b, &mut vec![0.0; m]);
            let reference = dot(&b, &theirs);
            let rel = (energy - reference).abs() / reference.abs();
            assert!(
                rel <= 3e-15,
                "{nx}×{nz}: ‖L⁻¹Pb‖² {energy:e} against bᵀK⁻¹b {reference:e}"
            );
        }
    }

    /// The two-part product with the lower triangle is the matrix faer
    /// factorised: `K (K⁻¹ b) = b`, on grids below and above the size from
    /// which it uses two threads.
    #[test]
    fn product_inverts_the_solve() {
        for (nx, nz) in [(6, 4), (64, 48)] {
            let mut solver = factorised_box(nx, nz, false, 10.0);
            let parallel = solver.matrix_nnz() >= PARALLEL_PRODUCT_ENTRIES;
            assert_eq!(parallel, nx > 6, "{nx}×{nz}: {} entries", solver.matrix_nnz());
            let m = solver.n_equations;
            let b: Vec<f64> = (0..m).map(|i| ((i * 53) % 97) as f64 / 97.0 - 0.5).collect();
            let scale = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let diff = solve_residual(&mut solver, &b);
            // measured: 4.8e-12 at 6 × 4 and 2.0e-11 at 64 × 48 of the
            // largest entry of b (the penalty, 1e4 × the viscosity, makes
            // K stiff)
            assert!(diff <= 6e-11 * scale, "{nx}×{nz}: {diff:e}");
        }
    }

    /// A matrix that is not positive definite is refused, not factorised
    /// (nor a panic), wherever the bad entry sits: a negative, an infinite
    /// or a NaN diagonal entry in a narrow supernode (the scalar loops), in
    /// a wide one (faer's blocked kernels) and in the root separator's.
    #[test]
    fn factorisation_refuses_what_is_not_positive_definite() {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        let mut solver = factorised_box(40, 24, false, 10.0);
        let SymbolicCholeskyRaw::Supernodal(sn) = solver.symbolic.raw() else {
            panic!("supernodal");
        };
        let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
        let width = |s: usize| (end[s] - begin[s]) as usize;
        let n_super = sn.n_supernodes();
        let narrow = (0..n_super)
            .find(|&s| width(s) < factorisation::DENSE_KERNEL_WIDTH)
            .expect("a narrow supernode");
        let wide = (0..n_super - 1)
            .find(|&s| width(s) >= factorisation::DENSE_KERNEL_WIDTH)
            .expect("a wide supernode");
        let root = n_super - 1;
        assert!(width(root) >= factorisation::DENSE_KERNEL_WIDTH);
        let columns: Vec<usize> = [narrow, wide, root].iter().map(|&s| begin[s] as usize).collect();
        let fwd: Vec<usize> = solver
            .symbolic
            .perm()
            .expect("ordering")
            .arrays()
            .0
            .iter()
            .map(|&i| i as usize)
            .collect();
        let good = solver.values.clone();
        for permuted in columns {
            let c = fwd[permuted];
            // The diagonal is the first entry of its column (rows ascending, r ≥ c).
            let k = solver.pattern.col_ptr()[c] as usize;
            assert_eq!(solver.pattern.row_idx()[k] as usize, c);
            for bad in [-1.0, f64::INFINITY, f64::NAN] {
                solver.values.clone_from(&good);
                solver.values[k] = bad * good[k].abs();
                let result = solver.factorise(&mut StokesStats::default());
                assert!(
                    matches!(result, Err(StokesError::NotPositiveDefinite)),
                    "column {permuted} set to {bad}: {result:?}"
                );
            }
        }
        solver.values.clone_from(&good);
        solver.factorise(&mut StokesStats::default()).expect("the good matrix");
    }

    /// Seconds per call of `f` over `reps` calls (the timing tests' unit).
    fn per_call(reps: usize, mut f: impl FnMut()) -> f64 {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        t.elapsed().as_secs_f64() / reps as f64
    }

    /// Times the two-part factorisation against faer's:
    /// `cargo test --release --lib factorisation_timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn factorisation_timing() {
        let pool = crate::threads::stepping_pool().expect("pool");
        for (nx, nz) in [(16, 16), (32, 32), (64, 64), (128, 64), (128, 128), (256, 256)] {
            let mut solver = factorised_box(nx, nz, false, 1e3);
            let reps = if nx >= 256 { 3 } else { 10 };
            let m = solver.n_equations;
            let (mut v, mut kv, mut half) = (vec![1.0; m], vec![0.0; m], Vec::new());
            // best of alternating rounds: two threads, one thread, faer, a CG
            // iteration (a substitution and a product)
            let mut best = [f64::MAX; 4];
            for _ in 0..5 {
                for (k, threshold) in [0.0, f64::INFINITY].into_iter().enumerate() {
                    solver.factorisation.as_mut().expect("supernodal").parallel_flops = threshold;
                    let t = per_call(reps, || solver.factorise(&mut StokesStats::default()).expect("factor"));
                    best[k] = best[k].min(t);
                }
                let t = per_call(reps, || solver.factorise_with_faer().expect("faer factorisation"));
                best[2] = best[2].min(t);
                let t = per_call(4 * reps, || {
                    solver.multiply(&v, &mut kv, &mut half);
                    v.copy_from_slice(&kv);
                    solver.solve_with_factor(&mut v);
                });
                best[3] = best[3].min(t);
            }
            let flops = solver.factor_flops();
            let rate = |t: f64| format!("{:.3} ms ({:.1} GFLOP/s)", t * 1e3, flops / t / 1e9);
            println!(
                "{nx}×{nz}: two threads {}, one thread {}, faer {}; CG iteration {:.3} ms ({:.1} per factorisation, F/nnz(L) {:.0}); {} threads",
                rate(best[0]),
                rate(best[1]),
                rate(best[2]),
                best[3] * 1e3,
                best[0] / best[3],
                flops / solver.factor_nnz() as f64,
                pool.current_num_threads()
            );
        }
    }

    /// Times the substitution against faer's solve:
    /// `cargo test --release --lib substitution_timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn substitution_timing() {
        let pool = crate::threads::stepping_pool().expect("pool");
        for n in [32, 64, 128, 256] {
            let mut solver = factorised_box(n, n, false, 1.0);
            let m = solver.n_equations;
            let mut v: Vec<f64> = (0..m).map(|i| (i % 7) as f64).collect();
            let reps = if n >= 256 { 10 } else { 40 };
            // best of alternating rounds: two threads, one thread, faer, two
            // threads without prefetching
            let mut best = [f64::MAX; 4];
            let prefetch = solver.substitution.as_ref().expect("supernodal").prefetch_ahead;
            for _ in 0..5 {
                for (k, threshold, ahead) in [(0, 0, prefetch), (1, usize::MAX, prefetch), (3, 0, 0)] {
                    let sub = solver.substitution.as_mut().expect("supernodal");
                    (sub.parallel_entries, sub.prefetch_ahead) = (threshold, ahead);
                    best[k] = best[k].min(per_call(reps, || solver.solve_with_factor(&mut v)));
                }
                best[2] = best[2].min(per_call(reps, || solver.solve_with_faer(&mut v)));
            }
            // a solve: a forward and a back pass
            let bytes = 2.0 * crate::bench::FACTOR_PASS_BYTES_PER_ENTRY * solver.factor_nnz() as f64;
            let rate = |t: f64| format!("{:.3} ms ({:.1} GB/s)", t * 1e3, bytes / t / 1e9);
            println!(
                "{n}²: two threads {}, one thread {}, faer {}; without prefetching {} ({} B ahead); {} threads in the pool",
                rate(best[0]),
                rate(best[1]),
                rate(best[2]),
                rate(best[3]),
                prefetch,
                pool.current_num_threads()
            );
        }
    }
}
