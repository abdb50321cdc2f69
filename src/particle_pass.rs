//! The particle pass: particle-quadrature element integrals (paper eq. 19).
//!
//! One pass over the (element-sorted) swarm accumulates, per element, the six
//! viscosity moments of [`crate::stokes::element_stiffness`], the body-force
//! vector `Σ_p w_p N_a(ξ_p) ρ_p g` and the element's bulk viscosity.
//!
//! The bulk viscosity of an element is the particle quadrature of
//! `∫ ξ (div u)² dΩ` with the element-mean divergence (P0 pressure), i.e. the
//! volume-weighted arithmetic mean `ξ_e = Σ w ξ / Σ w`: one incompressible
//! particle makes its element incompressible. The harmonic mean (uniform
//! pressure across the element, the soft bound) was tried first and is
//! wrong for the compression test: an element half filled with the
//! incompressible sample and half with the weak compressible background then
//! lets the sample's half lose volume, and the sample's free side lagged the
//! analytic velocity by 6 % after 50 steps at 64².
//! Elements run in parallel; each reads only its own contiguous particles.

use rayon::prelude::*;

use crate::mesh::{LOCAL_NODES, Mesh, shape};
use crate::rheology::MaterialTable;
use crate::stokes::element::add_viscosity_moments;
use crate::stokes::{ElementCoefficients, UniformStress};
use crate::swarm::Swarm;

