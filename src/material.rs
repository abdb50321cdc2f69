//! The material table: each material's parameters and the laws it carries
//! (its yield law with the stress cap [`yield_scale`] and the invariant
//! [`invariant`] it is measured in; its viscosity law in temperature and
//! depth, [`ViscosityLaw`]). It depends on no other module: the rheology,
//! the heat equation and the scene read it.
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
    /// Brittle failure (§5.2); `None` never yields.
    pub yield_law: Option<YieldLaw>,
    /// Dependence of the viscosity on temperature and depth (`η = η₀ f(T, d)`
    /// with `η₀ = viscosity`); `None` is a constant viscosity.
    pub viscosity_law: Option<ViscosityLaw>,
}

/// A yield law (paper §5.2, eqs. 31–36): von Mises when the friction angle is
/// zero, Drucker–Prager otherwise, optionally softening with plastic strain.
#[derive(Clone, Debug, PartialEq)]
pub struct YieldLaw {
    /// Cohesion `C`: the yield stress `τ_yield` of von Mises.
    pub cohesion: f64,
    /// Friction angle `φ` in radians.
    pub friction_angle: f64,
    /// Linear softening of the yield stress with plastic strain.
    pub softening: Option<Softening>,
    /// Tosi et al. (2015)'s composite form instead of a stress cap: the
    /// viscosity at high stress `η*` ([`YieldLaw::scale`]); None: the
    /// yield stress caps the stress (eqs. 31–36).
    pub composite_viscosity: Option<f64>,
}

/// The yield stress falls linearly from 1 × at plastic strain `start` to
/// `factor` × at `end`, and stays there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Softening {
    pub start: f64,
    pub end: f64,
    pub factor: f64,
}

impl YieldLaw {
    /// The factor `λ = η'/η_eff` on a particle's effective viscosity
    /// `eta_eff` for its trial stress `(τ_xx, τ_xz)` and yield stress `τ_y`.
    ///
    /// The stress cap (eqs. 33–35): `λ = τ_y/|τ|` where the trial exceeds
    /// yield, no lower than `floor/η_eff` ([`yield_scale`]).
    ///
    /// Tosi et al. (2015), eq. 7–8, for viscous materials: the linear
    /// viscosity `η_lin = η_eff` in series with a plastic one,
    ///
    /// ```text
    ///   η = 2 (1/η_lin + 1/η_pl)⁻¹,   η_pl = η* + σ_y/ε̇,   ε̇ = √(ε̇:ε̇) = √2 |D̂|
    /// ```
    ///
    /// (for a 2-D incompressible deviator `ε̇:ε̇ = 2(D̂_xx² + D_xz²) = 2|D̂|²`),
    /// with `|D̂| = |τ|/(2 η_lin)` from the viscous trial stress `2 η_lin D̂`.
    /// The factor 2 is the paper's: where `η_pl ≫ η_lin` (no yielding) the
    /// viscosity is `2 η_lin`, so `λ` runs from 2 down to `2η*/η_lin`. The
    /// floor does not apply (`η*` is this law's own).
    #[inline]
    pub fn scale(&self, trial_xx: f64, trial_xz: f64, yield_stress: f64, eta_eff: f64, floor: f64) -> f64 {
        match self.composite_viscosity {
            None => yield_scale(trial_xx, trial_xz, yield_stress, eta_eff, floor),
            Some(eta_star) => {
                let rate = std::f64::consts::SQRT_2 * invariant(trial_xx, trial_xz) / (2.0 * eta_eff);
                let plastic = if rate > 0.0 {
                    eta_star + yield_stress / rate
                } else {
                    f64::INFINITY
                };
                2.0 / (1.0 + eta_eff / plastic)
            }
        }
    }

