//! Temperature: the energy equation (paper eq. 30), thermal buoyancy
//! (eqs. 28–29), temperature- and depth-dependent viscosity, and the
//! convection diagnostics (Nusselt number, mean temperature, surface
//! velocity, mobility). Built into a model only when its scene has a
//! `[temperature]` table.
//!
//! # The equation
//!
//! Eq. 30 as printed reads `DT/Dt = −κ∇²T`; the sign is a typo (that
//! equation is ill-posed). vepic solves
//!
//! ```text
//!   ∂T/∂t + u·∇T = κ ∇²T + H
//! ```
//!
//! with `H` an internal heating rate (temperature per time).
//!
//! # Discretisation: Q1 nodal temperature with SUPG, explicit RK2
//!
//! Temperature lives on the mesh nodes (the velocity's Q1 space), as in
//! ELLIPSIS, Underworld and CitcomS, not on the particles: the benchmarks
//! measure a boundary heat flux, which a nodal field gives by its discrete
//! residual (below), and the particles carry composition and stress history,
//! which advection must not diffuse. The advection is stabilised by
//! streamline-upwind Petrov–Galerkin test functions (Brooks & Hughes 1982),
//! `W_a = N_a + τ_e u·∇N_a`, with the element's "doubly asymptotic" upwind
//! time
//!
//! ```text
//!   τ_e = (ξ̃(α_x) |u_x| h_x + ξ̃(α_z) |u_z| h_z) / (2 |u|²),
//!   ξ̃(α) = coth α − 1/α,   α_i = |u_i| h_i / (2κ)
//! ```
//!
//! at the element centre (ξ̃ → 1 where advection dominates, → α/3 → 0 where
//! diffusion does, so a conductive lid is solved by plain Galerkin). With the
//! lumped mass `M_a = Σ_e ∫ N_a` the semi-discrete system is
//! `M_a dT_a/dt = R_a(T, u)`,
//!
//! ```text
//!   R_a = −Σ_e ∫_e [ W_a (u·∇T − H) + κ ∇N_a·∇T ] dΩ      (2 × 2 Gauss points)
//! ```
//!
//! (the SUPG term of the diffusion, `τ u·∇N_a ∇²T`, is dropped: `∇²` of a
//! bilinear field is zero inside an element but for its twist term, the
//! usual choice), and it is advanced by Heun's predictor–corrector, second
//! order in time:
//!
//! ```text
//!   T* = Tⁿ + Δt M⁻¹ R(Tⁿ, uⁿ),   Tⁿ⁺¹ = Tⁿ + (Δt/2) M⁻¹ [R(Tⁿ, uⁿ) + R(T*, uⁿ⁺¹)]
//! ```
//!
//! `uⁿ⁺¹` is the velocity extrapolated from this solve and the last (a
//! viscous scene's instantaneous flow), else `uⁿ`. Fixed temperatures are
//! imposed at their nodes after each stage; an insulating side is the
//! natural condition (no flux term); periodic sides share their nodes.
//!
//! # Moving mesh: the arbitrary Lagrangian–Eulerian form
//!
//! Where walls move, the nodes move with them (paper §4.2; the mesh is
//! rescaled, its node lines keep their relative places), and the nodal
//! value `T_a(t)` is the temperature at a point `X_a(t)` that moves with the
//! mesh velocity `w` ([`crate::Model::mesh_velocity`]: the walls' normal
//! velocities spread linearly over the node lines between them), not at a
//! fixed point. By the chain rule, with eq. 30 for `∂T/∂t`,
//!
//! ```text
//!   dT_a/dt = ∂T/∂t + w·∇T = −(u − w)·∇T + κ ∇²T + H      at x = X_a(t),
//! ```
//!
//! so the semi-discrete system keeps its form with the advective velocity
//! relative to the nodes, `c = u − w`, in place of `u` (in the residual and in
//! the SUPG time alike), on the mesh where the nodes are:
//! `M_a(t) dT_a/dt = R_a(T, c; X(t))`. A fixed mesh (`w = 0`) gives the
//! Eulerian equation; nodes that move with the material (`w = u`) see only
//! diffusion and heating, the Lagrangian limit. Advecting with `u` on a
//! moving mesh counts the mesh's motion twice: once in `u·∇T` and once
//! more in carrying the nodal values to the moved nodes (with κ = 0, in a
//! column compressed at the rate the mesh follows, a tracer's temperature
//! drifted by up to 0.4 of the contrast while the column halved).
//!
//! The form is the non-conservative one, so no geometric conservation law
//! is needed: a uniform field has `∇T = 0` on any mesh, and a field in a
//! flow that the mesh follows exactly (`c = 0`, the homogeneous compression
//! of a column) is carried unchanged.
//!
//! In time: a step never straddles a wall's `until` (it lands on it), so
//! over a step the wall velocities are constant and each node moves on a
//! straight line, `X_a(t + s) = X_a(t) + s w_a`. Heun's method is applied
//! to the system above with its time dependence through `X(t)` kept:
//! `Tⁿ` lives on the mesh at `t`, the predictor `T*` and `Tⁿ⁺¹` on the mesh
//! at `t + Δt`,
//!
//! ```text
//!   T* = Tⁿ + Δt F(Tⁿ, cⁿ; Xⁿ),
//!   Tⁿ⁺¹ = Tⁿ + (Δt/2) [F(Tⁿ, cⁿ; Xⁿ) + F(T*, cⁿ⁺¹; Xⁿ⁺¹)],   F = M⁻¹R,
//! ```
//!
//! with `cⁿ⁺¹ = uⁿ⁺¹ − w`. Evaluating the second stage on the mesh at `t`
//! would be first order in the mesh's motion; on `Xⁿ⁺¹` the scheme stays
//! second order.
//!
//! Explicit stability. For the lumped Q1 Laplacian on a uniform grid the
//! largest eigenvalue of `M⁻¹K` is `4κ/h²` (the stripe mode: stencil centre
//! `8/3`, neighbours `−1/3`), and Heun's method is stable on the negative
//! real axis up to `λΔt = 2`, so `Δt ≤ h²/(2κ)`. The step is
//! `min(Courant, d · h²/κ)` with the diffusion number `d` (0.25 by default,
//! half the limit; [`Thermal::diffusion_limit`]).
//!
//! # Nusselt number: the consistent boundary flux
//!
//! At a node `a` of a fixed-temperature side the discrete equation's
//! Galerkin residual is the heat that crosses the boundary there (Gresho et
//! al. 1987; Zhong et al. 1993, "consistent boundary flux"): from the weak
//! form, `∮ N_a κ ∂T/∂n = Σ_e ∫ [N_a (∂T/∂t + u·∇T − H) + κ ∇N_a·∇T]`.
//! Summed over the side's nodes it is the side's total outward gradient
//! flux, and
//!
//! ```text
//!   Nu_top = −F_top / (κ ΔT W / D),   Nu_bottom = F_bottom / (κ ΔT W / D)
//! ```
//!
//! with `ΔT = T_bottom − T_top`, `W` the width and `D` the depth (a
//! conductive state `T = 1 − z` gives `F_top = −W`, `Nu = 1`). It converges
//! at the rate of the temperature itself, where the one-sided gradient at
//! the wall converges at first order. The `∂T/∂t` term is taken lumped,
//! which is zero at a fixed node (exact at steady state). On a moving
//! mesh the lumped term is the nodal rate `dT_a/dt = ∂T/∂t + w·∇T`, still
//! zero at a fixed node, so `u·∇T` becomes `(u − w)·∇T` there as in the
//! equation itself.
//!
//! # Buoyancy
//!
//! `ρ = ρ₀ (1 − α (T − T₀))` (eq. 28) gives, beside the compositional
//! `ρ₀ g` the particles carry, the thermal body force `−β (T − T₀) g` with
//! `β = ρ₀ α` (dimensional) or `β = Ra/|g|` (nondimensional: the force
//! `Ra T ẑ` of the Boussinesq equations). Its element vector is exact for
//! the bilinear temperature: `f_a = −β_e g Σ_b M_ab (T_b − T₀)` with the
//! consistent element mass `M_ab = h_x h_z/36 · {4, 2, 1}` (same node,
//! edge neighbour, opposite corner).

