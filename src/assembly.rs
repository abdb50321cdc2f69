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

use crate::material::YieldLaw;
use crate::mesh::{LOCAL_NODES, Location, Mesh, shape};
use crate::rheology::{MaterialTable, SmoothingWeights, invariant, rotate_history, strain_rate, yield_scale};
use crate::stokes::{ElementCoefficients, UniformStress, add_viscosity_moments};
use crate::swarm::{History, Swarm};

/// Fills `coeffs` from the particles.
///
/// Sign convention of the force (eq. 1, 28): with gravity `g = (g_x, g_z)`
/// (for the Earth `g_z < 0`) the body force is `f = ρ g`, and eq. 18's right
/// side is `∫ N f dΩ`, so a dense particle pushes its element's nodes along
/// `g`, i.e. down.
///
/// Stress history (eq. 16): the new stress is `τ = 2 η_eff D̂(u) + χ` with
/// the known `χ = a τ̃_h` ([`crate::rheology`]). In the weak form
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
/// # Mixed elements with memory: the uniform-stress share
///
/// The sums above are the arithmetic (Voigt) rule: every particle of an
/// element feels the element's strain rate. In an element that holds both
/// particles with memory (a stress or pressure history, `a ≠ 0` or
/// `b ≠ 0`) and particles without, the memory particles' share of the
/// element's stored stress is their weight fraction `f = Σ_mem w / Σ w`.
/// The weights are re-derived every step (`|Ω_e|/n` corrected for linear
/// exactness, [`crate::swarm::element_weights`]), so `f` jumps by `O(f/n)`
/// whenever any particle enters or leaves the element although the material
/// has not moved, and the history force jumps by `Δf σ h`. The solve answers
/// within one step with a velocity `∝ Δf σ /(η_eff Δt)`: for a Maxwell
/// material loaded elastically, `σ ≈ μ ε` and `η_eff ≈ μ dt_e`, a spike of
/// `Δf ε h/dt_e` — nothing when `dt_e` is long, everything when it is the
/// step. Measured on the §4 compression (μ = 1e5 MPa, dt_e = dt = 1e-3 s):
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
/// 4.9 %). The particles with memory then store the element's stress
/// ([`update_history`]), which is what the solve used.
///
/// When the memory particles are the stiffer phase (long `dt_e`) they set
/// the element's strain rate themselves, and the memoryless particles, which
/// store nothing, take the mixing error: the arithmetic rule is right there,
/// and the uniform one forces the memory particles to the soft phase's
/// stress (measured 5.3 % against 1.5 % at the default dt_e). Between the
/// two, the element law is the blend `θ · uniform + (1 − θ) · arithmetic`
/// (a linear law, so the blend is one: viscosity moments, history force and
/// `ξ`, `q` mix with `θ`) with `θ = 1` for `r = η̄_mem/η̄_other ≤ 1`, falling
/// linearly in `log₁₀ r` to 0 at `r = 10` ([`uniform_stress_share`]).
/// Measured Vx at I, μ = 1e5 MPa, 64²: 11.8 % (arithmetic) against 2.6 %
/// at dt_e = 2e-2 s (r = 2), 4.8 % against 2.4 % at 5e-2 s (r = 5). A
/// share reaching out to `r = 100` also moved the plate flexure, whose
/// elastic plate is the stiff phase (μ dt_e = 18.75 against the mantle's
/// η = 1): its w(α) error went from 0.11 % to 0.68 %.
///
/// Scenes with yield keep the arithmetic rule: their Newton tangent is
/// derived per particle.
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
    let stress = hist.has_stress();
    let pressure = hist.has_pressure();
    let h = table.interval;
    let uniform_rule = (stress || pressure) && !hist.has_plastic();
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
            let (hx, hz) = mesh.element_size(e);
            let particles = swarm.cell_start[e]..swarm.cell_start[e + 1];
            // The uniform-stress sums are needed only where particles with
            // and without memory share the element (most elements hold one
            // material): a scan of the materials decides it.
            let memory = |p: usize| {
                let mat = swarm.material[p] as usize;
                (stress && table.history_factor[mat] != 0.0) || (pressure && table.pressure_factor[mat] != 0.0)
            };
            let mixed = uniform_rule && {
                let first = particles.clone().next().map(memory);
                particles.clone().any(|p| Some(memory(p)) != first)
            };
            // Arithmetic sums: viscosity moments, body plus history force
            // (`fh`: the history force alone, mixed elements), Σwξ, Σwq.
            let mut mm = [0.0; 6];
            let mut ff = [0.0; 8];
            let mut fh = [0.0; 8];
            let (mut wsum, mut xisum, mut qsum, mut rsum) = (0.0, 0.0, 0.0, 0.0);
            // Uniform-stress sums: geometric moments Σw{1, ξ, η, …}, Σ w/η,
            // Σ w χ/η, Σ w q/η, Σ w/ξ; viscosity sums with and without memory.
            let mut gm = [0.0; 6];
            let (mut w_eta, mut chi_eta, mut q_eta, mut w_xi) = (0.0, [0.0; 2], 0.0, 0.0);
            let (mut mem_w, mut mem_we, mut oth_w, mut oth_we) = (0.0, 0.0, 0.0, 0.0);
            for p in particles {
                let mat = swarm.material[p] as usize;
                let w = swarm.weight[p];
                let (xi, eta) = (swarm.xi[p], swarm.eta[p]);
                let lambda = if yield_scale.is_empty() { 1.0 } else { yield_scale[p] };
                let visc = lambda * table.viscosity[mat];
                // (w λ) η_eff, the arithmetic rule's rounding as before.
                add_viscosity_moments(&mut mm, w * lambda * table.viscosity[mat], xi, eta);
                let wr = w * table.density[mat];
                rsum += wr;
                if wr != 0.0 {
                    let n = shape(xi, eta);
                    for a in 0..4 {
                        ff[2 * a] += wr * n[a] * gravity[0];
                        ff[2 * a + 1] += wr * n[a] * gravity[1];
                    }
                }
                let a_hist = if stress {
                    lambda * table.history_factor[mat]
                } else {
                    0.0
                };
                let b_hist = if pressure { table.pressure_factor[mat] } else { 0.0 };
                if a_hist != 0.0 {
                    let (rxx, rxz) = rotate_history(hist.tau_xx[p], hist.tau_xz[p], hist.spin[p], h);
                    let (cxx, cxz) = (w * a_hist * rxx, w * a_hist * rxz);
                    for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                        let dx = xa * (1.0 + ea * eta) / (2.0 * hx);
                        let dz = ea * (1.0 + xa * xi) / (2.0 * hz);
                        ff[2 * a] -= cxx * dx + cxz * dz;
                        ff[2 * a + 1] -= cxz * dx - cxx * dz;
                        if mixed {
                            fh[2 * a] -= cxx * dx + cxz * dz;
                            fh[2 * a + 1] -= cxz * dx - cxx * dz;
                        }
                    }
                    if mixed {
                        chi_eta[0] += cxx / visc;
                        chi_eta[1] += cxz / visc;
                    }
                }
                let xi_eff = table.bulk_viscosity[mat];
                wsum += w;
                xisum += w * xi_eff;
                if pressure {
                    let q = w * b_hist * hist.pressure[p];
                    qsum += q;
                    if mixed {
                        q_eta += q / visc;
                    }
                }
                if mixed {
                    add_viscosity_moments(&mut gm, w, xi, eta);
                    w_eta += w / visc;
                    w_xi += w / xi_eff;
                    if a_hist != 0.0 || b_hist != 0.0 {
                        mem_w += w;
                        mem_we += w * visc;
                    } else {
                        oth_w += w;
                        oth_we += w * visc;
                    }
                }
            }
            *rho = if wsum > 0.0 { rsum / wsum } else { 0.0 };
            let theta = if mixed && mem_w > 0.0 && oth_w > 0.0 && w_eta.is_finite() && w_eta > 0.0 {
                uniform_stress_share((mem_we / mem_w) / (oth_we / oth_w))
            } else {
                0.0
            };
            // Compliance 1/ξ_e; 0 (incompressible) when any particle is.
            let compressible = wsum > 0.0 && xisum.is_finite() && xisum > 0.0;
            if theta == 0.0 {
                *us = UniformStress::default();
                *m = mm;
                *f = ff;
                (*c, *s) = if compressible {
                    (wsum / xisum, qsum / xisum)
                } else {
                    (0.0, 0.0)
                };
                return;
            }
            let eta_h = wsum / w_eta;
            let chi = [chi_eta[0] / w_eta, chi_eta[1] / w_eta];
            let q_e = q_eta / w_eta;
            *m = std::array::from_fn(|k| theta * eta_h * gm[k] + (1.0 - theta) * mm[k]);
            // The uniform χ_e's force −Σ_p w_p Bᵀ(x_p) χ_e, with
            // Σ_p w_p ∂N_a/∂x = ξ_a (Σw + η_a Σwη)/(2h_x), Σ_p w_p ∂N_a/∂z = η_a (Σw + ξ_a Σwξ)/(2h_z).
            let (sw, sxi, seta) = (gm[0], gm[1], gm[2]);
            for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                let dx = xa * (sw + ea * seta) / (2.0 * hx);
                let dz = ea * (sw + xa * sxi) / (2.0 * hz);
                ff[2 * a] -= theta * (fh[2 * a] + chi[0] * dx + chi[1] * dz);
                ff[2 * a + 1] -= theta * (fh[2 * a + 1] + chi[1] * dx - chi[0] * dz);
            }
            *f = ff;
            // Bulk: p_e = −ξ_b ḋ_e + q_b with ξ_b, q_b the θ-blend of the
            // uniform (ξ_H = Σw/Σ(w/ξ), q_e) and arithmetic (ξ̄, q̄) laws.
            (*c, *s) = if compressible {
                let xi_b = theta * wsum / w_xi + (1.0 - theta) * xisum / wsum;
                let q_b = theta * q_e + (1.0 - theta) * qsum / wsum;
                (1.0 / xi_b, q_b / xi_b)
            } else {
                (0.0, 0.0)
            };
            *us = UniformStress {
                viscosity: eta_h,
                history: chi,
                share: theta,
                uniform_pressure: compressible,
            };
        });
}