/// Fills `coeffs` from the particles.
///
/// Sign convention of the force (eq. 1, 28): with gravity `g = (g_x, g_z)`
/// (for the Earth `g_z < 0`) the body force is `f = ρ g`, and eq. 18's right
/// side is `∫ N f dΩ`, so a dense particle pushes its element's nodes along
/// `g`, i.e. down.
///
/// Stress history (eq. 16): the new stress is `τ = 2 η_eff D̂(u) + χ` with
/// the known `χ = a τ`, `τ` the particle's stored (already rotated) stress
/// ([`crate::rheology`]). In the weak form
/// `∫ τ : D(v) = ∫ (2 η_eff D̂(u) + χ) : D(v)`, and for a 2-D deviator
/// `χ : D(v) = χ_xx (∂v_x/∂x − ∂v_z/∂z) + χ_xz (∂v_x/∂z + ∂v_z/∂x)`, so `χ`
/// enters the right side as `−Σ_p w_p (χ_xx X_a + χ_xz Z_a)` on `v_x` and
/// `−Σ_p w_p (χ_xz X_a − χ_xx Z_a)` on `v_z` of node `a`, with
/// `X_a = ∂N_a/∂x`, `Z_a = ∂N_a/∂z`.
///
/// Pressure history (eq. 15): each particle obeys `p = −ξ_eff D_kk + q`,
/// `q = b p_h`; the element mean is `p_e = −ξ̄ ḋ_e + q̄`, i.e. compliance
/// `c_e = Σw/Σwξ_eff` and source `s_e = Σwq/Σwξ_eff`.
///
/// # Mixed elements: one rule from the particles' incremental law
///
/// Every particle obeys the incremental law `τ = 2 λ η_eff D̂ + λ a τ̃`,
/// `p = −ξ_eff ḋ + b p_h` (`λ` its yield scale, 1 where it does not
/// yield). Its *memory* is `m = max(a, b) ∈ [0, 1]`: 0 for a viscous
/// particle, `e^{−h/α}` (exponential scheme) or `α/(α + h)` (first order)
/// for a Maxwell one, going to 0 continuously as the relaxation time `α`
/// falls below the interval `h`. An element's law is the blend
///
/// ```text
///   θ · uniform + (1 − θ) · arithmetic,   θ = M s(r),   M = max_e m − min_e m,
///   r = η̄_mem/η̄_other,   η̄_mem = Σ w m λη_eff / Σ w m,   η̄_other = Σ w (1 − m) λη_eff / Σ w (1 − m)
/// ```
///
/// with `s(r) = 1` for `r ≤ 1`, falling linearly in `log₁₀ r` to 0 at
/// `r = 10` ([`uniform_stress_share`]): each particle counts as `m` of
/// itself with memory and `1 − m` without, and `M` is the element's memory
/// contrast. The rule reads nothing but the particles' incremental laws
/// (`λ η_eff`, `a`, `b`) and is continuous in them, in viscous, elastic,
/// plastic and thermal scenes alike: a yield law that does not act
/// (`λ = 1`) changes nothing, and a shear modulus whose relaxation time is
/// far below the step changes `m` by `e^{−h/α}` and `η_eff` by `η e^{−h/α}`,
/// as it changes the particle's own law. (Measured on the §4 compression,
/// μ = 1e5 MPa, dt_e = dt = 1e-3 s: a never-acting yield law on the
/// background moves Vx at I by 3e-11 of itself, a background shear modulus
/// with α = 1.4e-5 s or 1.4e-6 s by 9e-12 and 0, at 32² and 64²; a rule
/// switched on by "the scene has a yield law" or by `a ≠ 0` would turn the
/// 1.36 % error at 32² into 595 %: `cargo test --release --test
/// integration mixing`.)
///
/// ## The arithmetic law
///
/// The sums above are the arithmetic (Voigt) rule: every particle of an
/// element feels the element's strain rate. It is the quadrature's own rule
/// and the element's law wherever the particles share one memory (`M = 0`),
/// the viscous-only elements among them. Neither bound is the law of a
/// mixed element in general: a laminate is harmonic for shear along its
/// layers (the layered Couette flow of `tests/integration/solver/viscosity_jump.rs`,
/// where the harmonic mean would be exact and the arithmetic one leaves a
/// first-order error) and arithmetic for extension along them (the bending
/// plate of the flexure benchmark, the §4 sample shortened along its free
/// side, where `ε̇_zz` is continuous across the interface). The comparisons
/// of averaging rules on mixed cells by Schmeling et al. (2008, PEPI 171,
/// 198–223) and Deubelbeiss & Kaus (2008, PEPI 171, 92–111) rank the means
/// by how they do on given set-ups (the harmonic mean did best where a weak
/// phase shears along the interface and decouples its neighbours); the
/// laminate says why such a ranking does not carry over to a cell
/// stretched along its interface. A choice between the means made from the
/// viscosities alone cannot be right for both kinds, so the viscous part of
/// the law stays the quadrature's arithmetic one: first order in `h` at a
/// jump that cuts an element (6.7e-2 of U at 16 rows in the Couette test,
/// 1.6e-2 at 64).
///
/// ## The uniform-stress share: the memory's weight jumps
///
/// Where the memories differ, the share of the element's stored stress that
/// the particles with memory carry is their weight fraction
/// `f = Σ w m / Σ w`. The weights are re-derived every step (`|Ω_e|/n`
/// corrected for linear exactness, [`crate::swarm::element_weights`]), so
/// `f` jumps by `O(f/n)` whenever any particle enters or leaves the element
/// although the material has not moved, and the history force jumps by
/// `Δf σ h`. The solve answers within one step with a velocity
/// `∝ Δf σ /(η_eff Δt)`: for a Maxwell material loaded elastically,
/// `σ ≈ μ ε` and `η_eff ≈ μ dt_e`, a spike of `Δf ε h/dt_e` — nothing when
/// `dt_e` is long, everything when it is the step. Measured on the §4
/// compression (μ = 1e5 MPa, dt_e = dt = 1e-3 s) under the arithmetic rule:
/// Vx at the sample's free side jumped to −5 × its value for single steps
/// at 32² (595 %), 216 % at 64², while a tracer inside the sample stayed
/// within 0.3 %.
///
/// Uniform stress (the Reuss bound) removes the sensitivity where it bites,
/// when the memory particles are the incrementally soft phase
/// (`η_eff,mem < η_other`: short `dt_e`). All particles then carry one
/// stress, `τ = 2 η_i D̂_i + χ_i` for each with `Σ w D̂_i/Σ w = D̂_e`, so
///
/// ```text
///   τ = 2 η_H D̂_e + χ_e,   η_H = Σw / Σ(w/η),   χ_e = Σ ω χ,   ω_i = (w_i/η_i) / Σ(w/η)
/// ```
///
/// and the memory particles' compliance share `Σ_mem ω ≈ 1 − (η_mem/η_other)(1 − f)/f`
/// saturates at 1: the element carries the memory stress whatever the
/// weights. (It is also the laminate answer for the stress components that
/// are continuous across an interface: at the sample's free side `σ_xx` and
/// `σ_xz`, the ones that load it.) The pressure history takes the *same*
/// weights, `q_e = Σ ω q`, so that the element's history stress
/// `χ_e − q_e I` is the ω-mean of the particles' `χ − q I`: a free side whose
/// particles have `σ_xx = χ_xx − q = 0` keeps it exactly. (The harmonic
/// weights of the bulk law, `w/ξ`, differ from `w/η`; with them the error
/// was 6.2 %.) The bulk law is the uniform-pressure one, compliance
/// `c = Σ(w/ξ)/Σw`, `p_e = −ξ_H ḋ_e + q_e` (with the arithmetic `ξ̄` it was
/// 4.9 %). Every particle of the element then stores the element's stress,
/// with memory or without ([`crate::history::update_history`]): that is
/// what the solve used.
///
/// When the memory particles are the stiffer phase (long `dt_e`) they set
/// the element's strain rate themselves, and the memoryless particles, which
/// store nothing, take the mixing error: the arithmetic rule is right there,
/// and the uniform one forces the memory particles to the soft phase's
/// stress (measured 5.3 % against 1.5 % at the default dt_e), hence `s(r)`.
/// The blend is one linear law (viscosity moments, history force and `ξ`,
/// `q` mix with `θ`). Measured Vx at I, μ = 1e5 MPa, 64²: 11.8 %
/// (arithmetic) against 2.6 % at dt_e = 2e-2 s (r = 2), 4.8 % against
/// 2.4 % at 5e-2 s (r = 5). A share reaching out to `r = 100` also moved
/// the plate flexure, whose elastic plate is the stiff phase
/// (μ dt_e = 18.75 against the mantle's η = 1): its w(α) error went from
/// 0.11 % to 0.68 %. The factor `M` makes the share vanish with the
/// contrast of memory, so that a particle whose memory falls to 0 moves the
/// element's law continuously to the arithmetic one.
///
/// With yield the particles' `λ` enter the sums (and so `r`) through
/// `λ η_eff` and `λ a τ̃`, but not the memory `m`, which is the elastic
/// law's alone. With `m = max(λ a, b)` a yielding particle of an elastic
/// plate counted as memoryless, so an element of the plate alone whose
/// particles yield in part became a mixed element (`M = a(1 − λ)`) and
/// took a uniform-stress share between its yielding and its non-yielding
/// particles of one material, a share that moved with the nonlinear
/// iterate's `λ`. On the subduction scene (32 × 8, 64 × 16, 128 × 32 with
/// steps 1, 0.5, 0.25, against 256 × 64 with 0.125, velocity at t = 1) the
/// 64 × 16 run then had 1485 particles at yield after its first step
/// against 41 (arithmetic rule) and 160 (this `m`), and its error against
/// the finest run was 1.10e-1 against 6.2e-2 and 7.5e-2; at 32 × 8 and
/// 128 × 32 the three agree (1.44e-1 to 1.46e-1, 3.0e-2 to 3.2e-2). A
/// pure-material element now has `M = 0` whatever yields, and the uniform
/// share acts where materials of different memory meet (a yielding plate
/// over the mantle, where `λ η_eff` falls to the mantle's `η`). The Newton
/// tangent ([`crate::plasticity::newton_tangent`]) is the arithmetic
/// share's, `1 − θ` of the per-particle one.
///
/// `yield_scale` holds each particle's `λ = η'/η_eff` (empty: no particle
/// yields); it scales the particle's viscosity and its history force
/// ([`crate::rheology::yield_scale`]).
pub fn gather_coefficients(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    gravity: [f64; 2],
    yield_scale: &[f64],
    coeffs: &mut ElementCoefficients,
) {
    let n_el = mesh.n_elements();
    coeffs.viscosity_moments.resize(n_el, [0.0; 6]);
    coeffs.force.resize(n_el, [0.0; 8]);
    coeffs.bulk_compliance.resize(n_el, 0.0);
    coeffs.bulk_source.resize(n_el, 0.0);
    coeffs.density.resize(n_el, 0.0);
    coeffs.uniform_stress.resize(n_el, UniformStress::default());
    let hist = &swarm.history;
    let pass = Pass {
        swarm,
        table,
        gravity,
        yield_scale,
        stress: hist.has_stress(),
        pressure: hist.has_pressure(),
    };
    let ElementCoefficients {
        viscosity_moments,
        force,
        bulk_compliance,
        bulk_source,
        density,
        uniform_stress,
        ..
    } = coeffs;
    viscosity_moments
        .par_iter_mut()
        .zip(force.par_iter_mut())
        .zip(bulk_compliance.par_iter_mut().zip(bulk_source.par_iter_mut()))
        .zip(density.par_iter_mut().zip(uniform_stress.par_iter_mut()))
        .enumerate()
        .for_each(|(e, (((m, f), (c, s)), (rho, us)))| {
            let size = mesh.element_size(e);
            let sums = pass.element_sums(e, size);
            *rho = sums.density();
            (*m, *f, (*c, *s), *us) = sums.coefficients(size);
        });
}

