//! Boundary: each side's condition (periodic x on both sides or neither,
//! a determined velocity, finite wall velocities) and a free surface's
//! initial topography.

use crate::boundary::{Boundary, Side, SideCondition};
use crate::error::Result;
use crate::mesh::Mesh;

use super::Validator;
use crate::scene::file::{BoundaryFile, SideFile};

impl Validator<'_> {
    /// Boundary: each side's condition, periodic x on both sides or neither
    /// (and with 2 elements or more), and a determined velocity.
    pub(super) fn boundary(&self, b: &BoundaryFile, x_range: [f64; 2], nx: usize) -> Result<Boundary> {
        let sides = [
            (Side::Left, &b.left),
            (Side::Right, &b.right),
            (Side::Bottom, &b.bottom),
            (Side::Top, &b.top),
        ];
        let mut conds = [SideCondition::FreeSlip; 4];
        for (k, (side, s)) in sides.iter().enumerate() {
            let field = format!("boundary.{}", side.name());
            conds[k] = self.side(&field, *side, s, x_range)?;
        }
        let boundary = Boundary {
            left: conds[0],
            right: conds[1],
            bottom: conds[2],
            top: conds[3],
        };
        let per_l = boundary.left == SideCondition::Periodic;
        let per_r = boundary.right == SideCondition::Periodic;
        if per_l != per_r {
            return Err(self.err(
                if per_l { "boundary.right" } else { "boundary.left" },
                "periodic x needs both left and right to be \"periodic\"",
            ));
        }
        if boundary.bottom == SideCondition::Periodic || boundary.top == SideCondition::Periodic {
            return Err(self.err("boundary", "only x can be periodic (left and right)"));
        }
        if per_l && nx < 2 {
            return Err(self.err("mesh.nx", "a periodic mesh needs at least 2 elements in x"));
        }
        if let Some(why) = boundary.undetermined_motion() {
            return Err(self.err("boundary", format!("the velocity is undetermined: {why}")));
        }
        Ok(boundary)
    }

    /// A free-surface top's initial displacement `h(x)` at each top node,
    /// from its `topography` formula (finite at every node); None without one.
    pub(super) fn initial_topography(&self, top: &SideFile, mesh: &Mesh) -> Result<Option<Vec<f64>>> {
        let SideFile::FreeSurface { topography: Some(text) } = top else {
            return Ok(None);
        };
        let field = "boundary.top.topography";
        let formula = crate::expression::Expression::parse(text, &["x"]).map_err(|m| self.err(field, m))?;
        let mut h = Vec::with_capacity(mesh.nx + 1);
        for &x in &mesh.xs {
            let v = formula.eval(&[x]);
            if !v.is_finite() {
                return Err(self.err(
                    field,
                    format!(
                        "`{}` is {} at x = {}: the initial topography must be finite along the whole top",
                        crate::expression::cut(text),
                        crate::error::number(v),
                        crate::error::number(x)
                    ),
                ));
            }
            h.push(v);
        }
        Ok(Some(h))
    }

    /// A boundary side: its condition where that side allows it, with finite velocities.
    fn side(&self, field: &str, side: Side, s: &SideFile, x_range: [f64; 2]) -> Result<SideCondition> {
        Ok(match s {
            SideFile::FreeSlip => SideCondition::FreeSlip,
            SideFile::NoSlip => SideCondition::NoSlip,
            SideFile::Open => SideCondition::Open,
            SideFile::OpenHydrostatic { column_x } => self.open_hydrostatic(field, side, *column_x, x_range)?,
            SideFile::FreeSurface { .. } => {
                if side != Side::Top {
                    return Err(self.err(field, "free_surface is for the top side"));
                }
                SideCondition::FreeSurface
            }
            SideFile::Periodic => SideCondition::Periodic,
            SideFile::Velocity { vx, vz, until } => SideCondition::Velocity {
                vx: self.wall_velocity(&format!("{field}.vx"), *vx)?,
                vz: self.wall_velocity(&format!("{field}.vz"), *vz)?,
                until: self.until(field, *until)?,
            },
            SideFile::MovingWall { vx, vz, until } => self.moving_wall(field, side, [*vx, *vz], *until)?,
            SideFile::Flow { gradient, centre } => {
                for v in gradient.iter().flatten() {
                    self.finite(&format!("{field}.gradient"), *v)?;
                }
                self.finite(&format!("{field}.centre"), centre[0])?;
                self.finite(&format!("{field}.centre"), centre[1])?;
                SideCondition::Flow {
                    gradient: *gradient,
                    centre: *centre,
                }
            }
        })
    }

    /// The time a side's motion stops: ≥ 0 when given.
    fn until(&self, field: &str, until: Option<f64>) -> Result<Option<f64>> {
        match until {
            Some(v) if !(v.is_finite() && v >= 0.0) => {
                Err(self.err(&format!("{field}.until"), format!("must be a time ≥ 0, got {v}")))
            }
            u => Ok(u),
        }
    }

    /// An open side under the hydrostatic pressure of a column: not the
    /// top; only the bottom takes a `column_x`, inside the box.
    fn open_hydrostatic(
        &self,
        field: &str,
        side: Side,
        column_x: Option<f64>,
        x_range: [f64; 2],
    ) -> Result<SideCondition> {
        if side == Side::Top {
            return Err(self.err(
                field,
                "open_hydrostatic is for the left, right and bottom sides (a top carries no column; use \"open\")",
            ));
        }
        if column_x.is_some() && side != Side::Bottom {
            return Err(self.err(
                &format!("{field}.column_x"),
                "only the bottom takes column_x (a side's column is the one at that side)",
            ));
        }
        if let Some(x) = column_x {
            let [x0, x1] = x_range;
            if !(x.is_finite() && x >= x0 && x <= x1) {
                return Err(self.err(
                    &format!("{field}.column_x"),
                    format!("must lie in the box, {x0} ≤ x ≤ {x1}, got {x}"),
                ));
            }
        }
        Ok(SideCondition::OpenHydrostatic { column_x })
    }

    /// A wall moving along its normal: the normal velocity only, finite.
    fn moving_wall(
        &self,
        field: &str,
        side: Side,
        [vx, vz]: [Option<f64>; 2],
        until: Option<f64>,
    ) -> Result<SideCondition> {
        let (normal, wrong, key) = match side.normal_component() {
            0 => (vx, vz, "vx"),
            _ => (vz, vx, "vz"),
        };
        if wrong.is_some() {
            return Err(self.err(
                field,
                format!(
                    "a moving {} wall moves along its normal: give `{key}` only (its tangential velocity is free)",
                    side.name()
                ),
            ));
        }
        let Some(v) = normal else {
            return Err(self.err(
                field,
                format!("a moving {} wall needs its normal velocity `{key}`", side.name()),
            ));
        };
        Ok(SideCondition::MovingWall {
            normal_velocity: self.wall_velocity(&format!("{field}.{key}"), v)?,
            until: self.until(field, until)?,
        })
    }
}