/// The uniform-stress share `θ` of a mixed element's law for the ratio
/// `r = η̄_mem/η̄_other` of the mean effective viscosities of its particles
/// with and without memory ([`gather_coefficients`]): 1 for `r ≤ 1`, then
/// linear in `log₁₀ r` down to 0 at `r = 10`.
#[inline]
pub fn uniform_stress_share(r: f64) -> f64 {
    if r <= 1.0 { 1.0 } else { (1.0 - r.log10()).max(0.0) }
}

/// What yield needs besides the material table: each material's yield law
/// and the viscosity floor.
#[derive(Clone, Debug, Default)]
pub struct Plasticity {
    pub laws: Vec<Option<YieldLaw>>,
    pub viscosity_floor: f64,
}

/// The solve's trial stress `2 η_eff D̂ + a τ̃` of particle `p` (the stress
/// after the interval `h` at the strain rate of `velocity`).
#[inline]
fn trial_stress(mesh: &Mesh, swarm: &Swarm, table: &MaterialTable, velocity: &[f64], p: usize) -> (f64, f64) {
    let mat = swarm.material[p] as usize;
    let loc = Location {
        element: swarm.element[p] as usize,
        xi: swarm.xi[p],
        eta: swarm.eta[p],
    };
    let (dxx, dxz, _, _) = strain_rate(mesh.velocity_gradient(velocity, loc));
    let eta_eff = table.viscosity[mat];
    let a = table.history_factor[mat];
    let h = &swarm.history;
    let (rxx, rxz) = if a != 0.0 {
        rotate_history(h.tau_xx[p], h.tau_xz[p], h.spin[p], table.interval)
    } else {
        (0.0, 0.0)
    };
    (2.0 * eta_eff * dxx + a * rxx, 2.0 * eta_eff * dxz + a * rxz)
}

