//! Thin elastic plate on a fluid under a line load (B3).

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
