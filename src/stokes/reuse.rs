//! The factor and its reuse: numeric factorisation, substitution, and
//! conjugate gradients preconditioned with the factor of an earlier matrix
//! ([`FactorReuse`]).

use std::time::Instant;

use faer::dyn_stack::MemStack;
use faer::sparse::SparseColMatRef;
use faer::sparse::linalg::cholesky::LltRef;
use faer::{Conj, MatMut, Side};
use serde::{Deserialize, Serialize};

use super::assembly::dot;
use super::{StokesError, StokesSolver, StokesStats};
#[cfg(doc)]
use super::{factorisation, substitution};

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
/// matrix product) up to 256², where the factorisation ([`factorisation`])
/// runs faster on the larger fronts while the substitution falls to memory
/// speed, so the two grow alike (about four iterations a factorisation
/// from 32² to 256²). `vepic bench --timing` prints each resolution's
/// factorisations and factor passes a step with their times.
pub(super) const MIN_CG_BUDGET: usize = 4;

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
pub(super) const MAX_BACKOFF: u32 = 63;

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
pub(super) struct CgBuffers {
    pub(super) x: Vec<f64>,
    pub(super) r: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) p: Vec<f64>,
    pub(super) q: Vec<f64>,
    /// The second half's partial product of [`multiply_lower`].
    pub(super) half: Vec<f64>,
}

impl StokesSolver {
    /// CG iterations one Stokes solve may spend, less than a factorisation
    /// costs ([`FactorReuse`]): `F / (40 nnz(L))`, from [`MIN_CG_BUDGET`]
    /// to [`MAX_CG_BUDGET`].
    pub fn reuse_budget(&self) -> usize {
        let per_iteration = CG_FLOPS_PER_FACTOR_ENTRY * self.factor_nnz() as f64;
        ((self.factor_flops() / per_iteration) as usize).clamp(MIN_CG_BUDGET, MAX_CG_BUDGET)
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

    /// Numeric factorisation of the current matrix into the buffers of the
    /// symbolic analysis; its time is added to `stats`.
    pub(super) fn factorise(&mut self, stats: &mut StokesStats) -> Result<(), StokesError> {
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
    pub(super) fn solve_with_factor(&mut self, v: &mut [f64]) {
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
    pub(super) fn precondition_forward(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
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
    pub(super) fn precondition_backward(&mut self, z: &mut [f64]) {
        if let Some(sub) = &mut self.substitution {
            self.work.factor_passes += 1;
            sub.backward_into(&self.symbolic, &self.l_values, z);
        }
    }

    /// faer's own numeric factorisation of the current matrix into the
    /// factor's buffers: the fallback where [`Factorisation::new`]
    /// declines, and the tests' reference.
    pub(super) fn factorise_with_faer(&mut self) -> Result<(), StokesError> {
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
    pub(super) fn solve_with_faer(&mut self, v: &mut [f64]) {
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
    pub(super) fn conjugate_gradients(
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
}