use rayon::prelude::*;

use crate::boundary::Side;
use crate::mesh::{LOCAL_NODES, Location, Mesh, shape};
use crate::stokes::element::element_values;

pub use crate::material::ViscosityLaw;

/// A side's thermal condition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThermalSide {
    /// Fixed temperature (Dirichlet).
    Fixed(f64),
    /// Zero heat flux (the natural condition).
    Insulating,
    /// Periodic in x (left and right together, with the velocity's periodic sides).
    Periodic,
}

/// How temperature makes buoyancy (eq. 28).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Buoyancy {
    /// Dimensional: thermal expansivity `α`; `β = ρ₀ α` from each element's density.
    Expansivity { alpha: f64, reference: f64 },
    /// Nondimensional: the force `Ra (T − T₀)` against gravity.
    Rayleigh { rayleigh: f64, reference: f64 },
}

impl Buoyancy {
    pub fn reference(&self) -> f64 {
        match *self {
            Buoyancy::Expansivity { reference, .. } | Buoyancy::Rayleigh { reference, .. } => reference,
        }
    }
}

/// Everything needed to build the temperature field.
#[derive(Clone, Debug)]
pub struct ThermalSpec {
    /// Thermal diffusivity `κ` (≥ 0).
    pub diffusivity: f64,
    /// Internal heating `H` (temperature per time).
    pub heating: f64,
    /// The four sides, in the order left, right, bottom, top.
    pub sides: [ThermalSide; 4],
    /// Initial nodal temperature, `n_nodes` values (fixed sides overwrite theirs).
    pub initial: Vec<f64>,
    pub buoyancy: Buoyancy,
    /// Diffusion number `d`: the step is at most `d h²/κ` (stable below 0.5).
    pub diffusion_number: f64,
}

