//! The analytic solution a scene is compared with: each solution's
//! material and the boundary conditions it is the solution for.

use crate::analytic::{
    Analytic, ColumnBase, Compression, Conduction, Flexure, LayeredBuildup, MaxwellShear, Relaxation, StressBuildup,
    TopographyRelaxation, ViscousLayer, relaxation_rate,
};
use crate::boundary::{Boundary, SideCondition};
use crate::error::Result;
use crate::error::number;
use crate::geometry::material_at;
use crate::geometry::{Region, Shape};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::thermal::{Buoyancy, ThermalSide, ThermalSpec};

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
    /// The `[temperature]` table, where the scene has one.
    pub thermal: Option<&'a ThermalSpec>,
    /// The free surface's initial displacement at the top nodes, where the
    /// scene gives one.
    pub topography: Option<&'a [f64]>,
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
            AnalyticFile::LayeredBuildup {} => self.layered_buildup(s),
            AnalyticFile::Conduction {} => self.conduction(s),
            AnalyticFile::TopographyRelaxation {
                amplitude,
                wavelength,
                crest,
            } => self.topography_relaxation([*amplitude, *wavelength, *crest], s),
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
        let (_, m) = self.elastic_material(material, s)?;
        let (strain_rate, _) = self.pure_shear("stress_buildup", s.boundary)?;
        Ok(Analytic::StressBuildup(StressBuildup {
            strain_rate,
            viscosity: m.viscosity,
            shear_modulus: m.shear_modulus.unwrap_or(f64::INFINITY),
        }))
    }

    /// The pure-shear flow `[[e, 0], [0, -e]]` (the same, centre included,
    /// on every side) that the build-up solutions need: `(e, centre)`.
    fn pure_shear(&self, kind: &str, boundary: &Boundary) -> Result<(f64, [f64; 2])> {
        let sides = [boundary.left, boundary.right, boundary.bottom, boundary.top];
        let SideCondition::Flow { gradient: g, centre } = sides[0] else {
            return Err(self.err(
                "analytic",
                format!("the {kind} solution needs a pure-shear flow on every side: {{ type = \"flow\", gradient = [[e, 0], [0, -e]] }}"),
            ));
        };
        if sides.iter().any(|s| *s != sides[0]) || g[0][1] != 0.0 || g[1][0] != 0.0 || g[0][0] != -g[1][1] {
            return Err(self.err(
                "analytic",
                format!("the {kind} solution needs the same pure-shear flow gradient [[e, 0], [0, -e]] on every side"),
            ));
        }
        Ok((g[0][0], centre))
    }

    /// Layered build-up ([`LayeredBuildup`]): pure shear on every side, a
    /// geometry of horizontal layers only (their faces parallel to a
    /// principal axis, which is what gives every layer the imposed rate),
    /// and no initial stress (the closed form starts from rest). Warns of a
    /// face off the flow's centre line: it moves through the fixed mesh, and
    /// the elements it crosses mix both layers' stresses.
    fn layered_buildup(&mut self, s: Sections) -> Result<Analytic> {
        let Sections {
            boundary,
            mesh,
            materials,
            regions,
            ..
        } = s;
        let (strain_rate, centre) = self.pure_shear("layered_buildup", boundary)?;
        let (box_x, box_z) = (mesh.x_range(), mesh.z_range());
        let mut moving = Vec::new();
        for (k, r) in regions.iter().enumerate() {
            match r.shape {
                Shape::Everywhere => {}
                Shape::Layer { z } => {
                    for face in z {
                        if face > box_z[0] && face < box_z[1] && face != centre[1] && strain_rate != 0.0 {
                            moving.push(face);
                        }
                    }
                }
                _ => {
                    return Err(self.err(
                        &format!("geometry.{k}.shape"),
                        "the layered_buildup solution needs horizontal layers (shape = \"everywhere\" or \"layer\"): only faces along a principal axis of the flow give every layer the imposed strain rate",
                    ));
                }
            }
            if r.initial_stress.is_some() {
                return Err(self.err(
                    &format!("geometry.{k}.stress"),
                    "the layered_buildup solution builds up from rest: remove the initial stress",
                ));
            }
        }
        if !moving.is_empty() {
            let faces: Vec<String> = moving.iter().map(|z| format!("z = {z}")).collect();
            self.warnings.push(format!(
                "layered_buildup: the layer faces at {} are off the flow's centre line z = {} and move with the material through the fixed mesh; the elements they cross average both layers' stresses, so probes and profiles there are off by up to the stress contrast",
                faces.join(", "),
                centre[1]
            ));
        }
        Ok(Analytic::LayeredBuildup(LayeredBuildup {
            strain_rate,
            centre,
            box_x,
            box_z,
            regions: regions.to_vec(),
            materials: materials
                .iter()
                .map(|m| (m.viscosity, m.shear_modulus.unwrap_or(f64::INFINITY)))
                .collect(),
        }))
    }

    /// Conduction ([`Conduction`]): a temperature field with a positive
    /// diffusivity, a fixed top, a fixed or insulating base, insulating (or
    /// periodic) sides, an initial temperature uniform in x and at most
    /// quadratic in depth, and a fluid at rest (no driven side, no thermal
    /// buoyancy).
    fn conduction(&self, s: Sections) -> Result<Analytic> {
        let Sections {
            boundary,
            mesh,
            gravity,
            thermal,
            ..
        } = s;
        let Some(t) = thermal else {
            return Err(self.err(
                "analytic",
                "the conduction solution is for the temperature: add a [temperature] table",
            ));
        };
        if t.diffusivity <= 0.0 {
            // NonNegative: never NaN
            return Err(self.err(
                "temperature.diffusivity",
                "the conduction solution needs a positive diffusivity",
            ));
        }
        let [left, right, bottom, top] = t.sides;
        let ThermalSide::Fixed(surface) = top else {
            return Err(self.err(
                "temperature.top",
                "the conduction solution needs a fixed surface temperature: temperature.top = T_s",
            ));
        };
        let bottom = match bottom {
            ThermalSide::Fixed(v) => Some(v),
            _ => None,
        };
        for (name, side) in [("left", left), ("right", right)] {
            if let ThermalSide::Fixed(_) = side {
                return Err(self.err(
                    &format!("temperature.{name}"),
                    "the conduction solution is one-dimensional in depth: the sides must be insulating (or periodic)",
                ));
            }
        }
        for (name, side) in [
            ("left", boundary.left),
            ("right", boundary.right),
            ("bottom", boundary.bottom),
            ("top", boundary.top),
        ] {
            if !matches!(
                side,
                SideCondition::FreeSlip | SideCondition::NoSlip | SideCondition::Periodic
            ) {
                return Err(self.err(
                    &format!("boundary.{name}"),
                    "the conduction solution is for a fluid at rest: every side must be free_slip, no_slip or periodic",
                ));
            }
        }
        match t.buoyancy {
            Buoyancy::Rayleigh { .. } => {
                return Err(self.err(
                    "temperature.rayleigh",
                    "the conduction solution is for a fluid at rest, and a cold top over a hot interior convects at a high enough Rayleigh number: use expansivity = 0.0 (no thermal buoyancy)",
                ));
            }
            Buoyancy::Expansivity { alpha, .. } if alpha != 0.0 && gravity != [0.0, 0.0] => {
                return Err(self.err(
                    "temperature.expansivity",
                    "the conduction solution is for a fluid at rest: use expansivity = 0.0 (no thermal buoyancy)",
                ));
            }
            Buoyancy::Expansivity { .. } => {}
        }
        let initial = self.depth_quadratic(t, mesh)?;
        Ok(Analytic::Conduction(Conduction {
            diffusivity: t.diffusivity,
            heating: t.heating,
            top: mesh.z_range()[1],
            depth: mesh.height(),
            surface,
            bottom,
            initial,
        }))
    }

    /// The initial temperature as `a₀ + a₁ d + a₂ d²` in the depth `d`
    /// below the top: the quadratic through the left column's top, middle
    /// and bottom nodes, which every node must match (to 1e-9 of the
    /// field's scale).
    fn depth_quadratic(&self, t: &ThermalSpec, mesh: &Mesh) -> Result<[f64; 3]> {
        let (nx, nz) = (mesh.nx, mesh.nz);
        let top = mesh.z_range()[1];
        let node = |i: usize, j: usize| t.initial[j * (nx + 1) + i];
        let depth = |j: usize| top - mesh.zs[j];
        // Lagrange through (d_a, d_b, d_c): the top, middle and bottom nodes.
        let (ja, jb, jc) = (nz, nz / 2, 0);
        let [da, db, dc] = [depth(ja), depth(jb), depth(jc)];
        let [ta, tb, tc] = [node(0, ja), node(0, jb), node(0, jc)];
        let coefficients = if jb == ja || jb == jc {
            let a1 = (tc - ta) / (dc - da);
            [ta - a1 * da, a1, 0.0]
        } else {
            // Divided differences.
            let f1 = (tb - ta) / (db - da);
            let f2 = ((tc - tb) / (dc - db) - f1) / (dc - da);
            [ta - f1 * da + f2 * da * db, f1 - f2 * (da + db), f2]
        };
        let scale = t.initial.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for j in 0..=nz {
            for i in 0..=nx {
                let d = depth(j);
                let fit = coefficients[0] + d * (coefficients[1] + d * coefficients[2]);
                let v = node(i, j);
                if (v - fit).abs() > 1e-9 * scale {
                    return Err(self.err(
                        "temperature.initial",
                        format!(
                            "the conduction solution starts from a temperature uniform in x and at most quadratic in depth (\"1\" for half-space cooling); this one is {} at (x, z) = ({}, {}) where that form gives {}",
                            number(v),
                            number(mesh.xs[i]),
                            number(mesh.zs[j]),
                            number(fit)
                        ),
                    ));
                }
            }
        }
        Ok(coefficients)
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

    /// Topography relaxation ([`TopographyRelaxation`]): a free-surface top
    /// whose initial topography is the cosine of the table, gravity straight
    /// down, horizontal layers (`everywhere` and `layer` shapes) of
    /// incompressible viscous materials of one density, a no-slip or
    /// free-slip base, and sides where the cosine's flow meets them: free
    /// slip at a crest or trough (`v_x ∝ sin k(x − x_c)` vanishes there) or
    /// periodic over whole wavelengths. The relaxation time is
    /// [`relaxation_rate`]'s for the column. Warns of a layer face inside an
    /// element row: the elements it crosses mix both viscosities.
    fn topography_relaxation(&mut self, [amplitude, wavelength, crest]: [f64; 3], s: Sections) -> Result<Analytic> {
        let Sections {
            boundary,
            mesh,
            materials,
            regions,
            gravity,
            topography,
            ..
        } = s;
        let wavelength = self.positive("analytic.wavelength", wavelength, "the wavelength")?;
        let crest = self.finite("analytic.crest", crest)?;
        if !amplitude.is_finite() || amplitude == 0.0 {
            return Err(self.err(
                "analytic.amplitude",
                format!("the amplitude must be finite and not zero, got {amplitude}"),
            ));
        }
        let g = -gravity[1];
        if g <= 0.0 || gravity[0] != 0.0 {
            return Err(self.err(
                "physics.gravity",
                "the topography_relaxation solution needs gravity straight down",
            ));
        }
        let (SideCondition::FreeSurface, Some(initial)) = (boundary.top, topography) else {
            return Err(self.err(
                "analytic",
                "the topography_relaxation solution needs a free-surface top with an initial topography: top = { type = \"free_surface\", topography = \"…\" }",
            ));
        };
        let k = 2.0 * std::f64::consts::PI / wavelength;
        for (&x, &h) in mesh.xs.iter().zip(initial) {
            let cosine = amplitude * (k * (x - crest)).cos();
            if (h - cosine).abs() > 1e-9 * amplitude.abs() {
                return Err(self.err(
                    "boundary.top.topography",
                    format!(
                        "the topography_relaxation solution starts from amplitude · cos(2π(x − crest)/wavelength) ({amplitude}, {wavelength}, {crest}); the initial topography is {} at x = {} where that gives {}",
                        number(h),
                        number(x),
                        number(cosine)
                    ),
                ));
            }
        }
        let base = match boundary.bottom {
            SideCondition::NoSlip => ColumnBase::NoSlip,
            SideCondition::FreeSlip => ColumnBase::FreeSlip,
            _ => {
                return Err(self.err(
                    "boundary.bottom",
                    "the topography_relaxation solution needs a no_slip or free_slip base",
                ));
            }
        };
        let [x0, x1] = mesh.x_range();
        let whole = |n: f64| (n - n.round()).abs() < 1e-9;
        let fits = if boundary.periodic_x() {
            whole((x1 - x0) / wavelength)
        } else {
            boundary.left == SideCondition::FreeSlip
                && boundary.right == SideCondition::FreeSlip
                && whole(2.0 * (x0 - crest) / wavelength)
                && whole(2.0 * (x1 - crest) / wavelength)
        };
        if !fits {
            return Err(self.err(
                "boundary",
                "the topography_relaxation solution is one cosine mode: the sides must be free_slip at a crest or trough of the cosine, or periodic over whole wavelengths",
            ));
        }
        // The column, bottom first: the intervals between the layer faces.
        let [z0, z1] = mesh.z_range();
        let mut faces = vec![z0, z1];
        for (i, r) in regions.iter().enumerate() {
            match r.shape {
                Shape::Everywhere => {}
                Shape::Layer { z } => faces.extend(z.iter().copied().filter(|f| *f > z0 && *f < z1)),
                _ => {
                    return Err(self.err(
                        &format!("geometry.{i}.shape"),
                        "the topography_relaxation solution needs horizontal layers (shape = \"everywhere\" or \"layer\")",
                    ));
                }
            }
            if r.initial_stress.is_some() {
                return Err(self.err(
                    &format!("geometry.{i}.stress"),
                    "the topography_relaxation solution starts from rest: remove the initial stress",
                ));
            }
        }
        faces.sort_by(f64::total_cmp);
        faces.dedup();
        let x_mid = 0.5 * (x0 + x1);
        let mut layers = Vec::new();
        let mut density = None;
        for pair in faces.windows(2) {
            let Some(m) = material_at(regions, x_mid, 0.5 * (pair[0] + pair[1])) else {
                return Err(self.err(
                    "geometry",
                    format!(
                        "the topography_relaxation solution needs material through the whole column; none between z = {} and {}",
                        pair[0], pair[1]
                    ),
                ));
            };
            let m = &materials[m as usize];
            if m.shear_modulus.is_some()
                || m.bulk_modulus.is_some()
                || m.bulk_viscosity.is_some()
                || m.viscosity_law.is_some()
            {
                return Err(self.err(
                    &format!("materials.{}", m.name),
                    "the topography_relaxation solution is for incompressible viscous layers of constant viscosity: no shear_modulus, bulk_modulus, bulk_viscosity or viscosity_law",
                ));
            }
            if density.is_some_and(|d| d != m.density) {
                return Err(self.err(
                    &format!("materials.{}.density", m.name),
                    "the topography_relaxation solution needs one density through the column (a density jump inside it is a second relaxing interface)",
                ));
            }
            density = Some(m.density);
            layers.push(ViscousLayer {
                thickness: pair[1] - pair[0],
                viscosity: m.viscosity,
            });
        }
        let density = density.unwrap_or(0.0);
        if density <= 0.0 {
            return Err(self.err(
                "materials",
                "the topography_relaxation solution needs a positive density: the surface's weight drives the flow",
            ));
        }
        let dz = mesh.height() / mesh.nz as f64;
        let inside: Vec<String> = faces[1..faces.len() - 1]
            .iter()
            .filter(|f| !whole((**f - z0) / dz))
            .map(|f| format!("z = {f}"))
            .collect();
        if !inside.is_empty() {
            self.warnings.push(format!(
                "topography_relaxation: the layer faces at {} lie inside element rows; the elements they cross mix both viscosities (put the faces on element edges for the comparison)",
                inside.join(", ")
            ));
        }
        let rate = relaxation_rate(k, &layers, density * g, base);
        Ok(Analytic::TopographyRelaxation(TopographyRelaxation {
            amplitude,
            wavelength,
            crest,
            relaxation_time: 1.0 / rate,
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
