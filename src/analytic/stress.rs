//! Stress histories of a homogeneous visco-elasto-plastic material:
//! Maxwell shear, build-up under pure shear (one layer, layers, and with
//! Drucker–Prager yield), and relaxation.

use crate::geometry::{Region, material_at};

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