/// What the particle pass reads, shared by every element.
struct Pass<'a> {
    swarm: &'a Swarm,
    table: &'a MaterialTable,
    gravity: [f64; 2],
    yield_scale: &'a [f64],
    /// The swarm carries a stress / a pressure history.
    stress: bool,
    pressure: bool,
}

/// One element's particle sums ([`gather_coefficients`]).
#[derive(Default)]
struct ElementSums {
    /// The element's memory contrast `M = max m − min m` over its particles
    /// ([`Pass::memory`]); where it is positive the uniform-stress sums are
    /// kept too.
    contrast: f64,
    // Arithmetic sums: viscosity moments, body plus history force, the
    // history force alone (mixed elements), Σw, Σwξ, Σwq, Σwρ.
    moments: [f64; 6],
    force: [f64; 8],
    history_force: [f64; 8],
    weight: f64,
    bulk_viscosity: f64,
    pressure_history: f64,
    density: f64,
    // Uniform-stress sums: geometric moments Σw{1, ξ, η, …}, Σ w/η,
    // Σ w χ/η, Σ w q/η, Σ w/ξ; the memory part (Σ w m, Σ w m η) and the
    // memoryless part (Σ w (1 − m), Σ w (1 − m) η) of the particles.
    geometric: [f64; 6],
    w_eta: f64,
    chi_eta: [f64; 2],
    q_eta: f64,
    w_xi: f64,
    memory: (f64, f64),
    other: (f64, f64),
}

