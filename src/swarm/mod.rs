//! Lagrangian particles: the integration points of every element integral
//! (paper eq. 19) and the carriers of material identity and stress history.
//!
//! Struct of arrays, kept sorted by element after every move so that each
//! element's particles are contiguous (`cell_start`): the per-element passes
//! (weights, moments, population control) then run in parallel without
//! gathering.
//!
//! # Weights
//!
//! Each element's weights start from the local volume `w⁰ = |Ω_e|/n` and are
//! corrected to integrate constants and linear functions exactly:
//! `w_p = w⁰ (λ₀ + λ₁ ξ_p + λ₂ η_p)` with `λ` solving the 3 × 3 system
//! `Σ_p w_p {1, ξ_p, η_p} = {|Ω_e|, 0, 0}`. A weight the correction would
//! make negative is held at zero and the others are corrected again
//! ([`element_weights`]); only where no such weights exist is the
//! correction scaled back towards the uniform weights (which still
//! integrate constants exactly) until every weight is at least `w⁰/10`. No
//! weight is ever negative.
//!
//! # Population control
//!
//! After advection every element keeps between `min` and `max` particles and
//! a particle in each of its four quadrants. A sparse element is refilled to
//! the target count, and an element with an empty quadrant gets one there, at
//! the centres of a `k × k` sub-grid, farthest-first from the particles
//! already there; each new particle copies material and history from its
//! nearest neighbour (searched in the element, then in the surrounding ring
//! of elements). A crowded element loses the particles whose nearest
//! neighbour is closest.
//!
//! The quadrant rule keeps the weight correction exact: with particles on
//! both sides of each local axis, positive weights integrating linear
//! functions exactly exist, so a uniform stress exerts no net force on a node.
//! Measured on the rotating pre-stressed box (`scenes/rotation.toml`): with
//! the count rule alone, elements at the inflow sides lost their particles
//! near the wall, the weight correction was scaled back there, and the
//! stress invariant drifted by 2.9 % over a turn; with the quadrant rule,
//! by less than 1e-3.

use rayon::prelude::*;

use crate::mesh::Mesh;

mod population;
#[cfg(test)]
mod tests;
mod weights;

pub use population::PopulationReport;
pub use weights::{element_weights, element_weights_into};

/// History variables, present only when the scene models them (each vector
/// is either empty or one entry per particle).
#[derive(Clone, Debug, Default)]
pub struct History {
    /// Stored deviatoric stress `τ_xx` (2-D deviator: `τ_zz = −τ_xx`).
    pub tau_xx: Vec<f64>,
    /// Stored deviatoric stress `τ_xz`.
    pub tau_xz: Vec<f64>,
    /// Spin `W_xz` of the last solve (rotates the stress in the next step).
    pub spin: Vec<f64>,
    /// Stored pressure (bulk visco-elasticity, eq. 15).
    pub pressure: Vec<f64>,
    /// Accumulated plastic strain.
    pub plastic_strain: Vec<f64>,
    /// Plastic fraction `1 − η_vep/η_ve` of the last step (0: not yielding).
    pub plastic_fraction: Vec<f64>,
    /// Reference height `z₀` of each particle: its height when the column
    /// was enabled ([`Swarm::enable_reference_height`]), so that `z − z₀`
    /// is its vertical displacement since then. Not a model variable: only
    /// the window asks for it (to exaggerate the particles' displacement),
    /// a headless run never carries it, and checkpoints do not store it. A
    /// particle added by population control takes its nearest neighbour's
    /// displacement: `z₀ = z₀,nb + (z − z_nb)`.
    pub reference_z: Vec<f64>,
}

impl History {
    /// Every per-particle column, present or not (the sort and population
    /// control permute them all alike).
    fn columns_mut(&mut self) -> [&mut Vec<f64>; 7] {
        [
            &mut self.tau_xx,
            &mut self.tau_xz,
            &mut self.spin,
            &mut self.pressure,
            &mut self.plastic_strain,
            &mut self.plastic_fraction,
            &mut self.reference_z,
        ]
    }
    /// Whether the particles carry plastic strain.
    pub fn has_plastic(&self) -> bool {
        !self.plastic_strain.is_empty()
    }
    /// Whether the particles carry a stress history.
    pub fn has_stress(&self) -> bool {
        !self.tau_xx.is_empty()
    }
    /// Whether the particles carry a pressure history.
    pub fn has_pressure(&self) -> bool {
        !self.pressure.is_empty()
    }
    /// Whether the particles carry a reference height ([`History::reference_z`]).
    pub fn has_reference_height(&self) -> bool {
        !self.reference_z.is_empty()
    }
}

