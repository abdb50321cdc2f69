//! Integration weights of the particles (the module docs of
//! [`crate::swarm`]).

use rayon::prelude::*;

use super::Swarm;
use crate::mesh::Mesh;

impl Swarm {
    /// Integration weights, element by element (module docs), written in
    /// place: each element's slice of the sorted swarm is its own.
    pub fn compute_weights(&mut self, mesh: &Mesh) {
        let mut slices: Vec<&mut [f64]> = Vec::with_capacity(mesh.n_elements());
        let mut rest = &mut self.weight[..];
        for e in 0..mesh.n_elements() {
            let (head, tail) = rest.split_at_mut(self.cell_start[e + 1] - self.cell_start[e]);
            slices.push(head);
            rest = tail;
        }
        let (cell_start, xi, eta) = (&self.cell_start, &self.xi, &self.eta);
        slices.into_par_iter().enumerate().for_each(|(e, out)| {
            let r = cell_start[e]..cell_start[e + 1];
            let (hx, hz) = mesh.element_size(e);
            element_weights_into(&xi[r.clone()], &eta[r], hx * hz, out);
        });
    }
}

/// [`element_weights`] into `out`, with the common case done without
/// allocating: the one-shot correction `w⁰(λ₀ + λ₁ξ + λ₂η)`, its 3 × 3
/// system `Σ_p w⁰ φ_p φ_pᵀ λ = (|Ω_e|, 0, 0)` (`φ = (1, ξ, η)`) solved by
/// cofactors (`λ = |Ω_e| S⁻¹ e₁`, the first column of the inverse), is
/// kept when every weight is non-negative; otherwise (a weight below the
/// floor, a degenerate layout) the general routine decides.
pub fn element_weights_into(xi: &[f64], eta: &[f64], area: f64, out: &mut [f64]) {
    let n = xi.len();
    if n >= 3 {
        let w0 = area / n as f64;
        let (mut a, mut b, mut aa, mut ab, mut bb) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&x, &y) in xi.iter().zip(eta) {
            a += x;
            b += y;
            aa += x * x;
            ab += x * y;
            bb += y * y;
        }
        let (s00, s01, s02, s11, s12, s22) = (w0 * n as f64, w0 * a, w0 * b, w0 * aa, w0 * ab, w0 * bb);
        let c0 = s11 * s22 - s12 * s12;
        let c1 = s02 * s12 - s01 * s22;
        let c2 = s01 * s12 - s02 * s11;
        let det = s00 * c0 + s01 * c1 + s02 * c2;
        let l = [area * c0 / det, area * c1 / det, area * c2 / det];
        if det > 0.0 && l.iter().all(|v| v.is_finite()) {
            let mut ok = true;
            for ((w, &x), &y) in out.iter_mut().zip(xi).zip(eta) {
                *w = w0 * (l[0] + l[1] * x + l[2] * y);
                ok &= *w >= 0.0;
            }
            if ok {
                return;
            }
        }
    }
    out.copy_from_slice(&element_weights(xi, eta, area));
}

/// Weights of one element's particles (module docs): uniform weights
/// `w⁰ = |Ω_e|/n` corrected to `w⁰(λ₀ + λ₁ξ + λ₂η)` so that constants and
/// linear functions integrate exactly. A weight that would fall below zero
/// is held at zero and the others are corrected again (a small active-set
/// iteration), which keeps the moments exact whenever the element centre
/// lies inside the particles' hull; only when it does not is the correction
/// scaled back towards the uniform weights, until every weight is at least
/// `w⁰/10`.
pub fn element_weights(xi: &[f64], eta: &[f64], area: f64) -> Vec<f64> {
    let n = xi.len();
    if n == 0 {
        return Vec::new();
    }
    let w0 = area / n as f64;
    let floor = 0.0;
    let mut held = vec![false; n];
    let mut w = vec![w0; n];
    for _ in 0..n {
        // Targets left for the free particles after the held ones.
        let mut target = nalgebra::Vector3::new(area, 0.0, 0.0);
        let mut s = nalgebra::Matrix3::<f64>::zeros();
        let mut free = 0;
        for k in 0..n {
            let phi = nalgebra::Vector3::new(1.0, xi[k], eta[k]);
            if held[k] {
                target -= floor * phi;
            } else {
                s += w0 * phi * phi.transpose();
                free += 1;
            }
        }
        let Some(lambda) = (free >= 3).then(|| s.lu().solve(&target)).flatten() else {
            break;
        };
        if !lambda.iter().all(|v| v.is_finite()) {
            break;
        }
        let mut newly_held = false;
        for k in 0..n {
            if !held[k] {
                w[k] = w0 * (lambda[0] + lambda[1] * xi[k] + lambda[2] * eta[k]);
                if w[k] < floor {
                    held[k] = true;
                    newly_held = true;
                }
            }
        }
        if !newly_held {
            return w;
        }
        for k in 0..n {
            if held[k] {
                w[k] = floor;
            }
        }
    }
    // Infeasible (or degenerate): scale the one-shot correction back until
    // every weight is at least w⁰/10; constants stay exact.
    let mut s = nalgebra::Matrix3::<f64>::zeros();
    for (&a, &b) in xi.iter().zip(eta) {
        let phi = nalgebra::Vector3::new(1.0, a, b);
        s += phi * phi.transpose();
    }
    let lambda = match s.lu().solve(&nalgebra::Vector3::new(n as f64, 0.0, 0.0)) {
        Some(l) if l.iter().all(|v| v.is_finite()) && n >= 3 => l,
        _ => nalgebra::Vector3::new(1.0, 0.0, 0.0),
    };
    let mut scale: f64 = 1.0;
    for (&a, &b) in xi.iter().zip(eta) {
        let corr = (lambda[0] - 1.0) + lambda[1] * a + lambda[2] * b;
        if 1.0 + corr < 0.1 {
            scale = scale.min(0.9 / -corr);
        }
    }
    xi.iter()
        .zip(eta)
        .map(|(&a, &b)| w0 * (1.0 + scale * ((lambda[0] - 1.0) + lambda[1] * a + lambda[2] * b)))
        .collect()
}
