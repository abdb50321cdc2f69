//! Acceleration of the Picard iteration on the effective viscosity.
//!
//! The Picard iteration is a fixed-point map `x ↦ G(x)`: the state `x` is the
//! velocity and the element pressures, `G(x)` the solution of the Stokes
//! system whose viscosities (the yield scales) come from `x`. Near a yield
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