/// The temperature field and its equation.
#[derive(Clone, Debug)]
pub struct Thermal {
    /// Nodal temperature (periodic copies hold their original's value).
    temperature: Vec<f64>,
    /// The fixed value of each node, where a side fixes it.
    fixed: Vec<Option<f64>>,
    diffusivity: f64,
    heating: f64,
    sides: [ThermalSide; 4],
    buoyancy: Buoyancy,
    diffusion_number: f64,
    /// Work buffers: the two stages' rates.
    rate: [Vec<f64>; 2],
}

/// `T_bottom − T_top` where both sides are fixed and differ (what a
/// Nusselt number is scaled by), for sides in the order of [`SIDES`].
pub fn contrast(sides: &[ThermalSide; 4]) -> Option<f64> {
    match (sides[2], sides[3]) {
        (ThermalSide::Fixed(b), ThermalSide::Fixed(t)) if b != t => Some(b - t),
        _ => None,
    }
}

/// The side order of [`ThermalSpec::sides`].
pub const SIDES: [Side; 4] = [Side::Left, Side::Right, Side::Bottom, Side::Top];

const GAUSS: f64 = 0.577_350_269_189_625_8; // 1/√3

impl Thermal {
    pub fn new(mesh: &Mesh, spec: ThermalSpec) -> Thermal {
        let n = mesh.n_nodes();
        let mut fixed = vec![None; n];
        // Left/right first, so that bottom and top own the corners (a
        // fixed-temperature top or bottom is what the benchmarks prescribe).
        for (side, cond) in SIDES.iter().zip(&spec.sides) {
            if let ThermalSide::Fixed(v) = *cond {
                for node in crate::boundary::side_nodes(mesh, *side) {
                    fixed[node] = Some(v);
                }
            }
        }
        let mut t = Thermal {
            temperature: spec.initial,
            fixed,
            diffusivity: spec.diffusivity,
            heating: spec.heating,
            sides: spec.sides,
            buoyancy: spec.buoyancy,
            diffusion_number: spec.diffusion_number,
            rate: [vec![0.0; n], vec![0.0; n]],
        };
        t.temperature.resize(n, 0.0);
        t.impose(mesh);
        t
    }

