//! The solution of a solve ([`StokesSolution`]) and the pressures of the
//! last solves from which the next one starts ([`PressureHistory`]).

use rayon::prelude::*;

use crate::mesh::Mesh;

/// The solution: nodal velocity and element pressure.
#[derive(Clone, Debug)]
pub struct StokesSolution {
    /// `2 · n_nodes` entries (periodic copies hold the same values as their originals).
    pub velocity: Vec<f64>,
    /// One pressure per element.
    pub pressure: Vec<f64>,
}

impl StokesSolution {
    /// A solution of zeros for `n_nodes` nodes and `n_elements` elements.
    pub fn zeros(n_nodes: usize, n_elements: usize) -> Self {
        StokesSolution {
            velocity: vec![0.0; 2 * n_nodes],
            pressure: vec![0.0; n_elements],
        }
    }

    /// The state vector `x = [velocity; pressure]` of the nonlinear
    /// iteration ([`crate::nonlinear`]), written into `out`.
    pub fn pack_into(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&self.velocity);
        out.extend_from_slice(&self.pressure);
    }

    /// [`StokesSolution::pack_into`] into a new vector.
    pub fn packed(&self) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.velocity.len() + self.pressure.len());
        self.pack_into(&mut x);
        x
    }

    /// Sets the solution from a packed state `x = [velocity; pressure]`.
    pub fn unpack(&mut self, x: &[f64]) {
        let (v, p) = x.split_at(self.velocity.len());
        self.velocity.copy_from_slice(v);
        self.pressure.copy_from_slice(p);
    }

    /// Sets the solution to the point `x0 + α (x1 − x0)` between two packed
    /// states (the line search of Picard–Newton).
    pub fn unpack_between(&mut self, x0: &[f64], x1: &[f64], alpha: f64) {
        let n = self.velocity.len();
        for (i, (a, b)) in x0.iter().zip(x1).enumerate() {
            let x = a + alpha * (b - a);
            if i < n {
                self.velocity[i] = x;
            } else {
                self.pressure[i - n] = x;
            }
        }
    }

    /// Relative change `|u − u_prev| / |u|` of the velocity from `previous`
    /// (the absolute change where `u = 0`).
    pub fn velocity_change(&self, previous: &[f64]) -> f64 {
        let norm = self.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        let diff = self
            .velocity
            .iter()
            .zip(previous)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        if norm > 0.0 { diff / norm } else { diff }
    }

    /// Linear extrapolation in time from the previous step's solution,
    /// `x ← 2 x − x_prev`, with `previous` left holding this step's `x`
    /// (the next step's second point). Where `previous` is empty (no earlier
    /// step) or `extrapolate` is false, `previous` just takes `x`.
    pub fn extrapolate_from(&mut self, previous: &mut StokesSolution, extrapolate: bool) {
        if !extrapolate || previous.velocity.len() != self.velocity.len() {
            previous.clone_from(self);
            return;
        }
        for (x, prev) in self
            .velocity
            .iter_mut()
            .zip(&mut previous.velocity)
            .chain(self.pressure.iter_mut().zip(&mut previous.pressure))
        {
            let now = *x;
            *x = 2.0 * now - *prev;
            *prev = now;
        }
    }
}

/// The element pressures of the last solves with their model times: the
/// points from which the next solve's first pressure is extrapolated in
/// time ([`PressureHistory::extrapolate`]), oldest first, at most
/// [`PressureHistory::POINTS`].
///
/// Why: the augmented-Lagrangian iteration starts from a pressure `p₀` and
/// each iteration cuts its error by about `1/γ_AL` (the penalty against
/// the element viscosity; `10⁻⁴` by default). Its first velocity solve
/// leaves a divergence `|ḋ| ≈ |p* − p₀| / κ_e` in each element, and the
/// iteration stops there only when that is below the divergence tolerance
/// (`10⁻⁸` of the largest strain rate). Starting from the last step's
/// pressure, `p* − p₀ = O(Δt)`; in the viscous compression at 128² that
/// left `2–4 × 10⁻⁵` after the first solve, so every step took a second
/// one. Extrapolated through the last three solves (quadratic Lagrange
/// extrapolation, exact for a pressure quadratic in time) the error is
/// `O(Δt³)` and the first solve leaves about `10⁻¹⁰` on a smooth step:
/// one pressure iteration, so one CG solve instead of two.
///
/// Where an element's pressure jumps (a material front has just entered
/// it, particle noise, a wall that stops) the extrapolation multiplies the
/// jump: a jump `J` in the last step puts the quadratic guess `2J` off and
/// the last pressure not at all, and the step after it `J` off against
/// nothing. So each element is extrapolated only where its last two rates
/// of change agree in sign and within a factor of two (a smooth history),
/// and keeps its last pressure elsewhere. The converged pressure is the
/// same to the tolerance either way; only the iterations differ.
///
/// Except for its constant where the equations leave that free (a closed
/// box of incompressible material, [`StokesSolver::constant_pressure_is_free`]):
/// there no iteration corrects a constant, and a guess extrapolated in
/// some elements only would shift the level for good (the mean pressure of
/// Rayleigh–Taylor at 64² by 6.7e-4 in 60 steps, against 7e-15 from the
/// last pressure). Such a guess is shifted back to the last pressure's
/// area-weighted mean.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PressureHistory {
    /// `(time, element pressures)` of the last solves, oldest first.
    pub points: Vec<(f64, Vec<f64>)>,
}

