//! The stress history update after the solve (paper eqs. 13–16 with the
//! 2003 smoothing): each particle's stored deviatoric stress and pressure at
//! the end of the step, yield of the stored stress by return mapping, and
//! the plastic strain.

use rayon::prelude::*;

use crate::mesh::{Location, Mesh};
use crate::plasticity::{Plasticity, particle_pressure};
use crate::rheology::{MaterialTable, SmoothingWeights, invariant, rotate_history, strain_rate};
use crate::stokes::{StokesSolution, UniformStress};
use crate::swarm::{History, Swarm};

/// After a solve, each particle's stress and pressure at the end of the step
/// `dt` ([`crate::rheology`], "Smoothing" and "Rotation"): with `τ` the
/// history the solve used and `τ_new = 2 η_eff D̂ + a τ` its new stress,
/// `τ ← R(W, dt) (1 − φ(1 − a)) τ + R(W, dt/2) φ (τ_new − a τ)`, turned with
/// the spin `W` of this solve's velocity; likewise `p ← p + φ_p (p_new − p)` with
/// `p_new = −ξ_eff ḋ_e + b p` (the element pressure where incompressible).
/// Viscous materials take `τ = 2 η D̂`. The spin is kept on the particle
/// (output and checkpoints; no later step reads it).
///
/// In a mixed element with a uniform-stress share `θ = uniform[e].share > 0`
/// ([`crate::particle_pass::gather_coefficients`]) every particle stores the
/// stress the solve gave it: `τ_new ← τ_new + θ (2 η_H D̂ + χ_e − τ_new)` and
/// `p_new ← p_new + θ (p_e − p_new)`, with memory or without (the element
/// law is one for all its particles), then the same smoothing; a viscous
/// particle (`a = 0`) has no history to smooth and stores `τ_new`.
/// `uniform` may be empty (no such element).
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
/// A Drucker–Prager `τ_y(p)` takes the pressure at the end of the step, the
/// one stored with the returned stress (with the pressure of the start of
/// the step the stress lagged `τ_y` by `dt · dτ_y/dt`). The solve decides
/// yield on this same `τ_ve` and pressure ([`crate::plasticity`]).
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
pub fn update_history(
    mesh: &Mesh,
    swarm: &mut Swarm,
    table: &MaterialTable,
    weights: &SmoothingWeights,
    plasticity: &Plasticity,
    solution: &StokesSolution,
    uniform: &[UniformStress],
) {
    let (velocity, element_pressure) = (&solution.velocity[..], &solution.pressure[..]);
    update_viscoelastic(mesh, swarm, table, weights, velocity, element_pressure, uniform);
    if !swarm.history.has_plastic() {
        return;
    }
    // The yield stress at the end of the step: the pressure the history has
    // just moved to (or the solve's element pressure where the particle
    // carries none) and the plastic strain at the start of the step; ∞ for
    // materials that cannot yield. The return is deviatoric (no plastic
    // volume change), so it leaves that pressure as it is: the return with
    // it is already the fixed point of "return, then re-evaluate τ_y(p)".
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
    let floor = plasticity.viscosity_floor;
    let dt = weights.dt;
    let (element, xi_s, eta_s, material) = (&swarm.element, &swarm.xi, &swarm.eta, &swarm.material);
    // The return of particle p's stress `τ_ve = (sxx, sxz)` whose
    // coefficient on 2D̂ is `g`: its plastic strain and fraction; returns λ_s.
    let return_map = |p: usize, sxx: f64, sxz: f64, g: f64, eps: &mut f64, frac: &mut f64| -> f64 {
        let mat = material[p] as usize;
        let lambda = plasticity.laws[mat].as_ref().map_or(1.0, |law| {
            law.scale(sxx, sxz, yield_stress[p], table.eta(p, mat), floor)
        });
        // Tosi's composite law reaches λ = 2 where nothing yields.
        let lambda_s = lambda.min(1.0);
        *frac = 1.0 - lambda_s;
        if lambda_s < 1.0 {
            *eps += dt * (1.0 - lambda_s) * invariant(sxx, sxz) / (2.0 * g);
        }
        lambda_s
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
                let lambda = return_map(p, *txx, *txz, weights.shear_of(p, mat) * table.eta(p, mat), eps, frac);
                *txx *= lambda;
                *txz *= lambda;
            });
    } else {
        // Viscous only: `τ_ve = 2 η D̂` at the final velocity, G = η.
        let gradients = mesh.element_gradients(velocity);
        plastic.enumerate().for_each(|(p, (eps, frac))| {
            let eta_eff = table.eta(p, material[p] as usize);
            let loc = Location {
                element: element[p] as usize,
                xi: xi_s[p],
                eta: eta_s[p],
            };
            let (dxx, dxz, _, _) = strain_rate(gradients.at(loc));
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
        let gradients = mesh.element_gradients(velocity);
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
                let (dxx, dxz, _, wxz) = strain_rate(gradients.at(loc));
                let eta_eff = table.eta(p, mat);
                let a = table.history(p, mat);
                let us = uniform.get(element[p] as usize).copied().unwrap_or_default();
                // Every particle of a uniform-stress element carries its share
                // of the element's stress, with memory or without.
                let blend = |(nxx, nxz): (f64, f64)| {
                    if us.share > 0.0 {
                        let t = us.share;
                        (
                            nxx + t * (2.0 * us.viscosity * dxx + us.history[0] - nxx),
                            nxz + t * (2.0 * us.viscosity * dxz + us.history[1] - nxz),
                        )
                    } else {
                        (nxx, nxz)
                    }
                };
                if a == 0.0 {
                    (*txx, *txz) = blend((2.0 * eta_eff * dxx, 2.0 * eta_eff * dxz));
                } else {
                    let (nxx, nxz) = blend((2.0 * eta_eff * dxx + a * *txx, 2.0 * eta_eff * dxz + a * *txz));
                    // Retained history `(1 − φ(1 − a)) τ`, turned over the whole
                    // step, and the increment `φ (τ_new − a τ)` it gained over
                    // the step, turned over half of it (on average it was added
                    // at the middle of the step).
                    let phi = weights.shear_of(p, mat);
                    let keep = 1.0 - phi * (1.0 - a);
                    let (kxx, kxz) = rotate_history(keep * *txx, keep * *txz, wxz, dt);
                    let (ixx, ixz) = rotate_history(phi * (nxx - a * *txx), phi * (nxz - a * *txz), wxz, 0.5 * dt);
                    (*txx, *txz) = (kxx + ixx, kxz + ixz);
                }
                *w = wxz;
            });
    }
    if pressure {
        // Element mean divergences, for the particles' bulk law.
        let div = crate::stokes::element::element_divergence(mesh, velocity);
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
