//! Boundary conditions, one per side of the box.
//!
//! Velocities are in the scene's coordinates (x to the right, z up): a top
//! wall moving down has `vz < 0`. A side whose prescribed *normal* velocity is
//! non-zero moves, and the mesh follows it (paper §4.2). Where two sides meet,
//! the side for which a component is normal decides it (the top wall's `vz`
//! wins over a no-slip side wall's tangential `vz = 0` at the corner).

use crate::mesh::Mesh;
use crate::stokes::VelocityConstraints;

/// The condition on one side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SideCondition {
    /// Zero normal velocity, zero shear traction.
    FreeSlip,
    /// Zero velocity.
    NoSlip,
    /// Zero traction (material may leave; it is removed once outside).
    Open,
    /// The normal traction of the initial lithostatic pressure of a material
    /// column, `t = −p_ref(z) n`. On the left and right sides, the column at
    /// that side: the side behaves like the continuation of a hydrostatic far
    /// field, so material flows through it as it would into an unbounded
    /// domain. On the bottom, the weight of the column at `column_x` (default:
    /// mid-width): the bottom behaves like a deep inviscid substratum in
    /// isostatic balance with that column, so a load sinks until buoyancy
    /// (and the plate's strength) carries it, and the far field keeps its
    /// level instead of rising to conserve the volume of a closed box.
    OpenHydrostatic { column_x: Option<f64> },
    /// Both components prescribed, the wall moving with its normal component;
    /// after `until` (if given) the velocity is zero.
    Velocity { vx: f64, vz: f64, until: Option<f64> },
    /// Prescribed normal velocity (the wall moves with it), zero shear traction;
    /// after `until` (if given) the wall stops.
    MovingWall { normal_velocity: f64, until: Option<f64> },
    /// Top only: a free surface in the small-displacement approximation
    /// (Zhong, Gurnis & Moresi 1996; the normal-stress free surface of
    /// CitcomS). The mesh stays put; the surface's displacement `h` above
    /// the top line is integrated from the normal velocity of each top node,
    /// `ḣ = v_z`, and the weight of that topography acts on the top as the
    /// normal traction `t_z = −ρ_s g h` (`ρ_s`: density of the top elements),
    /// anticipated to the end of the step (`h* + βΔt v_z`: BDF2 in a viscous
    /// scene, backward Euler on the first step and with elasticity; see
    /// `Model::surface_step`), which makes it unconditionally stable and
    /// gives the uniform vertical motion its isostatic restoring force. The
    /// lid's material moves through the fixed mesh while the surface's top
    /// stays on the top line, so a layer's thickness under the surface
    /// changes by the displacement: a finite-amplitude effect (docs/benchmarks.md B10). Material crossing the top is removed or
    /// refilled as at an open side. For deflections much smaller than an
    /// element: a PIC density interface moves in steps of a particle spacing
    /// (the body force of an element changes only when particles cross its
    /// edges), so deflections of a fraction of the spacing, such as a plate's
    /// forebulge, cannot be resolved by a sticky-air layer, but are by `h`.
    FreeSurface,
    /// Left and right are the same line.
    Periodic,
    /// A homogeneous flow `v = G (x − c)` prescribed on the side (both
    /// components): pure shear, simple shear or rigid rotation through a
    /// fixed box. The side does not move; material leaves through it where
    /// the flow points out (and is removed) and enters where it points in
    /// (population control refills those elements).
    Flow { gradient: [[f64; 2]; 2], centre: [f64; 2] },
}

/// The four sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boundary {
    pub left: SideCondition,
    pub right: SideCondition,
    pub bottom: SideCondition,
    pub top: SideCondition,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
    Bottom,
    Top,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::Left, Side::Right, Side::Bottom, Side::Top];
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
            Side::Bottom => "bottom",
            Side::Top => "top",
        }
    }
    /// Component normal to the side: 0 for x, 1 for z.
    pub fn normal_component(self) -> usize {
        match self {
            Side::Left | Side::Right => 0,
            Side::Bottom | Side::Top => 1,
        }
    }
}

/// The velocity `G (x − centre)` of a linear flow (`SideCondition::Flow`)
/// at the point `[x, z]`.
pub fn flow_velocity(gradient: [[f64; 2]; 2], centre: [f64; 2], [x, z]: [f64; 2]) -> [f64; 2] {
    let d = [x - centre[0], z - centre[1]];
    gradient.map(|row| row[0] * d[0] + row[1] * d[1])
}

impl SideCondition {
    /// Prescribed values `(normal, tangential)` at time `t`, `None` where free.
    fn prescribed(&self, side: Side, t: f64) -> (Option<f64>, Option<f64>) {
        let active = |until: &Option<f64>| until.is_none_or(|u| t < u);
        match *self {
            SideCondition::FreeSlip => (Some(0.0), None),
            SideCondition::NoSlip => (Some(0.0), Some(0.0)),
            SideCondition::Open
            | SideCondition::OpenHydrostatic { .. }
            | SideCondition::FreeSurface
            | SideCondition::Periodic => (None, None),
            SideCondition::Velocity { vx, vz, until } => {
                let (vx, vz) = if active(&until) { (vx, vz) } else { (0.0, 0.0) };
                match side.normal_component() {
                    0 => (Some(vx), Some(vz)),
                    _ => (Some(vz), Some(vx)),
                }
            }
            SideCondition::MovingWall { normal_velocity, until } => {
                (Some(if active(&until) { normal_velocity } else { 0.0 }), None)
            }
            // Values depend on position: see `constraints`.
            SideCondition::Flow { .. } => (Some(0.0), Some(0.0)),
        }
    }