impl PressureHistory {
    /// Points kept: three, for a quadratic in time.
    pub const POINTS: usize = 3;

    /// Largest ratio of an element's last two rates of change (either way)
    /// that still counts as a smooth history ([`PressureHistory`]).
    pub const SMOOTH_RATIO: f64 = 2.0;

    /// Adds the pressure of a solve at model time `time` (dropping the
    /// oldest point beyond [`PressureHistory::POINTS`], whose buffer it reuses).
    pub fn record(&mut self, time: f64, pressure: &[f64]) {
        let mut buffer = if self.points.len() >= Self::POINTS {
            self.points.remove(0).1
        } else {
            Vec::new()
        };
        buffer.clear();
        buffer.extend_from_slice(pressure);
        self.points.push((time, buffer));
    }

    /// Forgets every point (a changed parameter, a restart of the flow).
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Keeps only the points at or after `time` (the flow changed then).
    pub fn keep_from(&mut self, time: f64) {
        self.points.retain(|(t, _)| *t >= time);
    }

    /// The first pressure of a solve at model time `time`, written into
    /// `pressure`: in each element with a smooth history, the quadratic
    /// through the three kept points evaluated at `time`; elsewhere the
    /// last point's pressure. Returns whether it wrote: with fewer than
    /// three points, a length that does not match, or times that do not
    /// increase up to `time`, `pressure` is left as it is.
    ///
    /// The weights (Lagrange): for points `t_j`,
    /// `p(t) = Σ_j p_j Π_{k≠j} (t − t_k)/(t_j − t_k)`; with equal steps `h`
    /// and `t = t₂ + h` they are `(1, −3, 3)`. The history is smooth where
    /// the rates `s₁ = (p₁ − p₀)/(t₁ − t₀)` and `s₂ = (p₂ − p₁)/(t₂ − t₁)`
    /// satisfy `1/R ≤ s₂/s₁ ≤ R`, `R` = [`PressureHistory::SMOOTH_RATIO`].
    ///
    /// With `level` (the mesh of a pressure whose constant is free), the
    /// guess is shifted to the area-weighted mean of the last point.
    pub fn extrapolate(&self, time: f64, pressure: &mut [f64], level: Option<&Mesh>) -> bool {
        let [(t0, p0), (t1, p1), (t2, p2)] = self.points.as_slice() else {
            return false;
        };
        let (t0, t1, t2) = (*t0, *t1, *t2);
        if [p0, p1, p2].iter().any(|p| p.len() != pressure.len()) || !(t0 < t1 && t1 < t2 && t2 < time) {
            return false;
        }
        let w0 = (time - t1) * (time - t2) / ((t0 - t1) * (t0 - t2));
        let w1 = (time - t0) * (time - t2) / ((t1 - t0) * (t1 - t2));
        let w2 = (time - t0) * (time - t1) / ((t2 - t0) * (t2 - t1));
        let r = Self::SMOOTH_RATIO;
        pressure.par_iter_mut().enumerate().for_each(|(e, p)| {
            let s1 = (p1[e] - p0[e]) / (t1 - t0);
            let s2 = (p2[e] - p1[e]) / (t2 - t1);
            let smooth = s1 * s2 > 0.0 && (1.0 / r..=r).contains(&(s2 / s1));
            *p = if smooth {
                w0 * p0[e] + w1 * p1[e] + w2 * p2[e]
            } else {
                p2[e]
            };
        });
        if let Some(mesh) = level {
            let (mut shift, mut area) = (0.0, 0.0);
            for (e, (p, last)) in pressure.iter().zip(p2).enumerate() {
                let (hx, hz) = mesh.element_size(e);
                shift += hx * hz * (p - last);
                area += hx * hz;
            }
            let shift = shift / area;
            pressure.par_iter_mut().for_each(|p| *p -= shift);
        }
        true
    }
}
