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
    /// Bulk viscosity `ξ` (eq. 7); `None` is incompressible.
    pub bulk_viscosity: Option<f64>,
}

impl Material {
    /// A viscous incompressible material.
    pub fn viscous(name: &str, density: f64, viscosity: f64) -> Self {
        Material {
            name: name.to_string(),
            density,
            viscosity,
            bulk_viscosity: None,
        }
    }

    /// The same material with a finite bulk viscosity.
    pub fn with_bulk_viscosity(mut self, xi: f64) -> Self {
        self.bulk_viscosity = Some(xi);
        self
    }

    /// Bulk compliance `1/ξ` (0 when incompressible).
    #[inline]
    pub fn bulk_compliance(&self) -> f64 {
        self.bulk_viscosity.map_or(0.0, |xi| 1.0 / xi)
    }

    /// Whether the material can change volume.
    pub fn is_compressible(&self) -> bool {
        self.bulk_viscosity.is_some()
    }
}