impl Pass<'_> {
    /// Particle `p`'s yield scale `λ = η'/η_eff` (1 where nothing yields).
    #[inline]
    fn yield_scale(&self, p: usize) -> f64 {
        if self.yield_scale.is_empty() {
            1.0
        } else {
            self.yield_scale[p]
        }
    }

    /// Particle `p`'s memory `m = max(a, b) ∈ [0, 1]`: the factor of its
    /// elastic law on its stress history (`χ = a τ̃` before the yield scale)
    /// or on its pressure history (`q = b p`), whichever is larger. 0 for a
    /// viscous particle, `e^{−h/α}` (or `α/(α + h)`) for a Maxwell one: it
    /// goes to 0 continuously as the relaxation time `α` falls below the
    /// step. The yield scale `λ` is not part of it (see
    /// [`gather_coefficients`]).
    #[inline]
    fn memory(&self, p: usize) -> f64 {
        let mat = self.swarm.material[p] as usize;
        let a = if self.stress { self.table.history(p, mat) } else { 0.0 };
        let b = if self.pressure {
            self.table.pressure_factor[mat]
        } else {
            0.0
        };
        a.max(b)
    }

    /// The sums of element `e` (of size `(hx, hz)`) over its particles.
    fn element_sums(&self, e: usize, (hx, hz): (f64, f64)) -> ElementSums {
        let (swarm, table, hist) = (self.swarm, self.table, &self.swarm.history);
        let particles = swarm.cell_start[e]..swarm.cell_start[e + 1];
        // The uniform-stress sums are needed only where the particles'
        // memories differ (most elements hold one material): a scan of the
        // memories decides it.
        let contrast = if self.stress || self.pressure {
            let (lo, hi) = particles
                .clone()
                .map(|p| self.memory(p))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| (lo.min(m), hi.max(m)));
            (hi - lo).max(0.0)
        } else {
            0.0
        };
        let mixed = contrast > 0.0;
        let mut t = ElementSums {
            contrast,
            ..ElementSums::default()
        };
        for p in particles {
            let mat = swarm.material[p] as usize;
            let w = swarm.weight[p];
            let (xi, eta) = (swarm.xi[p], swarm.eta[p]);
            let lambda = self.yield_scale(p);
            let eta_eff = table.eta(p, mat);
            let visc = lambda * eta_eff;
            // (w λ) η_eff, the arithmetic rule's rounding as before.
            add_viscosity_moments(&mut t.moments, w * lambda * eta_eff, xi, eta);
            let wr = w * table.density[mat];
            t.density += wr;
            if wr != 0.0 {
                let n = shape(xi, eta);
                for (a, na) in n.iter().enumerate() {
                    t.force[2 * a] += wr * na * self.gravity[0];
                    t.force[2 * a + 1] += wr * na * self.gravity[1];
                }
            }
            let a_hist = if self.stress {
                lambda * table.history(p, mat)
            } else {
                0.0
            };
            let b_hist = if self.pressure { table.pressure_factor[mat] } else { 0.0 };
            if a_hist != 0.0 {
                let (cxx, cxz) = (w * a_hist * hist.tau_xx[p], w * a_hist * hist.tau_xz[p]);
                for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                    let dx = xa * (1.0 + ea * eta) / (2.0 * hx);
                    let dz = ea * (1.0 + xa * xi) / (2.0 * hz);
                    t.force[2 * a] -= cxx * dx + cxz * dz;
                    t.force[2 * a + 1] -= cxz * dx - cxx * dz;
                    if mixed {
                        t.history_force[2 * a] -= cxx * dx + cxz * dz;
                        t.history_force[2 * a + 1] -= cxz * dx - cxx * dz;
                    }
                }
                if mixed {
                    t.chi_eta[0] += cxx / visc;
                    t.chi_eta[1] += cxz / visc;
                }
            }
            let xi_eff = table.bulk_viscosity[mat];
            t.weight += w;
            t.bulk_viscosity += w * xi_eff;
            if self.pressure {
                let q = w * b_hist * hist.pressure[p];
                t.pressure_history += q;
                if mixed {
                    t.q_eta += q / visc;
                }
            }
            if mixed {
                add_viscosity_moments(&mut t.geometric, w, xi, eta);
                t.w_eta += w / visc;
                t.w_xi += w / xi_eff;
                let m = self.memory(p);
                t.memory.0 += w * m;
                t.memory.1 += w * m * visc;
                t.other.0 += w * (1.0 - m);
                t.other.1 += w * (1.0 - m) * visc;
            }
        }
        t
    }
}