/// The pressure a particle's yield law sees: its own stored pressure where
/// it carries one, else its element's.
#[inline]
fn particle_pressure(swarm: &Swarm, element_pressure: &[f64], p: usize) -> f64 {
    if swarm.history.has_pressure() {
        swarm.history.pressure[p]
    } else {
        element_pressure[swarm.element[p] as usize]
    }
}

/// A yielding-capable particle's scale `λ` and trial stress for the
/// velocity field `velocity`; `None` for materials without a yield law.
///
/// This is the solve's yield state: with smoothing the trial is the stress
/// predicted over `dt_e` (the 2003 scheme's solve does not know `dt`), so a
/// particle can weaken in the solve up to one `dt_e` before its stored
/// stress reaches the yield surface. The stored stress itself yields only
/// when it gets there ([`update_history`]). At steady yield the two agree.
#[inline]
fn yield_state(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    velocity: &[f64],
    element_pressure: &[f64],
    p: usize,
) -> Option<(f64, f64, f64)> {
    let mat = swarm.material[p] as usize;
    let law = plasticity.laws[mat].as_ref()?;
    let (txx, txz) = trial_stress(mesh, swarm, table, velocity, p);
    let ty = law.yield_stress(
        particle_pressure(swarm, element_pressure, p),
        swarm.history.plastic_strain[p],
    );
    Some((
        yield_scale(txx, txz, ty, table.viscosity[mat], plasticity.viscosity_floor),
        txx,
        txz,
    ))
}

