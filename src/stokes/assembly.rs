//! The assembly: element matrices from the particles' viscosity moments
//! plus the penalty, gathered into the lower triangle of the velocity
//! matrix; the right-hand side; the matrix product.

use rayon::prelude::*;

use super::element::{divergence_operator, element_stiffness};
use super::{Assembled, ElementCoefficients, SKIP, StokesSolution, StokesSolver, VelocityConstraints};
use crate::mesh::Mesh;

/// The entries `8 i + j` of an element matrix that the assembly keeps, in
/// that order: the lower triangle in the equation numbering (`q_i ≥ q_j`,
/// both free), the only ones the gather reads (the factorisation takes the
/// lower triangle); 36 of the 64 where the eight components are free and
/// distinct.
pub(super) fn kept_entries(q: &[u32; 8]) -> impl Iterator<Item = usize> + '_ {
    (0..64).filter(move |&f| {
        let (r, c) = (q[f / 8], q[f % 8]);
        r != SKIP && c != SKIP && r >= c
    })
}

impl StokesSolver {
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
    pub(super) fn multiply(&self, x: &[f64], y: &mut [f64], half: &mut Vec<f64>) {
        multiply_lower(self.pattern.col_ptr(), self.pattern.row_idx(), &self.values, x, y, half);
    }

    /// The right-hand side with the pressure term of the AL system for
    /// pressures `p`, written into `rhs` (reused across iterations).
    pub(super) fn pressure_rhs(
        &self,
        mesh: &Mesh,
        coeffs: &ElementCoefficients,
        asm: &Assembled,
        p: &[f64],
        rhs: &mut Vec<f64>,
    ) {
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

    /// The free components of a nodal field, in equation order (the
    /// inverse of [`StokesSolver::scatter_velocity`] on them).
    pub(super) fn free_components(&self, velocity: &[f64], x: &mut [f64]) {
        for (g, &q) in self.equation.iter().enumerate() {
            if q != SKIP {
                x[q as usize] = velocity[g];
            }
        }
    }

    /// Writes the solution vector and the prescribed values into the nodal field.
    pub(super) fn scatter_velocity(
        &self,
        mesh: &Mesh,
        constraints: &VelocityConstraints,
        x: &[f64],
        velocity: &mut [f64],
    ) {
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
pub(super) const PARALLEL_PRODUCT_ENTRIES: usize = 50_000;

/// `aᵀ b`.
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
