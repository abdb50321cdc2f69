//! Heat conduction in a column: half-space cooling and the steady geotherm.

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
