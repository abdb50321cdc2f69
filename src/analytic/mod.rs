//! Closed-form solutions used by scenes, tests and the benchmark.

use crate::quantity::Quantity;

mod compression;
mod conduction;
mod flexure;
mod relaxation;
mod stress;
#[cfg(test)]
mod tests;

pub use compression::Compression;
pub use conduction::Conduction;
pub use flexure::Flexure;
pub use relaxation::{ColumnBase, TopographyRelaxation, ViscousLayer, relaxation_rate, uniform_layer_relaxation_time};
pub use stress::{DruckerPragerBuildup, LayeredBuildup, MaxwellShear, Relaxation, StressBuildup};

/// An analytic solution a probe can be compared with.
#[derive(Clone, Debug, PartialEq)]
pub enum Analytic {
    Compression(Compression),
    MaxwellShear(MaxwellShear),
    StressBuildup(StressBuildup),
    Relaxation(Relaxation),
    Flexure(Flexure),
    LayeredBuildup(LayeredBuildup),
    Conduction(Conduction),
    TopographyRelaxation(TopographyRelaxation),
}

impl Analytic {
    /// The analytic value of `q` at time `t` for a probe that started at
    /// `start` (a tracer, `lagrangian`) or sits there (a fixed point).
    pub fn value(&self, q: Quantity, start: (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
        match self {
            Analytic::Compression(c) => c.value(q, start, lagrangian, t),
            Analytic::MaxwellShear(m) => (q == Quantity::TauXz).then(|| m.tau_xz(t)),
            Analytic::StressBuildup(b) => match q {
                Quantity::TauXx => Some(b.tau_xx(t)),
                Quantity::SqrtJ2 => Some(b.tau_xx(t).abs()),
                _ => None,
            },
            Analytic::Flexure(f) => match q {
                Quantity::Topography => Some(f.deflection(start.0)),
                Quantity::TopographyMax => Some(f.bulge().1),
                Quantity::TopographyArgmax => Some(f.bulge().0),
                _ => None,
            },
            Analytic::Relaxation(r) => {
                let f = (-t / r.relaxation_time).exp();
                match q {
                    Quantity::TauXx => Some(r.initial[0] * f),
                    Quantity::TauXz => Some(r.initial[1] * f),
                    Quantity::SqrtJ2 => Some(r.initial[0].hypot(r.initial[1]) * f),
                    _ => None,
                }
            }
            Analytic::LayeredBuildup(l) => {
                let tau = l.tau_xx(start, lagrangian, t)?;
                match q {
                    Quantity::TauXx => Some(tau),
                    Quantity::SqrtJ2 => Some(tau.abs()),
                    _ => None,
                }
            }
            // At rest: a tracer stays at its start.
            Analytic::Conduction(c) => (q == Quantity::Temperature).then(|| c.temperature(start.1, t)),
            Analytic::TopographyRelaxation(r) => match q {
                Quantity::Topography => Some(r.topography(start.0, t)),
                Quantity::TopographyMax => Some(r.maximum(t)),
                _ => None,
            },
        }
    }

    /// The scene-file name of the solution.
    pub fn name(&self) -> &'static str {
        match self {
            Analytic::Compression(_) => "compression",
            Analytic::MaxwellShear(_) => "maxwell_shear",
            Analytic::StressBuildup(_) => "stress_buildup",
            Analytic::Relaxation(_) => "relaxation",
            Analytic::Flexure(_) => "flexure",
            Analytic::LayeredBuildup(_) => "layered_buildup",
            Analytic::Conduction(_) => "conduction",
            Analytic::TopographyRelaxation(_) => "topography_relaxation",
        }
    }

    /// The quantities this solution provides.
    pub fn provides(&self) -> &'static [Quantity] {
        match self {
            Analytic::Compression(_) => &[
                Quantity::Vx,
                Quantity::Vz,
                Quantity::Pressure,
                Quantity::TauXx,
                Quantity::StrainRate,
                Quantity::SqrtJ2,
            ],
            Analytic::MaxwellShear(_) => &[Quantity::TauXz],
            Analytic::StressBuildup(_) => &[Quantity::TauXx, Quantity::SqrtJ2],
            Analytic::Relaxation(_) => &[Quantity::TauXx, Quantity::TauXz, Quantity::SqrtJ2],
            Analytic::Flexure(_) => &[
                Quantity::Topography,
                Quantity::TopographyMax,
                Quantity::TopographyArgmax,
            ],
            Analytic::LayeredBuildup(_) => &[Quantity::TauXx, Quantity::SqrtJ2],
            Analytic::Conduction(_) => &[Quantity::Temperature],
            Analytic::TopographyRelaxation(_) => &[Quantity::Topography, Quantity::TopographyMax],
        }
    }

    /// Whether the solution varies in space (its probes then need a point
    /// or a tracer, not a region or the whole box).
    pub fn varies_in_space(&self) -> bool {
        matches!(
            self,
            Analytic::Compression(_) | Analytic::LayeredBuildup(_) | Analytic::Conduction(_)
        )
    }
}
