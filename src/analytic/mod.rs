//! Closed-form solutions used by scenes, tests and the benchmark.

use crate::geometry::{Region, material_at};
use crate::probe::Quantity;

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

/// Stress build-up in horizontal layers of different Maxwell materials
/// under one pure-shear flow `v = G (x − c)`, `G = [[e, 0], [0, −e]]`,
/// prescribed on every side of a fixed box (material flows through it).
///
/// # Why every layer has the imposed strain rate (and which layering)
///
/// Try the homogeneous flow `v = (e (x − c_x), −e (z − c_z))` in every layer,
/// with a stress uniform in each layer. Across an interface with normal `n`
/// two things must hold:
///
/// 1. the velocity is continuous, so the stretching rate *along* the
///    interface is the same on both sides;
/// 2. the traction `σ·n` is continuous (equilibrium).
///
/// For horizontal interfaces (`n = ẑ`) the tangential rate is `D_xx = e`
/// on both sides (condition 1 holds for the homogeneous flow, and
/// incompressibility fixes `D_zz = −e` too). The traction is
/// `(σ_xz, σ_zz) = (τ_xz, −τ_xx − p)` (2-D deviator, `τ_zz = −τ_xx`):
/// `τ_xz = 0` in every layer because `x` and `z` are the principal axes of
/// `G` and the flow has no spin, and `σ_zz` is made continuous by a pressure
/// jump, `p_i = C − τ_xx,i`. The normal stress along the layers,
/// `σ_xx = τ_xx,i − p_i = 2τ_xx,i − C`, may jump: it acts on no interface.
/// Equilibrium inside each layer holds trivially (uniform stress). So the
/// homogeneous flow with layer-wise stress is the solution, and each layer
/// builds up its own stress at the common rate `D̂_xx = e` with no
/// Jaumann rotation:
///
/// ```text
///   τ_xx,i(t) = 2 η_i e (1 − e^{−μ_i t/η_i})          (Maxwell, eq. 6 with W = 0)
/// ```
///
/// the [`StressBuildup`] closed form per layer. The same argument holds for
/// vertical interfaces (the other principal axis). It fails in simple shear
/// `v_x = γ̇ z` with horizontal layers: there condition 2 makes the shear
/// *stress* `τ_xz` continuous, and layers of different viscosity shear at
/// different rates (a series, Reuss, composite), so no layer sees the
/// imposed rate; and with vertical layers condition 2 fails outright.
///
/// # Where the material came from
///
/// A fixed point `(x, z)` holds at time `t` the material that started at
/// `x₀ = c_x + (x − c_x) e^{−et}`, `z₀ = c_z + (z − c_z) e^{et}` (integrate
/// `v`); its layer is the scene's geometry there. Where `(x₀, z₀)` lies
/// outside the box the material flowed in later with no stress history: no
/// value (`None`). An interface on the centre line `z = c_z` stays put; any
/// other moves with the material, through the fixed mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct LayeredBuildup {
    /// `e`: `D̂_xx = e`, `D̂_zz = −e`.
    pub strain_rate: f64,
    /// The flow's fixed point `c`.
    pub centre: [f64; 2],
    pub box_x: [f64; 2],
    pub box_z: [f64; 2],
    /// The scene's geometry (horizontal layers).
    pub regions: Vec<Region>,
    /// `(η, μ)` of each material by index (`μ = ∞`: viscous).
    pub materials: Vec<(f64, f64)>,
}

impl LayeredBuildup {
    /// Where the material at `(x, z)` at time `t` started (a tracer's
    /// `start` is that already); `None` where it flowed in after `t = 0`.
    pub fn origin(&self, (x, z): (f64, f64), lagrangian: bool, t: f64) -> Option<(f64, f64)> {
        let (x0, z0) = if lagrangian {
            (x, z)
        } else {
            let f = (self.strain_rate * t).exp();
            (
                self.centre[0] + (x - self.centre[0]) / f,
                self.centre[1] + (z - self.centre[1]) * f,
            )
        };
        let tol = 1e-12 * (self.box_x[1] - self.box_x[0]).max(self.box_z[1] - self.box_z[0]);
        let inside = |v: f64, [a, b]: [f64; 2]| v >= a - tol && v <= b + tol;
        (inside(x0, self.box_x) && inside(z0, self.box_z)).then_some((x0, z0))
    }

