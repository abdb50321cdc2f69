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
//! `Σ_p w_p {1, ξ_p, η_p} = {|Ω_e|, 0, 0}`. When the correction would make a
//! weight smaller than a tenth of `w⁰`, it is scaled back towards the uniform
//! weights (which still integrate constants exactly), so no weight is ever
//! negative.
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

/// A new particle: its position, its local coordinates in its element and
/// the particle it copies.
#[derive(Clone, Copy, Debug)]
struct NewParticle {
    x: f64,
    z: f64,
    xi: f64,
    eta: f64,
    source: usize,
}

/// A population-control plan for one element: its index, the particles it
/// keeps, and the new ones.
type Plan = (usize, Vec<usize>, Vec<NewParticle>);

/// What one population-control pass did.
#[derive(Clone, Copy, Debug, Default)]
pub struct PopulationReport {
    pub added: usize,
    pub removed: usize,
    /// Particles that left the box through an open boundary.
    pub left_domain: usize,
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

    /// Keeps every element between `pop.min` and `pop.max` particles (see the
    /// module docs). The swarm must be sorted ([`Swarm::relocate`]); it stays sorted.
    pub fn control_population(&mut self, mesh: &Mesh, pop: Population) -> PopulationReport {
        let n_el = mesh.n_elements();
        let needs: Vec<usize> = (0..n_el)
            .into_par_iter()
            .filter(|&e| {
                let r = self.cell_start[e]..self.cell_start[e + 1];
                let c = r.len();
                c < pop.min || c > pop.max || self.quadrants(r) != ALL_QUADRANTS
            })
            .collect();
        let mut report = PopulationReport::default();
        if needs.is_empty() {
            return report;
        }
        // Per element to change: the particles to keep (indices) and the new
        // ones (position, source particle to copy).
        let plans: Vec<Plan> = needs
            .par_iter()
            .map(|&e| {
                let range = self.cell_start[e]..self.cell_start[e + 1];
                let count = range.len();
                if count > pop.max {
                    (e, self.thin(range, pop.max), Vec::new())
                } else {
                    let target = if count < pop.min { pop.target } else { 0 };
                    (e, range.clone().collect(), self.refill(mesh, e, target))
                }
            })
            .collect();
        // Rebuild, still sorted by element: untouched elements are copied as
        // they are, a planned one gets its kept and new particles.
        let mut keep = std::mem::take(&mut self.scratch.order);
        keep.clear();
        let mut added: Vec<(usize, u32, NewParticle)> = Vec::new(); // (position in output, element, particle)
        let mut cell_start = Vec::with_capacity(n_el + 1);
        cell_start.push(0);
        let mut plan_iter = plans.into_iter().peekable();
        for e in 0..n_el {
            if plan_iter.peek().is_some_and(|p| p.0 == e) {
                let (_, kept, new) = plan_iter.next().expect("peeked");
                report.removed += (self.cell_start[e + 1] - self.cell_start[e]) - kept.len();
                keep.extend(kept);
                for particle in new {
                    added.push((keep.len(), e as u32, particle));
                    keep.push(usize::MAX);
                }
            } else {
                keep.extend(self.cell_start[e]..self.cell_start[e + 1]);
            }
            cell_start.push(keep.len());
        }
        report.added = added.len();
        // The source of an added particle gives its material and history.
        let mut source = keep;
        for &(pos, _, particle) in &added {
            source[pos] = particle.source;
        }
        let Scratch { f64s, u32s, u16s, .. } = &mut self.scratch;
        for column in [&mut self.x, &mut self.z, &mut self.xi, &mut self.eta, &mut self.weight] {
            permute(column, &source, f64s);
        }
        permute(&mut self.element, &source, u32s);
        permute(&mut self.material, &source, u16s);
        for c in self.history.columns_mut() {
            if !c.is_empty() {
                permute(c, &source, f64s);
            }
        }
        self.scratch.order = source;
        // Each added particle copied its source; its own place and location:
        let reference = self.history.has_reference_height();
        for &(pos, e, particle) in &added {
            if reference {
                // The source's displacement, not its reference height:
                // z₀ = z₀,src + (z − z_src) (`self.z[pos]` is still z_src).
                self.history.reference_z[pos] += particle.z - self.z[pos];
            }
            self.x[pos] = particle.x;
            self.z[pos] = particle.z;
            self.xi[pos] = particle.xi;
            self.eta[pos] = particle.eta;
            // In the element it was made for (its source may lie in a neighbour).
            self.element[pos] = e;
        }
        // No relocation: a new particle is made at known local coordinates
        // in its element, so the layout is sorted and located as built.
        self.cell_start = cell_start;
        report
    }

