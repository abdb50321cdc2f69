//! Relaxation of a free-surface topography over viscous layers
//! (the propagator matrix of Stokes flow; Crameri et al. 2012).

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