    /// Nodal temperatures.
    pub fn temperature(&self) -> &[f64] {
        &self.temperature
    }
    pub fn buoyancy(&self) -> Buoyancy {
        self.buoyancy
    }
    pub fn sides(&self) -> [ThermalSide; 4] {
        self.sides
    }
    /// Changes the Rayleigh number of a nondimensional scene (the window's
    /// slider); refused for a dimensional one or a value that is not
    /// positive and finite.
    pub fn set_rayleigh(&mut self, ra: f64) -> Result<(), String> {
        match &mut self.buoyancy {
            Buoyancy::Rayleigh { rayleigh, .. } if ra.is_finite() && ra > 0.0 => {
                *rayleigh = ra;
                Ok(())
            }
            Buoyancy::Rayleigh { .. } => Err(format!("the Rayleigh number must be positive and finite, not {ra}")),
            Buoyancy::Expansivity { .. } => {
                Err("the scene's buoyancy is dimensional (expansivity), so it has no Rayleigh number".into())
            }
        }
    }

    /// The Rayleigh number of a nondimensional scene (None: dimensional).
    pub fn rayleigh(&self) -> Option<f64> {
        match self.buoyancy {
            Buoyancy::Rayleigh { rayleigh, .. } => Some(rayleigh),
            Buoyancy::Expansivity { .. } => None,
        }
    }

    /// The temperature difference across the box, `T_bottom − T_top`, where
    /// both are fixed ([`contrast`]).
    pub fn contrast(&self) -> Option<f64> {
        contrast(&self.sides)
    }

    /// The smallest and largest fixed side temperature, where two differ
    /// (the colour scale a temperature field keeps over a run).
    pub fn fixed_range(&self) -> Option<(f64, f64)> {
        let fixed = self.sides.iter().filter_map(|s| match *s {
            ThermalSide::Fixed(v) => Some(v),
            _ => None,
        });
        let (lo, hi) = fixed.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        (hi > lo).then_some((lo, hi))
    }

    /// The range a temperature picture spans: the fixed sides' where two
    /// differ, else the field's own (the window's isotherms and colour
    /// scale, the recording's colours).
    pub fn limits(&self) -> (f64, f64) {
        self.fixed_range().unwrap_or_else(|| self.range())
    }

    /// The temperature at a location.
    #[inline]
    pub fn at(&self, mesh: &Mesh, loc: Location) -> f64 {
        let nodes = mesh.element_field_nodes(loc.element);
        let n = shape(loc.xi, loc.eta);
        (0..4).map(|a| n[a] * self.temperature[nodes[a]]).sum()
    }

    /// The longest stable step of the explicit diffusion, `d h_min²/κ`
    /// (module docs); infinite without diffusion.
    pub fn diffusion_limit(&self, mesh: &Mesh) -> f64 {
        if self.diffusivity > 0.0 {
            let h = mesh.min_spacing();
            self.diffusion_number * h * h / self.diffusivity
        } else {
            f64::INFINITY
        }
    }

    /// Advances the nodal temperature over `dt` (Heun's method, module
    /// docs, "Moving mesh"): `start` and `end` are the mesh at `t` and at
    /// `t + dt` (the same mesh where no wall moves), `c0` and `c1` the
    /// velocity relative to the nodes, `u − w`, at the start and the end
    /// of the step. The first stage is evaluated on `start`, the second on
    /// `end`, where the result lives.
    pub fn advance(&mut self, start: &Mesh, end: &Mesh, c0: &[f64], c1: &[f64], dt: f64) {
        let mut rate = std::mem::take(&mut self.rate);
        self.rates(start, &self.temperature, c0, &mut rate[0]);
        let mut predicted: Vec<f64> = self.temperature.iter().zip(&rate[0]).map(|(t, r)| t + dt * r).collect();
        self.impose_on(end, &mut predicted);
        self.rates(end, &predicted, c1, &mut rate[1]);
        for ((t, r0), r1) in self.temperature.iter_mut().zip(&rate[0]).zip(&rate[1]) {
            *t += 0.5 * dt * (r0 + r1);
        }
        self.rate = rate;
        self.impose(end);
    }

