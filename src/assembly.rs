//! The particle pass: particle-quadrature element integrals (paper eq. 19).
//!
//! One pass over the (element-sorted) swarm accumulates, per element, the six
//! viscosity moments of [`crate::stokes::element_stiffness`], the body-force
//! vector `Σ_p w_p N_a(ξ_p) ρ_p g` and the element's bulk viscosity.
//!
//! The bulk viscosity of an element is the particle quadrature of
//! `∫ ξ (div u)² dΩ` with the element-mean divergence (P0 pressure), i.e. the
//! volume-weighted arithmetic mean `ξ_e = Σ w ξ / Σ w`: one incompressible
//! particle makes its element incompressible. The harmonic mean (uniform
//! pressure across the element, the soft bound) was tried first and is
//! wrong for the compression test: an element half filled with the
//! incompressible sample and half with the weak compressible background then
//! lets the sample's half lose volume, and the sample's free side lagged the
//! analytic velocity by 6 % after 50 steps at 64².
//! Elements run in parallel; each reads only its own contiguous particles.

use rayon::prelude::*;

use crate::mesh::{Mesh, shape};
use crate::rheology::MaterialTable;
use crate::stokes::ElementCoefficients;
use crate::swarm::Swarm;

/// Fills `coeffs` from the particles.
///
/// Sign convention of the force (eq. 1, 28): with gravity `g = (g_x, g_z)`
/// (for the Earth `g_z < 0`) the body force is `f = ρ g`, and eq. 18's right
/// side is `∫ N f dΩ`, so a dense particle pushes its element's nodes along
/// `g`, i.e. down.
pub fn gather_coefficients(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    gravity: [f64; 2],
    coeffs: &mut ElementCoefficients,
) {
    let n_el = mesh.n_elements();
    coeffs.viscosity_moments.resize(n_el, [0.0; 6]);
    coeffs.force.resize(n_el, [0.0; 8]);
    coeffs.bulk_compliance.resize(n_el, 0.0);
    coeffs.bulk_source.resize(n_el, 0.0);
    let ElementCoefficients {
        viscosity_moments,
        force,
        bulk_compliance,
        bulk_source,
    } = coeffs;
    viscosity_moments
        .par_iter_mut()
        .zip(force.par_iter_mut())
        .zip(bulk_compliance.par_iter_mut().zip(bulk_source.par_iter_mut()))
        .enumerate()
        .for_each(|(e, ((m, f), (c, s)))| {
            let mut mm = [0.0; 6];
            let mut ff = [0.0; 8];
            let mut wsum = 0.0;
            let mut xisum = 0.0;
            for p in swarm.cell_start[e]..swarm.cell_start[e + 1] {
                let mat = swarm.material[p] as usize;
                let w = swarm.weight[p];
                let (xi, eta) = (swarm.xi[p], swarm.eta[p]);
                let we = w * table.viscosity[mat];
                mm[0] += we;
                mm[1] += we * xi;
                mm[2] += we * eta;
                mm[3] += we * xi * xi;
                mm[4] += we * eta * eta;
                mm[5] += we * xi * eta;
                let wr = w * table.density[mat];
                if wr != 0.0 {
                    let n = shape(xi, eta);
                    for a in 0..4 {
                        ff[2 * a] += wr * n[a] * gravity[0];
                        ff[2 * a + 1] += wr * n[a] * gravity[1];
                    }
                }
                wsum += w;
                xisum += w * table.bulk_viscosity[mat];
            }
            *m = mm;
            *f = ff;
            // Compliance 1/ξ_e; 0 (incompressible) when any particle is.
            *c = if wsum > 0.0 && xisum.is_finite() && xisum > 0.0 {
                wsum / xisum
            } else {
                0.0
            };
            *s = 0.0;
        });
}
