//! The analytic solution a scene is compared with: each solution's
//! material and the boundary conditions it is the solution for.

use crate::analytic::{Analytic, Compression, Flexure, MaxwellShear, Relaxation, StressBuildup};
use crate::boundary::{Boundary, SideCondition};
use crate::error::Result;
use crate::geometry::Region;
use crate::material::Material;
use crate::mesh::Mesh;

use super::{AnalyticFile, Index, Validator};

/// The validated sections an analytic solution reads.
#[derive(Clone, Copy)]
pub(super) struct Sections<'a> {
    pub boundary: &'a Boundary,
    pub mesh: &'a Mesh,
    pub materials: &'a [Material],
    pub regions: &'a [Region],
    pub index: &'a Index,
    pub gravity: [f64; 2],
}

impl Validator<'_> {
    /// The analytic solution: the one of its kind, checked against the scene.
    pub(super) fn analytic(&mut self, a: &AnalyticFile, s: Sections) -> Result<Analytic> {
        match a {
            AnalyticFile::Flexure {
                material,
                mantle,
                thickness,
                load,
                x_load,
                broken,
            } => self.flexure(material, mantle, [*thickness, *load, *x_load], *broken, s),
            AnalyticFile::Compression { material } => self.compression(material, s),
            AnalyticFile::MaxwellShear { material } => self.maxwell_shear(material, s),
            AnalyticFile::StressBuildup { material } => self.stress_buildup(material, s),
            AnalyticFile::Relaxation { material } => self.relaxation(material, s),
        }
    }

    /// Flexure: an elastic plate on a fluid mantle under gravity straight
    /// down, a positive thickness and line load, and a free-surface top.
    fn flexure(
        &self,
        material: &str,
        mantle: &str,
        [thickness, load, x_load]: [f64; 3],
        broken: bool,
        s: Sections,
    ) -> Result<Analytic> {
        let Sections {
            boundary,
            materials,
            index,
            gravity,
            ..
        } = s;

        let (_, m) = self.elastic_material(material, s)?;
        let Some(&k) = index.get(mantle) else {
            return Err(self.err("analytic.mantle", format!("unknown material `{mantle}`")));
        };
        let rho = materials[k as usize].density;
        let h = self.positive("analytic.thickness", thickness, "the plate thickness")?;
        let v0 = self.positive("analytic.load", load, "the line load")?;
        let g = -gravity[1];
        if g <= 0.0 || gravity[0] != 0.0 {
            return Err(self.err("physics.gravity", "the flexure solution needs gravity straight down"));
        }
        if boundary.top != SideCondition::FreeSurface {
            return Err(self.err(
                "analytic",
                "the flexure solution is the deflection of a free surface: set boundary.top = \"free_surface\"",
            ));
        }
        let mu = m.shear_modulus.unwrap_or(f64::INFINITY);
        Ok(Analytic::Flexure(Flexure::new(mu, h, rho, g, v0, x_load, broken)))
    }

    /// Compression (the paper's §4): a moving top going down at a constant
    /// speed over a free-slip base and symmetry axis.
    fn compression(&mut self, material: &str, s: Sections) -> Result<Analytic> {
        let Sections {
            boundary,
            mesh,
            materials,
            index,
            ..
        } = s;

        let Some(&m) = index.get(material) else {
            return Err(self.err("analytic.material", format!("unknown material `{material}`")));
        };
        let m = &materials[m as usize];
        let speed = match boundary.top {
            SideCondition::MovingWall {
                normal_velocity,
                until: None,
            } if normal_velocity < 0.0 => -normal_velocity,
            _ => {
                return Err(self.err(
                    "analytic",
                    "the compression solution needs the top to be a moving wall going down at a constant speed: top = { type = \"moving_wall\", vz = -V }",
                ));
            }
        };
        if boundary.bottom != SideCondition::FreeSlip || boundary.left != SideCondition::FreeSlip {
            return Err(self.err(
                "analytic",
                "the compression solution needs a free-slip base (bottom) and a free-slip symmetry axis (left)",
            ));
        }
        if boundary.right != SideCondition::Open {
            self.warnings.push(
                "the compression solution assumes a traction-free far side; a closed right wall adds a confining pressure from the background".into(),
            );
        }
        Ok(Analytic::Compression(Compression {
            speed,
            h0: mesh.height(),
            z_base: mesh.z_range()[0],
            x_axis: mesh.x_range()[0],
            viscosity: m.viscosity,
            bulk_viscosity: m.bulk_viscosity,
            shear_modulus: m.shear_modulus,
            bulk_modulus: m.bulk_modulus,
        }))
    }

    /// Maxwell shear: a Maxwell layer on a no-slip base, sheared by a top
    /// moving sideways until a time, periodic in x.
    fn maxwell_shear(&self, material: &str, s: Sections) -> Result<Analytic> {
        let Sections { boundary, mesh, .. } = s;

        let (_, m) = self.elastic_material(material, s)?;
        let (
            SideCondition::Velocity {
                vx,
                vz: 0.0,
                until: Some(until),
            },
            SideCondition::NoSlip,
        ) = (boundary.top, boundary.bottom)
        else {
            return Err(self.err(
                "analytic",
                "the maxwell_shear solution needs a no-slip base and a top moving sideways until a time: top = { type = \"velocity\", vx = V, vz = 0.0, until = T }",
            ));
        };
        if !boundary.periodic_x() {
            return Err(self.err(
                "analytic",
                "the maxwell_shear solution needs periodic left and right sides",
            ));
        }
        Ok(Analytic::MaxwellShear(MaxwellShear {
            speed: vx,
            height: mesh.height(),
            until,
            viscosity: m.viscosity,
            shear_modulus: m.shear_modulus.unwrap_or(f64::INFINITY),
        }))
    }

    /// Stress build-up: the same pure-shear flow `[[e, 0], [0, -e]]` on every side.
    fn stress_buildup(&self, material: &str, s: Sections) -> Result<Analytic> {
        let boundary = s.boundary;

        let (_, m) = self.elastic_material(material, s)?;
        let sides = [boundary.left, boundary.right, boundary.bottom, boundary.top];
        let SideCondition::Flow { gradient: g, .. } = sides[0] else {
            return Err(self.err("analytic", "the stress_buildup solution needs a pure-shear flow on every side: { type = \"flow\", gradient = [[e, 0], [0, -e]] }"));
        };
        if sides.iter().any(|s| *s != sides[0]) || g[0][1] != 0.0 || g[1][0] != 0.0 || g[0][0] != -g[1][1] {
            return Err(self.err(
                "analytic",
                "the stress_buildup solution needs the same pure-shear flow gradient [[e, 0], [0, -e]] on every side",
            ));
        }
        Ok(Analytic::StressBuildup(StressBuildup {
            strain_rate: g[0][0],
            viscosity: m.viscosity,
            shear_modulus: m.shear_modulus.unwrap_or(f64::INFINITY),
        }))
    }

    /// Relaxation: a Maxwell material that fills the box with an initial stress.
    fn relaxation(&self, material: &str, s: Sections) -> Result<Analytic> {
        let regions = s.regions;

        let (k, m) = self.elastic_material(material, s)?;
        let initial = regions
            .iter()
            .rev()
            .find(|r| r.material == k)
            .and_then(|r| r.initial_stress);
        let Some(initial) = initial else {
            return Err(self.err("analytic", format!("the relaxation solution needs an initial stress on `{material}`'s geometry entry (stress = [τ_xx, τ_xz])")));
        };
        if regions.iter().any(|r| r.material != k) {
            return Err(self.err(
                "analytic",
                format!("the relaxation solution needs `{material}` to fill the box"),
            ));
        }
        Ok(Analytic::Relaxation(Relaxation {
            initial,
            relaxation_time: m.relaxation_time().unwrap_or(f64::INFINITY),
        }))
    }

    /// Warns when the analytic solution (which has no yield) is compared
    /// with a scene where some material can yield.
    pub(super) fn analytic_without_yield(&mut self, a: &Analytic, materials: &[Material]) {
        // With a yield law the column is the response without failure (a
        // probe could read a 37 % "error" that is the yield itself).
        let yielding: Vec<String> = materials
            .iter()
            .filter(|m| m.yield_law.is_some())
            .map(|m| format!("`{}`", m.name))
            .collect();
        if !yielding.is_empty() {
            self.warnings.push(format!(
                "the {} solution has no yield but {} can yield: the `_analytic` values are the response without failure, exact only until a particle yields (the run's closing errors are split there)",
                a.name(),
                yielding.join(", ")
            ));
        }
    }

    /// A material named by the analytic solution that has a shear modulus (a Maxwell material).
    fn elastic_material<'m>(&self, name: &str, s: Sections<'m>) -> Result<(u16, &'m Material)> {
        let Sections { materials, index, .. } = s;
        let Some(&k) = index.get(name) else {
            return Err(self.err("analytic.material", format!("unknown material `{name}`")));
        };
        let m = &materials[k as usize];
        if m.shear_modulus.is_none() {
            return Err(self.err(
                "analytic.material",
                format!("material `{name}` has no shear modulus: this solution is for a Maxwell material"),
            ));
        }
        Ok((k, m))
    }
}
