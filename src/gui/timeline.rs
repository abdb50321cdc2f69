//! The worker's snapshots of the running model, for going back in time and
//! branching from there, and the earlier runs' probe curves the plot keeps.
//!
//! A snapshot is the model's [`ModelState`] (what a checkpoint stores, so
//! a restore continues bit for bit as the uninterrupted run would have)
//! plus what a checkpoint leaves out because only the window changes it:
//! the slider parameters ([`Parameters`]). Snapshots are taken every
//! [`Timeline::every`] steps within a memory budget; over it, every other
//! snapshot but the newest is dropped (the timeline thins out evenly
//! rather than forgetting its start).

use std::sync::Arc;

use super::worker::ProbeSeries;
use crate::boundary::{Boundary, SideCondition};
use crate::checkpoint::ModelState;
use crate::material::Material;
use crate::{Model, StepReport};

/// Steps between snapshots unless the user sets another interval.
pub const DEFAULT_EVERY: u64 = 10;
/// Bytes the snapshots may take unless the user sets another budget.
pub const DEFAULT_BUDGET: usize = 256 << 20;
/// Earlier runs the probe plot keeps.
pub const MAX_EARLIER_RUNS: usize = 5;

/// What the window may change on a running model, which a [`ModelState`]
/// does not hold.
#[derive(Clone, Debug)]
pub struct Parameters {
    pub materials: Vec<Material>,
    pub dt_e: Option<f64>,
    pub dt_max: Option<f64>,
    pub rayleigh: Option<f64>,
    /// The sides with their prescribed velocities (the push, [`Model::set_push_speed`]).
    pub boundary: Boundary,
}

impl Parameters {
    pub fn of(model: &Model) -> Parameters {
        Parameters {
            materials: model.materials().to_vec(),
            dt_e: model.elastic().map(|e| e.dt_e),
            dt_max: model.time_control().dt_max,
            rayleigh: model.thermal().and_then(crate::thermal::Thermal::rayleigh),
            boundary: *model.boundary(),
        }
    }

    /// Sets these parameters on `model`, touching only those that differ
    /// (a change invalidates some of the model's state, which the restore
    /// that follows puts back).
    pub fn apply(&self, model: &mut Model) -> crate::Result<()> {
        let now = Parameters::of(model);
        for (i, (m, was)) in self.materials.iter().zip(&now.materials).enumerate() {
            let cohesion = |m: &Material| m.yield_law.as_ref().map(|l| l.cohesion);
            if m.viscosity != was.viscosity || m.shear_modulus != was.shear_modulus || cohesion(m) != cohesion(was) {
                model.change_material(
                    i,
                    crate::model::MaterialChange {
                        viscosity: Some(m.viscosity),
                        shear_modulus: m.shear_modulus,
                        cohesion: cohesion(m),
                    },
                )?;
            }
        }
        if let Some(dt_e) = self.dt_e
            && now.dt_e != Some(dt_e)
        {
            model.set_dt_e(dt_e)?;
        }
        if self.dt_max != now.dt_max {
            model.set_dt_max(self.dt_max)?;
        }
        if let Some(ra) = self.rayleigh
            && now.rayleigh != Some(ra)
        {
            model.set_rayleigh(ra)?;
        }
        if self.boundary != now.boundary {
            model.set_prescribed_velocities(self.boundary)?;
        }
        Ok(())
    }

