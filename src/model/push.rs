//! The boundary's push: the speed of the moving walls and of the other
//! prescribed velocities, changed on the running model (the window's
//! slider), from the next step.
//!
//! Every prescribed velocity is scaled by one factor, so the ratios between
//! the sides (and the shape of a homogeneous `flow` side) stay as the scene
//! set them, and the push is read as one speed: the largest a side
//! prescribes ([`Model::push_speed`]). What the change may not touch is
//! decided when the model is built:
//!
//! - which velocity components are fixed (the solver's sparsity pattern and
//!   symbolic factorisation are of the free ones) and whether the pressure's
//!   constant is free: a scale factor changes values, never which components
//!   are prescribed;
//! - whether the mesh moves and where the integrals are taken
//!   ([`super::IntegrationPoints`]: fixed Gauss points where nothing moves):
//!   a positive factor keeps a moving wall moving and a wall at rest at
//!   rest, so a side at rest cannot be set moving (that needs a new model);
//! - when a side stops (`until`), which is the scene's.
//!
//! A scaled push changes the flow at once, so the extrapolations from the
//! last steps (the advection's mid-step velocity, the pressure iteration's
//! start) are dropped, as for a material change. The analytic curves of
//! the scene's probes stay those of the scene's speeds.

use super::Model;
use crate::boundary::{Boundary, Side, SideCondition, flow_velocity};
use crate::error::{Error, Result};

/// `c` with its prescribed velocities times `factor`.
fn scaled(c: SideCondition, factor: f64) -> SideCondition {
    match c {
        SideCondition::Velocity { vx, vz, until } => SideCondition::Velocity {
            vx: vx * factor,
            vz: vz * factor,
            until,
        },
        SideCondition::MovingWall { normal_velocity, until } => SideCondition::MovingWall {
            normal_velocity: normal_velocity * factor,
            until,
        },
        SideCondition::Flow { gradient: g, centre } => SideCondition::Flow {
            gradient: g.map(|row| row.map(|v| v * factor)),
            centre,
        },
        other => other,
    }
}

/// The largest speed side `c` prescribes on the box `[x0, x1] × [z0, z1]`
/// (0 where it prescribes none): `|(vx, vz)|` of a velocity side, the
/// normal speed of a moving wall, and the largest `|G (x − c)|` of a
/// homogeneous flow, which is linear in x and so largest at a corner.
fn side_speed(c: SideCondition, [x0, x1]: [f64; 2], [z0, z1]: [f64; 2]) -> f64 {
    match c {
        SideCondition::Velocity { vx, vz, .. } => vx.hypot(vz),
        SideCondition::MovingWall { normal_velocity, .. } => normal_velocity.abs(),
        SideCondition::Flow { gradient: g, centre } => [[x0, z0], [x1, z0], [x0, z1], [x1, z1]]
            .iter()
            .map(|&p| {
                let [vx, vz] = flow_velocity(g, centre, p);
                vx.hypot(vz)
            })
            .fold(0.0, f64::max),
        _ => 0.0,
    }
}