    /// Whether some temperature is not finite (the step blew up).
    pub fn first_non_finite(&self) -> Option<usize> {
        self.temperature.iter().position(|t| !t.is_finite())
    }

    fn impose(&mut self, mesh: &Mesh) {
        let mut t = std::mem::take(&mut self.temperature);
        self.impose_on(mesh, &mut t);
        self.temperature = t;
    }

    /// Fixed values and periodic copies on a nodal field.
    fn impose_on(&self, mesh: &Mesh, t: &mut [f64]) {
        for (v, f) in t.iter_mut().zip(&self.fixed) {
            if let Some(f) = f {
                *v = *f;
            }
        }
        if mesh.periodic_x {
            for n in 0..mesh.n_nodes() {
                let k = mesh.periodic_node(n);
                if k != n {
                    t[n] = t[k];
                }
            }
        }
    }

    /// `dT/dt = M⁻¹ R(T, v)` at every free node (0 at fixed ones).
    fn rates(&self, mesh: &Mesh, temperature: &[f64], velocity: &[f64], out: &mut [f64]) {
        let kappa = self.diffusivity;
        let heating = self.heating;
        let element: Vec<([f64; 4], [f64; 4])> = (0..mesh.n_elements())
            .into_par_iter()
            .map(|e| {
                let (hx, hz) = mesh.element_size(e);
                let nodes = mesh.element_field_nodes(e);
                let te: [f64; 4] = std::array::from_fn(|a| temperature[nodes[a]]);
                let ue = element_values(mesh, velocity, e);
                let tau = supg_time(centre_velocity(&ue), hx, hz, kappa);
                let r = element_residual(&te, &ue, hx, hz, kappa, heating, tau);
                (r, [hx * hz * 0.25; 4])
            })
            .collect();
        let mut mass = vec![0.0; out.len()];
        out.iter_mut().for_each(|v| *v = 0.0);
        for (e, (r, m)) in element.iter().enumerate() {
            let nodes = mesh.element_field_nodes(e);
            for a in 0..4 {
                out[nodes[a]] += r[a];
                mass[nodes[a]] += m[a];
            }
        }
        for ((o, m), f) in out.iter_mut().zip(&mass).zip(&self.fixed) {
            *o = if f.is_some() || *m == 0.0 { 0.0 } else { *o / m };
        }
        if mesh.periodic_x {
            for n in 0..mesh.n_nodes() {
                let k = mesh.periodic_node(n);
                if k != n {
                    out[n] = out[k];
                }
            }
        }
    }

    /// Adds the thermal body force to the element force vectors (module
    /// docs, "Buoyancy"); `density` is each element's mean `ρ₀` (for the
    /// dimensional form).
    pub fn add_buoyancy(&self, mesh: &Mesh, density: &[f64], gravity: [f64; 2], force: &mut [[f64; 8]]) {
        let g_norm = gravity[0].hypot(gravity[1]);
        let t0 = self.buoyancy.reference();
        let temperature = &self.temperature;
        force.par_iter_mut().enumerate().for_each(|(e, f)| {
            let beta = match self.buoyancy {
                Buoyancy::Expansivity { alpha, .. } => density[e] * alpha,
                Buoyancy::Rayleigh { rayleigh, .. } if g_norm > 0.0 => rayleigh / g_norm,
                Buoyancy::Rayleigh { .. } => 0.0,
            };
            if beta == 0.0 {
                return;
            }
            let (hx, hz) = mesh.element_size(e);
            let nodes = mesh.element_field_nodes(e);
            let dt: [f64; 4] = std::array::from_fn(|b| temperature[nodes[b]] - t0);
            let m = hx * hz / 36.0;
            for a in 0..4 {
                // Σ_b M_ab ΔT_b with weights 4 (same), 2 (edge), 1 (opposite).
                let mt = m * (4.0 * dt[a] + 2.0 * dt[(a + 1) % 4] + 2.0 * dt[(a + 3) % 4] + dt[(a + 2) % 4]);
                f[2 * a] -= beta * gravity[0] * mt;
                f[2 * a + 1] -= beta * gravity[1] * mt;
            }
        });
    }