    /// Indices to keep when thinning a crowded element down to `max`: removes,
    /// one at a time, a particle of the closest pair.
    fn thin(&self, range: std::ops::Range<usize>, max: usize) -> Vec<usize> {
        let mut idx: Vec<usize> = range.collect();
        while idx.len() > max {
            let mut best = (f64::INFINITY, 0);
            for a in 0..idx.len() {
                for b in a + 1..idx.len() {
                    let d = self.local_distance2(idx[a], idx[b]);
                    if d < best.0 {
                        best = (d, b);
                    }
                }
            }
            idx.swap_remove(best.1);
        }
        idx.sort_unstable();
        idx
    }

    #[inline]
    fn local_distance2(&self, a: usize, b: usize) -> f64 {
        let dx = self.xi[a] - self.xi[b];
        let dz = self.eta[a] - self.eta[b];
        dx * dx + dz * dz
    }

    /// Bit `q` set when quadrant `q` (signs of ξ, η) of the element holds a particle.
    fn quadrants(&self, range: std::ops::Range<usize>) -> u8 {
        range.fold(0u8, |m, p| m | quadrant(self.xi[p], self.eta[p]))
    }

    /// New particles for an element: up to `target` particles in all, and at
    /// least one in each quadrant. Returns positions and the particle each copies.
    fn refill(&self, mesh: &Mesh, e: usize, target: usize) -> Vec<NewParticle> {
        let range = self.cell_start[e]..self.cell_start[e + 1];
        let (hx, hz) = mesh.element_size(e);
        let (kx, kz) = sub_grid(target.max(4), hx, hz);
        let (kx, kz) = (kx.max(2), kz.max(2));
        let mut occupied = self.quadrants(range.clone());
        let mut pts: Vec<(f64, f64)> = range.clone().map(|p| (self.xi[p], self.eta[p])).collect();
        let mut candidates: Vec<(f64, f64)> = (0..kz)
            .flat_map(|j| {
                (0..kx).map(move |i| {
                    (
                        -1.0 + (2 * i + 1) as f64 / kx as f64,
                        -1.0 + (2 * j + 1) as f64 / kz as f64,
                    )
                })
            })
            .collect();
        let mut out = Vec::new();
        while (pts.len() < target || occupied != ALL_QUADRANTS) && !candidates.is_empty() {
            // Farthest candidate from the current points (in physical
            // distance), from an empty quadrant while there is one.
            let wanted = |&(cx, ce): &(f64, f64)| occupied == ALL_QUADRANTS || quadrant(cx, ce) & occupied == 0;
            let (k, _) = candidates
                .iter()
                .enumerate()
                .filter(|(_, c)| wanted(c))
                .map(|(k, &(cx, ce))| {
                    let d = pts
                        .iter()
                        .map(|&(px, pe)| {
                            let dx = (cx - px) * hx;
                            let dz = (ce - pe) * hz;
                            dx * dx + dz * dz
                        })
                        .fold(f64::INFINITY, f64::min);
                    (k, d)
                })
                .fold((usize::MAX, -1.0), |a, b| if b.1 > a.1 { b } else { a });
            if k == usize::MAX {
                break;
            }
            let (cx, ce) = candidates.swap_remove(k);
            occupied |= quadrant(cx, ce);
            let (x, z) = mesh.global_position(e, cx, ce);
            if let Some(source) = self.nearest(mesh, e, x, z) {
                out.push(NewParticle {
                    x,
                    z,
                    xi: cx,
                    eta: ce,
                    source,
                });
            }
            pts.push((cx, ce));
        }
        out
    }

