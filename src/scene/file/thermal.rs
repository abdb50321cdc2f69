//! The `[temperature]` table as serde reads it: the energy equation's
//! initial and side conditions, the buoyancy, the materials' viscosity laws
//! and the steady-state stop.

use serde::Deserialize;

use crate::scene::checked::{
    Diffusivity, Expansivity, Iterations, NonNegative, Positive, Rayleigh, SteadyRate, Tolerance,
};

/// The `[temperature]` table: the energy equation (eq. 30), its initial
/// and boundary conditions, and the buoyancy (eq. 28).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureFile {
    /// Initial temperature, a formula in `x` and `z` (checked at every node).
    pub initial: String,
    /// κ (default 1).
    #[serde(default = "unit_diffusivity")]
    pub diffusivity: NonNegative<Diffusivity>,
    /// Internal heating H, temperature per time (default 0).
    #[serde(default)]
    pub heating: f64,
    /// Nondimensional buoyancy: the force `Ra (T − T₀)` against gravity.
    pub rayleigh: Option<Positive<Rayleigh>>,
    /// Dimensional buoyancy: `ρ = ρ₀ (1 − α (T − T₀))`.
    pub expansivity: Option<NonNegative<Expansivity>>,
    /// T₀ (default 0).
    #[serde(default)]
    pub reference: f64,
    /// The explicit step's diffusion number, `dt ≤ d h²/κ` (0 < d ≤ 0.5; default 0.25).
    pub diffusion_number: Option<f64>,
    /// Each side: a fixed temperature (a number), "insulating" (the default) or "periodic".
    #[serde(default)]
    pub left: ThermalSideFile,
    #[serde(default)]
    pub right: ThermalSideFile,
    #[serde(default)]
    pub bottom: ThermalSideFile,
    #[serde(default)]
    pub top: ThermalSideFile,
}

fn unit_diffusivity() -> NonNegative<Diffusivity> {
    NonNegative::new(1.0)
}

/// A side's thermal condition as written: a number (fixed temperature) or a name.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum ThermalSideFile {
    Fixed(f64),
    #[default]
    Insulating,
    Periodic,
}

impl<'de> Deserialize<'de> for ThermalSideFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = ThermalSideFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a fixed temperature (a number), \"insulating\" or \"periodic\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<ThermalSideFile, E> {
                if v.is_finite() && v.abs() <= crate::scene::MAX_MAGNITUDE {
                    Ok(ThermalSideFile::Fixed(v))
                } else {
                    Err(E::custom(format!(
                        "a fixed temperature must be finite and at most {:e} in magnitude, got {v:e}",
                        crate::scene::MAX_MAGNITUDE
                    )))
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<ThermalSideFile, E> {
                self.visit_f64(v as f64)
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<ThermalSideFile, E> {
                match s {
                    "insulating" => Ok(ThermalSideFile::Insulating),
                    "periodic" => Ok(ThermalSideFile::Periodic),
                    other => Err(E::unknown_variant(other, &["insulating", "periodic"])),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A material's viscosity law in temperature and depth ([`crate::thermal::ViscosityLaw`]).
#[derive(Debug, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum ViscosityLawFile {
    /// `η = η₀ exp(−γ_T T + γ_z d)`.
    FrankKamenetskii {
        gamma_t: f64,
        #[serde(default)]
        gamma_z: f64,
    },
    /// `η = η₀ exp(E/(T + T_s) − E/(1 + T_s))`.
    Arrhenius {
        activation: f64,
        #[serde(default)]
        offset: f64,
    },
}

/// The steady-state stop ([`crate::model::SteadyStop`]): when every probe
/// in `probes` has changed by less than `rate` (relative, per unit of model
/// time: `|Δv| ≤ rate · |v| · Δt` from one step's reading to the next) for
/// `window` steps in a row, and, where `nusselt_agreement` is given (the
/// scene must then probe the Nusselt number at both the top and the bottom,
/// `nusselt_top` and `nusselt_bottom`), the two agree to it (relative to the
/// top's). `rate` is required. `tolerance`, a change per step, is refused
/// with a message: a run of short steps passes it while the state still
/// drifts.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteadyFile {
    pub probes: Vec<String>,
    pub rate: Option<Positive<SteadyRate>>,
    /// Read only to be refused with the way to `rate`.
    pub tolerance: Option<f64>,
    #[serde(default = "default_window")]
    pub window: Iterations,
    pub nusselt_agreement: Option<Positive<Tolerance>>,
}

fn default_window() -> Iterations {
    Iterations(20)
}
