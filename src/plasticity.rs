//! Yield (paper §2.3, eq. 17): each particle's yield scale `λ` in the
//! nonlinear loop, and the Newton tangent of the yield law (Picard–Newton).
//!
//! # The solve's yield and the stored stress's yield
//!
//! The solve's stress is the stress over the interval `h = dt_e`,
//! `τ_trial = 2 η_eff D̂ + a τ` (the 2003 scheme), and the solve weakens a
//! particle by `λ = τ_y/|τ_trial|` where that lies above the yield stress.
//! The particle stores the smoothed stress after the step `dt ≤ dt_e`,
//! `τ_ve` ([`crate::history::update_history`]), and returns that to the
//! yield surface on its own. With `dt < dt_e` the two can differ in the
//! steps around the onset of yield: a solve that yields on `τ_ve` instead,
//! with the history stress that makes the stored value of its stress the
//! returned one, `(1 − λ)(a τ − R(W, dt/2)⁻¹ R(W, dt) k τ/φ)`, needs a
//! stress `1/φ` times the yield stress's change in the solve, and with the
//! §6 plate (φ ≈ dt/dt_e ≈ 0.01) that stopped the subduction scene's
//! self-convergence (order 0.01 where the trial stress gives 1.18) and its
//! 128 × 64 run (a non-finite velocity at step 89). What the difference
//! does to an answer is measured on a stress-driven sample
//! (`drucker_prager_free_side_…`, tests/integration/benchmarks/b6_b11_yield.rs).
//!
//! The pressure: the solve's `τ_y` takes the pressure over its interval,
//! `p_new = −ξ_eff ḋ_e + b p` at the iterate (eq. 7; the element pressure
//! where the particle carries none), as its trial stress is; the return
//! takes the pressure [`crate::history::update_history`] stores at the end
//! of the step, `p + φ_p (p_new − p)`. The return is deviatoric, so it does not move that pressure: no further
//! iteration between `p` and `τ_y(p)` is needed. With the pressure of the
//! start of the step a Drucker–Prager build-up whose pressure grows lagged
//! `τ_y` by `dt · dτ_y/dt` (3.9 % at dt = dt_e, first order); now it
//! follows its closed form ([`crate::analytic::DruckerPragerBuildup`]) to
//! round-off at any step.
//!
//! In a mixed element with a uniform-stress share the stored stress takes
//! that share ([`crate::history::update_history`]) and the prediction here
//! does not.

use rayon::prelude::*;

use crate::material::YieldLaw;
use crate::mesh::{ElementGradients, LOCAL_NODES, Location, Mesh};
use crate::rheology::{MaterialTable, strain_rate};
use crate::stokes::element::element_divergence;
use crate::stokes::{ElementCoefficients, StokesSolution};
use crate::swarm::Swarm;

/// What yield needs besides the material table: each material's yield law
/// and the viscosity floor.
#[derive(Clone, Debug, Default)]
pub struct Plasticity {
    pub laws: Vec<Option<YieldLaw>>,
    pub viscosity_floor: f64,
}

/// A yield-capable particle's state at an iterate: its scale `λ` and the
/// trial stress it was decided on (whose direction the Newton tangent
/// takes).
#[derive(Clone, Copy, Debug)]
struct YieldState {
    lambda: f64,
    stress: (f64, f64),
}

/// The pressure a particle's yield law sees: its own stored pressure where
/// it carries one, else its element's.
#[inline]
pub(crate) fn particle_pressure(swarm: &Swarm, element_pressure: &[f64], p: usize) -> f64 {
    if swarm.history.has_pressure() {
        swarm.history.pressure[p]
    } else {
        element_pressure[swarm.element[p] as usize]
    }
}

