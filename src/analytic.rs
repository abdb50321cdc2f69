//! Closed-form solutions used by scenes, tests and the benchmark.

use crate::probe::Quantity;

/// An analytic solution a probe can be compared with.
#[derive(Clone, Debug, PartialEq)]
pub enum Analytic {
    Compression(Compression),
    MaxwellShear(MaxwellShear),
    StressBuildup(StressBuildup),
    Relaxation(Relaxation),
    Flexure(Flexure),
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

    fn value(&self, q: Quantity, (x0, z0): (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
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

/// Simple shear of a Maxwell body with the Jaumann rate (Farrington et al.
/// 2014; docs/benchmarks.md B2): a layer of height `h` sheared by its top at speed
/// `V` until `until`, then held.
///
/// For `t ≤ until`: `τ_xz = e^{−μt/η} (C₂ cos(Vt/h) − C₁ sin(Vt/h)) − C₂` with
/// `C₁ = −V²η²μ/(μ²h² + V²η²)`, `C₂ = −Vhημ²/(μ²h² + V²η²)`; after it,
/// `τ_xz = τ_xz(until) e^{−μ(t − until)/η}`. The rotation frequency `V/h` is
/// twice the spin `W_xz = V/(2h)`: the Jaumann terms make the stress oscillate.
#[derive(Clone, Debug, PartialEq)]
pub struct MaxwellShear {
    pub speed: f64,
    pub height: f64,
    pub until: f64,
    pub viscosity: f64,
    pub shear_modulus: f64,
}

impl MaxwellShear {
    pub fn tau_xz(&self, t: f64) -> f64 {
        let (v, h, eta, mu) = (self.speed, self.height, self.viscosity, self.shear_modulus);
        let den = mu * mu * h * h + v * v * eta * eta;
        let c1 = -v * v * eta * eta * mu / den;
        let c2 = -v * h * eta * mu * mu / den;
        let load = |t: f64| (-mu * t / eta).exp() * (c2 * (v * t / h).cos() - c1 * (v * t / h).sin()) - c2;
        if t <= self.until {
            load(t)
        } else {
            load(self.until) * (-mu * (t - self.until) / eta).exp()
        }
    }

    /// Deborah number of the loading: relaxation time over loading time.
    pub fn deborah_number(&self) -> f64 {
        self.viscosity / self.shear_modulus / self.until
    }
}

/// Stress build-up under pure shear at a constant strain rate `ε̇`
/// (`D̂_xx = ε̇`): `τ_xx = 2 η ε̇ (1 − e^{−t/α})`, `α = η/μ`.
#[derive(Clone, Debug, PartialEq)]
pub struct StressBuildup {
    pub strain_rate: f64,
    pub viscosity: f64,
    pub shear_modulus: f64,
}

impl StressBuildup {
    pub fn tau_xx(&self, t: f64) -> f64 {
        2.0 * self.viscosity * self.strain_rate * -(-t * self.shear_modulus / self.viscosity).exp_m1()
    }
}

/// Relaxation of an initial stress with no flow: `τ = τ₀ e^{−t/α}`.
#[derive(Clone, Debug, PartialEq)]
pub struct Relaxation {
    /// `(τ_xx, τ_xz)` at t = 0.
    pub initial: [f64; 2],
    pub relaxation_time: f64,
}

/// Thin elastic plate on a fluid under a line load (Turcotte & Schubert,
/// docs/benchmarks.md B3), for an incompressible plate in plane strain.
///
/// Flexural rigidity `D = E h³/(12(1 − ν²))`; with `ν = ½` (incompressible)
/// `E = 2μ(1 + ν) = 3μ` and `1 − ν² = ¾`, so `D = μ h³/3`. Flexural parameter
/// `α = (4D/(Δρ g))^{1/4}`. Continuous plate under the line load `V0` at
/// `x_load`: `w = −w0 e^{−u}(cos u + sin u)`, `u = |x − x_load|/α`,
/// `w0 = V0 α³/(8D)`; the forebulge is the maximum of `w` at `u = π`, height
/// `w0 e^{−π}`. Broken plate (free end at the load): `w = −w0 e^{−u} cos u`,
/// `w0 = V0 α³/(4D)`; forebulge at `u = 3π/4`, height `w0 e^{−3π/4}/√2`.
/// `w` is positive upwards (the topography `h`).
#[derive(Clone, Debug, PartialEq)]
pub struct Flexure {
    /// Flexural parameter `α`.
    pub alpha: f64,
    /// Deflection under the load, `w0 > 0` (downwards).
    pub w0: f64,
    pub x_load: f64,
    pub broken: bool,
}

impl Flexure {
    /// From the plate's shear modulus and thickness, the density contrast
    /// under it, gravity and the full line load (per unit length).
    pub fn new(
        shear_modulus: f64,
        thickness: f64,
        density_contrast: f64,
        g: f64,
        load: f64,
        x_load: f64,
        broken: bool,
    ) -> Self {
        let d = shear_modulus * thickness.powi(3) / 3.0;
        let alpha = (4.0 * d / (density_contrast * g)).powf(0.25);
        let w0 = load * alpha.powi(3) / if broken { 4.0 * d } else { 8.0 * d };
        Flexure {
            alpha,
            w0,
            x_load,
            broken,
        }
    }
    /// Deflection (positive up) at `x`.
    pub fn deflection(&self, x: f64) -> f64 {
        let u = (x - self.x_load).abs() / self.alpha;
        if self.broken {
            -self.w0 * (-u).exp() * u.cos()
        } else {
            -self.w0 * (-u).exp() * (u.cos() + u.sin())
        }
    }
    /// Forebulge `(x, height)` (on the side `x > x_load`).
    pub fn bulge(&self) -> (f64, f64) {
        let u = if self.broken {
            0.75 * std::f64::consts::PI
        } else {
            std::f64::consts::PI
        };
        (
            self.x_load + u * self.alpha,
            self.deflection(self.x_load + u * self.alpha),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flexure_matches_the_textbook_numbers() {
        // D = 93.75 · 0.2³ / 3 = 0.25, α = (4 · 0.25)^{1/4} = 1, w0 = 0.02/(8 · 0.25) = 0.01.
        let f = Flexure::new(93.75, 0.2, 1.0, 1.0, 0.02, 0.0, false);
        assert!((f.alpha - 1.0).abs() < 1e-12 && (f.w0 - 0.01).abs() < 1e-12);
        assert!((f.deflection(0.0) + 0.01).abs() < 1e-15);
        // First zero at 3πα/4, forebulge +0.0432 w0 at πα.
        assert!(f.deflection(0.75 * std::f64::consts::PI).abs() < 1e-15);
        let (xb, hb) = f.bulge();
        assert!((xb - std::f64::consts::PI).abs() < 1e-12 && (hb / f.w0 - 0.04321).abs() < 1e-4);
        let b = Flexure::new(93.75, 0.2, 1.0, 1.0, 0.02, 0.0, true);
        assert!((b.w0 - 0.02).abs() < 1e-12);
        assert!((b.bulge().1 / b.w0 - 0.0670).abs() < 1e-3);
    }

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
            shear_modulus: None,
            bulk_modulus: None,
        };
        assert!((c.spreading_factor() - 0.6).abs() < 1e-15);
        let path = |t: f64| 0.25 * (1.0 / c.height(t)).powf(0.6);
        let (t, h) = (0.3, 1e-6);
        let fd = (path(t + h) - path(t - h)) / (2.0 * h);
        let v = c.value(Quantity::Vx, (0.25, 0.5), true, t).unwrap();
        assert!((fd - v).abs() < 1e-8 * v.abs(), "{fd} {v}");
    }

    /// The RK4 state of a visco-elastic sample against the paper's closed
    /// form, eq. 25. As printed, eq. 25's exponent `(b/a)(h₀ − Vt)` lacks a
    /// `1/V` (solve `a ṗ + b p = −2V/(h₀ − Vt)` with `u = h₀ − Vt` to see it);
    /// with `k = b/(aV)`, `p = (2/a) e^{ku} [ln(u/h₀) + Σ_i (−k)^i (u^i − h₀^i)/(i·i!)]`.
    #[test]
    fn viscoelastic_state_matches_eq_25() {
        for (v, mu) in [(1.0, 1e4), (2.0, 1e5)] {
            let c = Compression {
                speed: v,
                h0: 1.0,
                z_base: 0.0,
                x_axis: 0.0,
                viscosity: 1e6,
                bulk_viscosity: Some(4e6),
                shear_modulus: Some(mu),
                bulk_modulus: Some(3e5),
            };
            let a = -(1.0 / 3e5 + 1.0 / mu);
            let b = -(1.0 / 4e6 + 1.0 / 1e6);
            let k = b / (a * v);
            let t = 0.2;
            let u = 1.0 - v * t;
            let mut series = (u / 1.0f64).ln();
            let mut fact = 1.0;
            for i in 1..30 {
                fact *= i as f64;
                series += (-k).powi(i) * (u.powi(i) - 1.0) / (i as f64 * fact);
            }
            let p25 = 2.0 / a * (k * u).exp() * series;
            let (p, _, _) = c.viscoelastic_state(t);
            assert!((p - p25).abs() < 1e-9 * p25.abs(), "{p} against eq. 25: {p25}");
        }
    }

    /// Underworld2's peak value of the simple-shear benchmark (docs/benchmarks.md B2).
    #[test]
    fn maxwell_shear_peak() {
        let m = MaxwellShear {
            speed: 0.05,
            height: 1.0,
            until: 1.0,
            viscosity: 100.0,
            shear_modulus: 100.0,
        };
        assert!((m.tau_xz(1.0) - 3.1596).abs() < 1e-4, "{}", m.tau_xz(1.0));
        assert_eq!(m.tau_xz(0.0), 0.0);
    }
}
