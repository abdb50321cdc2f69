//! The nonlinear loop of one solve: one function per scheme, as ASPECT
//! keeps one per solver scheme (`solver_schemes.cc`).
//!
//! With yield the Stokes problem is nonlinear: each particle's effective
//! viscosity `λ η_eff` depends on its trial stress, hence on the velocity
//! (paper §2.3, eq. 17; §5.2: "iterated until the velocity solution is
//! unchanged to within the error tolerance"). Every scheme works on a
//! [`NonlinearProblem`], which assembles the system at the current iterate
//! (its yield scales taken from it), measures the residual of the iterate
//! in a system, and solves a system into the iterate; the model implements
//! it ([`crate::model`]). The state `x` of the iteration is the velocity and
//! the element pressures, packed by [`StokesSolution::pack_into`].
//!
//! - [`linear`]: one solve (no material yields).
//! - [`picard`]: `x_{k+1} = G(x_k)`, `G(x)` the solution of the system the
//!   yield scales of `x` give.
//! - [`anderson`]: Picard accelerated by Anderson mixing ([`Anderson`]).
//! - [`picard_newton`]: a Picard first iterate, then Newton steps on the
//!   consistent tangent of the yield viscosity with a backtracking line
//!   search, falling back to a Picard step where the Newton direction does
//!   not reduce the residual.
//!
//! Each iteration after the first checks the residual of the last iterate in
//! the system its own yield scales give (the system the next solve uses)
//! and stops when it and the last velocity change are both below tolerance.
//!
//! # Anderson mixing
//!
//! The Picard iteration is a fixed-point map `x ↦ G(x)`. Near a yield
//! surface the map contracts slowly (its rate approaches 1 where the plastic
//! zone changes shape), which is why Picard alone stalls on hard cases
//! (Spiegelman, May & Wilson 2016).
//!
//! Anderson acceleration (Anderson 1965; Walker & Ni 2011, "type II", no
//! damping) keeps the last `m` iterates and their residuals `f = G(x) − x`,
//! and takes the combination of the `G`s whose combined residual is smallest:
//!
//! ```text
//!   γ = argmin ‖f_k − ΔF γ‖,   x_{k+1} = G(x_k) − ΔG γ,
//! ```
//!
//! with `ΔF`, `ΔG` the differences of successive residuals and maps. It
//! needs no Jacobian and no new matrix: one small least-squares problem
//! (`m × m` normal equations, regularised) per iteration. The velocity and
//! pressure blocks have different units, so each is scaled by the norm of its
//! first map value before the least-squares fit.

use std::collections::VecDeque;

use crate::error::Result;
use crate::stokes::{Assembled, StokesSolution, StokesStats};

/// What a nonlinear scheme needs from the model.
pub trait NonlinearProblem {
    /// The system at the current iterate: its yield scales, the particle
    /// pass and the assembly.
    fn assemble(&mut self) -> Assembled;
    /// The Picard–Newton system at the current iterate: the Picard system
    /// with the yield law's tangent and its right-hand side
    /// ([`crate::plasticity::newton_tangent`]).
    fn assemble_newton(&mut self) -> Assembled;
    /// Relative residual of the current iterate in `system`.
    fn residual(&mut self, system: &Assembled) -> f64;
    /// Solves `system` into the current iterate.
    fn solve(&mut self, system: &Assembled) -> Result<StokesStats>;
    /// The current iterate.
    fn iterate(&mut self) -> &mut StokesSolution;
}

/// Shortest line-search step before Picard–Newton falls back to Picard.
pub const MIN_LINE_SEARCH_STEP: f64 = 0.1;

/// Sufficient decrease of the line search (Armijo): `r(α) ≤ (1 − c α) r(0)`.
pub const ARMIJO: f64 = 1e-4;

/// One solve: no material can yield, so the problem is linear.
pub fn linear(problem: &mut impl NonlinearProblem) -> Result<(StokesStats, NonlinearStats)> {
    let system = problem.assemble();
    let stokes = problem.solve(&system)?;
    let nl = NonlinearStats {
        iterations: 1,
        converged: true,
        ..NonlinearStats::default()
    };
    Ok((stokes, nl))
}

/// Plain Picard: `x_{k+1} = G(x_k)`.
pub fn picard(
    problem: &mut impl NonlinearProblem,
    settings: &NonlinearSettings,
) -> Result<(StokesStats, NonlinearStats)> {
    let mut nl = NonlinearStats::default();
    let mut stokes = StokesStats::default();
    let mut previous = Vec::new();
    let max_it = settings.max_iterations.max(1);
    let mut system = problem.assemble();
    for it in 0..max_it {
        if it > 0 && nl.check(problem, &system, settings) {
            break;
        }
        previous.clone_from(&problem.iterate().velocity);
        stokes = picard_step(problem, &mut system, it + 1 == max_it)?;
        nl.end_iteration(it, problem.iterate(), &previous);
    }
    Ok((stokes, nl))
}