/// A yielding-capable particle's state for the velocity field of
/// `gradients` (element divergences `divergence`, empty without a pressure
/// history); `None` for materials without a yield law.
///
/// The trial stress and the pressure are the solve's over its interval:
/// `p_new = −ξ_eff ḋ_e + b p` at this iterate (module docs).
#[inline]
fn yield_state(
    gradients: &ElementGradients,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    element_pressure: &[f64],
    divergence: &[f64],
    p: usize,
) -> Option<YieldState> {
    let mat = swarm.material[p] as usize;
    let law = plasticity.laws[mat].as_ref()?;
    let e = swarm.element[p] as usize;
    let loc = Location {
        element: e,
        xi: swarm.xi[p],
        eta: swarm.eta[p],
    };
    let (dxx, dxz, _, _) = strain_rate(gradients.at(loc));
    let eta_eff = table.eta(p, mat);
    let a = table.history(p, mat);
    let h = &swarm.history;
    // τ_trial = 2 η_eff D̂ + a τ (the history as the solve uses it).
    let stress = if a != 0.0 {
        (
            2.0 * eta_eff * dxx + a * h.tau_xx[p],
            2.0 * eta_eff * dxz + a * h.tau_xz[p],
        )
    } else {
        (2.0 * eta_eff * dxx, 2.0 * eta_eff * dxz)
    };
    let pressure = if h.has_pressure() {
        let xi_eff = table.bulk_viscosity[mat];
        if xi_eff.is_finite() {
            -xi_eff * divergence[e] + table.pressure_factor[mat] * h.pressure[p]
        } else {
            element_pressure[e]
        }
    } else {
        element_pressure[e]
    };
    let ty = law.yield_stress(pressure, h.plastic_strain[p]);
    let lambda = law.scale(stress.0, stress.1, ty, eta_eff, plasticity.viscosity_floor);
    Some(YieldState { lambda, stress })
}

/// The divergences [`yield_state`] needs (none without a pressure history).
fn divergence_for_yield(mesh: &Mesh, swarm: &Swarm, velocity: &[f64]) -> Vec<f64> {
    if swarm.history.has_pressure() {
        element_divergence(mesh, velocity)
    } else {
        Vec::new()
    }
}