    /// `τ_xx` of the material at `(x, z)` (a fixed point) or that started
    /// there (a tracer) at time `t`: its layer's `2 η e (1 − e^{−μt/η})`.
    pub fn tau_xx(&self, at: (f64, f64), lagrangian: bool, t: f64) -> Option<f64> {
        let (x0, z0) = self.origin(at, lagrangian, t)?;
        let m = material_at(&self.regions, x0, z0)?;
        let &(viscosity, shear_modulus) = self.materials.get(m as usize)?;
        if !shear_modulus.is_finite() {
            return Some(2.0 * viscosity * self.strain_rate);
        }
        Some(
            StressBuildup {
                strain_rate: self.strain_rate,
                viscosity,
                shear_modulus,
            }
            .tau_xx(t),
        )
    }
}

/// One-dimensional conduction through the depth of the box at rest: the
/// conductive geotherm, transient and steady.
///
/// With `d = z_top − z` the depth, `∂T/∂t = κ ∂²T/∂d² + H` (the energy
/// equation of [`crate::thermal`] with `u = 0` and `T` uniform in x), a
/// fixed surface temperature `T(0) = T_s`, a base `d = L` either fixed,
/// `T(L) = T_b`, or insulating, `∂T/∂d = 0`, and an initial temperature
/// `T(d, 0) = a₀ + a₁ d + a₂ d²` (uniform: a₀).
///
/// Steady geotherm (`κ T'' = −H`):
///
/// ```text
///   fixed base:       T_∞(d) = T_s + (T_b − T_s) d/L + (H/2κ) d (L − d)
///   insulating base:  T_∞(d) = T_s + (H/2κ) d (2L − d)
/// ```
///
/// Transient: `θ = T − T_∞` solves the heat equation with `θ(0) = 0` and
/// `θ(L) = 0` (fixed) or `θ_d(L) = 0` (insulating), whose eigenfunctions are
/// `sin(k_n d)` with `k_n = nπ/L` or `(n − ½)π/L`, `n = 1, 2, …`:
///
/// ```text
///   T(d, t) = T_∞(d) + Σ_n b_n sin(k_n d) e^{−κ k_n² t},
///   b_n = (2/L) ∫₀ᴸ (T(d, 0) − T_∞(d)) sin(k_n d) dd
/// ```
///
/// in closed form for the quadratic `T(d, 0) − T_∞ = c₀ + c₁ d + c₂ d²`
/// (`∫ sin = (1 − cos kL)/k`, `∫ d sin = sin kL/k² − L cos kL/k`,
/// `∫ d² sin = −L² cos kL/k + 2L sin kL/k² + 2(cos kL − 1)/k³`). The series is
/// summed until `κ k_n² t > 40` (`e^{−40} ≈ 4e-18`).
///
/// Limits. From a uniform start `T_0` under a cold top, while the cooled
/// layer is thin against the box (`erfc(L/2√(κt))` negligible), this is
/// half-space cooling (Turcotte & Schubert eq. 4.113):
/// `T = T_s + (T_0 − T_s) erf(d / 2√(κt))`; late, it is the steady geotherm.
/// Unit tests check both limits and the equation itself.
#[derive(Clone, Debug, PartialEq)]
pub struct Conduction {
    /// `κ > 0`.
    pub diffusivity: f64,
    /// `H`, temperature per time.
    pub heating: f64,
    /// `z` of the top (where `d = 0`).
    pub top: f64,
    /// `L`, the depth of the box.
    pub depth: f64,
    /// `T_s`.
    pub surface: f64,
    /// `T_b` (fixed base) or `None` (insulating base).
    pub bottom: Option<f64>,
    /// `[a₀, a₁, a₂]`: `T(d, 0) = a₀ + a₁ d + a₂ d²`.
    pub initial: [f64; 3],
}

impl Conduction {
    /// The steady geotherm as `[s₀, s₁, s₂]`, `T_∞ = s₀ + s₁ d + s₂ d²`.
    fn steady_coefficients(&self) -> [f64; 3] {
        let (l, q) = (self.depth, self.heating / (2.0 * self.diffusivity));
        match self.bottom {
            Some(tb) => [self.surface, (tb - self.surface) / l + q * l, -q],
            None => [self.surface, 2.0 * q * l, -q],
        }
    }

