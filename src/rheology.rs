//! The constitutive update: what each particle contributes to the element
//! integrals (effective viscosity, bulk compliance) and, after a solve, the
//! particle's new state.
//!
//! The scene decides once which terms exist ([`Terms`]); a purely viscous
//! scene carries no history arrays and runs none of the elastic arithmetic.

use crate::material::Material;

/// Which physics a model carries, decided once from its materials and scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Terms {
    /// Some material can change volume (finite bulk viscosity).
    pub compressible: bool,
}

impl Terms {
    pub fn from_materials(materials: &[Material]) -> Self {
        Terms {
            compressible: materials.iter().any(Material::is_compressible),
        }
    }

    /// One line per modelled term, for `vepic check` and the run log.
    pub fn describe(&self) -> Vec<String> {
        let mut v = vec!["viscous shear (eq. 6 with μ → ∞: τ = 2η D̂)".to_string()];
        if self.compressible {
            v.push("bulk viscosity on compressible materials (eq. 7 with K → ∞: p = −ξ tr D)".into());
        } else {
            v.push("incompressible everywhere (element-wise divergence constraint)".into());
        }
        v.push("no elasticity, no yield, no temperature: no history arrays, no nonlinear loop".into());
        v
    }
}

/// Per-material coefficients flattened for the particle pass.
#[derive(Clone, Debug, Default)]
pub struct MaterialTable {
    /// Effective shear viscosity per material.
    pub viscosity: Vec<f64>,
    /// Effective bulk viscosity `ξ_eff` per material (`∞` = incompressible).
    pub bulk_viscosity: Vec<f64>,
    pub density: Vec<f64>,
}

impl MaterialTable {
    /// The viscous coefficients: `η_eff = η`, `ξ_eff = ξ` (eq. 13 with μ, K → ∞).
    pub fn viscous(materials: &[Material]) -> Self {
        MaterialTable {
            viscosity: materials.iter().map(|m| m.viscosity).collect(),
            bulk_viscosity: materials
                .iter()
                .map(|m| m.bulk_viscosity.unwrap_or(f64::INFINITY))
                .collect(),
            density: materials.iter().map(|m| m.density).collect(),
        }
    }
}

/// Deviatoric strain-rate components and spin from a velocity gradient
/// `g = (∂vx/∂x, ∂vx/∂z, ∂vz/∂x, ∂vz/∂z)`: returns `(D̂_xx, D_xz, div, W_xz)`
/// with the 2-D deviator `D̂_xx = (D_xx − D_zz)/2 = −D̂_zz` (eq. 3, 9).
#[inline]
pub fn strain_rate(g: [f64; 4]) -> (f64, f64, f64, f64) {
    let dxx_dev = 0.5 * (g[0] - g[3]);
    let dxz = 0.5 * (g[1] + g[2]);
    let div = g[0] + g[3];
    let wxz = 0.5 * (g[1] - g[2]);
    (dxx_dev, dxz, div, wxz)
}

/// Second invariant `sqrt(½ A_ij A_ij)` of a 2-D deviatoric tensor with
/// components `A_xx = −A_zz` and `A_xz`: `sqrt(A_xx² + A_xz²)`.
#[inline]
pub fn invariant(a_xx: f64, a_xz: f64) -> f64 {
    (a_xx * a_xx + a_xz * a_xz).sqrt()
}
