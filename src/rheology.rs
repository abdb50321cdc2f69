//! The constitutive update: what each particle contributes to the element
//! integrals (effective viscosity, stress history, bulk law) and, after a
//! solve, the particle's new stress and pressure.
//!
//! # Maxwell visco-elasticity (eqs. 6–16)
//!
//! Eq. 6 with the Jaumann rate (eq. 8) differenced over an interval `h`
//! (eq. 10) gives, solving for the new stress,
//!
//! ```text
//!   τ^{n+1} [1/(2μh) + 1/(2η)] = D̂^{n+1} + τ̃^n/(2μh),   τ̃^n = τ^n + h (W τ^n − τ^n W)
//!   τ^{n+1} = η_eff (2 D̂^{n+1} + τ̃^n/(μ h)),            η_eff = η μ h/(η + μ h)   (eq. 13)
//! ```
//!
//! The factor 2 on `D̂` is eq. 33's: eqs. 11 and 14 of the paper drop it. So
//! `τ^{n+1} = 2 η_eff D̂ + χ` with the history stress `χ = a τ̃^n`,
//! `a = η_eff/(μh) = α/(α + h)`, `α = η/μ`; here the stored `τ^n` already
//! carries the rotation of the steps before ("Rotation" below), so the
//! solve takes `τ̃^n = τ^n`. In the momentum equation `χ` is
//! known, so it moves to the right-hand side as `−∫ Bᵀ χ dΩ` (eq. 16; the
//! minus sign is checked by the build-up tests, not by reading).
//!
//! Two schemes share this form over an interval `h` and differ in `η_eff`
//! and `a`:
//!
//! * [`HistoryScheme::FirstOrder`] — the paper's backward difference above.
//! * [`HistoryScheme::Exponential`] — the exact solution of
//!   `τ̇ + τ/α = 2μ D̂` for a strain rate held over the interval:
//!   `a = e^{−h/α}`, `η_eff = η (1 − e^{−h/α})`. Exact for constant strain
//!   rates at any interval, unconditionally stable (`a ∈ (0, 1)`).
//!
//! # Smoothing (Moresi et al. 2003)
//!
//! With smoothing (the default) the interval is the scene's elastic step,
//! `h = dt_e`, whatever the Courant step `dt ≤ dt_e`: the solve's effective
//! viscosity does not change with `dt`. After the solve the stored history
//! moves towards the new stress by a weight `φ`:
//! `τ ← τ + φ (τ_new − τ)`, turned by the rotation below. The first-order scheme uses the
//! 2003 paper's `φ = dt/dt_e`, which relaxes with the effective time
//! `α + dt_e` (the first-order error in `dt_e`). The exponential scheme uses
//! `φ = (1 − e^{−dt/α})/(1 − e^{−dt_e/α})`, which makes the stored stress the
//! exact Maxwell stress after `dt` for a constant strain rate:
//! `τ + φ(1 − a)(2ηD̂ − τ) = e^{−dt/α} τ + (1 − e^{−dt/α}) 2ηD̂`. (Both rotate
//! the retained part of the history too, which the 2003 formula omits; it
//! keeps the smoothed history objective.) Without smoothing `h = dt` and
//! `φ = 1` (the 2001 scheme when first order).
//!
//! Why smoothing matters even for an exact integrator: with `h = dt ≪ α`,
//! `η_eff ≈ μ dt` is tiny, and the velocity answers every small imbalance of
//! the history forces (an interface particle entering an element) with a
//! large, one-step jump. Measured on the visco-elastic compression test at
//! 64²: exponential over `dt` gave single-step spikes of 9.5 % in Vx at I;
//! over `dt_e` with the weight above, none.
//!
//! # Rotation
//!
//! The Jaumann terms `W τ − τ W` (eq. 8) rotate the stored stress, over each
//! step `dt`, with the spin `W` of that step's own solve, after its Maxwell
//! update, the velocity that moves the particles over the step also turning
//! their stress. Of the smoothed update `τ + φ (τ_new − τ)`, the retained
//! history `(1 − φ(1 − a)) τ` turns over the whole step and the increment
//! `φ (τ_new − a τ)` it gained over the step over half of it (on average it
//! was added at the middle of the step):
//!
//! ```text
//!   τ ← R(W, dt) (1 − φ(1 − a)) τ + R(W, dt/2) φ (τ_new − a τ)
//! ```
//!
//! which is second order in the spin for a constant `W` (the Maxwell shear's
//! error over its history: 9.4e-7, where turning the whole update over the
//! step gave 1e-4). `R` is the orthogonal Cayley rotation of angle
//! `2 atan(w dt)` (`w = W_xz`, [`rotate_history`]), which agrees with
//! `τ + dt (Wτ − τW)` to second order and keeps the invariant exactly (the
//! explicit form grows it by `(1 + 4w²dt²)^{1/2}` per step: 1.3 % over one
//! turn at 1000 steps per turn).
//! The paper's eq. 10 evaluates the Jaumann terms at the start of the
//! interval: the solve's history `τ̃ = τ + h (Wτ − τW)` over `h = dt_e` with
//! the previous solve's spin. The two agree to first order in `dt`; they
//! differ beyond the Jaumann bound ([`beyond_jaumann_bound`]).
//!
//! Derivation. Take a uniform stress `τ₀` with principal value `s`
//! (`τ_xx = s`) at rest and a velocity perturbation of stream function
//! `ψ e^{i k·x}`, `k` at angle `θ` to `x`. Per unit elastic stiffness the
//! curl of the divergence of `2μ D̂` is `μ k⁴ ψ` and that of the Jaumann
//! stress rate `W τ₀ − τ₀ W` is `s k⁴ cos 2θ ψ`; write `σ = (s/μ) cos 2θ`,
//! `|σ| ≤ √J₂/μ`. Let `x` be the (scaled) out-of-balance part of the stored
//! stress. In the first-order scheme `η_eff = a μ h` and `φ = dt/h`.
//!
//! * Previous spin in the solve over `h` (eq. 10 as written): the solve
//!   balances `2 η_eff D̂^{n+1}` against `a h (Wⁿτ₀ − τ₀Wⁿ)`, and since
//!   `η_eff = a μ h` the interval cancels: `ψ^{n+1} = −σ ψⁿ − xⁿ`. The
//!   perturbation is multiplied by `|σ|` each step, whatever `dt` and `dt_e`:
//!   beyond the bound a growth per step, so per unit time it grows as `1/dt`.
//! * This step's spin over `dt`, after the solve (the scheme here): the
//!   solve gives `ψ^{n+1} = −xⁿ` and the step adds `φ σ ψ^{n+1}` to the
//!   imbalance left by the smoothing, `x^{n+1} = (1 − φ) xⁿ + φ σ ψ^{n+1}`,
//!   so `x^{n+1} = (1 − φ (1 + σ)) xⁿ`: the forward-Euler step `dt` of
//!   `ẋ = −(1 + σ) x / dt_e`. Below the bound the imbalance relaxes over
//!   `dt_e/(1 + σ)`; beyond it the worst direction (`σ = −√J₂/μ`) grows at
//!   the rate `(√J₂/μ − 1)/dt_e`, the same at any `dt ≤ dt_e`.
//!
//! At `dt = dt_e` (and without smoothing, `h = dt`) both give `−σ` per
//! step: the quasi-static model itself has no rate beyond the bound (its
//! incremental problem has the symbol `μ + s cos 2θ`, which vanishes in some
//! direction once `√J₂ > μ`: loss of ellipticity, Biot's internal
//! instability), so a growth per elastic interval is as far as any step
//! bounds it. The exact finite rotation `e^{W h}` in place of the Cayley one
//! changes none of this: every orthogonal form agrees with `I + W h` to
//! first order in `W`, and the growth is a first-order perturbation.
//! Measured ([`beyond_jaumann_bound`]): the §4 compression no longer grows
//! at all; the build-up with every side prescribed grows at 1.3–1.6 ×
//! `(√J₂/μ − 1)/dt_e` at `dt = dt_e/2 … dt_e/16`, where the previous spin in
//! the solve gave 2.5–9.7 × (∝ 1/dt).
//!
//! The bulk law (eqs. 7, 12, 15) has the same structure:
//! `p^{n+1} = −ξ_eff D_kk + b p^n` with `β = ξ/K`, first order
//! `ξ_eff = ξ K h/(ξ + K h)`, `b = β/(β + h)`; exponential
//! `ξ_eff = ξ (1 − e^{−h/β})`, `b = e^{−h/β}`; a purely elastic bulk
//! (`ξ → ∞`) has `ξ_eff = K h`, `b = 1`; a purely viscous one `ξ_eff = ξ`,
//! `b = 0`; an incompressible one `ξ_eff = ∞`.