    /// The steady geotherm `T_∞` at depth `d`.
    pub fn steady(&self, d: f64) -> f64 {
        let [s0, s1, s2] = self.steady_coefficients();
        s0 + d * (s1 + d * s2)
    }

    /// The temperature at height `z` at time `t`.
    pub fn temperature(&self, z: f64, t: f64) -> f64 {
        let (l, kappa) = (self.depth, self.diffusivity);
        let d = (self.top - z).clamp(0.0, l);
        let [a0, a1, a2] = self.initial;
        if t <= 0.0 {
            return if d == 0.0 { self.surface } else { a0 + d * (a1 + d * a2) };
        }
        let s = self.steady_coefficients();
        let [c0, c1, c2] = [a0 - s[0], a1 - s[1], a2 - s[2]];
        let shift = if self.bottom.is_some() { 0.0 } else { 0.5 };
        let mut sum = 0.0;
        for n in 1..=1_000_000u32 {
            let k = (n as f64 - shift) * std::f64::consts::PI / l;
            let decay = kappa * k * k * t;
            if decay > 40.0 {
                break;
            }
            let (sk, ck) = (k * l).sin_cos();
            let i0 = (1.0 - ck) / k;
            let i1 = sk / (k * k) - l * ck / k;
            let i2 = -l * l * ck / k + 2.0 * l * sk / (k * k) + 2.0 * (ck - 1.0) / (k * k * k);
            let b = 2.0 / l * (c0 * i0 + c1 * i1 + c2 * i2);
            sum += b * (k * d).sin() * (-decay).exp();
        }
        self.steady(d) + sum
    }
}

/// Stress build-up of a compressible Drucker–Prager Maxwell sample under a
/// prescribed homogeneous flow with deviatoric rate `D̂_xx = ε̇` (no spin, no
/// shear) and volume rate `D_kk = d` (`v = G (x − c)`,
/// `G = [[ε̇ + d/2, 0], [0, −ε̇ + d/2]]`, on every side of a fixed box), with
/// a purely elastic bulk (modulus `K`, no bulk viscosity).
///
/// # Derivation
///
/// The bulk law (eq. 7 with `ξ → ∞`) is `ṗ = −K D_kk`, so from `p(0) = 0`
///
/// ```text
///   p(t) = −K d t,     τ_y(t) = C cos φ + p(t) sin φ = c₀ + s t,
///   c₀ = C cos φ,      s = −K d sin φ
/// ```
///
/// (`τ_y` of [`crate::material::YieldLaw::yield_stress`]; plastic flow is
/// deviatoric, so yield leaves `p` alone). The deviatoric law is Maxwell with
/// a plastic rate along the stress: `τ̇/(2μ) + τ/(2η) + D_p = D̂` (eq. 6; the
/// Jaumann terms vanish without spin), one component `τ = τ_xx` since
/// `τ_xz = 0`, and `√J₂ = |τ_xx|` ([`crate::rheology::invariant`]). With
/// `α = η/μ` and `T = 2ηε̇` (taking `ε̇ > 0`; the stress has the sign of `ε̇`):
///
/// 1. Visco-elastic, `D_p = 0`, while `τ < τ_y`:
///    `τ(t) = T (1 − e^{−t/α})`. It reaches the yield stress at the first
///    root `t₁` of `f(t) = T (1 − e^{−t/α}) − c₀ − s t`. `f(0) = −c₀ < 0`
///    and `f` is concave (`f'' = −T e^{−t/α}/α²`), largest at
///    `t* = α ln(T/(α s))` for `s > 0`; the sample yields iff `f(t*) ≥ 0`
///    (for `s ≤ 0`, iff `f` turns positive at all), and `t₁ ∈ (0, t*]` is
///    found by bisection on the increasing branch.
/// 2. At yield, `τ = τ_y(t)`, `τ̇ = s`, for as long as the plastic rate this
///    asks for is not negative:
///    `D_p = ε̇ − s/(2μ) − τ_y(t)/(2η) ≥ 0`  ⇔  `τ_y(t) ≤ T − α s`,
///    i.e. until `t₂ = (T − α s − c₀)/s` (∞ for `s ≤ 0`). The plastic strain
///    (the code's `ε_p = ∫ |D_p| dt`, `|D_p| = D_p,xx` here) is
///
///    ```text
///      ε_p(t) = (ε̇ − s/(2μ) − c₀/(2η)) (t − t₁) − s (t² − t₁²)/(4η)
///    ```
/// 3. For `t > t₂` the visco-elastic stress grows more slowly than `τ_y`
///    and the sample unloads elastically from `τ₂ = T − α s`:
///    `τ = T − (T − τ₂) e^{−(t − t₂)/α}` (below `τ_y`: a concave curve
///    tangent to the line `τ_y(t)` at `t₂`), and `ε_p` stays at `ε_p(t₂)`.
///
/// Up to `t₂` the stress is `min(T (1 − e^{−t/α}), τ_y(t))`. With `φ = 0`
/// (`s = 0`) this is the von Mises build-up, `t₁ = α ln(T/(T − C))`.
#[derive(Clone, Debug, PartialEq)]
pub struct DruckerPragerBuildup {
    /// `ε̇ = D̂_xx`.
    pub strain_rate: f64,
    /// `d = D_kk`.
    pub divergence: f64,
    pub viscosity: f64,
    pub shear_modulus: f64,
    pub bulk_modulus: f64,
    pub cohesion: f64,
    /// `φ` in radians.
    pub friction_angle: f64,
}