/// Population-control limits per element.
#[derive(Clone, Copy, Debug)]
pub struct Population {
    /// Count an element is refilled to.
    pub target: usize,
    pub min: usize,
    pub max: usize,
}

#[derive(Clone, Debug, Default)]
pub struct Swarm {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub material: Vec<u16>,
    /// Integration weight (an area).
    pub weight: Vec<f64>,
    /// Element containing the particle, and its local coordinates.
    pub element: Vec<u32>,
    pub xi: Vec<f64>,
    pub eta: Vec<f64>,
    pub history: History,
    /// Particles of element `e` are `cell_start[e] .. cell_start[e + 1]`.
    pub cell_start: Vec<usize>,
    /// Buffers the sort and population control write into, kept between
    /// steps (not model state: a clone starts without them).
    pub scratch: Scratch,
}

/// The work buffers of [`Swarm::relocate`] and [`Swarm::control_population`].
///
/// Both rebuild every per-particle column in a new order. Gathered into a
/// fresh vector each time, every column cost its size in page faults: at
/// 1024² (16.7 M particles, 134 MB a column) the kernel zeroing the new
/// pages was a third of the step's time. Here a column is gathered into a
/// kept buffer of its type and the two are swapped, so the old column is
/// the buffer for the next one.
#[derive(Debug, Default)]
pub struct Scratch {
    f64s: Vec<f64>,
    u32s: Vec<u32>,
    u16s: Vec<u16>,
    /// The new order (or source) of the particles.
    order: Vec<usize>,
    /// The relocation's new element and local coordinates, before sorting.
    element: Vec<u32>,
    xi: Vec<f64>,
    eta: Vec<f64>,
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch::default()
    }
}

/// `out ← from[order]`, into `out`'s allocation.
fn gather_into<T: Copy + Send + Sync>(from: &[T], order: &[usize], out: &mut Vec<T>) {
    out.clear();
    out.par_extend(order.par_iter().map(|&i| from[i]));
}

/// `column ← column[order]`, written into `spare` (which then holds the
/// old column: the next gather's buffer).
fn permute<T: Copy + Send + Sync>(column: &mut Vec<T>, order: &[usize], spare: &mut Vec<T>) {
    gather_into(column, order, spare);
    std::mem::swap(column, spare);
}

impl Swarm {
    /// The particles inside the rectangle `[x0, x1] × [z0, z1]` (edges included).
    pub fn in_rectangle(&self, x: [f64; 2], z: [f64; 2]) -> impl Iterator<Item = usize> + '_ {
        (0..self.len())
            .filter(move |&p| self.x[p] >= x[0] && self.x[p] <= x[1] && self.z[p] >= z[0] && self.z[p] <= z[1])
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// A regular layout: `kx × kz` particles at sub-cell centres of every
    /// element, with `kx · kz ≥ per_cell` chosen to follow the element's
    /// aspect ratio. With `jitter > 0` each particle is displaced by up to
    /// `jitter` sub-cells (deterministic for a given seed).
    pub fn regular(mesh: &Mesh, per_cell: usize, jitter: f64, seed: u64) -> Swarm {
        let mut s = Swarm::default();
        let mut rng = SplitMix64(seed ^ 0x9e37_79b9_7f4a_7c15);
        for e in 0..mesh.n_elements() {
            let (hx, hz) = mesh.element_size(e);
            let (kx, kz) = sub_grid(per_cell, hx, hz);
            for j in 0..kz {
                for i in 0..kx {
                    let mut xi = -1.0 + (2 * i + 1) as f64 / kx as f64;
                    let mut eta = -1.0 + (2 * j + 1) as f64 / kz as f64;
                    if jitter > 0.0 {
                        xi += jitter * (rng.next_f64() - 0.5) * 2.0 / kx as f64;
                        eta += jitter * (rng.next_f64() - 0.5) * 2.0 / kz as f64;
                        xi = xi.clamp(-0.999, 0.999);
                        eta = eta.clamp(-0.999, 0.999);
                    }
                    let (x, z) = mesh.global_position(e, xi, eta);
                    s.x.push(x);
                    s.z.push(z);
                }
            }
        }
        s.located(mesh)
    }

