//! Closed-form solutions used by scenes, tests and the benchmark.

use crate::probe::Quantity;

/// An analytic solution a probe can be compared with.
#[derive(Clone, Debug, PartialEq)]
pub enum Analytic {
    Compression(Compression),
}

impl Analytic {
    /// The analytic value of `q` at time `t` for a probe that started at
    /// `start` (a tracer, `lagrangian`) or sits there (a fixed point).
    pub fn value(&self, q: Quantity, start: (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
        match self {
            Analytic::Compression(c) => c.value(q, start, lagrangian, t),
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
        }
    }
}

/// The paper's §4 test: a sample of height `h0`, squeezed between a
/// free-slip base and a top wall moving down at speed `V`, free to spread
/// sideways (its free side is a weak background material), with its
/// symmetry axis on the free-slip wall `x = x_axis`.
///
/// # Derivation (viscous limits of eqs. 20–26)
///
/// The deformation is homogeneous. Kinematics (eq. 22): `D_zz = −V/H(t)` with
/// `H = h0 − V t`. The free side gives `σ_xx = τ_xx − p = 0` (eq. 20). With the
/// 2-D deviator, the viscous law is `τ_xx = 2η D̂_xx = η (D_xx − D_zz)`
/// (eq. 21 with μ → ∞) and the bulk law `p = −ξ (D_xx + D_zz)` (eq. 7 with
/// K → ∞). Then `η (D_xx − D_zz) = −ξ (D_xx + D_zz)`, so
///
/// ```text
///   D_xx = c V/H,   c = (ξ − η)/(ξ + η)    (c = 1 when incompressible)
///   V_x  = c V (x − x_axis)/H               (eq. 26 in this limit)
///   p    = τ_xx = η (1 + c) V/H
/// ```
///
/// A material point starting at `x₀` follows `dx/dt = c V x/H`, i.e.
/// `x(t) = x₀ (h0/H)^c` (from the axis), and `z(t) = z₀ H/h0` (from the base).
/// Independent check: incompressible, `V_x = V x/H` (BENCHMARKS B1).
///
/// The solution also holds in the background (with its own `c`) when the
/// box's far side is open (zero traction): `σ_xx = 0` everywhere, so the
/// background exerts no confining pressure on the sample. A closed far wall
/// would add a confining pressure of order `ξ_bg V/H` and break the
/// comparison by several per cent.
#[derive(Clone, Debug, PartialEq)]
pub struct Compression {
    /// Speed of the top wall (positive, moving down).
    pub speed: f64,
    /// Initial height of the sample (the box).
    pub h0: f64,
    /// Height of the base.
    pub z_base: f64,
    /// Position of the symmetry axis.
    pub x_axis: f64,
    /// Sample shear viscosity.
    pub viscosity: f64,
    /// Sample bulk viscosity (`None`: incompressible).
    pub bulk_viscosity: Option<f64>,
}

impl Compression {
    /// `D_xx/(V/H)`.
    pub fn spreading_factor(&self) -> f64 {
        match self.bulk_viscosity {
            None => 1.0,
            Some(xi) => (xi - self.viscosity) / (xi + self.viscosity),
        }
    }
    pub fn height(&self, t: f64) -> f64 {
        self.h0 - self.speed * t
    }

    fn value(&self, q: Quantity, (x0, z0): (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
        let h = self.height(t);
        if h <= 0.0 {
            return None;
        }
        let c = self.spreading_factor();
        let rate = self.speed / h;
        let (x, z) = if lagrangian {
            (
                self.x_axis + (x0 - self.x_axis) * (self.h0 / h).powf(c),
                self.z_base + (z0 - self.z_base) * h / self.h0,
            )
        } else {
            (x0, z0)
        };
        let p = self.viscosity * (1.0 + c) * rate;
        Some(match q {
            Quantity::Vx => c * rate * (x - self.x_axis),
            Quantity::Vz => -rate * (z - self.z_base),
            Quantity::Pressure | Quantity::TauXx => p,
            Quantity::SqrtJ2 => p.abs(),
            Quantity::StrainRate => 0.5 * (1.0 + c) * rate,
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tracer path integrates the velocity: finite-difference check.
    #[test]
    fn tracer_path_integrates_velocity() {
        let c = Compression {
            speed: 1.0,
            h0: 1.0,
            z_base: 0.0,
            x_axis: 0.0,
            viscosity: 1e6,
            bulk_viscosity: Some(4e6),
        };
        assert!((c.spreading_factor() - 0.6).abs() < 1e-15);
        let path = |t: f64| 0.25 * (1.0 / c.height(t)).powf(0.6);
        let (t, h) = (0.3, 1e-6);
        let fd = (path(t + h) - path(t - h)) / (2.0 * h);
        let v = c.value(Quantity::Vx, (0.25, 0.5), true, t).unwrap();
        assert!((fd - v).abs() < 1e-8 * v.abs(), "{fd} {v}");
    }
}