    /// The Nusselt number through the top or bottom (module docs: the
    /// consistent boundary flux) with the velocity relative to the nodes,
    /// `u − w` (the solution's velocity where no wall moves); NaN unless
    /// both are at fixed, different temperatures.
    pub fn nusselt(&self, mesh: &Mesh, velocity: &[f64], side: Side) -> f64 {
        let Some(contrast) = self.contrast() else {
            return f64::NAN;
        };
        if self.diffusivity <= 0.0 {
            return f64::NAN;
        }
        let (row, local, sign) = match side {
            Side::Top => (mesh.nz - 1, [2usize, 3], -1.0),
            Side::Bottom => (0, [0, 1], 1.0),
            _ => return f64::NAN,
        };
        let mut flux = 0.0;
        for i in 0..mesh.nx {
            let e = mesh.element(i, row);
            let (hx, hz) = mesh.element_size(e);
            let nodes = mesh.element_field_nodes(e);
            let te: [f64; 4] = std::array::from_fn(|a| self.temperature[nodes[a]]);
            let ue = element_values(mesh, velocity, e);
            // The Galerkin residual (τ = 0) has the opposite sign of R.
            let r = element_residual(&te, &ue, hx, hz, self.diffusivity, self.heating, 0.0);
            flux -= r[local[0]] + r[local[1]];
        }
        sign * flux / (self.diffusivity * contrast * mesh.width() / mesh.height())
    }

    /// The mean temperature over the box (exact for the bilinear field).
    pub fn mean(&self, mesh: &Mesh) -> f64 {
        let sum: f64 = (0..mesh.n_elements())
            .map(|e| {
                let (hx, hz) = mesh.element_size(e);
                let nodes = mesh.element_field_nodes(e);
                0.25 * hx * hz * nodes.iter().map(|&n| self.temperature[n]).sum::<f64>()
            })
            .sum();
        sum / (mesh.width() * mesh.height())
    }

    /// Smallest and largest nodal temperature.
    pub fn range(&self) -> (f64, f64) {
        self.temperature
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            })
    }
}

/// What `vepic check` says of the temperature: one line per modelled
/// term, or that there is none.
pub fn describe(spec: Option<&ThermalSpec>, materials: &[crate::material::Material]) -> Vec<String> {
    let Some(t) = spec else {
        return vec!["no temperature (no energy equation)".into()];
    };
    let mut v = vec![format!(
        "temperature: Q1 nodal field, energy equation (eq. 30) with SUPG and Heun's method, κ = {:e}{}",
        t.diffusivity,
        if t.heating != 0.0 {
            format!(", heating H = {:e}", t.heating)
        } else {
            String::new()
        }
    )];
    v.push(match t.buoyancy {
        Buoyancy::Rayleigh { rayleigh, reference } => {
            format!(
                "thermal buoyancy Ra (T − T₀) against gravity, Ra = {rayleigh:e}, T₀ = {}",
                crate::error::number(reference)
            )
        }
        Buoyancy::Expansivity { alpha, reference } => {
            format!(
                "thermal buoyancy ρ = ρ₀ (1 − α (T − T₀)) (eq. 28), α = {alpha:e}, T₀ = {}",
                crate::error::number(reference)
            )
        }
    });
    for m in materials {
        match m.viscosity_law {
            Some(ViscosityLaw::FrankKamenetskii { gamma_t, gamma_z }) => v.push(format!(
                "`{}`: η = {:e} exp(−{gamma_t} T + {gamma_z} d) (Frank-Kamenetskii; d: depth)",
                m.name, m.viscosity
            )),
            Some(ViscosityLaw::Arrhenius { activation, offset }) => v.push(format!(
                "`{}`: η = {:e} exp({activation}/(T + {offset}) − {activation}/(1 + {offset})) (Arrhenius)",
                m.name, m.viscosity
            )),
            None => {}
        }
    }
    v
}

