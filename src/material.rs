//! The material table.
//!
//! Units are the scene's own (SI or nondimensional, stated in the scene); the
//! code never converts. A material absent a bulk viscosity is incompressible
//! (the limit `ξ → ∞` of eq. 7 is a constraint, not a large number: see
//! [`crate::stokes`]).

/// One material's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Reference density `ρ₀` (eq. 28).
    pub density: f64,
    /// Shear viscosity `η` (eq. 6).
    pub viscosity: f64,
    /// Bulk viscosity `ξ` (eq. 7); `None` is no viscous volume change.
    pub bulk_viscosity: Option<f64>,
    /// Shear modulus `μ` (eq. 6); `None` is purely viscous in shear.
    pub shear_modulus: Option<f64>,
    /// Bulk modulus `K_e` (eq. 7); `None` is no elastic volume change.
    pub bulk_modulus: Option<f64>,
}

impl Material {
    /// A viscous incompressible material.
    pub fn viscous(name: &str, density: f64, viscosity: f64) -> Self {
        Material {
            name: name.to_string(),
            density,
            viscosity,
            bulk_viscosity: None,
            shear_modulus: None,
            bulk_modulus: None,
        }
    }

    /// The same material with a finite bulk viscosity.
    pub fn with_bulk_viscosity(mut self, xi: f64) -> Self {
        self.bulk_viscosity = Some(xi);
        self
    }

    /// Whether the material can change volume.
    pub fn is_compressible(&self) -> bool {
        self.bulk_viscosity.is_some() || self.bulk_modulus.is_some()
    }

    /// Shear relaxation time `α = η/μ` (`None` when purely viscous).
    pub fn relaxation_time(&self) -> Option<f64> {
        self.shear_modulus.map(|mu| self.viscosity / mu)
    }

    /// Bulk relaxation time `β = ξ/K` (`None` without a bulk modulus; ∞
    /// for an elastic bulk without bulk viscosity).
    pub fn bulk_relaxation_time(&self) -> Option<f64> {
        self.bulk_modulus
            .map(|k| self.bulk_viscosity.map_or(f64::INFINITY, |xi| xi / k))
    }
}