/// One evaluation of the Picard map: solves `system` into the iterate and,
/// unless it was the `last` iteration, assembles the system at the new
/// iterate (the one the next convergence check and solve use).
fn picard_step(problem: &mut impl NonlinearProblem, system: &mut Assembled, last: bool) -> Result<StokesStats> {
    let stokes = problem.solve(system)?;
    if !last {
        *system = problem.assemble();
    }
    Ok(stokes)
}

/// Anderson-accelerated Picard with `depth` previous iterates: the solve
/// gives `G(x_k)`, the mixing the next iterate.
pub fn anderson(
    problem: &mut impl NonlinearProblem,
    settings: &NonlinearSettings,
    depth: usize,
) -> Result<(StokesStats, NonlinearStats)> {
    let mut nl = NonlinearStats::default();
    let mut stokes = StokesStats::default();
    let (mut x, mut g) = (Vec::new(), Vec::new());
    let mut mixing = Anderson::new(depth, problem.iterate().velocity.len());
    let max_it = settings.max_iterations.max(1);
    let mut system = problem.assemble();
    for it in 0..max_it {
        if it > 0 && nl.check(problem, &system, settings) {
            break;
        }
        problem.iterate().pack_into(&mut x);
        stokes = problem.solve(&system)?;
        problem.iterate().pack_into(&mut g);
        problem.iterate().unpack(&mixing.next(&x, &g));
        if it + 1 < max_it {
            system = problem.assemble();
        }
        let n_vel = problem.iterate().velocity.len();
        nl.end_iteration(it, problem.iterate(), &x[..n_vel]);
    }
    Ok((stokes, nl))
}

/// Picard–Newton: a Picard first iterate, then from each iterate `x_k` the
/// Newton solution `x_N` of the tangent system, accepted at the first step
/// `α ∈ {1, 1/2, 1/4, …}` down to [`MIN_LINE_SEARCH_STEP`] with
/// `r(x_k + α (x_N − x_k)) ≤ (1 − 10⁻⁴ α) r(x_k)`; without such a step the
/// iteration takes a Picard step from `x_k`. Each trial costs a particle
/// pass and an assembly, no factorisation.
pub fn picard_newton(
    problem: &mut impl NonlinearProblem,
    settings: &NonlinearSettings,
) -> Result<(StokesStats, NonlinearStats)> {
    let mut nl = NonlinearStats::default();
    let mut stokes = StokesStats::default();
    let (mut x, mut newton) = (Vec::new(), Vec::new());
    let max_it = settings.max_iterations.max(1);
    let mut system = problem.assemble();
    for it in 0..max_it {
        if it > 0 && nl.check(problem, &system, settings) {
            break;
        }
        problem.iterate().pack_into(&mut x);
        let mut picard = true;
        if it > 0 {
            let r_k = nl.residual;
            let tangent = problem.assemble_newton();
            stokes = problem.solve(&tangent)?;
            problem.iterate().pack_into(&mut newton);
            let mut alpha = 1.0;
            loop {
                problem.iterate().unpack_between(&x, &newton, alpha);
                system = problem.assemble();
                if problem.residual(&system) <= (1.0 - ARMIJO * alpha) * r_k {
                    picard = false;
                    break;
                }
                if alpha < MIN_LINE_SEARCH_STEP {
                    break;
                }
                alpha *= 0.5;
            }
            nl.line_search.push(if picard { 0.0 } else { alpha });
            if picard {
                // No decrease along the Newton direction: a Picard step from x_k.
                problem.iterate().unpack(&x);
                system = problem.assemble();
            }
        }
        if picard {
            stokes = picard_step(problem, &mut system, it + 1 == max_it)?;
        }
        let n_vel = problem.iterate().velocity.len();
        nl.end_iteration(it, problem.iterate(), &x[..n_vel]);
    }
    Ok((stokes, nl))
}

/// How the nonlinear loop updates its iterate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NonlinearMethod {
    /// Plain Picard: `x_{k+1} = G(x_k)`.
    Picard,
    /// Anderson-accelerated Picard with `depth` previous iterates.
    Anderson { depth: usize },
    /// Picard first, then Picard–Newton steps (the consistent tangent of the
    /// yield viscosity without its pressure dependence,
    /// [`crate::plasticity::newton_tangent`]) with a backtracking line search.
    Newton,
}

impl NonlinearMethod {
    pub fn name(self) -> &'static str {
        match self {
            NonlinearMethod::Picard => "picard",
            NonlinearMethod::Anderson { .. } => "anderson",
            NonlinearMethod::Newton => "newton",
        }
    }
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

impl NonlinearStats {
    /// The convergence check at the start of an iteration after the first:
    /// the residual of the last iterate in `system` (the one its own yield
    /// scales give), recorded; true when it and the last velocity change are
    /// within tolerance.
    fn check(&mut self, problem: &mut impl NonlinearProblem, system: &Assembled, s: &NonlinearSettings) -> bool {
        self.residual = problem.residual(system);
        self.residuals.push(self.residual);
        self.converged = self.velocity_change <= s.velocity_tolerance && self.residual <= s.residual_tolerance;
        self.converged
    }