/// The Newton correction of the element matrices at the iterate `velocity`
/// (Picard–Newton: the yield stress's pressure dependence is left out, which
/// keeps the tangent symmetric), written into `coeffs.tangent`, and the
/// matching right-hand side added to `coeffs.force`.
///
/// Derivation. At yield a particle's stress is `τ = τ_y e/|e|` with
/// `e = 2 D̂(u) + χ/η_eff` (the trial direction, [`crate::rheology::yield_scale`])
/// and `|e| = (e_xx² + e_xz²)^{1/2}`, so with `n = e/|e|` and `η' = λ η_eff = τ_y/|e|`
/// its derivative is `dτ/du = 2η' (I − n nᵀ) B`, where `B u = (D̂_xx, D_xz)`.
/// The weak form's stress term is `∫ τ : D(v) = ∫ 2 (Bv)ᵀ τ`, so the Picard
/// matrix is `∫ 4η' BᵀB` and the Jacobian `∫ 4η' Bᵀ(I − n nᵀ)B`: each
/// yielding particle subtracts `4 η' w (Bᵀn)(Bᵀn)ᵀ`. The tangent keeps the
/// viscosity floor along `n` (the subtraction is scaled by `1 − η_floor/η'`),
/// so it stays positive definite; particles held at the floor contribute
/// none. The Newton system `J u_{k+1} + Bᵀp = f + (J − K) u_k` moves the
/// correction applied to the current iterate to the right side:
/// `+4 η' w (1 − η_floor/η') (Bᵀn) (n · B u_k)` per particle.
///
/// A pressure-dependent yield stress adds `dτ/dp = (∂τ_y/∂p) n`, the
/// coupling `G = Σ_p 2 w (∂τ_y/∂p) Bᵀn` of each element pressure into its
/// momentum equations. It is left out: with it the saddle point is not
/// symmetric, and the augmented-Lagrangian pressure iteration (which
/// reuses the symmetric factorisation of `J`) stalled at a divergence
/// residual of 1e-8 after 400 iterations on the Spiegelman case. Without
/// it the Drucker–Prager iteration converges linearly (a ratio of about
/// 0.7 per iteration there) instead of quadratically.
///
/// In an element with a uniform-stress share `θ`
/// ([`crate::particle_pass::gather_coefficients`]) the per-particle law
/// holds for its arithmetic part only, so the correction is scaled by
/// `1 − θ`; the uniform part (the harmonic mean of the `λ η_eff`) keeps its
/// Picard matrix there, and the iteration converges linearly in those
/// elements.
pub fn newton_tangent(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    solution: &StokesSolution,
    coeffs: &mut ElementCoefficients,
) {
    let (velocity, element_pressure) = (&solution.velocity[..], &solution.pressure[..]);
    let n_el = mesh.n_elements();
    coeffs.tangent.resize(n_el, [0.0; 64]);
    let floor = plasticity.viscosity_floor;
    let gradients = mesh.element_gradients(velocity);
    let uniform = &coeffs.uniform_stress;
    let divergence = divergence_for_yield(mesh, swarm, velocity);
    coeffs
        .tangent
        .par_iter_mut()
        .zip(coeffs.force.par_iter_mut())
        .enumerate()
        .for_each(|(e, (t, f))| {
            *t = [0.0; 64];
            // The element law is `(1 − θ)` arithmetic: the tangent below is
            // that share's; the uniform-stress share stays Picard.
            let arithmetic = 1.0 - uniform.get(e).map_or(0.0, |u| u.share);
            let (hx, hz) = mesh.element_size(e);
            let nodes = mesh.element_field_nodes(e);
            for p in swarm.cell_start[e]..swarm.cell_start[e + 1] {
                let Some(y) = yield_state(&gradients, swarm, table, plasticity, element_pressure, &divergence, p)
                else {
                    continue;
                };
                let (lambda, (txx, txz)) = (y.lambda, y.stress);
                let mat = swarm.material[p] as usize;
                let eta = lambda * table.eta(p, mat);
                // Tosi's composite law has no tangent here (Picard only).
                let composite = plasticity.laws[mat]
                    .as_ref()
                    .is_some_and(|l| l.composite_viscosity.is_some());
                if composite || lambda >= 1.0 || eta <= floor * (1.0 + 1e-12) {
                    continue;
                }
                let norm = (txx * txx + txz * txz).sqrt();
                let (nxx, nxz) = (txx / norm, txz / norm);
                let (xi, et) = (swarm.xi[p], swarm.eta[p]);
                let mut g = [0.0; 8];
                let mut nd = 0.0;
                for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                    let dx = xa * (1.0 + ea * et) / (2.0 * hx);
                    let dz = ea * (1.0 + xa * xi) / (2.0 * hz);
                    g[2 * a] = 0.5 * (nxx * dx + nxz * dz);
                    g[2 * a + 1] = 0.5 * (nxz * dx - nxx * dz);
                    nd += g[2 * a] * velocity[2 * nodes[a]] + g[2 * a + 1] * velocity[2 * nodes[a] + 1];
                }
                let c = 4.0 * (eta - floor) * swarm.weight[p] * arithmetic;
                for i in 0..8 {
                    for j in 0..8 {
                        t[8 * i + j] -= c * g[i] * g[j];
                    }
                    f[i] -= c * g[i] * nd;
                }
            }
        });
}