    /// What differs in `self` from `other`, as the plot's legend says it
    /// (`"μ slab = 10"`); empty where nothing does.
    pub fn differences(&self, other: &Parameters) -> String {
        let n = |v: f64| super::number(v, 4);
        let mut out = Vec::new();
        for (m, o) in self.materials.iter().zip(&other.materials) {
            if m.viscosity != o.viscosity {
                out.push(format!("η {} = {}", m.name, n(m.viscosity)));
            }
            if m.shear_modulus != o.shear_modulus
                && let Some(mu) = m.shear_modulus
            {
                out.push(format!("μ {} = {}", m.name, n(mu)));
            }
            let c = |m: &Material| m.yield_law.as_ref().map(|l| l.cohesion);
            if c(m) != c(o)
                && let Some(c) = c(m)
            {
                out.push(format!("C {} = {}", m.name, n(c)));
            }
        }
        if self.dt_e != other.dt_e
            && let Some(v) = self.dt_e
        {
            out.push(format!("dt_e = {}", n(v)));
        }
        if self.dt_max != other.dt_max {
            out.push(match self.dt_max {
                Some(v) => format!("dt max = {}", n(v)),
                None => "no dt cap".into(),
            });
        }
        if self.rayleigh != other.rayleigh
            && let Some(v) = self.rayleigh
        {
            out.push(format!("Ra = {}", n(v)));
        }
        if self.boundary != other.boundary {
            out.push(format!("push ×{}", n(push_ratio(&self.boundary, &other.boundary))));
        }
        out.join(", ")
    }
}

/// How many times `b`'s largest prescribed velocity component is
/// `reference`'s (1 where either prescribes none).
fn push_ratio(b: &Boundary, reference: &Boundary) -> f64 {
    let largest = |b: &Boundary| {
        [b.left, b.right, b.bottom, b.top]
            .into_iter()
            .map(|c| match c {
                SideCondition::Velocity { vx, vz, .. } => vx.abs().max(vz.abs()),
                SideCondition::MovingWall { normal_velocity, .. } => normal_velocity.abs(),
                SideCondition::Flow { gradient, .. } => gradient.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs())),
                _ => 0.0,
            })
            .fold(0.0, f64::max)
    };
    let (a, r) = (largest(b), largest(reference));
    if a > 0.0 && r > 0.0 { a / r } else { 1.0 }
}

/// The model as it was after one step.
pub struct Snapshot {
    pub step: u64,
    pub time: f64,
    pub state: ModelState,
    pub parameters: Parameters,
    /// The report of the step that led here (None at step 0).
    pub report: Option<StepReport>,
    /// Entries of each probe series up to here.
    pub probe_len: usize,
    /// Estimated memory of the snapshot ([`state_bytes`]).
    pub bytes: usize,
}

impl Snapshot {
    pub fn of(model: &Model, report: Option<&StepReport>, probe_len: usize) -> Snapshot {
        let state = model.checkpoint_state();
        let bytes = state_bytes(&state) + report.map_or(0, report_bytes);
        Snapshot {
            step: state.step_count,
            time: state.time,
            state,
            parameters: Parameters::of(model),
            report: report.cloned(),
            probe_len,
            bytes,
        }
    }
}

/// Bytes of a model state's arrays (and of the struct itself).
pub fn state_bytes(s: &ModelState) -> usize {
    use std::mem::size_of_val as b;
    let w = &s.swarm;
    let h = &w.history;
    std::mem::size_of::<ModelState>()
        + b(&s.xs[..])
        + b(&s.zs[..])
        + b(&w.x[..])
        + b(&w.z[..])
        + b(&w.material[..])
        + b(&w.weight[..])
        + b(&w.element[..])
        + b(&w.xi[..])
        + b(&w.eta[..])
        + b(&w.cell_start[..])
        + b(&h.tau_xx[..])
        + b(&h.tau_xz[..])
        + b(&h.spin[..])
        + b(&h.pressure[..])
        + b(&h.plastic_strain[..])
        + b(&h.plastic_fraction[..])
        + b(&h.reference_z[..])
        + b(&s.yield_scale[..])
        + b(&s.solution.velocity[..])
        + b(&s.solution.pressure[..])
        + b(&s.previous_solution.velocity[..])
        + b(&s.previous_solution.pressure[..])
        + s.velocity_history.as_ref().map_or(0, |(_, v)| b(&v[..]))
        + s.pressure_history.points.iter().map(|(_, p)| b(&p[..])).sum::<usize>()
        + b(&s.topography[..])
        + b(&s.tracers[..])
        + s.temperature.as_ref().map_or(0, |t| b(&t[..]))
        + b(&s.steady_last[..])
}