impl DruckerPragerBuildup {
    /// `(T, α, c₀, s)` of the derivation.
    fn constants(&self) -> (f64, f64, f64, f64) {
        let (sin, cos) = self.friction_angle.sin_cos();
        (
            2.0 * self.viscosity * self.strain_rate.abs(),
            self.viscosity / self.shear_modulus,
            self.cohesion * cos,
            -self.bulk_modulus * self.divergence * sin,
        )
    }

    /// `p(t) = −K d t`.
    pub fn pressure(&self, t: f64) -> f64 {
        -self.bulk_modulus * self.divergence * t
    }

    /// `τ_y(t) = c₀ + s t`.
    pub fn yield_stress(&self, t: f64) -> f64 {
        let (_, _, c0, s) = self.constants();
        c0 + s * t
    }

    /// The onset of yield `t₁` (`None`: the sample never yields).
    pub fn yield_time(&self) -> Option<f64> {
        let (tt, alpha, c0, s) = self.constants();
        let f = |t: f64| -tt * (-t / alpha).exp_m1() - c0 - s * t;
        let upper = if s > 0.0 {
            if tt <= alpha * s {
                return None;
            }
            alpha * (tt / (alpha * s)).ln()
        } else {
            // f increases for ever; double until it is positive.
            let mut t = alpha;
            while f(t) < 0.0 {
                t *= 2.0;
                if t > 1e6 * alpha {
                    return None;
                }
            }
            t
        };
        if f(upper) < 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (0.0, upper);
        while hi - lo > f64::EPSILON * hi {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(hi)
    }

    /// The end of yield `t₂` (∞ when `τ_y` does not grow).
    pub fn unloading_time(&self) -> f64 {
        let (tt, alpha, c0, s) = self.constants();
        if s > 0.0 {
            (tt - alpha * s - c0) / s
        } else {
            f64::INFINITY
        }
    }

    /// `τ_xx(t)`.
    pub fn tau_xx(&self, t: f64) -> f64 {
        let (tt, alpha, _, s) = self.constants();
        let t2 = self.unloading_time();
        let magnitude = if self.yield_time().is_some() && t > t2 {
            tt - alpha * s * (-(t - t2) / alpha).exp()
        } else {
            (-tt * (-t / alpha).exp_m1()).min(self.yield_stress(t))
        };
        magnitude.copysign(self.strain_rate)
    }

    /// The accumulated plastic strain `ε_p(t)`.
    pub fn plastic_strain(&self, t: f64) -> f64 {
        let Some(t1) = self.yield_time() else {
            return 0.0;
        };
        let (_, _, c0, s) = self.constants();
        let (eta, mu) = (self.viscosity, self.shear_modulus);
        let t = t.min(self.unloading_time());
        if t <= t1 {
            return 0.0;
        }
        (self.strain_rate.abs() - s / (2.0 * mu) - c0 / (2.0 * eta)) * (t - t1) - s * (t * t - t1 * t1) / (4.0 * eta)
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

    /// `erf` by its Taylor series (to ~1e-10 for x ≤ 3.5; tests only).
    fn erf(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..200 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        2.0 / std::f64::consts::PI.sqrt() * sum
    }

    fn cooling(bottom: Option<f64>, heating: f64) -> Conduction {
        Conduction {
            diffusivity: 1.0,
            heating,
            top: 1.0,
            depth: 1.0,
            surface: 0.0,
            bottom,
            initial: [1.0, 0.0, 0.0],
        }
    }

    /// Early on, the series is half-space cooling `erf(d/2√(κt))` (the base
    /// is 7 thermal lengths away at t = 0.005).
    #[test]
    fn conduction_is_half_space_cooling_early() {
        assert!((erf(1.0) - 0.842_700_792_949_714_9).abs() < 1e-14);
        for bottom in [Some(1.0), None] {
            let c = cooling(bottom, 0.0);
            for t in [1e-4f64, 5e-3] {
                for k in 0..=20 {
                    let d = 0.02 * k as f64;
                    // Past x = 3.5 the series loses its digits; erfc(3.5) = 7.4e-7.
                    let x = d / (2.0 * t.sqrt());
                    let (hs, tol) = if x <= 3.5 { (erf(x), 1e-8) } else { (1.0, 1e-6) };
                    let v = c.temperature(1.0 - d, t);
                    assert!((v - hs).abs() < tol, "t {t} d {d}: {v} against {hs}");
                }
            }
        }
    }

    /// Late, the steady geotherms: linear, and with internal heating.
    #[test]
    fn conduction_reaches_the_steady_geotherm() {
        for (bottom, h, t) in [(Some(1.0), 0.0, 5.0), (Some(1.0), 3.0, 5.0), (None, 3.0, 20.0)] {
            let c = cooling(bottom, h);
            for k in 0..=10 {
                let d = 0.1 * k as f64;
                let steady = match bottom {
                    Some(tb) => tb * d + h / 2.0 * d * (1.0 - d),
                    None => h / 2.0 * d * (2.0 - d),
                };
                let v = c.temperature(1.0 - d, t);
                assert!((v - steady).abs() < 1e-9, "{bottom:?} H {h}: {v} against {steady}");
            }
        }
    }

    /// The series solves `T_t = κ T_dd + H` with its boundary conditions
    /// (finite differences at an intermediate time), from a quadratic start.
    #[test]
    fn conduction_solves_the_heat_equation() {
        for bottom in [Some(0.5), None] {
            let c = Conduction {
                diffusivity: 0.7,
                heating: 2.0,
                top: 0.5,
                depth: 2.0,
                surface: 0.2,
                bottom,
                initial: [1.0, -0.3, 0.4],
            };
            let t = 0.05;
            let (ht, hz) = (1e-5, 1e-3);
            for z in [-1.2, -0.5, 0.1] {
                let tt = (c.temperature(z, t + ht) - c.temperature(z, t - ht)) / (2.0 * ht);
                let tzz = (c.temperature(z + hz, t) - 2.0 * c.temperature(z, t) + c.temperature(z - hz, t)) / (hz * hz);
                let residual = tt - (0.7 * tzz + 2.0);
                assert!(residual.abs() < 1e-4, "{bottom:?} z {z}: residual {residual}");
            }
            assert!((c.temperature(0.5, t) - 0.2).abs() < 1e-12);
            match bottom {
                Some(tb) => assert!((c.temperature(-1.5, t) - tb).abs() < 1e-12),
                None => {
                    let slope = (c.temperature(-1.5 + hz, t) - c.temperature(-1.5, t)) / hz;
                    assert!(slope.abs() < 1e-2, "flux at the base {slope}");
                }
            }
            // Before the first step: the initial quadratic below the top.
            assert!((c.temperature(-0.5, 0.0) - (1.0 - 0.3 + 0.4)).abs() < 1e-15);
        }
    }

    /// Two layers sheared together: each builds up its own stress, and the
    /// material a fixed point holds is traced back along the flow.
    #[test]
    fn layered_buildup_reads_each_layer() {
        use crate::geometry::Shape;
        let l = LayeredBuildup {
            strain_rate: -0.01,
            centre: [0.0, 0.0],
            box_x: [-0.5, 0.5],
            box_z: [-0.5, 0.5],
            regions: vec![
                Region {
                    shape: Shape::Everywhere,
                    material: 0,
                    initial_stress: None,
                },
                Region {
                    shape: Shape::Layer { z: [0.2, 0.5] },
                    material: 1,
                    initial_stress: None,
                },
            ],
            materials: vec![(1.0, 1.0), (4.0, 2.0)],
        };
        let t: f64 = 2.0;
        let lower = 2.0 * 1.0 * -0.01 * -(-t).exp_m1();
        let upper = 2.0 * 4.0 * -0.01 * -(-t * 0.5).exp_m1();
        assert_eq!(l.tau_xx((0.0, -0.3), false, t), Some(lower));
        assert_eq!(l.tau_xx((0.0, 0.3), false, t), Some(upper));
        // Extension in z: the face at 0.2 has moved up to 0.2 e^{0.02}.
        assert_eq!(l.tau_xx((0.0, 0.2035), false, t), Some(lower));
        assert_eq!(l.tau_xx((0.0, 0.2035), true, t), Some(upper));
        // Shortening in x: near the side the material flowed in after t = 0.
        assert_eq!(l.tau_xx((0.495, 0.0), false, t), None);
    }
}

/// The base of a layered column under a free surface: what the flow sees
/// below its lowest layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnBase {
    /// `v = 0`.
    NoSlip,
    /// `v_z = 0`, `σ_xz = 0`.
    FreeSlip,
}

/// One layer of a column: thickness and viscosity (incompressible, Newtonian).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViscousLayer {
    pub thickness: f64,
    pub viscosity: f64,
}