use crate::material::Material;
pub use crate::material::{invariant, yield_scale};

/// How the stress history is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HistoryScheme {
    FirstOrder,
    Exponential,
}

/// The elastic time control of a scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElasticSettings {
    /// The elastic step `dt_e`: the interval of the first-order scheme's
    /// difference, and the largest step either scheme takes.
    pub dt_e: f64,
    pub scheme: HistoryScheme,
    /// Smooth the history over `dt_e` (2003); when false the interval is
    /// `dt` itself (for the first-order scheme: 2001).
    pub smoothing: bool,
}

impl ElasticSettings {
    /// Whether the solve needs the step length before it (without smoothing;
    /// then `dt` comes from the previous step's velocity).
    pub fn needs_dt_before_solve(&self) -> bool {
        !self.smoothing
    }
    /// The interval `h` of the constitutive update for a step `dt`.
    pub fn interval(&self, dt: f64) -> f64 {
        if self.smoothing { self.dt_e } else { dt }
    }
    /// Smoothing weight `φ` for a step `dt` of a Maxwell element with
    /// relaxation time `relax_time` (module docs; 1 without smoothing).
    pub fn smoothing_weight(&self, dt: f64, relax_time: f64) -> f64 {
        if !self.smoothing || dt >= self.dt_e {
            return 1.0;
        }
        match self.scheme {
            HistoryScheme::FirstOrder => dt / self.dt_e,
            HistoryScheme::Exponential if relax_time.is_finite() => {
                (-dt / relax_time).exp_m1() / (-self.dt_e / relax_time).exp_m1()
            }
            HistoryScheme::Exponential => dt / self.dt_e,
        }
    }
}

