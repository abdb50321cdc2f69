//! Element kinematics of the Q1–P0 element: nodal values, the element-mean
//! divergence, the velocity gradient at the centre, and the viscous element
//! matrix from the particles' viscosity moments. The solver, the plastic
//! and bulk laws and the heat equation read velocities through these.

use rayon::prelude::*;

use crate::mesh::{LOCAL_NODES, Mesh};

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
pub(super) fn dot8(a: &[f64; 8], b: &[f64; 8]) -> f64 {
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
pub(super) fn centre_strain_rate(hx: f64, hz: f64, u: &[f64; 8]) -> f64 {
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

/// Element mean divergences `ḋ_e` of `velocity` (the P0 pressure's).
pub(crate) fn element_divergence(mesh: &Mesh, velocity: &[f64]) -> Vec<f64> {
    (0..mesh.n_elements())
        .into_par_iter()
        .map(|e| {
            let (hx, hz) = mesh.element_size(e);
            let u = element_values(mesh, velocity, e);
            divergence_operator(hx, hz).iter().zip(&u).map(|(b, v)| b * v).sum()
        })
        .collect()
}
