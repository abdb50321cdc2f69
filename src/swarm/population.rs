//! Population control ([`Swarm::control_population`]; the module docs of
//! [`crate::swarm`]): refilling sparse elements and empty quadrants,
//! thinning crowded elements.

use rayon::prelude::*;

use super::{Population, Scratch, Swarm, permute, sub_grid};
use crate::mesh::Mesh;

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
}

/// Every quadrant of an element occupied.
const ALL_QUADRANTS: u8 = 0b1111;

/// The quadrant bit of local coordinates `(ξ, η)`.
#[inline]
fn quadrant(xi: f64, eta: f64) -> u8 {
    1 << ((xi >= 0.0) as u8 + 2 * (eta >= 0.0) as u8)
}