/// Each particle's yield scale `λ` for the velocity field `velocity` (1 for
/// materials without a yield law).
pub fn yield_scales(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    solution: &StokesSolution,
    out: &mut Vec<f64>,
) {
    let (velocity, element_pressure) = (&solution.velocity[..], &solution.pressure[..]);
    out.resize(swarm.len(), 1.0);
    let gradients = mesh.element_gradients(velocity);
    let divergence = divergence_for_yield(mesh, swarm, velocity);
    out.par_iter_mut().enumerate().for_each(|(p, l)| {
        *l = yield_state(&gradients, swarm, table, plasticity, element_pressure, &divergence, p)
            .map_or(1.0, |y| y.lambda);
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;
    use crate::particle_pass::gather_coefficients;
    use crate::stokes::element::element_stiffness;

    /// The element residual `R(u) = K(λ(u)) u` of one element whose
    /// particles all yield, and the element matrix plus the Newton tangent.
    fn residual_and_jacobian(u: &[f64; 8]) -> ([f64; 8], [f64; 64], [f64; 64]) {
        let mesh = Mesh::uniform(1, 1, [0.0, 1.0], [0.0, 1.0], false);
        let mut swarm = Swarm::regular(&mesh, 16, 0.3, 7);
        swarm.compute_weights(&mesh);
        swarm.history.plastic_strain = vec![0.0; swarm.len()];
        swarm.history.plastic_fraction = vec![0.0; swarm.len()];
        let mut m = Material::viscous("m", 0.0, 1.0);
        m.yield_law = Some(YieldLaw {
            cohesion: 0.1,
            friction_angle: 0.0,
            softening: None,
            composite_viscosity: None,
        });
        let table = MaterialTable::viscous(&[m.clone()]);
        let plasticity = Plasticity {
            laws: vec![m.yield_law.clone()],
            // Small: the tangent keeps the floor along n on purpose (with 1e-6
            // the difference is 4 η_floor g gᵀ, 1.5e-5 of R here).
            viscosity_floor: 1e-12,
        };
        // Nodal velocities in the mesh's field layout (nodes 0, 1, 3, 2 of
        // the 2 × 2 node grid are the element's local 0, 1, 2, 3).
        let nodes = mesh.element_field_nodes(0);
        let mut velocity = vec![0.0; 8];
        for a in 0..4 {
            velocity[2 * nodes[a]] = u[2 * a];
            velocity[2 * nodes[a] + 1] = u[2 * a + 1];
        }
        let solution = StokesSolution {
            velocity,
            pressure: vec![0.0],
        };
        let mut scale = Vec::new();
        yield_scales(&mesh, &swarm, &table, &plasticity, &solution, &mut scale);
        assert!(scale.iter().all(|&l| l < 1.0), "every particle yields");
        let mut coeffs = ElementCoefficients::zeros(1);
        gather_coefficients(&mesh, &swarm, &table, [0.0, 0.0], &scale, &mut coeffs);
        let k = element_stiffness(1.0, 1.0, &coeffs.viscosity_moments[0]);
        let mut r = [0.0; 8];
        for i in 0..8 {
            r[i] = (0..8).map(|j| k[8 * i + j] * u[j]).sum();
        }
        newton_tangent(&mesh, &swarm, &table, &plasticity, &solution, &mut coeffs);
        let mut jac = k;
        for (a, t) in jac.iter_mut().zip(&coeffs.tangent[0]) {
            *a += t;
        }
        (r, k, jac)
    }

    /// A divergence-free bilinear field `v = (e x + c z, d x − e z)` on the
    /// unit element, at local nodes (0,0), (1,0), (1,1), (0,1).
    fn field(e: f64, c: f64, d: f64) -> [f64; 8] {
        let mut u = [0.0; 8];
        for (a, (x, z)) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].into_iter().enumerate() {
            u[2 * a] = e * x + c * z;
            u[2 * a + 1] = d * x - e * z;
        }
        u
    }

    /// The Newton tangent is the derivative of the yield residual: central
    /// differences of `R` along a divergence-free direction match `J d`.
    /// Measured: relative difference 1.9e-10 (the Picard matrix alone: 0.98).
    #[test]
    fn newton_tangent_is_the_derivative_of_the_residual() {
        let u = field(0.7, 0.4, -0.9);
        let d = field(-0.3, 0.8, 0.5);
        let h = 1e-6;
        let plus: [f64; 8] = std::array::from_fn(|i| u[i] + h * d[i]);
        let minus: [f64; 8] = std::array::from_fn(|i| u[i] - h * d[i]);
        let (rp, _, _) = residual_and_jacobian(&plus);
        let (rm, _, _) = residual_and_jacobian(&minus);
        let (_, k, jac) = residual_and_jacobian(&u);
        let fd: Vec<f64> = (0..8).map(|i| (rp[i] - rm[i]) / (2.0 * h)).collect();
        let times = |m: &[f64; 64]| -> Vec<f64> { (0..8).map(|i| (0..8).map(|j| m[8 * i + j] * d[j]).sum()).collect() };
        let norm = fd.iter().map(|v| v * v).sum::<f64>().sqrt();
        let off = |p: &[f64]| fd.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt() / norm;
        let (newton, picard) = (off(&times(&jac)), off(&times(&k)));
        eprintln!("relative difference: Newton {newton:.2e}, Picard {picard:.2e}");
        assert!(newton < 1e-6, "tangent off by {newton:.2e}");
        assert!(picard > 0.1, "the check cannot tell the tangent from the Picard matrix");
    }
}