/// Per-material smoothing weights of one step (shear and bulk).
#[derive(Clone, Debug, Default)]
pub struct SmoothingWeights {
    pub dt: f64,
    pub shear: Vec<f64>,
    pub bulk: Vec<f64>,
    /// Each particle's shear weight where viscosities are per particle
    /// ([`MaterialTable::particle_viscosity`]; empty otherwise).
    pub particle_shear: Vec<f64>,
}

impl SmoothingWeights {
    pub fn new(materials: &[Material], elastic: Option<&ElasticSettings>, dt: f64) -> Self {
        let w = |relax: Option<f64>| match (elastic, relax) {
            (Some(e), Some(r)) => e.smoothing_weight(dt, r),
            _ => 1.0,
        };
        SmoothingWeights {
            dt,
            shear: materials.iter().map(|m| w(m.relaxation_time())).collect(),
            bulk: materials.iter().map(|m| w(m.bulk_relaxation_time())).collect(),
            particle_shear: Vec::new(),
        }
    }

    /// As [`SmoothingWeights::new`], with the shear weights of particles
    /// whose viscous `η_p` is their own (relaxation time `η_p/μ`).
    pub fn per_particle(
        materials: &[Material],
        elastic: Option<&ElasticSettings>,
        dt: f64,
        viscous: &[f64],
        material: &[u16],
    ) -> Self {
        let mut w = Self::new(materials, elastic, dt);
        w.particle_shear = viscous
            .iter()
            .zip(material)
            .map(|(&eta, &m)| match (elastic, materials[m as usize].shear_modulus) {
                (Some(e), Some(mu)) => e.smoothing_weight(dt, eta / mu),
                _ => 1.0,
            })
            .collect();
        w
    }

    /// Particle `p`'s (of material `mat`) shear weight `φ`.
    #[inline]
    pub fn shear_of(&self, p: usize, mat: usize) -> f64 {
        if self.particle_shear.is_empty() {
            self.shear[mat]
        } else {
            self.particle_shear[p]
        }
    }
}

/// Which physics a model carries, decided once from its materials and scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Terms {
    /// Some material can change volume.
    pub compressible: bool,
    /// Some material has a shear modulus: stress history on particles.
    pub elastic: bool,
    /// Some material has a bulk modulus: pressure history on particles.
    pub bulk_elastic: bool,
    /// Some material can yield: plastic strain on particles, a nonlinear loop.
    pub plastic: bool,
}