/// The Newton correction of the element matrices at the iterate `velocity`
/// (Picard–Newton: the yield stress's pressure dependence is left out, which
/// keeps the tangent symmetric), written into `coeffs.tangent`, and the
/// matching right-hand side added to `coeffs.force`.
///
/// Derivation. At yield a particle's stress is `τ = τ_y e/|e|` with
/// `e = 2 D̂(u) + χ/η_eff` (the trial direction, [`crate::rheology::yield_scale`])
/// and `|e| = (e_xx² + e_xz²)^{1/2}`, so with `n = e/|e|` and `η' = λ η_eff = τ_y/|e|`
/// its derivative is `dτ/du = 2η' (I − n nᵀ) B`, where `B u = (D̂_xx, D_xz)`.
/// The weak form's stress term is `∫ τ : D(v) = ∫ 2 (Bv)ᵀ τ`, so the Picard
/// matrix is `∫ 4η' BᵀB` and the Jacobian `∫ 4η' Bᵀ(I − n nᵀ)B`: each
/// yielding particle subtracts `4 η' w (Bᵀn)(Bᵀn)ᵀ`. The tangent keeps the
/// viscosity floor along `n` (the subtraction is scaled by `1 − η_floor/η'`),
/// so it stays positive definite; particles held at the floor contribute
/// none. The Newton system `J u_{k+1} + Bᵀp = f + (J − K) u_k` moves the
/// correction applied to the current iterate to the right side:
/// `+4 η' w (1 − η_floor/η') (Bᵀn) (n · B u_k)` per particle.
///
/// A pressure-dependent yield stress adds `dτ/dp = (∂τ_y/∂p) n`, the
/// coupling `G = Σ_p 2 w (∂τ_y/∂p) Bᵀn` of each element pressure into its
/// momentum equations. It is left out: with it the saddle point is not
/// symmetric, and the augmented-Lagrangian pressure iteration (which
/// reuses the symmetric factorisation of `J`) stalled at a divergence
/// residual of 1e-8 after 400 iterations on the Spiegelman case. Without
/// it the Drucker–Prager iteration converges linearly (a ratio of about
/// 0.7 per iteration there) instead of quadratically.
pub fn newton_tangent(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    velocity: &[f64],
    element_pressure: &[f64],
    coeffs: &mut ElementCoefficients,
) {
    let n_el = mesh.n_elements();
    coeffs.tangent.resize(n_el, [0.0; 64]);
    let floor = plasticity.viscosity_floor;
    coeffs
        .tangent
        .par_iter_mut()
        .zip(coeffs.force.par_iter_mut())
        .enumerate()
        .for_each(|(e, (t, f))| {
            *t = [0.0; 64];
            let (hx, hz) = mesh.element_size(e);
            let nodes = mesh.element_field_nodes(e);
            for p in swarm.cell_start[e]..swarm.cell_start[e + 1] {
                let Some((lambda, txx, txz)) =
                    yield_state(mesh, swarm, table, plasticity, velocity, element_pressure, p)
                else {
                    continue;
                };
                let eta = lambda * table.viscosity[swarm.material[p] as usize];
                if lambda >= 1.0 || eta <= floor * (1.0 + 1e-12) {
                    continue;
                }
                let norm = (txx * txx + txz * txz).sqrt();
                let (nxx, nxz) = (txx / norm, txz / norm);
                let (xi, et) = (swarm.xi[p], swarm.eta[p]);
                let mut g = [0.0; 8];
                let mut nd = 0.0;
                for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                    let dx = xa * (1.0 + ea * et) / (2.0 * hx);
                    let dz = ea * (1.0 + xa * xi) / (2.0 * hz);
                    g[2 * a] = 0.5 * (nxx * dx + nxz * dz);
                    g[2 * a + 1] = 0.5 * (nxz * dx - nxx * dz);
                    nd += g[2 * a] * velocity[2 * nodes[a]] + g[2 * a + 1] * velocity[2 * nodes[a] + 1];
                }
                let c = 4.0 * (eta - floor) * swarm.weight[p];
                for i in 0..8 {
                    for j in 0..8 {
                        t[8 * i + j] -= c * g[i] * g[j];
                    }
                    f[i] -= c * g[i] * nd;
                }
            }
        });
}