/// Why `new` cannot replace side `s`'s condition `old` on a running model,
/// if it cannot: only the values of the velocities `old` prescribes may
/// change, each non-zero one staying non-zero (module docs).
fn live_change_refused(s: Side, old: SideCondition, new: SideCondition) -> Option<String> {
    let nonzero = |v: f64| v != 0.0;
    let same_kind = match (old, new) {
        (
            SideCondition::Velocity { vx, vz, until },
            SideCondition::Velocity {
                vx: nx,
                vz: nz,
                until: nu,
            },
        ) => until == nu && nonzero(vx) == nonzero(nx) && nonzero(vz) == nonzero(nz),
        (
            SideCondition::MovingWall {
                normal_velocity: v,
                until,
            },
            SideCondition::MovingWall {
                normal_velocity: nv,
                until: nu,
            },
        ) => until == nu && nonzero(v) == nonzero(nv),
        (
            SideCondition::Flow { gradient: g, centre },
            SideCondition::Flow {
                gradient: ng,
                centre: nc,
            },
        ) => centre == nc && (0..4).all(|k| nonzero(g[k / 2][k % 2]) == nonzero(ng[k / 2][k % 2])),
        (a, b) => a == b,
    };
    let finite = match new {
        SideCondition::Velocity { vx, vz, .. } => vx.is_finite() && vz.is_finite(),
        SideCondition::MovingWall { normal_velocity, .. } => normal_velocity.is_finite(),
        SideCondition::Flow { gradient, .. } => gradient.iter().flatten().all(|v| v.is_finite()),
        _ => true,
    };
    if !finite {
        return Some(format!("the {} side's velocity must be finite", s.name()));
    }
    (!same_kind).then(|| {
        format!(
            "the {} side would change from {old:?} to {new:?}: on a running model only the values of the \
             velocities a side prescribes can change (which components are fixed, whether a wall moves and \
             when it stops are set when the model is built)",
            s.name()
        )
    })
}

impl Model {
    /// The boundary's push: the largest speed any side prescribes (module
    /// docs), whether or not the side has stopped yet; `None` where no side
    /// prescribes a non-zero velocity.
    pub fn push_speed(&self) -> Option<f64> {
        let (x, z) = (self.mesh.x_range(), self.mesh.z_range());
        let v = Side::ALL
            .iter()
            .map(|&s| side_speed(self.boundary.side(s), x, z))
            .fold(0.0, f64::max);
        (v > 0.0).then_some(v)
    }

    /// Scales every prescribed velocity by one factor so that the push
    /// ([`Model::push_speed`]) becomes `speed`, acting from the next step.
    /// Refused (the model unchanged) where no side prescribes a velocity
    /// (a side at rest cannot be set moving on a running model: module
    /// docs) and for a speed that is not positive and finite.
    pub fn set_push_speed(&mut self, speed: f64) -> Result<()> {
        let Some(now) = self.push_speed() else {
            return Err(Error::Parameter(
                "no side prescribes a velocity (free-slip, no-slip, open, free-surface and periodic sides have \
                 no push): a side at rest cannot be set moving on a running model, since whether the mesh moves \
                 and where the integrals are taken are set when it is built"
                    .into(),
            ));
        };
        if !(speed.is_finite() && speed > 0.0) {
            return Err(Error::Parameter(format!(
                "the push must be a positive, finite speed, not {speed}"
            )));
        }
        let factor = speed / now;
        if !(factor.is_finite() && factor > 0.0) {
            return Err(Error::Parameter(format!(
                "the push {speed} is {factor} times the present {now}: out of range"
            )));
        }
        let b = self.boundary;
        self.set_prescribed_velocities(Boundary {
            left: scaled(b.left, factor),
            right: scaled(b.right, factor),
            bottom: scaled(b.bottom, factor),
            top: scaled(b.top, factor),
        })
    }

    /// Puts `boundary`'s prescribed velocities on the model, acting from the
    /// next step (the window's rewind restores a snapshot's push this way,
    /// bit for bit). Refused, the model unchanged, unless `boundary` differs
    /// from the model's only in the values of the velocities its sides
    /// prescribe, each non-zero one staying non-zero and finite.
    pub fn set_prescribed_velocities(&mut self, boundary: Boundary) -> Result<()> {
        for s in Side::ALL {
            if let Some(why) = live_change_refused(s, self.boundary.side(s), boundary.side(s)) {
                return Err(Error::Parameter(why));
            }
        }
        if boundary == self.boundary {
            return Ok(());
        }
        self.boundary = boundary;
        // The constraints are rebuilt from the boundary at each solve; the
        // flow changes at once, so nothing is extrapolated across the change.
        self.constraints = self.boundary.constraints(&self.mesh, self.time);
        self.velocity_history = None;
        self.pressure_history.clear();
        Ok(())
    }
}