    /// Four points per element at the 2 × 2 Gauss points `ξ, η = ±1/√3`
    /// (weights `|Ω_e|/4` from [`Swarm::compute_weights`], which the
    /// symmetric layout leaves exact): fixed integration points
    /// ([`crate::model::IntegrationPoints::Gauss`]).
    pub fn gauss_points(mesh: &Mesh) -> Swarm {
        let g = 1.0 / 3f64.sqrt();
        let mut s = Swarm::default();
        for e in 0..mesh.n_elements() {
            for (xi, eta) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
                let (x, z) = mesh.global_position(e, xi, eta);
                s.x.push(x);
                s.z.push(z);
            }
        }
        s.located(mesh)
    }

    /// The swarm of the positions in `x`, `z`: material 0, zero weights,
    /// sorted into its elements.
    fn located(mut self, mesh: &Mesh) -> Swarm {
        let n = self.x.len();
        self.material = vec![0; n];
        self.weight = vec![0.0; n];
        self.relocate(mesh);
        self
    }

    /// Allocates the history columns the scene models.
    pub fn enable_history(&mut self, stress: bool, pressure: bool, plastic: bool) {
        let n = self.len();
        let h = &mut self.history;
        if stress {
            for c in [&mut h.tau_xx, &mut h.tau_xz, &mut h.spin] {
                c.resize(n, 0.0);
            }
        }
        if pressure {
            h.pressure.resize(n, 0.0);
        }
        if plastic {
            h.plastic_strain.resize(n, 0.0);
            h.plastic_fraction.resize(n, 0.0);
        }
    }

    /// Starts the [`History::reference_z`] column at the particles' present
    /// heights (a no-op when it is there already).
    pub fn enable_reference_height(&mut self) {
        if self.history.reference_z.len() != self.len() {
            self.history.reference_z = self.z.clone();
        }
    }

    /// Recomputes element and local coordinates of every particle, removes
    /// those outside the box (open boundaries; periodic x is wrapped), and
    /// re-sorts the swarm by element. Returns how many left the box.
    pub fn relocate(&mut self, mesh: &Mesh) -> usize {
        let n = self.len();
        let Scratch {
            f64s,
            u16s,
            order,
            element,
            xi,
            eta,
            ..
        } = &mut self.scratch;
        for v in [&mut *xi, &mut *eta] {
            v.clear();
            v.resize(n, 0.0);
        }
        element.clear();
        element.resize(n, u32::MAX);
        let xs = &mut self.x;
        let zs = &self.z;
        xs.par_iter_mut()
            .zip(zs.par_iter())
            .zip(element.par_iter_mut().zip(xi.par_iter_mut().zip(eta.par_iter_mut())))
            .for_each(|((x, &z), (el, (xi, eta)))| {
                *x = mesh.wrap_x(*x);
                if let Some(loc) = mesh.locate(*x, z) {
                    *el = loc.element as u32;
                    *xi = loc.xi;
                    *eta = loc.eta;
                }
            });
        // Counting sort by element; particles outside (u32::MAX) are dropped.
        let n_el = mesh.n_elements();
        let mut start = vec![0usize; n_el + 1];
        let mut left = 0;
        for &e in element.iter() {
            if e == u32::MAX {
                left += 1;
            } else {
                start[e as usize + 1] += 1;
            }
        }
        for e in 0..n_el {
            start[e + 1] += start[e];
        }
        order.clear();
        order.resize(n - left, 0);
        let mut next = start.clone();
        for (p, &e) in element.iter().enumerate() {
            if e != u32::MAX {
                order[next[e as usize]] = p;
                next[e as usize] += 1;
            }
        }
        let sorted = order.iter().enumerate().all(|(i, &p)| i == p);
        if !sorted || left > 0 {
            for column in [&mut self.x, &mut self.z, &mut self.weight] {
                permute(column, order, f64s);
            }
            permute(&mut self.material, order, u16s);
            for c in self.history.columns_mut() {
                if !c.is_empty() {
                    permute(c, order, f64s);
                }
            }
            // The new locations, in the new order, over the old ones.
            gather_into(xi, order, &mut self.xi);
            gather_into(eta, order, &mut self.eta);
            gather_into(element, order, &mut self.element);
        } else {
            std::mem::swap(&mut self.element, element);
            std::mem::swap(&mut self.xi, xi);
            std::mem::swap(&mut self.eta, eta);
        }
        self.cell_start = start;
        left
    }

    /// Particle counts per element.
    pub fn counts(&self) -> impl Iterator<Item = usize> + '_ {
        self.cell_start.windows(2).map(|w| w[1] - w[0])
    }
}

/// Sub-grid `kx × kz` with `kx · kz ≥ n`, following the element's aspect ratio.
pub fn sub_grid(n: usize, hx: f64, hz: f64) -> (usize, usize) {
    let n = n.max(1);
    let ratio = (hx / hz).clamp(1e-3, 1e3);
    let kx = ((n as f64 * ratio).sqrt().round() as usize).clamp(1, n);
    let kz = n.div_ceil(kx);
    (kx, kz)
}

/// A small deterministic generator for jittered layouts (SplitMix64, Steele et al. 2014).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
