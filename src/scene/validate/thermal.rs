//! Temperature: the `[temperature]` table (initial formula, sides,
//! buoyancy, diffusion number), the materials' viscosity laws and the
//! steady-state stop.

use std::collections::BTreeMap;

use crate::boundary::Boundary;
use crate::error::Result;
use crate::expression::Expression;
use crate::material::Material;
use crate::mesh::Mesh;
use crate::model::{NusseltBalance, SteadyStop};
use crate::probe::{Probe, Quantity};
use crate::thermal::{Buoyancy, ThermalSide, ThermalSpec, ViscosityLaw};

use super::Validator;
use crate::error::number;
use crate::expression::cut;
use crate::scene::MAX_MAGNITUDE;
use crate::scene::file::{MaterialFile, SteadyFile, TemperatureFile, ThermalSideFile, ViscosityLawFile};

/// The default diffusion number: half the explicit limit ([`crate::thermal`]).
const DEFAULT_DIFFUSION_NUMBER: f64 = 0.25;

/// Viscosity contrasts beyond this are refused: the velocity system's
/// Cholesky factorisation loses all digits near `1/ε ≈ 4.5e15`.
const MAX_VISCOSITY_CONTRAST: f64 = 1e12;

impl Validator<'_> {
    /// The `[temperature]` table: the initial formula, finite at every
    /// node; one buoyancy (Rayleigh number or expansivity); sides that
    /// agree with the velocity's periodicity.
    pub(super) fn temperature(
        &self,
        t: &TemperatureFile,
        mesh: &Mesh,
        boundary: &Boundary,
        gravity: [f64; 2],
    ) -> Result<ThermalSpec> {
        let formula = Expression::parse(&t.initial, &["x", "z"]).map_err(|m| self.err("temperature.initial", m))?;
        let mut initial = Vec::with_capacity(mesh.n_nodes());
        for j in 0..=mesh.nz {
            for i in 0..=mesh.nx {
                let (x, z) = (mesh.xs[i], mesh.zs[j]);
                let v = formula.eval(&[x, z]);
                if !(v.is_finite() && v.abs() <= MAX_MAGNITUDE) {
                    return Err(self.err(
                        "temperature.initial",
                        format!(
                            "`{}` is {} at (x, z) = ({}, {}): the initial temperature must be finite everywhere in the box (and at most {MAX_MAGNITUDE:e} in magnitude)",
                            cut(&t.initial),
                            number(v),
                            number(x),
                            number(z)
                        ),
                    ));
                }
                initial.push(v);
            }
        }
        for (field, v) in [
            ("temperature.heating", t.heating),
            ("temperature.reference", t.reference),
        ] {
            if !(v.is_finite() && v.abs() <= MAX_MAGNITUDE) {
                return Err(self.err(
                    field,
                    format!("must be finite and at most {MAX_MAGNITUDE:e} in magnitude, got {v:e}"),
                ));
            }
        }
        let buoyancy = match (t.rayleigh, t.expansivity) {
            (Some(ra), None) => {
                if gravity == [0.0, 0.0] {
                    return Err(self.err(
                        "temperature.rayleigh",
                        "a Rayleigh number needs gravity to say which way is up: set physics.gravity",
                    ));
                }
                Buoyancy::Rayleigh {
                    rayleigh: ra.get(),
                    reference: t.reference,
                }
            }
            (None, Some(alpha)) => Buoyancy::Expansivity {
                alpha: alpha.get(),
                reference: t.reference,
            },
            (Some(_), Some(_)) => {
                return Err(self.err(
                    "temperature.rayleigh",
                    "give either rayleigh (nondimensional) or expansivity (dimensional), not both",
                ));
            }
            (None, None) => {
                return Err(self.err(
                    "temperature",
                    "say how temperature makes buoyancy: rayleigh = Ra (nondimensional) or expansivity = α (dimensional; 0 for none)",
                ));
            }
        };
        let diffusion_number = match t.diffusion_number {
            None => DEFAULT_DIFFUSION_NUMBER,
            Some(d) if d > 0.0 && d <= 0.5 => d,
            Some(d) => {
                return Err(self.err(
                    "temperature.diffusion_number",
                    format!("must be in (0, 0.5] (the explicit scheme is unstable above 0.5), got {d}"),
                ));
            }
        };
        let periodic = boundary.periodic_x();
        let side = |name: &str, f: ThermalSideFile, lateral: bool| -> Result<ThermalSide> {
            let field = format!("temperature.{name}");
            match f {
                ThermalSideFile::Fixed(v) => {
                    if lateral && periodic {
                        Err(self.err(&field, "the sides are periodic (boundary.left/right): they cannot also fix a temperature"))
                    } else {
                        Ok(ThermalSide::Fixed(v))
                    }
                }
                ThermalSideFile::Periodic if !lateral || !periodic => Err(self.err(
                    &field,
                    "periodic temperature needs periodic velocity sides (boundary.left = boundary.right = \"periodic\")",
                )),
                ThermalSideFile::Periodic => Ok(ThermalSide::Periodic),
                ThermalSideFile::Insulating if lateral && periodic => Ok(ThermalSide::Periodic),
                ThermalSideFile::Insulating => Ok(ThermalSide::Insulating),
            }
        };
        let sides = [
            side("left", t.left, true)?,
            side("right", t.right, true)?,
            side("bottom", t.bottom, false)?,
            side("top", t.top, false)?,
        ];
        Ok(ThermalSpec {
            diffusivity: t.diffusivity.get(),
            heating: t.heating,
            sides,
            initial,
            buoyancy,
            diffusion_number,
        })
    }

    /// Each material's viscosity law: only with a temperature field, finite
    /// coefficients, and a viscosity that stays positive and finite (and
    /// within [`MAX_VISCOSITY_CONTRAST`]) over the scene's temperatures (the
    /// initial field's range and the fixed sides) and depths. Returns the
    /// lowest viscosity a law reaches there (∞ without laws), which sets
    /// the default viscosity floor at yield.
    pub(super) fn viscosity_laws(
        &self,
        files: &BTreeMap<String, MaterialFile>,
        materials: &mut [Material],
        thermal: Option<&ThermalSpec>,
        mesh: &Mesh,
    ) -> Result<f64> {
        let mut lowest = f64::INFINITY;
        for (m, (name, file)) in materials.iter_mut().zip(files) {
            let Some(law_file) = &file.viscosity_law else {
                continue;
            };
            let field = format!("materials.{name}.viscosity_law");
            let Some(thermal) = thermal else {
                return Err(self.err(
                    &field,
                    "a viscosity law in temperature needs a temperature field: add a [temperature] table",
                ));
            };
            let finite = |v: f64, what: &str| -> Result<f64> {
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(self.err(&format!("{field}.{what}"), format!("must be finite, got {v}")))
                }
            };
            let law = match *law_file {
                ViscosityLawFile::FrankKamenetskii { gamma_t, gamma_z } => ViscosityLaw::FrankKamenetskii {
                    gamma_t: finite(gamma_t, "gamma_t")?,
                    gamma_z: finite(gamma_z, "gamma_z")?,
                },
                ViscosityLawFile::Arrhenius { activation, offset } => ViscosityLaw::Arrhenius {
                    activation: finite(activation, "activation")?,
                    offset: finite(offset, "offset")?,
                },
            };
            // The law's extremes lie at the corners of (T, d): it is monotonic in each.
            let (mut lo, mut hi) = thermal
                .initial
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
            for s in &thermal.sides {
                if let ThermalSide::Fixed(v) = *s {
                    (lo, hi) = (lo.min(v), hi.max(v));
                }
            }
            let depth = mesh.height();
            let values: Vec<(f64, f64, f64)> = [(lo, 0.0), (lo, depth), (hi, 0.0), (hi, depth)]
                .iter()
                .map(|&(t, d)| (t, d, m.viscosity * law.factor(t, d)))
                .collect();
            if let Some(&(t, d, v)) = values.iter().find(|(_, _, v)| !(v.is_finite() && *v > 0.0)) {
                return Err(self.err(
                    &field,
                    format!(
                        "the viscosity is {v:e} at T = {t:.6e}, depth {d:.6e}: the law overflows (or vanishes) at the scene's temperatures ({lo:.6e} to {hi:.6e}); lower its coefficients or rescale the temperature"
                    ),
                ));
            }
            if matches!(law, ViscosityLaw::Arrhenius { offset, .. } if lo + offset <= 0.0) {
                return Err(self.err(
                    &format!("{field}.offset"),
                    format!("T + offset must stay positive, but the scene's temperatures reach {lo:.6e}"),
                ));
            }
            let (min, max) = values
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &(_, _, v)| (a.min(v), b.max(v)));
            if max / min > MAX_VISCOSITY_CONTRAST {
                return Err(self.err(
                    &field,
                    format!(
                        "the law spans a viscosity contrast of {:.1e} over the scene's temperatures and depths, beyond what the direct solver resolves ({MAX_VISCOSITY_CONTRAST:.0e})",
                        max / min
                    ),
                ));
            }
            m.viscosity_law = Some(law);
            lowest = lowest.min(min);
        }
        Ok(lowest)
    }

    /// The scales of the energy equation and the buoyancy over the scene's
    /// temperatures (the initial field's range, the fixed sides and T₀),
    /// each at most [`MAX_MAGNITUDE`]: the diffusion rate `κ max(1, ΔT)/h²`
    /// (h the smallest spacing), the buoyancy `B = Ra |T − T₀|max |g|` (or
    /// `ρ_max α |T − T₀|max |g|`), the Stokes velocity it drives,
    /// `U = B L²/η_min` (L the box's longer side, η_min the lowest
    /// viscosity), and its advection rate `U ΔT/h`. The diffusion step
    /// `d h²/κ` must be a normal double, and with `time.end` reach it in
    /// at most 2⁵³ steps (the largest step count a checkpoint holds).
    /// `gravity` and `end` are the scene's `physics.gravity` and `time.end`.
    pub(super) fn thermal_scales(
        &self,
        t: &TemperatureFile,
        spec: &ThermalSpec,
        mesh: &Mesh,
        materials: &[Material],
        lowest_viscosity: f64,
        (gravity, end): ([f64; 2], Option<f64>),
    ) -> Result<()> {
        let (mut lo, mut hi) = spec
            .initial
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        for s in &spec.sides {
            if let ThermalSide::Fixed(v) = *s {
                (lo, hi) = (lo.min(v), hi.max(v));
            }
        }
        let spread = hi - lo;
        let h = mesh.min_spacing();
        let kappa = spec.diffusivity;
        let too_large = |v: f64| !(v.is_finite() && v <= MAX_MAGNITUDE);
        if kappa > 0.0 {
            let rate = kappa * spread.max(1.0) / (h * h);
            if too_large(rate) {
                return Err(self.err(
                    "temperature.diffusivity",
                    format!(
                        "κ = {kappa:e} over the smallest spacing h = {h:e} gives a diffusion rate κ max(1, ΔT)/h² = {rate:e} \
                         (ΔT = {spread:e}), beyond {MAX_MAGNITUDE:e}: the energy equation overflows"
                    ),
                ));
            }
            let dt = spec.diffusion_number * h * h / kappa;
            let field = if t.diffusion_number.is_some() {
                "temperature.diffusion_number"
            } else {
                "temperature.diffusivity"
            };
            if !dt.is_normal() {
                return Err(self.err(
                    field,
                    format!(
                        "the diffusion step d h²/κ = {dt:e} (d = {:e}, h = {h:e}, κ = {kappa:e}) is below the smallest normal double: time cannot advance",
                        spec.diffusion_number
                    ),
                ));
            }
            if let Some(end) = end
                && end / dt > crate::checkpoint::MAX_STEP as f64
            {
                return Err(self.err(
                    field,
                    format!(
                        "the diffusion step d h²/κ = {dt:e} reaches time.end = {end:e} only after {:.1e} steps, more than 2⁵³",
                        end / dt
                    ),
                ));
            }
        }
        let reference = spec.buoyancy.reference();
        let excess = (hi - reference).abs().max((lo - reference).abs());
        let g = gravity[0].hypot(gravity[1]);
        let (field, factor) = match spec.buoyancy {
            Buoyancy::Rayleigh { rayleigh, .. } => ("temperature.rayleigh", rayleigh),
            Buoyancy::Expansivity { alpha, .. } => (
                "temperature.expansivity",
                alpha * materials.iter().map(|m| m.density).fold(0.0, f64::max),
            ),
        };
        let eta = materials.iter().map(|m| m.viscosity).fold(lowest_viscosity, f64::min);
        let length = mesh.width().max(mesh.height());
        let buoyancy = factor * excess * g;
        let velocity = buoyancy * length * length / eta;
        let advection = velocity * spread / h;
        for (what, v) in [
            ("the buoyancy", buoyancy),
            ("the velocity it drives, B L²/η_min,", velocity),
            ("its advection rate U ΔT/h", advection),
        ] {
            if too_large(v) {
                return Err(self.err(
                    field,
                    format!(
                        "over the scene's temperatures ({} to {}, T₀ = {}) {what} is {v:e}, beyond {MAX_MAGNITUDE:e}: the solve overflows \
                         (|g| = {g:e}, L = {length:e}, η_min = {eta:e}, h = {h:e})",
                        number(lo),
                        number(hi),
                        number(reference)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The steady-state stop: named probes, each one of the scene's; the
    /// rate per unit time (a per-step `tolerance` is refused with the way
    /// to it); the scene's top and bottom Nusselt probes for their
    /// agreement, where `nusselt_agreement` is given ([`SteadyStop`]).
    pub(super) fn steady(&self, s: &SteadyFile, probes: &[Probe]) -> Result<SteadyStop> {
        if s.probes.is_empty() {
            return Err(self.err("time.steady.probes", "name at least one probe to watch"));
        }
        if let Some(t) = s.tolerance {
            return Err(self.err(
                "time.steady.tolerance",
                format!(
                    "the steady-state stop takes `rate`, the largest relative change per unit of model time, \
                     instead of `tolerance`, a change per step (a run of short steps passes that while the state \
                     still drifts): a tolerance of {t:e} per step at a step of dt is a rate of {t:e}/dt"
                ),
            ));
        }
        let Some(rate) = s.rate else {
            return Err(self.err(
                "time.steady",
                "give `rate`, the largest relative change per unit of model time of each watched probe \
                 (e.g. rate = 1e-4)",
            ));
        };
        let mut indices = Vec::new();
        for name in &s.probes {
            match probes.iter().position(|p| &p.name == name) {
                Some(k) => indices.push(k),
                None => {
                    let known: Vec<&str> = probes.iter().map(|p| p.name.as_str()).collect();
                    return Err(self.err(
                        "time.steady.probes",
                        format!("no probe is named `{name}` (the scene's probes: {})", known.join(", ")),
                    ));
                }
            }
        }
        let find = |q: Quantity| probes.iter().position(|p| p.quantity == q);
        let nusselt = match (
            s.nusselt_agreement,
            find(Quantity::NusseltTop),
            find(Quantity::NusseltBottom),
        ) {
            (None, _, _) => None,
            (Some(tolerance), Some(top), Some(bottom)) => Some(NusseltBalance {
                top,
                bottom,
                tolerance: tolerance.get(),
            }),
            (Some(_), _, _) => {
                return Err(self.err(
                    "time.steady.nusselt_agreement",
                    "the top–bottom Nusselt agreement needs a `nusselt_top` and a `nusselt_bottom` probe",
                ));
            }
        };
        Ok(SteadyStop {
            probes: indices,
            rate: rate.get(),
            window: s.window.get(),
            nusselt,
        })
    }
}