/// Each particle's yield scale `λ` for the velocity field `velocity` (1 for
/// materials without a yield law).
pub fn yield_scales(
    mesh: &Mesh,
    swarm: &Swarm,
    table: &MaterialTable,
    plasticity: &Plasticity,
    velocity: &[f64],
    element_pressure: &[f64],
    out: &mut Vec<f64>,
) {
    out.resize(swarm.len(), 1.0);
    out.par_iter_mut().enumerate().for_each(|(p, l)| {
        *l = yield_state(mesh, swarm, table, plasticity, velocity, element_pressure, p).map_or(1.0, |y| y.0);
    });
}

/// After a solve, each particle's stress and pressure at the end of the step
/// `dt` ([`crate::rheology`], "Smoothing"): with `τ_e = R(h) τ` the history
/// the solve used and `τ_new = 2 η_eff D̂ + a τ_e` its new stress,
/// `τ ← R(dt) τ + φ (τ_new − τ_e)`; likewise `p ← p + φ_p (p_new − p)` with
/// `p_new = −ξ_eff ḋ_e + b p` (the element pressure where incompressible).
/// Viscous materials take `τ = 2 η D̂`. The spin is stored for the next step.
///
/// In a mixed element with a uniform-stress share `θ = uniform[e].share > 0`
/// ([`gather_coefficients`]) a particle with memory stores the stress the
/// solve gave it: `τ_new ← τ_new + θ (2 η_H D̂ + χ_e − τ_new)` and
/// `p_new ← p_new + θ (p_e − p_new)`, then the same smoothing. `uniform` may
/// be empty (no such element).
///
/// # Yield of the stored stress (return mapping)
///
/// Yield is decided on the stress the particle *stores* at the end of the
/// step, `τ_ve` above, not on the solve's trial stress over the interval
/// `h`: with smoothing and `dt < dt_e` the two differ (the trial is the
/// stress after `dt_e`), and testing the trial made yield start early by up
/// to a whole `dt_e`. Where `|τ_ve| > τ_y` the stress is returned radially,
/// `τ = λ_s τ_ve` with `λ_s = τ_y/|τ_ve|` (the floor's `η_floor/η_eff` below
/// it), so a yielding particle follows `min(τ_ve(t), τ_y)` at any step.
///
/// Plastic strain. The stored update is affine in the strain rate,
/// `τ_ve = A + 2 G D̂` with `G = φ η_eff` (module docs of
/// [`crate::rheology`]; `G = η` for a viscous material, where `φ = 1`). A
/// plastic strain rate `D_p` along the stress takes `2 G D_p` off it, so the
/// return `τ_ve − λ_s τ_ve` is `2 G |D_p|`:
///
/// ```text
///   |D_p| = (1 − λ_s) |τ_ve| / (2 G),     ε_p += dt |D_p|
/// ```
///
/// For the exponential scheme `G = η (1 − e^{−dt/α})` for any `dt ≤ dt_e`,
/// and at steady yield (`τ = τ_y` held, no rotation)
/// `|τ_ve| − τ_y = (1 − e^{−dt/α})(2η|D̂| − τ_y)`, so `|D_p| = |D̂| − τ_y/(2η)`:
/// the exact Maxwell plastic rate. The first-order scheme gives the same
/// steady rate (`G = φ η h/(α + h)`, `τ_ve − τ_y = φ (2 η_eff D̂ − (1 − a) τ_y)`).
/// A viscous material has `|D_p| = (1 − λ_s)|D̂|`. (The previous rule,
/// `dt (1 − λ)|D̂|` for every material, is that viscous value; with
/// elasticity it is `2G/|τ|·|D̂|` times too small: 15× in the VEP build-up.)
/// The plastic fraction is `1 − λ_s`.
#[allow(clippy::too_many_arguments)] // the mixed elements' uniform-stress state joined the step's fields
pub fn update_history(
    mesh: &Mesh,
    swarm: &mut Swarm,
    table: &MaterialTable,
    weights: &SmoothingWeights,
    plasticity: &Plasticity,
    velocity: &[f64],
    element_pressure: &[f64],
    uniform: &[UniformStress],
) {
    if !swarm.history.has_plastic() {
        update_viscoelastic(mesh, swarm, table, weights, velocity, element_pressure, uniform);
        return;
    }
    // The yield stress at the start of the step (its pressure and plastic
    // strain), before the history moves; ∞ for materials that cannot yield.
    let yield_stress: Vec<f64> = (0..swarm.len())
        .into_par_iter()
        .map(|p| {
            plasticity.laws[swarm.material[p] as usize]
                .as_ref()
                .map_or(f64::INFINITY, |law| {
                    law.yield_stress(
                        particle_pressure(swarm, element_pressure, p),
                        swarm.history.plastic_strain[p],
                    )
                })
        })
        .collect();
    update_viscoelastic(mesh, swarm, table, weights, velocity, element_pressure, uniform);
    let floor = plasticity.viscosity_floor;
    let dt = weights.dt;
    let (element, xi_s, eta_s, material) = (&swarm.element, &swarm.xi, &swarm.eta, &swarm.material);
    // The return of particle p's stress `τ_ve = (sxx, sxz)` whose
    // coefficient on 2D̂ is `g`: its plastic strain and fraction; returns λ_s.
    let return_map = |p: usize, sxx: f64, sxz: f64, g: f64, eps: &mut f64, frac: &mut f64| -> f64 {
        let mat = material[p] as usize;
        let lambda = yield_scale(sxx, sxz, yield_stress[p], table.viscosity[mat], floor);
        *frac = 1.0 - lambda;
        if lambda < 1.0 {
            *eps += dt * (1.0 - lambda) * invariant(sxx, sxz) / (2.0 * g);
        }
        lambda
    };
    let History {
        tau_xx,
        tau_xz,
        plastic_strain,
        plastic_fraction,
        ..
    } = &mut swarm.history;
    let plastic = plastic_strain.par_iter_mut().zip(plastic_fraction.par_iter_mut());
    if !tau_xx.is_empty() {
        // The stored stress, G = φ η_eff.
        plastic
            .zip(tau_xx.par_iter_mut().zip(tau_xz.par_iter_mut()))
            .enumerate()
            .for_each(|(p, ((eps, frac), (txx, txz)))| {
                let mat = material[p] as usize;
                let lambda = return_map(p, *txx, *txz, weights.shear[mat] * table.viscosity[mat], eps, frac);
                *txx *= lambda;
                *txz *= lambda;
            });
    } else {
        // Viscous only: `τ_ve = 2 η D̂` at the final velocity, G = η.
        plastic.enumerate().for_each(|(p, (eps, frac))| {
            let eta_eff = table.viscosity[material[p] as usize];
            let loc = Location {
                element: element[p] as usize,
                xi: xi_s[p],
                eta: eta_s[p],
            };
            let (dxx, dxz, _, _) = strain_rate(mesh.velocity_gradient(velocity, loc));
            return_map(p, 2.0 * eta_eff * dxx, 2.0 * eta_eff * dxz, eta_eff, eps, frac);
        });
    }
}