    /// The nearest particle to `(x, z)`, searching element `e`, then rings of
    /// elements around it.
    fn nearest(&self, mesh: &Mesh, e: usize, x: f64, z: f64) -> Option<usize> {
        let (ei, ej) = mesh.element_ij(e);
        let max_ring = mesh.nx.max(mesh.nz);
        for ring in 0..=max_ring {
            let mut best: Option<(f64, usize)> = None;
            let r = ring as isize;
            for dj in -r..=r {
                for di in -r..=r {
                    if di.abs() != r && dj.abs() != r {
                        continue;
                    }
                    let j = ej as isize + dj;
                    let mut i = ei as isize + di;
                    if j < 0 || j >= mesh.nz as isize {
                        continue;
                    }
                    if mesh.periodic_x {
                        i = i.rem_euclid(mesh.nx as isize);
                    } else if i < 0 || i >= mesh.nx as isize {
                        continue;
                    }
                    let f = mesh.element(i as usize, j as usize);
                    for p in self.cell_start[f]..self.cell_start[f + 1] {
                        let dx = self.x[p] - x;
                        let dz = self.z[p] - z;
                        let d = dx * dx + dz * dz;
                        if best.is_none_or(|b| d < b.0) {
                            best = Some((d, p));
                        }
                    }
                }
            }
            if let Some((_, p)) = best {
                return Some(p);
            }
        }
        None
    }

    /// Integration weights, element by element (module docs), written in
    /// place: each element's slice of the sorted swarm is its own.
    pub fn compute_weights(&mut self, mesh: &Mesh) {
        let mut slices: Vec<&mut [f64]> = Vec::with_capacity(mesh.n_elements());
        let mut rest = &mut self.weight[..];
        for e in 0..mesh.n_elements() {
            let (head, tail) = rest.split_at_mut(self.cell_start[e + 1] - self.cell_start[e]);
            slices.push(head);
            rest = tail;
        }
        let (cell_start, xi, eta) = (&self.cell_start, &self.xi, &self.eta);
        slices.into_par_iter().enumerate().for_each(|(e, out)| {
            let r = cell_start[e]..cell_start[e + 1];
            let (hx, hz) = mesh.element_size(e);
            element_weights_into(&xi[r.clone()], &eta[r], hx * hz, out);
        });
    }

    /// Particle counts per element.
    pub fn counts(&self) -> impl Iterator<Item = usize> + '_ {
        self.cell_start.windows(2).map(|w| w[1] - w[0])
    }
}

/// Every quadrant of an element occupied.
const ALL_QUADRANTS: u8 = 0b1111;

/// The quadrant bit of local coordinates `(ξ, η)`.
#[inline]
fn quadrant(xi: f64, eta: f64) -> u8 {
    1 << ((xi >= 0.0) as u8 + 2 * (eta >= 0.0) as u8)
}

/// [`element_weights`] into `out`, with the common case done without
/// allocating: the one-shot correction `w⁰(λ₀ + λ₁ξ + λ₂η)`, its 3 × 3
/// system `Σ_p w⁰ φ_p φ_pᵀ λ = (|Ω_e|, 0, 0)` (`φ = (1, ξ, η)`) solved by
/// cofactors (`λ = |Ω_e| S⁻¹ e₁`, the first column of the inverse), is
/// kept when every weight is non-negative; otherwise (a weight below the
/// floor, a degenerate layout) the general routine decides.
pub fn element_weights_into(xi: &[f64], eta: &[f64], area: f64, out: &mut [f64]) {
    let n = xi.len();
    if n >= 3 {
        let w0 = area / n as f64;
        let (mut a, mut b, mut aa, mut ab, mut bb) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&x, &y) in xi.iter().zip(eta) {
            a += x;
            b += y;
            aa += x * x;
            ab += x * y;
            bb += y * y;
        }
        let (s00, s01, s02, s11, s12, s22) = (w0 * n as f64, w0 * a, w0 * b, w0 * aa, w0 * ab, w0 * bb);
        let c0 = s11 * s22 - s12 * s12;
        let c1 = s02 * s12 - s01 * s22;
        let c2 = s01 * s12 - s02 * s11;
        let det = s00 * c0 + s01 * c1 + s02 * c2;
        let l = [area * c0 / det, area * c1 / det, area * c2 / det];
        if det > 0.0 && l.iter().all(|v| v.is_finite()) {
            let mut ok = true;
            for ((w, &x), &y) in out.iter_mut().zip(xi).zip(eta) {
                *w = w0 * (l[0] + l[1] * x + l[2] * y);
                ok &= *w >= 0.0;
            }
            if ok {
                return;
            }
        }
    }
    out.copy_from_slice(&element_weights(xi, eta, area));
}