impl ElementSums {
    /// The element's mean density.
    fn density(&self) -> f64 {
        if self.weight > 0.0 {
            self.density / self.weight
        } else {
            0.0
        }
    }

    /// The element's coefficients from its sums: viscosity moments, force,
    /// bulk compliance and source, and the uniform-stress state.
    fn coefficients(&self, (hx, hz): (f64, f64)) -> ([f64; 6], [f64; 8], (f64, f64), UniformStress) {
        let (wsum, xisum, qsum) = (self.weight, self.bulk_viscosity, self.pressure_history);
        let ((mem_w, mem_we), (oth_w, oth_we)) = (self.memory, self.other);
        let theta = if self.contrast > 0.0 && mem_w > 0.0 && oth_w > 0.0 && self.w_eta.is_finite() && self.w_eta > 0.0 {
            self.contrast * uniform_stress_share((mem_we / mem_w) / (oth_we / oth_w))
        } else {
            0.0
        };
        // Compliance 1/ξ_e; 0 (incompressible) when any particle is.
        let compressible = wsum > 0.0 && xisum.is_finite() && xisum > 0.0;
        if theta == 0.0 {
            let bulk = if compressible {
                (wsum / xisum, qsum / xisum)
            } else {
                (0.0, 0.0)
            };
            return (self.moments, self.force, bulk, UniformStress::default());
        }
        let w_eta = self.w_eta;
        let eta_h = wsum / w_eta;
        let chi = [self.chi_eta[0] / w_eta, self.chi_eta[1] / w_eta];
        let q_e = self.q_eta / w_eta;
        let (gm, mm) = (&self.geometric, &self.moments);
        let moments = std::array::from_fn(|k| theta * eta_h * gm[k] + (1.0 - theta) * mm[k]);
        // The uniform χ_e's force −Σ_p w_p Bᵀ(x_p) χ_e, with
        // Σ_p w_p ∂N_a/∂x = ξ_a (Σw + η_a Σwη)/(2h_x), Σ_p w_p ∂N_a/∂z = η_a (Σw + ξ_a Σwξ)/(2h_z).
        let (sw, sxi, seta) = (gm[0], gm[1], gm[2]);
        let (mut force, fh) = (self.force, &self.history_force);
        for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
            let dx = xa * (sw + ea * seta) / (2.0 * hx);
            let dz = ea * (sw + xa * sxi) / (2.0 * hz);
            force[2 * a] -= theta * (fh[2 * a] + chi[0] * dx + chi[1] * dz);
            force[2 * a + 1] -= theta * (fh[2 * a + 1] + chi[1] * dx - chi[0] * dz);
        }
        // Bulk: p_e = −ξ_b ḋ_e + q_b with ξ_b, q_b the θ-blend of the
        // uniform (ξ_H = Σw/Σ(w/ξ), q_e) and arithmetic (ξ̄, q̄) laws.
        let bulk = if compressible {
            let xi_b = theta * wsum / self.w_xi + (1.0 - theta) * xisum / wsum;
            let q_b = theta * q_e + (1.0 - theta) * qsum / wsum;
            (1.0 / xi_b, q_b / xi_b)
        } else {
            (0.0, 0.0)
        };
        let uniform = UniformStress {
            viscosity: eta_h,
            history: chi,
            share: theta,
            uniform_pressure: compressible,
        };
        (moments, force, bulk, uniform)
    }
}

/// The factor `s(r)` of a mixed element's uniform-stress share
/// `θ = M s(r)` for the ratio `r = η̄_mem/η̄_other` of the memory-weighted
/// and memoryless-weighted mean effective viscosities of its particles
/// ([`gather_coefficients`]): 1 for `r ≤ 1`, then linear in `log₁₀ r` down
/// to 0 at `r = 10`.
#[inline]
pub fn uniform_stress_share(r: f64) -> f64 {
    if r <= 1.0 { 1.0 } else { (1.0 - r.log10()).max(0.0) }
}