    /// Whether material may cross the side (it is then not clamped back).
    pub fn lets_material_through(&self) -> bool {
        matches!(
            self,
            SideCondition::Open
                | SideCondition::OpenHydrostatic { .. }
                | SideCondition::FreeSurface
                | SideCondition::Periodic
                | SideCondition::Flow { .. }
        )
    }

    /// Which components the condition fixes: `(normal, tangential)`.
    pub fn fixes(&self) -> (bool, bool) {
        let (n, t) = self.prescribed(Side::Left, 0.0);
        (n.is_some(), t.is_some())
    }
}

impl Boundary {
    pub fn side(&self, s: Side) -> SideCondition {
        match s {
            Side::Left => self.left,
            Side::Right => self.right,
            Side::Bottom => self.bottom,
            Side::Top => self.top,
        }
    }

    pub fn periodic_x(&self) -> bool {
        self.left == SideCondition::Periodic
    }

    /// Velocity of each wall along its normal at time `t` (x for left/right, z
    /// for bottom/top): how the box moves.
    pub fn wall_velocity(&self, s: Side, t: f64) -> f64 {
        match self.side(s) {
            c @ (SideCondition::Velocity { .. } | SideCondition::MovingWall { .. }) => {
                c.prescribed(s, t).0.unwrap_or(0.0)
            }
            _ => 0.0,
        }
    }

    /// The first time after `t` at which a side's velocity switches off.
    pub fn next_event(&self, t: f64) -> Option<f64> {
        Side::ALL
            .iter()
            .filter_map(|&s| match self.side(s) {
                SideCondition::Velocity { until, .. } | SideCondition::MovingWall { until, .. } => until,
                _ => None,
            })
            .filter(|&u| u > t * (1.0 + 1e-12) + 1e-300)
            .reduce(f64::min)
    }

    /// Whether any wall moves at some time.
    pub fn moves(&self) -> bool {
        Side::ALL.iter().any(|&s| match self.side(s) {
            SideCondition::Velocity { vx, vz, .. } => {
                if s.normal_component() == 0 {
                    vx != 0.0
                } else {
                    vz != 0.0
                }
            }
            SideCondition::MovingWall { normal_velocity, .. } => normal_velocity != 0.0,
            _ => false,
        })
    }

    /// The per-node constraints at time `t` on `mesh`.
    pub fn constraints(&self, mesh: &Mesh, t: f64) -> VelocityConstraints {
        let mut c = VelocityConstraints::free(mesh);
        // Tangential constraints first, so normal ones override them at corners.
        for pass in 0..2 {
            for s in Side::ALL {
                let (normal, tangential) = self.side(s).prescribed(s, t);
                let nc = s.normal_component();
                let (comp, value) = if pass == 0 { (1 - nc, tangential) } else { (nc, normal) };
                let Some(v) = value else { continue };
                for n in side_nodes(mesh, s) {
                    c.fixed[2 * n + comp] = Some(match self.side(s) {
                        SideCondition::Flow { gradient, centre } => {
                            let (x, z) = mesh.node_position(n);
                            flow_velocity(gradient, centre, [x, z])[comp]
                        }
                        _ => v,
                    });
                }
            }
        }
        c
    }

    /// Why the velocity would be undetermined, if it would be: a rigid
    /// translation or rotation left free. `compressible_everywhere` is not
    /// enough to fix rigid motions, so it is not an argument.
    pub fn undetermined_motion(&self) -> Option<&'static str> {
        let mut fix_x = false;
        let mut fix_z = false;
        let mut normal = false;
        for s in Side::ALL {
            let (n, t) = self.side(s).fixes();
            let nc = s.normal_component();
            if n {
                normal = true;
                if nc == 0 { fix_x = true } else { fix_z = true }
            }
            if t {
                if nc == 0 { fix_z = true } else { fix_x = true }
            }
        }
        // The free surface's weight restores a uniform vertical motion.
        fix_z |= self.top == SideCondition::FreeSurface;
        if !fix_x {
            Some("no side fixes the x velocity, so a uniform horizontal translation is undetermined")
        } else if !fix_z {
            Some("no side fixes the z velocity, so a uniform vertical translation is undetermined")
        } else if !normal && !self.periodic_x() {
            Some("no side fixes a normal velocity, so a rigid rotation is undetermined")
        } else {
            None
        }
    }
}

/// Nodes on a side of the mesh.
pub fn side_nodes(mesh: &Mesh, s: Side) -> Vec<usize> {
    match s {
        Side::Left => (0..=mesh.nz).map(|j| mesh.node(0, j)).collect(),
        Side::Right => (0..=mesh.nz).map(|j| mesh.node(mesh.nx, j)).collect(),
        Side::Bottom => (0..=mesh.nx).map(|i| mesh.node(i, 0)).collect(),
        Side::Top => (0..=mesh.nx).map(|i| mesh.node(i, mesh.nz)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_takes_the_normal_condition() {
        let mesh = Mesh::uniform(2, 2, [0.0, 1.0], [0.0, 1.0], false);
        let b = Boundary {
            left: SideCondition::NoSlip,
            right: SideCondition::FreeSlip,
            bottom: SideCondition::FreeSlip,
            top: SideCondition::MovingWall {
                normal_velocity: -1.0,
                until: None,
            },
        };
        let c = b.constraints(&mesh, 0.0);
        let corner = mesh.node(0, 2);
        assert_eq!(c.fixed[2 * corner], Some(0.0));
        assert_eq!(c.fixed[2 * corner + 1], Some(-1.0));
        assert!(b.undetermined_motion().is_none());
        let open = Boundary {
            left: SideCondition::Open,
            right: SideCondition::Open,
            bottom: SideCondition::FreeSlip,
            top: SideCondition::Open,
        };
        assert!(open.undetermined_motion().unwrap().contains("horizontal"));
    }
}