/// Bytes of a step report's value arrays (probes and profiles).
fn report_bytes(r: &StepReport) -> usize {
    std::mem::size_of::<StepReport>()
        + 16 * r.probes.len()
        + r.profiles
            .iter()
            .map(|p| 8 * (p.s.len() + p.x.len() + p.z.len() + p.values.len() + 2 * p.analytic.len()))
            .sum::<usize>()
}

/// The snapshots of the running model, oldest first.
pub struct Timeline {
    /// Steps between snapshots (at least 1).
    pub every: u64,
    /// Bytes the snapshots may take.
    pub budget: usize,
    snapshots: Vec<Snapshot>,
}

impl Default for Timeline {
    fn default() -> Self {
        Timeline {
            every: DEFAULT_EVERY,
            budget: DEFAULT_BUDGET,
            snapshots: Vec::new(),
        }
    }
}

impl Timeline {
    /// Bytes the snapshots take.
    pub fn used(&self) -> usize {
        self.snapshots.iter().map(|s| s.bytes).sum()
    }

    pub fn len(&self) -> usize {
        self.snapshots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.snapshots.is_empty()
    }

    /// Whether a snapshot is due after `step`.
    pub fn due(&self, step: u64) -> bool {
        step.is_multiple_of(self.every.max(1))
    }

    /// Adds a snapshot (replacing any at its step or later: those belong to
    /// a branch left behind), then keeps within the budget. A snapshot
    /// larger than the whole budget is not kept.
    pub fn push(&mut self, s: Snapshot) {
        self.snapshots.retain(|o| o.step < s.step);
        if s.bytes <= self.budget {
            self.snapshots.push(s);
        }
        self.trim();
    }

    /// Drops snapshots until the rest fit the budget: every other one but
    /// the newest while there are three or more, else the oldest.
    pub fn trim(&mut self) {
        while self.used() > self.budget && !self.snapshots.is_empty() {
            let n = self.snapshots.len();
            if n <= 2 {
                self.snapshots.remove(0);
            } else {
                let mut i = 0;
                self.snapshots.retain(|_| {
                    let keep = i % 2 == 0 || i == n - 1;
                    i += 1;
                    keep
                });
            }
        }
    }

    pub fn get(&self, step: u64) -> Option<&Snapshot> {
        self.snapshots.iter().find(|s| s.step == step)
    }

    /// Drops the snapshots after `step` (a branch starts there).
    pub fn truncate_after(&mut self, step: u64) {
        self.snapshots.retain(|s| s.step <= step);
    }

    pub fn clear(&mut self) {
        self.snapshots.clear();
    }

    /// Each snapshot's step and time, oldest first.
    pub fn marks(&self) -> Vec<(u64, f64)> {
        self.snapshots.iter().map(|s| (s.step, s.time)).collect()
    }

    /// Bytes of the newest snapshot (0 without one).
    pub fn last_bytes(&self) -> usize {
        self.snapshots.last().map_or(0, |s| s.bytes)
    }
}

/// A run the user left by a reset or a rewind: its probe curves and its
/// parameters at the end.
#[derive(Clone)]
pub struct EarlierRun {
    /// Its number among the runs kept since the last clear (1 = first).
    pub number: usize,
    pub probes: Arc<Vec<ProbeSeries>>,
    pub parameters: Parameters,
    /// What the run was, where it was one of an experiment's (`"De = 0.1"`);
    /// None: it is named by what differs from the running model.
    pub label: Option<String>,
}

/// An earlier run as the plot draws it.
#[derive(Clone, Debug)]
pub struct RunCurves {
    /// What differs from the running model (`"μ slab = 10"`), else `"run N"`.
    pub label: String,
    pub probes: Arc<Vec<ProbeSeries>>,
}

impl EarlierRun {
    pub fn curves(&self, now: &Parameters) -> RunCurves {
        let d = self.parameters.differences(now);
        RunCurves {
            label: if let Some(l) = &self.label {
                l.clone()
            } else if d.is_empty() {
                format!("run {}", self.number)
            } else {
                d
            },
            probes: self.probes.clone(),
        }
    }
}
