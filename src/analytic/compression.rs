//! The paper's §4 benchmark: a sample squeezed by a moving wall (B1).

use crate::quantity::Quantity;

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
/// Independent check: incompressible, `V_x = V x/H` (docs/benchmarks.md B1).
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
    /// Sample bulk viscosity (`None`: no viscous volume change).
    pub bulk_viscosity: Option<f64>,
    /// Sample shear modulus (`None`: viscous).
    pub shear_modulus: Option<f64>,
    /// Sample bulk modulus (`None`: no elastic volume change).
    pub bulk_modulus: Option<f64>,
}

impl Compression {
    fn is_viscous(&self) -> bool {
        self.shear_modulus.is_none() && self.bulk_modulus.is_none()
    }

    /// Visco-elastic sample: `(p, D_xx, ln stretch)` at time `t`, where the
    /// stretch is `(x(t) − x_axis)/(x₀ − x_axis)` of a material point.
    ///
    /// Derivation (eqs. 20–24). With `σ_xx = 0`, `τ_xx = p`, the x component
    /// of eq. 6 (no spin in pure shear) and eq. 7 read
    /// `ṗ/μ + p/η = D_xx − D_zz` and `ṗ/K + p/ξ = −(D_xx + D_zz)`; adding them,
    /// `(1/μ + 1/K) ṗ + (1/η + 1/ξ) p = −2 D_zz = 2V/H` (eq. 23), and then
    /// `D_xx = ṗ/μ + p/η − V/H`. An absent modulus or bulk viscosity drops its
    /// term; an incompressible sample has `D_xx = V/H`. Integrated with RK4 in
    /// 2000 steps from `p(0) = 0` (a unit test checks it against eq. 25).
    pub fn viscoelastic_state(&self, t: f64) -> (f64, f64, f64) {
        let inv = |v: Option<f64>| v.map_or(0.0, |v| 1.0 / v);
        let (im, ik, ie, ix) = (
            inv(self.shear_modulus),
            inv(self.bulk_modulus),
            1.0 / self.viscosity,
            inv(self.bulk_viscosity),
        );
        let incompressible = self.bulk_modulus.is_none() && self.bulk_viscosity.is_none();
        let a = im + ik;
        let rate = |t: f64| self.speed / self.height(t);
        // Returns (ṗ, D_xx) for state p at time t.
        let rhs = |t: f64, p: f64| -> (f64, f64) {
            let r = rate(t);
            if incompressible {
                // Shear law alone: ṗ/μ + p/η = 2V/H.
                let pdot = if im > 0.0 { (2.0 * r - ie * p) / im } else { 0.0 };
                (pdot, r)
            } else {
                let pdot = if a > 0.0 { (2.0 * r - (ie + ix) * p) / a } else { 0.0 };
                (pdot, pdot * im + p * ie - r)
            }
        };
        let n = 2000;
        let dt = t / n as f64;
        let (mut p, mut lx, mut tt) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let (k1, d1) = rhs(tt, p);
            let (k2, d2) = rhs(tt + 0.5 * dt, p + 0.5 * dt * k1);
            let (k3, d3) = rhs(tt + 0.5 * dt, p + 0.5 * dt * k2);
            let (k4, d4) = rhs(tt + dt, p + dt * k3);
            p += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            lx += dt / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
            tt += dt;
        }
        let (_, dxx) = rhs(t, p);
        (p, dxx, lx)
    }

    /// `D_xx/(V/H)` of the viscous sample.
    pub fn spreading_factor(&self) -> f64 {
        match self.bulk_viscosity {
            None => 1.0,
            Some(xi) => (xi - self.viscosity) / (xi + self.viscosity),
        }
    }
    pub fn height(&self, t: f64) -> f64 {
        self.h0 - self.speed * t
    }

    pub(super) fn value(&self, q: Quantity, (x0, z0): (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
        let h = self.height(t);
        if h <= 0.0 {
            return None;
        }
        let rate = self.speed / h;
        if !self.is_viscous() {
            let (p, dxx, lx) = self.viscoelastic_state(t);
            let x = if lagrangian {
                self.x_axis + (x0 - self.x_axis) * lx.exp()
            } else {
                x0
            };
            let z = if lagrangian {
                self.z_base + (z0 - self.z_base) * h / self.h0
            } else {
                z0
            };
            return Some(match q {
                Quantity::Vx => dxx * (x - self.x_axis),
                Quantity::Vz => -rate * (z - self.z_base),
                Quantity::Pressure | Quantity::TauXx => p,
                Quantity::SqrtJ2 => p.abs(),
                Quantity::StrainRate => 0.5 * (dxx + rate),
                _ => return None,
            });
        }
        let c = self.spreading_factor();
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