impl Terms {
    pub fn from_materials(materials: &[Material]) -> Self {
        Terms {
            compressible: materials.iter().any(Material::is_compressible),
            elastic: materials.iter().any(|m| m.shear_modulus.is_some()),
            bulk_elastic: materials.iter().any(|m| m.bulk_modulus.is_some()),
            plastic: materials.iter().any(|m| m.yield_law.is_some()),
        }
    }

    /// One line per modelled term, for `vepic check` and the run log.
    pub fn describe(&self, elastic: Option<&ElasticSettings>) -> Vec<String> {
        let mut v = Vec::new();
        if self.elastic {
            v.push(
                "Maxwell visco-elastic shear with the Jaumann rate (eqs. 6, 8, 10, 14): stress history on particles"
                    .into(),
            );
            if let Some(e) = elastic {
                v.push(match (e.scheme, e.smoothing) {
                    (HistoryScheme::Exponential, true) => format!(
                        "exponential history over dt_e = {:e}, smoothed to each step dt ≤ dt_e (exact for constant rates)",
                        e.dt_e
                    ),
                    (HistoryScheme::Exponential, false) => {
                        format!("exponential history over each step dt ≤ dt_e = {:e}, no smoothing", e.dt_e)
                    }
                    (HistoryScheme::FirstOrder, true) => {
                        format!("first-order history (eq. 13) over dt_e = {:e} with 2003 smoothing φ = dt/dt_e", e.dt_e)
                    }
                    (HistoryScheme::FirstOrder, false) => {
                        "first-order history (eq. 13) with dt_e = dt (2001, no smoothing)".into()
                    }
                });
            }
        } else {
            v.push("viscous shear (eq. 6 with μ → ∞: τ = 2η D̂); no stress history".into());
        }
        if self.bulk_elastic {
            v.push("bulk visco-elasticity (eqs. 7, 15): pressure history on particles".into());
        } else if self.compressible {
            v.push("bulk viscosity on compressible materials (eq. 7 with K → ∞: p = −ξ tr D)".into());
        } else {
            v.push("incompressible everywhere (element-wise divergence constraint)".into());
        }
        if self.plastic {
            v.push(
                "yield (eqs. 31–36) with a Picard loop on the effective viscosity; plastic strain on particles".into(),
            );
        } else {
            v.push("no yield (no nonlinear loop)".into());
        }
        v
    }
}

/// Per-material coefficients of one step, flattened for the particle pass.
#[derive(Clone, Debug, Default)]
pub struct MaterialTable {
    /// Effective shear viscosity `η_eff` per material.
    pub viscosity: Vec<f64>,
    /// Factor `a` on the stored stress history (`χ = a τ`); 0 when viscous.
    pub history_factor: Vec<f64>,
    /// Effective bulk viscosity `ξ_eff` (`∞` = incompressible).
    pub bulk_viscosity: Vec<f64>,
    /// Factor `b` on the pressure history (`p = −ξ_eff D_kk + b p^n`).
    pub pressure_factor: Vec<f64>,
    pub density: Vec<f64>,
    /// The interval `h` the coefficients were built for (0 when viscous).
    pub interval: f64,
    /// Where a material's viscosity follows temperature or depth
    /// ([`crate::material::ViscosityLaw`]), each particle's `η_eff` and `a`
    /// (empty otherwise: the material's value holds for all its particles).
    pub particle_viscosity: Vec<f64>,
    pub particle_history_factor: Vec<f64>,
}

impl MaterialTable {
    /// The viscous coefficients: `η_eff = η`, `ξ_eff = ξ` (eq. 13 with μ, K → ∞).
    pub fn viscous(materials: &[Material]) -> Self {
        Self::for_step(materials, None, 0.0)
    }

    /// Particle `p`'s (of material `mat`) effective viscosity `η_eff`.
    #[inline]
    pub fn eta(&self, p: usize, mat: usize) -> f64 {
        if self.particle_viscosity.is_empty() {
            self.viscosity[mat]
        } else {
            self.particle_viscosity[p]
        }
    }

    /// Particle `p`'s factor `a` on its rotated stress history.
    #[inline]
    pub fn history(&self, p: usize, mat: usize) -> f64 {
        if self.particle_history_factor.is_empty() {
            self.history_factor[mat]
        } else {
            self.particle_history_factor[p]
        }
    }