    /// Records iteration `it`'s velocity change from `previous`.
    fn end_iteration(&mut self, it: usize, iterate: &StokesSolution, previous: &[f64]) {
        self.iterations = it + 1;
        self.velocity_change = iterate.velocity_change(previous);
        if it > 0 {
            self.changes.push(self.velocity_change);
        }
    }
}

/// The Anderson mixing history of one nonlinear solve.
#[derive(Clone, Debug)]
pub struct Anderson {
    depth: usize,
    /// Scale of each block (velocity, pressure): `1/‖G‖` at the first call.
    scale: Option<(f64, f64)>,
    /// Length of the velocity block.
    split: usize,
    /// Previous (scaled) residuals and maps.
    f: VecDeque<Vec<f64>>,
    g: VecDeque<Vec<f64>>,
}

impl Anderson {
    /// Mixing for states whose first `split` entries are the velocity block.
    pub fn new(depth: usize, split: usize) -> Self {
        Anderson {
            depth: depth.max(1),
            scale: None,
            split,
            f: VecDeque::new(),
            g: VecDeque::new(),
        }
    }

    /// Forgets the history (a restart), keeping the scaling.
    pub fn restart(&mut self) {
        self.f.clear();
        self.g.clear();
    }

    /// The next iterate from the current one `x` and its map value `g`
    /// (plain Picard while the history is empty).
    pub fn next(&mut self, x: &[f64], g: &[f64]) -> Vec<f64> {
        let split = self.split;
        let (sv, sp) = *self.scale.get_or_insert_with(|| {
            let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
            let inv = |n: f64| if n > 0.0 { 1.0 / n } else { 1.0 };
            (inv(norm(&g[..split])), inv(norm(&g[split..])))
        });
        let s = |i: usize| if i < split { sv } else { sp };
        let f: Vec<f64> = (0..x.len()).map(|i| s(i) * (g[i] - x[i])).collect();
        let gs: Vec<f64> = (0..x.len()).map(|i| s(i) * g[i]).collect();
        let m = self.f.len();
        let mut out: Vec<f64> = g.to_vec();
        if m > 0 {
            // ΔF_j = f_{j+1} − f_j over the stored residuals and the new one.
            let df: Vec<Vec<f64>> = (0..m)
                .map(|j| {
                    let next = if j + 1 < m { &self.f[j + 1] } else { &f };
                    next.iter().zip(&self.f[j]).map(|(a, b)| a - b).collect()
                })
                .collect();
            let dg: Vec<Vec<f64>> = (0..m)
                .map(|j| {
                    let next = if j + 1 < m { &self.g[j + 1] } else { &gs };
                    next.iter().zip(&self.g[j]).map(|(a, b)| a - b).collect()
                })
                .collect();
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
            let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
            let mut b = nalgebra::DVector::<f64>::zeros(m);
            for i in 0..m {
                for j in 0..=i {
                    let v = dot(&df[i], &df[j]);
                    a[(i, j)] = v;
                    a[(j, i)] = v;
                }
                b[i] = dot(&df[i], &f);
            }
            // Tikhonov regularisation relative to the largest diagonal keeps
            // nearly dependent differences from blowing γ up.
            let reg = 1e-10 * (0..m).map(|i| a[(i, i)]).fold(0.0, f64::max);
            for i in 0..m {
                a[(i, i)] += reg;
            }
            if let Some(gamma) = a.cholesky().map(|c| c.solve(&b))
                && gamma.iter().all(|v| v.is_finite())
            {
                for (j, dgj) in dg.iter().enumerate() {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o -= gamma[j] * dgj[i] / s(i);
                    }
                }
            } else {
                self.restart();
            }
        }
        self.f.push_back(f);
        self.g.push_back(gs);
        while self.f.len() > self.depth {
            self.f.pop_front();
            self.g.pop_front();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slowly contracting linear map `G(x) = A x + b` (rates 0.99, 0.9, 0.5):
    /// Picard needs ~1400 iterations to 1e-6, Anderson(3) is exact after the
    /// history spans the space (measured: 1e-6 in 6 iterations).
    #[test]
    fn anderson_beats_picard_on_a_slow_contraction() {
        let rates = [0.99, 0.9, 0.5, 0.95];
        let b = [1.0, -2.0, 0.5, 3.0];
        let fixed: Vec<f64> = (0..4).map(|i| b[i] / (1.0 - rates[i])).collect();
        let g = |x: &[f64]| -> Vec<f64> { (0..4).map(|i| rates[i] * x[i] + b[i]).collect() };
        let err = |x: &[f64]| -> f64 { x.iter().zip(&fixed).map(|(a, f)| (a - f).abs()).fold(0.0, f64::max) };
        let tol = 1e-6 * fixed.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let mut x = vec![0.0; 4];
        let mut picard = 0;
        while err(&x) > tol {
            x = g(&x);
            picard += 1;
        }
        let mut aa = Anderson::new(4, 2);
        let mut x = vec![0.0; 4];
        let mut anderson = 0;
        while err(&x) > tol && anderson < 100 {
            let gx = g(&x);
            x = aa.next(&x, &gx);
            anderson += 1;
        }
        assert!(picard > 1000, "picard {picard}");
        assert!(anderson <= 8, "anderson {anderson}");
    }
}