/// `sqrt(∫ v_x² dx / W)` along the top of the box (exact for the linear
/// trace), and the largest `|v_x|` there.
pub fn surface_velocity(mesh: &Mesh, velocity: &[f64]) -> (f64, f64) {
    let nz = mesh.nz;
    let mut sum = 0.0;
    let mut max = 0.0f64;
    for i in 0..mesh.nx {
        let a = velocity[2 * mesh.node(i, nz)];
        let b = velocity[2 * mesh.node(i + 1, nz)];
        sum += (mesh.xs[i + 1] - mesh.xs[i]) * (a * a + a * b + b * b) / 3.0;
        max = max.max(a.abs()).max(b.abs());
    }
    ((sum / mesh.width()).sqrt(), max)
}

/// The element's velocity at its centre.
#[inline]
fn centre_velocity(ue: &[f64; 8]) -> (f64, f64) {
    (
        0.25 * (ue[0] + ue[2] + ue[4] + ue[6]),
        0.25 * (ue[1] + ue[3] + ue[5] + ue[7]),
    )
}

/// The SUPG time `τ_e` (module docs).
#[inline]
fn supg_time((ux, uz): (f64, f64), hx: f64, hz: f64, kappa: f64) -> f64 {
    let speed2 = ux * ux + uz * uz;
    if speed2 == 0.0 {
        return 0.0;
    }
    let upwind = |u: f64, h: f64| -> f64 {
        if kappa <= 0.0 {
            return 1.0;
        }
        let alpha = u * h / (2.0 * kappa);
        if alpha < 1e-3 {
            alpha / 3.0
        } else if alpha > 20.0 {
            1.0 - 1.0 / alpha
        } else {
            1.0 / alpha.tanh() - 1.0 / alpha
        }
    };
    (upwind(ux.abs(), hx) * ux.abs() * hx + upwind(uz.abs(), hz) * uz.abs() * hz) / (2.0 * speed2)
}

/// `R_a = −∫_e [(N_a + τ u·∇N_a)(u·∇T − H) + κ ∇N_a·∇T]` over one element by
/// 2 × 2 Gauss points (module docs).
#[inline]
fn element_residual(te: &[f64; 4], ue: &[f64; 8], hx: f64, hz: f64, kappa: f64, heating: f64, tau: f64) -> [f64; 4] {
    let mut r = [0.0; 4];
    let w = 0.25 * hx * hz;
    for &(gx, gz) in &[(-GAUSS, -GAUSS), (GAUSS, -GAUSS), (GAUSS, GAUSS), (-GAUSS, GAUSS)] {
        let n = shape(gx, gz);
        let mut dn = [(0.0, 0.0); 4];
        for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
            dn[a] = (xa * (1.0 + ea * gz) / (2.0 * hx), ea * (1.0 + xa * gx) / (2.0 * hz));
        }
        let (mut ux, mut uz, mut tx, mut tz) = (0.0, 0.0, 0.0, 0.0);
        for a in 0..4 {
            ux += n[a] * ue[2 * a];
            uz += n[a] * ue[2 * a + 1];
            tx += dn[a].0 * te[a];
            tz += dn[a].1 * te[a];
        }
        let advection = ux * tx + uz * tz - heating;
        for a in 0..4 {
            let test = n[a] + tau * (ux * dn[a].0 + uz * dn[a].1);
            r[a] -= w * (test * advection + kappa * (dn[a].0 * tx + dn[a].1 * tz));
        }
    }
    r
}

// ---- Checkpoints (src/model/checkpoint.rs): the nodal temperature is the
// ---- field's only state; everything else comes from the scene.
impl Thermal {
    /// Sets the nodal temperature to a checkpoint's (one value per node).
    pub(crate) fn restore_temperature(&mut self, temperature: Vec<f64>) {
        debug_assert_eq!(temperature.len(), self.temperature.len());
        self.temperature = temperature;
    }
}
// ---- end of checkpoints

#[cfg(test)]
mod tests;