    /// As [`MaterialTable::for_step`], with each particle's own viscous
    /// `η_p` (its material's `η₀` times its viscosity law at its temperature
    /// and depth): `η_eff` and `a` per particle, from `η_p` and the relaxation
    /// time `η_p/μ`.
    pub fn for_step_per_particle(
        materials: &[Material],
        elastic: Option<&ElasticSettings>,
        h: f64,
        viscous: &[f64],
        material: &[u16],
    ) -> Self {
        let mut t = Self::for_step(materials, elastic, h);
        let scheme = elastic.map(|e| e.scheme);
        (t.particle_viscosity, t.particle_history_factor) = viscous
            .iter()
            .zip(material)
            .map(|(&eta, &m)| match (materials[m as usize].shear_modulus, scheme) {
                (Some(mu), Some(s)) => relax(s, eta, eta / mu, h),
                _ => (eta, 0.0),
            })
            .unzip();
        t
    }

    /// Coefficients for the constitutive update over the interval `h` (module docs).
    pub fn for_step(materials: &[Material], elastic: Option<&ElasticSettings>, h: f64) -> Self {
        let scheme = elastic.map(|e| e.scheme);
        let mut t = MaterialTable {
            interval: h,
            ..Default::default()
        };
        for m in materials {
            let (eta_eff, a) = match (m.shear_modulus, scheme) {
                (Some(mu), Some(s)) => relax(s, m.viscosity, m.viscosity / mu, h),
                _ => (m.viscosity, 0.0),
            };
            let (xi_eff, b) = match (m.bulk_modulus, m.bulk_viscosity, scheme) {
                (Some(k), Some(xi), Some(s)) => relax(s, xi, xi / k, h),
                (Some(k), None, Some(_)) => (k * h, 1.0),
                (_, Some(xi), _) => (xi, 0.0),
                _ => (f64::INFINITY, 0.0),
            };
            t.viscosity.push(eta_eff);
            t.history_factor.push(a);
            t.bulk_viscosity.push(xi_eff);
            t.pressure_factor.push(b);
            t.density.push(m.density);
        }
        t
    }
}

/// `(effective viscosity, history factor)` of a Maxwell element of viscosity
/// `visc` and relaxation time `relax_time` over the interval `h`.
fn relax(scheme: HistoryScheme, visc: f64, relax_time: f64, h: f64) -> (f64, f64) {
    match scheme {
        HistoryScheme::FirstOrder => {
            let a = relax_time / (relax_time + h);
            (visc * h / (relax_time + h), a)
        }
        HistoryScheme::Exponential => {
            let x = h / relax_time;
            (-visc * (-x).exp_m1(), (-x).exp())
        }
    }
}

/// The Jaumann rotation of a stored 2-D deviatoric stress `(τ_xx, τ_xz)` over
/// the interval `h` with spin `w = W_xz`: the Cayley rotation of angle
/// `2 atan(w h)` (module docs, "Rotation"). To first order
/// `(τ_xx + 2wh τ_xz, τ_xz − 2wh τ_xx)`, which is `τ + h (Wτ − τW)`.
#[inline]
pub fn rotate_history(txx: f64, txz: f64, w: f64, h: f64) -> (f64, f64) {
    let t = w * h;
    let d = 1.0 / (1.0 + t * t);
    let c = (1.0 - t * t) * d;
    let s = 2.0 * t * d;
    (c * txx + s * txz, c * txz - s * txx)
}