/// The visco-elastic part of [`update_history`].
fn update_viscoelastic(
    mesh: &Mesh,
    swarm: &mut Swarm,
    table: &MaterialTable,
    weights: &SmoothingWeights,
    velocity: &[f64],
    element_pressure: &[f64],
    uniform: &[UniformStress],
) {
    let h = table.interval;
    let dt = weights.dt;
    let (element, xi_s, eta_s, material) = (&swarm.element, &swarm.xi, &swarm.eta, &swarm.material);
    let hist = &mut swarm.history;
    let stress = hist.has_stress();
    let pressure = hist.has_pressure();
    let n = element.len();
    if stress {
        let History {
            tau_xx, tau_xz, spin, ..
        } = hist;
        (0..n)
            .into_par_iter()
            .zip(tau_xx.par_iter_mut().zip(tau_xz.par_iter_mut()))
            .zip(spin.par_iter_mut())
            .for_each(|((p, (txx, txz)), w)| {
                let mat = material[p] as usize;
                let loc = Location {
                    element: element[p] as usize,
                    xi: xi_s[p],
                    eta: eta_s[p],
                };
                let (dxx, dxz, _, wxz) = strain_rate(mesh.velocity_gradient(velocity, loc));
                let eta_eff = table.viscosity[mat];
                let a = table.history_factor[mat];
                if a == 0.0 {
                    (*txx, *txz) = (2.0 * eta_eff * dxx, 2.0 * eta_eff * dxz);
                } else {
                    let (exx, exz) = rotate_history(*txx, *txz, *w, h);
                    let us = uniform.get(element[p] as usize).copied().unwrap_or_default();
                    let (mut nxx, mut nxz) = (2.0 * eta_eff * dxx + a * exx, 2.0 * eta_eff * dxz + a * exz);
                    if us.share > 0.0 {
                        let t = us.share;
                        nxx += t * (2.0 * us.viscosity * dxx + us.history[0] - nxx);
                        nxz += t * (2.0 * us.viscosity * dxz + us.history[1] - nxz);
                    }
                    let (rxx, rxz) = rotate_history(*txx, *txz, *w, dt);
                    let phi = weights.shear[mat];
                    *txx = rxx + phi * (nxx - exx);
                    *txz = rxz + phi * (nxz - exz);
                }
                *w = wxz;
            });
    }
    if pressure {
        // Element mean divergences, for the particles' bulk law.
        let div: Vec<f64> = (0..mesh.n_elements())
            .into_par_iter()
            .map(|e| {
                let (hx, hz) = mesh.element_size(e);
                let u = crate::stokes::element_values(mesh, velocity, e);
                crate::stokes::divergence_operator(hx, hz)
                    .iter()
                    .zip(&u)
                    .map(|(b, v)| b * v)
                    .sum()
            })
            .collect();
        hist.pressure.par_iter_mut().enumerate().for_each(|(p, pp)| {
            let mat = material[p] as usize;
            let e = element[p] as usize;
            let xi_eff = table.bulk_viscosity[mat];
            let us = uniform.get(e).copied().unwrap_or_default();
            if xi_eff.is_finite() {
                let mut p_new = -xi_eff * div[e] + table.pressure_factor[mat] * *pp;
                if us.share > 0.0 && us.uniform_pressure {
                    p_new += us.share * (element_pressure[e] - p_new);
                }
                *pp += weights.bulk[mat] * (p_new - *pp);
            } else {
                *pp = element_pressure[e];
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, YieldLaw};
    use crate::stokes::{ElementCoefficients, element_stiffness};

    /// The element residual `R(u) = K(λ(u)) u` of one element whose
    /// particles all yield, and the element matrix plus the Newton tangent.
    fn residual_and_jacobian(u: &[f64; 8]) -> ([f64; 8], [f64; 64], [f64; 64]) {
        let mesh = Mesh::uniform(1, 1, [0.0, 1.0], [0.0, 1.0], false);
        let mut swarm = Swarm::regular(&mesh, 16, 0.3, 7);
        swarm.compute_weights(&mesh);
        swarm.history.plastic_strain = vec![0.0; swarm.len()];
        swarm.history.plastic_fraction = vec![0.0; swarm.len()];
        let mut m = Material::viscous("m", 0.0, 1.0);
        m.yield_law = Some(YieldLaw {
            cohesion: 0.1,
            friction_angle: 0.0,
            softening: None,
        });
        let table = MaterialTable::viscous(&[m.clone()]);
        let plasticity = Plasticity {
            laws: vec![m.yield_law.clone()],
            // Small: the tangent keeps the floor along n on purpose (with 1e-6
            // the difference is 4 η_floor g gᵀ, 1.5e-5 of R here).
            viscosity_floor: 1e-12,
        };
        // Nodal velocities in the mesh's field layout (nodes 0, 1, 3, 2 of
        // the 2 × 2 node grid are the element's local 0, 1, 2, 3).
        let nodes = mesh.element_field_nodes(0);
        let mut velocity = vec![0.0; 8];
        for a in 0..4 {
            velocity[2 * nodes[a]] = u[2 * a];
            velocity[2 * nodes[a] + 1] = u[2 * a + 1];
        }
        let pressure = vec![0.0];
        let mut scale = Vec::new();
        yield_scales(&mesh, &swarm, &table, &plasticity, &velocity, &pressure, &mut scale);
        assert!(scale.iter().all(|&l| l < 1.0), "every particle yields");
        let mut coeffs = ElementCoefficients::zeros(1);
        gather_coefficients(&mesh, &swarm, &table, [0.0, 0.0], &scale, &mut coeffs);
        let k = element_stiffness(1.0, 1.0, &coeffs.viscosity_moments[0]);
        let mut r = [0.0; 8];
        for i in 0..8 {
            r[i] = (0..8).map(|j| k[8 * i + j] * u[j]).sum();
        }
        newton_tangent(&mesh, &swarm, &table, &plasticity, &velocity, &pressure, &mut coeffs);
        let mut jac = k;
        for (a, t) in jac.iter_mut().zip(&coeffs.tangent[0]) {
            *a += t;
        }
        (r, k, jac)
    }

    /// A divergence-free bilinear field `v = (e x + c z, d x − e z)` on the
    /// unit element, at local nodes (0,0), (1,0), (1,1), (0,1).
    fn field(e: f64, c: f64, d: f64) -> [f64; 8] {
        let mut u = [0.0; 8];
        for (a, (x, z)) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].into_iter().enumerate() {
            u[2 * a] = e * x + c * z;
            u[2 * a + 1] = d * x - e * z;
        }
        u
    }

    /// The Newton tangent is the derivative of the yield residual: central
    /// differences of `R` along a divergence-free direction match `J d`.
    /// Measured: relative difference 1.9e-10 (the Picard matrix alone: 0.98).
    #[test]
    fn newton_tangent_is_the_derivative_of_the_residual() {
        let u = field(0.7, 0.4, -0.9);
        let d = field(-0.3, 0.8, 0.5);
        let h = 1e-6;
        let plus: [f64; 8] = std::array::from_fn(|i| u[i] + h * d[i]);
        let minus: [f64; 8] = std::array::from_fn(|i| u[i] - h * d[i]);
        let (rp, _, _) = residual_and_jacobian(&plus);
        let (rm, _, _) = residual_and_jacobian(&minus);
        let (_, k, jac) = residual_and_jacobian(&u);
        let fd: Vec<f64> = (0..8).map(|i| (rp[i] - rm[i]) / (2.0 * h)).collect();
        let times = |m: &[f64; 64]| -> Vec<f64> { (0..8).map(|i| (0..8).map(|j| m[8 * i + j] * d[j]).sum()).collect() };
        let norm = fd.iter().map(|v| v * v).sum::<f64>().sqrt();
        let off = |p: &[f64]| fd.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt() / norm;
        let (newton, picard) = (off(&times(&jac)), off(&times(&k)));
        eprintln!("relative difference: Newton {newton:.2e}, Picard {picard:.2e}");
        assert!(newton < 1e-6, "tangent off by {newton:.2e}");
        assert!(picard > 0.1, "the check cannot tell the tangent from the Picard matrix");
    }
}