/// The relaxation rate `1/τ` of a free-surface topography `h = h₀ cos kx`
/// over a stack of viscous layers (bottom first) of one density `ρ` under
/// gravity `g` (`rho_g = ρ g`), from the propagator matrix of Stokes flow.
///
/// # Derivation
///
/// One Fourier mode, linearised about the flat surface: `v_z = W(z) cos kx`,
/// `v_x = U(z) sin kx`, and the stress's departure from the lithostatic
/// state `−ρ g (z_top − z)`: `σ_zz = Σ_zz(z) cos kx`, `σ_xz = Σ_xz(z) sin kx`,
/// `σ_xx = Σ_xx(z) cos kx`. In a layer of viscosity `η` (uniform density,
/// so the lithostatic state carries the whole body force):
///
/// ```text
///   continuity   k U + W' = 0                      →  W'    = −k U
///   τ_xz = η(∂_z v_x + ∂_x v_z) = η (U' − k W)     →  U'    =  k W + Σ_xz/η
///   z-momentum   ∂_z σ_zz + ∂_x σ_xz = 0           →  Σ_zz' = −k Σ_xz
///   x-momentum   ∂_x σ_xx + ∂_z σ_xz = 0           →  Σ_xz' =  k Σ_xx
///   σ_xx − σ_zz = 2η(∂_x v_x − ∂_z v_z) = 4ηk U    →  Σ_xz' =  k Σ_zz + 4ηk² U
/// ```
///
/// In the variables `y = (W, U, Σ_zz/2ηk, Σ_xz/2ηk)` this is `y' = k A y`,
///
/// ```text
///   A = [ 0 −1  0  0 ]        P(ξ) = exp(ξA), ξ = k d, C = cosh ξ, S = sinh ξ:
///       [ 1  0  0  2 ]
///       [ 0  0  0 −1 ]        [ C − ξS   −ξC      S − ξC   −ξS    ]
///       [ 0  2  1  0 ]        [ ξC       C + ξS   ξS       S + ξC ]
///                             [ S − ξC   −ξS      C − ξS   −ξC    ]
///                             [ ξS       S + ξC   ξC       C + ξS ]
/// ```
///
/// (`P(0) = I` and `P' = A P` entry by entry; the general solution is the
/// biharmonic `W = (a + b z) e^{kz} + (c + d z) e^{−kz}`). `P(k d)` carries
/// `y` from a layer's base to its top. The dimensional state `(W, U, Σ_zz,
/// Σ_xz)` is continuous across an interface (velocity and traction), so
/// passing from a layer of `η_i` into one of `η_{i+1}` rescales the two
/// stress entries of `y` by `η_i/η_{i+1}`.
///
/// The base leaves two entries of `y` free: no slip `W = U = 0` (`Σ_zz`,
/// `Σ_xz` free), free slip `W = Σ_xz = 0` (`U`, `Σ_zz` free). The top is the
/// displaced surface `z_top + h` with no traction: `Σ_xz = 0` and, to first
/// order in `h`, `σ_zz^lith(z_top + h) + Σ_zz = 0`, i.e. `Σ_zz = −ρ g h`.
/// These two conditions fix the two free entries (a 2 × 2 solve), and the
/// surface moves with the material, `dh/dt = W(z_top)`, so the topography
/// decays as `e^{−t/τ}` with
///
/// ```text
///   1/τ = −W(z_top)/h.
/// ```
///
/// One layer of thickness `H` (`ξ = kH`, `τ₀ = 2ηk/(ρg)`, the half-space
/// time), solving the 2 × 2 by hand:
///
/// ```text
///   no-slip base:    τ = τ₀ (C² + ξ²)/(S C − ξ)
///   free-slip base:  τ = τ₀ (S C + ξ)/S²
/// ```
///
/// both `→ τ₀` as `ξ → ∞` ([`uniform_layer_relaxation_time`]).
pub fn relaxation_rate(wavenumber: f64, layers: &[ViscousLayer], rho_g: f64, base: ColumnBase) -> f64 {
    let k = wavenumber;
    // The two solutions that satisfy the base, in the lowest layer's variables.
    let mut columns: [[f64; 4]; 2] = match base {
        ColumnBase::NoSlip => [[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
        ColumnBase::FreeSlip => [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
    };
    let mut viscosity = layers.first().map_or(1.0, |l| l.viscosity);
    for layer in layers {
        let r = viscosity / layer.viscosity;
        viscosity = layer.viscosity;
        let p = layer_propagator(k * layer.thickness);
        for y in &mut columns {
            y[2] *= r;
            y[3] *= r;
            let mut next = [0.0; 4];
            for (i, row) in p.iter().enumerate() {
                next[i] = row.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
            }
            *y = next;
        }
    }
    // Top: c₁ y₁ + c₂ y₂ with Σ_xz = 0 and Σ_zz/2ηk = −ρ g h/2ηk (h = 1).
    let [y1, y2] = columns;
    let load = -rho_g / (2.0 * viscosity * k);
    let det = y1[2] * y2[3] - y2[2] * y1[3];
    let (c1, c2) = (load * y2[3] / det, -load * y1[3] / det);
    -(c1 * y1[0] + c2 * y2[0])
}

/// `P(ξ) = exp(ξA)` of [`relaxation_rate`]: the propagator of
/// `y = (W, U, Σ_zz/2ηk, Σ_xz/2ηk)` across a layer of `ξ = k d`.
fn layer_propagator(xi: f64) -> [[f64; 4]; 4] {
    let (s, c) = (xi.sinh(), xi.cosh());
    [
        [c - xi * s, -xi * c, s - xi * c, -xi * s],
        [xi * c, c + xi * s, xi * s, s + xi * c],
        [s - xi * c, -xi * s, c - xi * s, -xi * c],
        [xi * s, s + xi * c, xi * c, c + xi * s],
    ]
}

/// The closed-form relaxation time of one layer of thickness `H` and
/// viscosity `η` ([`relaxation_rate`]'s one-layer limit).
pub fn uniform_layer_relaxation_time(
    wavenumber: f64,
    thickness: f64,
    viscosity: f64,
    rho_g: f64,
    base: ColumnBase,
) -> f64 {
    let xi = wavenumber * thickness;
    let (s, c) = (xi.sinh(), xi.cosh());
    let half_space = 2.0 * viscosity * wavenumber / rho_g;
    match base {
        ColumnBase::NoSlip => half_space * (c * c + xi * xi) / (s * c - xi),
        ColumnBase::FreeSlip => half_space * (s * c + xi) / (s * s),
    }
}

/// A cosine topography `h = h₀ cos(2π(x − x_c)/λ)` relaxing on a free
/// surface over horizontal viscous layers: `h(x, t) = h(x, 0) e^{−t/τ}`,
/// `τ` from [`relaxation_rate`] (Crameri et al. 2012, case 1:
/// docs/benchmarks.md B10).
#[derive(Clone, Debug, PartialEq)]
pub struct TopographyRelaxation {
    /// `h₀`.
    pub amplitude: f64,
    /// `λ`.
    pub wavelength: f64,
    /// `x_c`, where `h = h₀`.
    pub crest: f64,
    /// `τ`.
    pub relaxation_time: f64,
}

impl TopographyRelaxation {
    /// `h(x, t)`.
    pub fn topography(&self, x: f64, t: f64) -> f64 {
        let k = 2.0 * std::f64::consts::PI / self.wavelength;
        self.amplitude * (k * (x - self.crest)).cos() * (-t / self.relaxation_time).exp()
    }

    /// `max_x h = |h₀| e^{−t/τ}`: the crest's value (the trough's where
    /// `h₀ < 0`), the maximum over any stretch that holds one.
    pub fn maximum(&self, t: f64) -> f64 {
        self.amplitude.abs() * (-t / self.relaxation_time).exp()
    }
}

#[cfg(test)]
mod relaxation_tests {
    use super::*;

    const YEAR: f64 = 365.25 * 86400.0;

    /// Crameri et al. (2012), case 1: k = 2π/2800 km, ρ g = 3300 · 10.
    fn crameri(layers: &[ViscousLayer], base: ColumnBase) -> f64 {
        1.0 / relaxation_rate(2.0 * std::f64::consts::PI / 2.8e6, layers, 3.3e4, base) / (1e3 * YEAR)
    }

    const MANTLE: ViscousLayer = ViscousLayer {
        thickness: 6e5,
        viscosity: 1e21,
    };
    const LID: ViscousLayer = ViscousLayer {
        thickness: 1e5,
        viscosity: 1e23,
    };

    /// The propagator through one layer against the closed forms derived
    /// by hand from the top conditions (and, deep, the half-space time
    /// `2ηk/ρg`), over both bases and kH from thin to deep. Bounds 3× the
    /// measured round-off.
    #[test]
    fn one_layer_matches_the_closed_forms() {
        for base in [ColumnBase::NoSlip, ColumnBase::FreeSlip] {
            for kh in [0.05, 0.3, 1.0, std::f64::consts::FRAC_PI_2, 3.0, 8.0] {
                let (k, eta, rho_g) = (2.0, 3.0, 5.0);
                let layer = ViscousLayer {
                    thickness: kh / k,
                    viscosity: eta,
                };
                let tau = 1.0 / relaxation_rate(k, &[layer], rho_g, base);
                let closed = uniform_layer_relaxation_time(k, kh / k, eta, rho_g, base);
                // Measured: ≤ 7.8e-15 at kH ≥ 0.3, 3.3e-14 at kH = 0.05 (S C − ξ ∝ ξ³ cancels).
                assert!(
                    (tau / closed - 1.0).abs() < 1e-13,
                    "{base:?} kH = {kh}: {tau} against {closed}"
                );
            }
            let deep = 1.0
                / relaxation_rate(
                    2.0,
                    &[ViscousLayer {
                        thickness: 10.0,
                        viscosity: 3.0,
                    }],
                    5.0,
                    base,
                );
            // kH = 20: the base's share is O(kH e^{−2kH}) ~ 2e-16; measured
            // 4.6e-14, the round-off of the propagator's e^{kH} entries.
            let e = (deep / (2.0 * 3.0 * 2.0 / 5.0) - 1.0).abs();
            assert!(e < 1.4e-13, "{base:?}: deep {deep}");
        }
    }

    /// Two layers of one viscosity are one layer; the published case 1 and
    /// its variants (docs/benchmarks.md B10: 14.81 kyr, 8.047 kyr with a
    /// free-slip base, 8.984 kyr without the lid).
    #[test]
    fn two_layers_give_crameri_case_1() {
        let same = ViscousLayer { viscosity: 1e21, ..LID };
        for base in [ColumnBase::NoSlip, ColumnBase::FreeSlip] {
            let split = crameri(&[MANTLE, same], base);
            let whole = crameri(
                &[ViscousLayer {
                    thickness: 7e5,
                    viscosity: 1e21,
                }],
                base,
            );
            assert!((split / whole - 1.0).abs() < 1e-14, "{base:?}: {split} against {whole}");
        }
        // Measured: 14.8108, 8.04713, 8.98435 kyr (Julian year); the bounds
        // are the published numbers' rounding.
        let lid = crameri(&[MANTLE, LID], ColumnBase::NoSlip);
        assert!((lid - 14.81).abs() < 0.005, "no slip: {lid} kyr");
        let free = crameri(&[MANTLE, LID], ColumnBase::FreeSlip);
        assert!((free - 8.047).abs() < 0.0005, "free slip: {free} kyr");
        let bare = crameri(
            &[ViscousLayer {
                thickness: 7e5,
                viscosity: 1e21,
            }],
            ColumnBase::NoSlip,
        );
        assert!((bare - 8.984).abs() < 0.0005, "no lid: {bare} kyr");
    }
}