/// Weights of one element's particles (module docs): uniform weights
/// `w⁰ = |Ω_e|/n` corrected to `w⁰(λ₀ + λ₁ξ + λ₂η)` so that constants and
/// linear functions integrate exactly. A weight that would fall below
/// `w⁰/10` is held there and the others are corrected again (a small
/// active-set iteration), which keeps the moments exact whenever the element
/// centre lies inside the particles' hull; only when it does not is the
/// correction scaled back towards the uniform weights.
pub fn element_weights(xi: &[f64], eta: &[f64], area: f64) -> Vec<f64> {
    let n = xi.len();
    if n == 0 {
        return Vec::new();
    }
    let w0 = area / n as f64;
    let floor = 0.0;
    let mut held = vec![false; n];
    let mut w = vec![w0; n];
    for _ in 0..n {
        // Targets left for the free particles after the held ones.
        let mut target = nalgebra::Vector3::new(area, 0.0, 0.0);
        let mut s = nalgebra::Matrix3::<f64>::zeros();
        let mut free = 0;
        for k in 0..n {
            let phi = nalgebra::Vector3::new(1.0, xi[k], eta[k]);
            if held[k] {
                target -= floor * phi;
            } else {
                s += w0 * phi * phi.transpose();
                free += 1;
            }
        }
        let Some(lambda) = (free >= 3).then(|| s.lu().solve(&target)).flatten() else {
            break;
        };
        if !lambda.iter().all(|v| v.is_finite()) {
            break;
        }
        let mut newly_held = false;
        for k in 0..n {
            if !held[k] {
                w[k] = w0 * (lambda[0] + lambda[1] * xi[k] + lambda[2] * eta[k]);
                if w[k] < floor {
                    held[k] = true;
                    newly_held = true;
                }
            }
        }
        if !newly_held {
            return w;
        }
        for k in 0..n {
            if held[k] {
                w[k] = floor;
            }
        }
    }
    // Infeasible (or degenerate): scale the one-shot correction back until
    // every weight is at least the floor; constants stay exact.
    let mut s = nalgebra::Matrix3::<f64>::zeros();
    for (&a, &b) in xi.iter().zip(eta) {
        let phi = nalgebra::Vector3::new(1.0, a, b);
        s += phi * phi.transpose();
    }
    let lambda = match s.lu().solve(&nalgebra::Vector3::new(n as f64, 0.0, 0.0)) {
        Some(l) if l.iter().all(|v| v.is_finite()) && n >= 3 => l,
        _ => nalgebra::Vector3::new(1.0, 0.0, 0.0),
    };
    let mut scale: f64 = 1.0;
    for (&a, &b) in xi.iter().zip(eta) {
        let corr = (lambda[0] - 1.0) + lambda[1] * a + lambda[2] * b;
        if 1.0 + corr < 0.1 {
            scale = scale.min(0.9 / -corr);
        }
    }
    xi.iter()
        .zip(eta)
        .map(|(&a, &b)| w0 * (1.0 + scale * ((lambda[0] - 1.0) + lambda[1] * a + lambda[2] * b)))
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_integrate_linear_functions() {
        let xi = [-0.9, -0.2, 0.4, 0.8, 0.1, -0.5];
        let eta = [-0.7, 0.6, -0.3, 0.9, 0.0, -0.1];
        let w = element_weights(&xi, &eta, 2.0);
        let s0: f64 = w.iter().sum();
        let s1: f64 = w.iter().zip(&xi).map(|(w, x)| w * x).sum();
        let s2: f64 = w.iter().zip(&eta).map(|(w, x)| w * x).sum();
        assert!((s0 - 2.0).abs() < 1e-14 && s1.abs() < 1e-14 && s2.abs() < 1e-14);
        assert!(w.iter().all(|&v| v > 0.0));
    }

    /// Clustered but feasible: the active set keeps the moments exact.
    #[test]
    fn weights_stay_exact_when_the_plain_correction_goes_negative() {
        let xi = [-0.9, -0.85, -0.8, 0.95, 0.9, -0.7];
        let eta = [-0.9, 0.9, 0.85, 0.1, -0.2, -0.8];
        let w = element_weights(&xi, &eta, 1.0);
        let s1: f64 = w.iter().zip(&xi).map(|(w, x)| w * x).sum();
        let s2: f64 = w.iter().zip(&eta).map(|(w, x)| w * x).sum();
        assert!(s1.abs() < 1e-14 && s2.abs() < 1e-14, "{s1} {s2} {w:?}");
        assert!(w.iter().all(|&v| v > 0.0));
    }

    #[test]
    fn weights_never_negative_for_clustered_particles() {
        // Everything in one corner plus one far particle: the exact correction
        // would need a negative weight.
        let xi = [0.9, 0.95, 0.92, 0.97, -0.95];
        let eta = [0.9, 0.93, 0.97, 0.91, 0.95];
        let w = element_weights(&xi, &eta, 4.0);
        assert!(w.iter().all(|&v| v >= 0.0));
        assert!((w.iter().sum::<f64>() - 4.0).abs() < 1e-13);
    }

    /// The allocation-free path gives the general routine's weights: on
    /// a feasible layout (its one-shot correction), and on the clustered
    /// ones above where it hands over (active set, scaled-back correction)
    /// and a collinear one (degenerate system).
    #[test]
    fn weights_in_place_match_the_general_routine() {
        let layouts: [(&[f64], &[f64]); 4] = [
            (&[-0.9, -0.2, 0.4, 0.8, 0.1, -0.5], &[-0.7, 0.6, -0.3, 0.9, 0.0, -0.1]),
            (
                &[-0.9, -0.85, -0.8, 0.95, 0.9, -0.7],
                &[-0.9, 0.9, 0.85, 0.1, -0.2, -0.8],
            ),
            (&[0.9, 0.95, 0.92, 0.97, -0.95], &[0.9, 0.93, 0.97, 0.91, 0.95]),
            (&[-0.5, 0.0, 0.5, 0.9], &[-0.5, 0.0, 0.5, 0.9]),
        ];
        for (xi, eta) in layouts {
            let general = element_weights(xi, eta, 3.0);
            let mut fast = vec![0.0; xi.len()];
            element_weights_into(xi, eta, 3.0, &mut fast);
            for (a, b) in fast.iter().zip(&general) {
                assert!((a - b).abs() < 1e-13, "{fast:?} against {general:?}");
            }
        }
    }

    #[test]
    fn population_refills_and_thins() {
        let mesh = Mesh::uniform(4, 4, [0.0, 1.0], [0.0, 1.0], false);
        let mut s = Swarm::regular(&mesh, 16, 0.0, 1);
        // Squash all particles of the left column into element 0.
        for p in 0..s.len() {
            if s.x[p] < 0.25 {
                s.x[p] = 0.01 + 0.2 * s.x[p];
                s.z[p] = 0.01 + 0.2 * s.z[p];
            }
        }
        s.relocate(&mesh);
        let pop = Population {
            target: 16,
            min: 8,
            max: 32,
        };
        let rep = s.control_population(&mesh, pop);
        assert!(rep.added > 0 && rep.removed > 0);
        assert!(
            s.counts().all(|c| (8..=32).contains(&c)),
            "{:?}",
            s.counts().collect::<Vec<_>>()
        );
    }

    /// Every column travels with its particle through the sort (with
    /// particles leaving the box) and population control, twice over, so the
    /// second pass gathers into the buffers the first left: each particle
    /// carries its number in `τ_xx` and functions of it in the other
    /// columns, and its element and local coordinates are where the mesh
    /// locates it.
    #[test]
    fn sort_and_population_control_keep_every_column_with_its_particle() {
        let mesh = Mesh::uniform(6, 4, [0.0, 1.5], [0.0, 1.0], false);
        let mut s = Swarm::regular(&mesh, 16, 0.3, 7);
        s.enable_history(true, true, true);
        // Where particle `id` is put, a scrambled place (some outside the box).
        let place = |id: usize, round: usize| {
            let t = (id * 7919 + round * 104_729) as f64;
            // crowded to the left (x ∝ u²), sparse to the right
            (1.7 * (t * 0.618_034).fract().powi(2) - 0.1, (t * 0.414_214).fract())
        };
        let tag = |s: &mut Swarm, round: usize| {
            for p in 0..s.len() {
                let id = p + 1000 * round;
                let (x, z) = place(id, round);
                s.x[p] = x;
                s.z[p] = z;
                s.material[p] = (id % 7) as u16;
                s.weight[p] = 3.0 * id as f64;
                let h = &mut s.history;
                h.tau_xx[p] = id as f64;
                for (k, c) in [&mut h.tau_xz, &mut h.spin, &mut h.pressure, &mut h.plastic_strain]
                    .into_iter()
                    .enumerate()
                {
                    c[p] = (k + 2) as f64 * id as f64;
                }
                h.plastic_fraction[p] = -(id as f64);
            }
        };
        // Whether particle `p` is the one its tag says, with every column.
        let intact = |s: &Swarm, p: usize, round: usize| {
            let id = s.history.tau_xx[p] as usize;
            let h = &s.history;
            (s.x[p], s.z[p]) == place(id, round)
                && s.material[p] == (id % 7) as u16
                && h.tau_xz[p] == 2.0 * id as f64
                && h.spin[p] == 3.0 * id as f64
                && h.pressure[p] == 4.0 * id as f64
                && h.plastic_strain[p] == 5.0 * id as f64
                && h.plastic_fraction[p] == -(id as f64)
        };
        let located = |s: &Swarm| {
            assert_eq!(s.cell_start.last().copied(), Some(s.len()));
            for e in 0..mesh.n_elements() {
                for p in s.cell_start[e]..s.cell_start[e + 1] {
                    let loc = mesh.locate(s.x[p], s.z[p]).expect("in the box");
                    assert_eq!((loc.element, loc.xi, loc.eta), (e, s.xi[p], s.eta[p]), "particle {p}");
                    assert_eq!(s.element[p] as usize, e, "particle {p}");
                }
            }
        };
        let pop = Population {
            target: 16,
            min: 12,
            max: 20,
        };
        for round in 0..2 {
            tag(&mut s, round);
            let outside = (0..s.len()).filter(|&p| mesh.locate(s.x[p], s.z[p]).is_none()).count();
            let before = s.len();
            let left = s.relocate(&mesh);
            assert!(outside > 0);
            assert_eq!((left, s.len()), (outside, before - outside));
            located(&s);
            assert!((0..s.len()).all(|p| intact(&s, p, round) && s.weight[p] == 3.0 * s.history.tau_xx[p]));
            let rep = s.control_population(&mesh, pop);
            assert!(rep.added > 0 && rep.removed > 0, "{rep:?}");
            located(&s);
            // The kept particles are whole; an added one copied its source's
            // columns but has its own place.
            let kept = (0..s.len()).filter(|&p| intact(&s, p, round)).count();
            assert_eq!(kept, s.len() - rep.added);
            assert_eq!(s.len(), before - outside - rep.removed + rep.added);
        }
    }

    /// The reference height travels with its particle through the sort, and
    /// a particle added by population control takes its neighbour's
    /// displacement (not its reference height).
    #[test]
    fn reference_height_survives_sorting_and_population_control() {
        let mesh = Mesh::uniform(4, 4, [0.0, 1.0], [0.0, 1.0], false);
        let mut s = Swarm::regular(&mesh, 16, 0.0, 1);
        assert!(!s.history.has_reference_height());
        s.enable_reference_height();
        assert_eq!(s.history.reference_z, s.z);
        // Every particle rises by more than an element: the top row leaves
        // the box, the bottom row empties (refilled); the left two columns
        // are squashed into the first, which empties the second (refilled)
        // and crowds the first (thinned).
        let dz = 0.3;
        for p in 0..s.len() {
            s.z[p] += dz;
            if s.x[p] < 0.5 {
                s.x[p] = 0.01 + 0.2 * s.x[p];
            }
        }
        // The sort moves particles between elements.
        let n = s.len();
        let left = s.relocate(&mesh);
        assert!(left > 0 && s.len() == n - left && s.history.reference_z.len() == s.len());
        let displaced = |s: &Swarm| (0..s.len()).all(|p| (s.z[p] - s.history.reference_z[p] - dz).abs() < 1e-12);
        assert!(displaced(&s), "the sort lost the reference heights");
        let pop = Population {
            target: 16,
            min: 8,
            max: 24,
        };
        let rep = s.control_population(&mesh, pop);
        assert!(rep.added > 0 && rep.removed > 0, "{rep:?}");
        assert_eq!(s.history.reference_z.len(), s.len());
        assert!(displaced(&s), "population control lost the displacement");
        // Enabling again keeps the column.
        s.enable_reference_height();
        assert!(displaced(&s));
    }
}