/// Whether a stored 2-D deviatoric stress `(τ_xx, τ_xz)` lies beyond the
/// Jaumann bound of a material with shear modulus `mu`: `√J₂ > μ`, with
/// `√J₂ = (τ_xx² + τ_xz²)^{1/2}` ([`invariant`]), i.e. a principal stress
/// difference `σ₁ − σ₂ = 2√J₂` above `2μ`.
///
/// Derivation. The Jaumann rate adds the spin terms `W τ − τ W` to the
/// stress rate ([`rotate_history`]: to first order `τ̇_xz` gains
/// `−2 W_xz τ_xx`). In the principal frame of the stress,
/// `τ = diag(s, −s)` with `s = √J₂`, a small velocity perturbation with
/// strain rate `D_xz` and spin `W_xz` loads the shear stress elastically at
/// `τ̇_xz = 2μ D_xz − 2 s W_xz`. The two simple shears along the principal
/// axes have `W_xz = ±D_xz`, so their incremental shear moduli are `μ − s`
/// and `μ + s`: beyond `s = μ` a shear along one principal axis unloads the
/// material instead of loading it, the elastic part of the incremental law
/// is no longer positive definite, and a perturbation of that shape grows
/// instead of being resisted. It is a property of the Jaumann-rate
/// (hypo-elastic) model at elastic strains of order one (`s = μ` is an
/// elastic shear strain of 1/2), not of the scheme: no step length or mesh
/// removes the threshold. How fast a perturbation grows beyond it is the
/// scheme's (module docs, "Rotation"): with the rotation over each step by
/// its own spin, at most at the rate `(√J₂/μ − 1)/dt_e`.
///
/// Measured (tests/integration/solver/jaumann.rs). In the §4 visco-elastic
/// compression at 32², whose sample's uniaxial stress gives `√J₂ = p` and
/// whose analytic pressure reaches `μ` at t = 0.404 s, two runs whose μ
/// differ by 1e-9 agree to 1e-10 in Vx to t = 0.6 s at dt = 2.5e-4, 5e-4
/// and 1e-3 s, and Vx stays within 1.1e-3, 2.5e-3 and 5.1e-3 of the closed
/// form. In the build-up with every side prescribed at ε̇ = 1
/// (`√J₂ = μ` at t = ln 2), the error passes 1 % at t = 4.5, 4.0 and 3.7
/// at `dt = dt_e/2, /4, /8`.
#[inline]
pub fn beyond_jaumann_bound(txx: f64, txz: f64, mu: f64) -> bool {
    invariant(txx, txz) > mu
}

/// Deviatoric strain-rate components and spin from a velocity gradient
/// `g = (∂vx/∂x, ∂vx/∂z, ∂vz/∂x, ∂vz/∂z)`: returns `(D̂_xx, D_xz, div, W_xz)`
/// with the 2-D deviator `D̂_xx = (D_xx − D_zz)/2 = −D̂_zz` (eq. 3, 9).
#[inline]
pub fn strain_rate(g: [f64; 4]) -> (f64, f64, f64, f64) {
    let dxx_dev = 0.5 * (g[0] - g[3]);
    let dxz = 0.5 * (g[1] + g[2]);
    let div = g[0] + g[3];
    let wxz = 0.5 * (g[1] - g[2]);
    (dxx_dev, dxz, div, wxz)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Cayley rotation agrees with `τ + h(Wτ − τW)` to first order and
    /// keeps the invariant.
    #[test]
    fn rotation_is_jaumann_to_first_order_and_orthogonal() {
        let (a, b, w, h) = (3.0, -1.5, 0.7, 1e-4);
        let (ra, rb) = rotate_history(a, b, w, h);
        // Wτ − τW for τ = [[a, b], [b, −a]], W = [[0, w], [−w, 0]]: (2wb, −2wa).
        assert!((ra - (a + h * 2.0 * w * b)).abs() < 1e-7);
        assert!((rb - (b - h * 2.0 * w * a)).abs() < 1e-7);
        let (ra, rb) = rotate_history(a, b, w, 0.9);
        assert!((invariant(ra, rb) - invariant(a, b)).abs() < 1e-14);
    }

    /// Both schemes reduce to the same coefficients as h/α → 0, and the
    /// exponential one relaxes exactly.
    #[test]
    fn schemes_agree_for_small_steps() {
        let (e1, a1) = relax(HistoryScheme::FirstOrder, 10.0, 2.0, 1e-6);
        let (e2, a2) = relax(HistoryScheme::Exponential, 10.0, 2.0, 1e-6);
        assert!((e1 - e2).abs() < 1e-11 && (a1 - a2).abs() < 1e-11);
        let (_, a) = relax(HistoryScheme::Exponential, 10.0, 2.0, 3.0);
        assert!((a - (-1.5f64).exp()).abs() < 1e-15);
        // Elastic limit η → ∞: η_eff → μ h.
        let (e, a) = relax(HistoryScheme::Exponential, 1e30, 1e30, 0.1);
        assert!((e - 0.1).abs() < 1e-12 && (a - 1.0).abs() < 1e-12);
    }
}