    /// `τ_y = (C cos φ + p sin φ) · s(ε_p)` (the plane-strain Drucker–Prager
    /// fit to Mohr–Coulomb; von Mises when `φ = 0`), never negative.
    #[inline]
    pub fn yield_stress(&self, pressure: f64, plastic_strain: f64) -> f64 {
        let (s, c) = self.friction_angle.sin_cos();
        let mut ty = self.cohesion * c + pressure * s;
        if let Some(soft) = self.softening {
            let f = ((plastic_strain - soft.start) / (soft.end - soft.start)).clamp(0.0, 1.0);
            ty *= 1.0 - (1.0 - soft.factor) * f;
        }
        ty.max(0.0)
    }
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
            yield_law: None,
            viscosity_law: None,
        }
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

/// A material's viscosity law in temperature and depth: `η = η₀ f(T, d)`
/// with `η₀` the material's viscosity and `d = z_top − z` the depth below
/// the top of the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViscosityLaw {
    /// Frank-Kamenetskii, `f = exp(−γ_T T + γ_z d)` (Blankenbach 2a, Tosi et
    /// al. 2015 with `γ_T = ln Δη_T`, `γ_z = ln Δη_z` for a unit box): `η₀` is
    /// the viscosity at `T = 0` at the surface.
    FrankKamenetskii { gamma_t: f64, gamma_z: f64 },
    /// Arrhenius in nondimensional form, `f = exp(E/(T + T_s) − E/(1 + T_s))`
    /// with `E` the activation energy over `R ΔT` and `T_s` the surface
    /// temperature offset `T_surface/ΔT`: `η₀` is the viscosity at `T = 1`.
    Arrhenius { activation: f64, offset: f64 },
}

impl ViscosityLaw {
    /// The factor `f(T, d)` on the material's viscosity.
    #[inline]
    pub fn factor(&self, temperature: f64, depth: f64) -> f64 {
        match *self {
            ViscosityLaw::FrankKamenetskii { gamma_t, gamma_z } => (-gamma_t * temperature + gamma_z * depth).exp(),
            ViscosityLaw::Arrhenius { activation, offset } => {
                (activation / (temperature + offset) - activation / (1.0 + offset)).exp()
            }
        }
    }
}

/// The yield scale `λ = η'/η_eff ∈ (0, 1]` of a particle (eqs. 33–36).
///
/// Derivation. With the history, the trial stress is
/// `τ_trial = 2 η_eff D̂ + a τ = η_eff E`, `E = 2 D̂ + (a/η_eff) τ` (`τ` the
/// stored history, already rotated, module docs) — the
/// paper's `D̂_eff` of eq. 36 (for the first-order scheme `a/η_eff = 1/(μh)`).
/// At yield the stress keeps the direction of `E` and the magnitude
/// `|τ| = τ_y` with `|τ| = sqrt(½ τ_ij τ_ij)` (for the 2-D deviator
/// `sqrt(τ_xx² + τ_xz²)`), so `η' = τ_y/|E|` with the *same* normalisation
/// on `E`; eq. 36's `|D| = (2 D_ij D_ij)^{1/2}` is not it. Then
/// `τ = η' E = λ τ_trial` lies on the yield surface exactly, and `λ` scales
/// both the particle's viscosity and its history force. `floor` is the
/// viscosity floor, `λ ≥ floor/η_eff`.
#[inline]
pub fn yield_scale(trial_xx: f64, trial_xz: f64, yield_stress: f64, eta_eff: f64, floor: f64) -> f64 {
    let t = invariant(trial_xx, trial_xz);
    if t <= yield_stress {
        1.0
    } else {
        (yield_stress / t).max((floor / eta_eff).min(1.0))
    }
}

/// Second invariant `sqrt(½ A_ij A_ij)` of a 2-D deviatoric tensor with
/// components `A_xx = −A_zz` and `A_xz`: `sqrt(A_xx² + A_xz²)`.
#[inline]
pub fn invariant(a_xx: f64, a_xz: f64) -> f64 {
    (a_xx * a_xx + a_xz * a_xz).sqrt()
}
