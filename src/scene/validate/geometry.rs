//! Geometry: the `[[geometry]]` entries as regions of defined materials,
//! and the trial swarm on which every entry must own particles.

use crate::error::Result;
use crate::geometry::{Region, Shape};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::swarm::Swarm;

use super::{Index, Validator};
use crate::scene::file::{GeometryFile, ParticlesFile};

impl Validator<'_> {
    pub(super) fn regions(
        &self,
        geometry: &[GeometryFile],
        index: &Index,
        materials: &[Material],
    ) -> Result<Vec<Region>> {
        if geometry.is_empty() {
            return Err(self.err(
                "geometry",
                "the scene assigns no material: add at least one [[geometry]] entry",
            ));
        }
        geometry
            .iter()
            .enumerate()
            .map(|(k, g)| self.region(&format!("geometry.{k}"), g, index, materials))
            .collect()
    }

    /// The trial swarm: the starting particles, every one of which gets a
    /// material, and every geometry entry owns some.
    pub(super) fn trial_swarm(&self, mesh: &Mesh, regions: &[Region], p: &ParticlesFile) -> Result<Swarm> {
        let swarm = Swarm::regular(mesh, p.per_cell.get(), p.jitter.get(), p.seed);
        let mut owned = vec![0usize; regions.len()];
        for q in 0..swarm.len() {
            match regions.iter().rposition(|r| r.shape.contains(swarm.x[q], swarm.z[q])) {
                Some(k) => owned[k] += 1,
                None => {
                    return Err(self.err(
                        "geometry",
                        format!(
                            "no geometry entry covers the point ({:.4e}, {:.4e}); start with shape = \"everywhere\" or a layer covering the box",
                            swarm.x[q], swarm.z[q]
                        ),
                    ));
                }
            }
        }
        if let Some(k) = owned.iter().position(|&c| c == 0) {
            return Err(self.err(
                &format!("geometry.{k}"),
                "this entry assigns its material to no particle (it lies outside the box, is too small for the resolution, or later entries cover it)",
            ));
        }
        Ok(swarm)
    }

    /// A geometry entry: a valid shape of a defined material, an initial
    /// stress only on an elastic material.
    fn region(&self, base: &str, g: &GeometryFile, index: &Index, materials: &[Material]) -> Result<Region> {
        let (material, shape) = self.shape(base, g)?;
        let Some(&m) = index.get(material) else {
            let known: Vec<&str> = index.keys().map(String::as_str).collect();
            return Err(self.err(
                &format!("{base}.material"),
                format!("unknown material `{material}`; the scene defines: {}", known.join(", ")),
            ));
        };
        let initial_stress = match g.stress() {
            Some(st) => {
                self.finite(&format!("{base}.stress"), st[0])?;
                self.finite(&format!("{base}.stress"), st[1])?;
                if materials[m as usize].shear_modulus.is_none() {
                    return Err(self.err(
                        &format!("{base}.stress"),
                        format!("material `{material}` has no shear modulus, so it keeps no stress: an initial stress needs an elastic material"),
                    ));
                }
                Some(st)
            }
            None => None,
        };
        Ok(Region {
            shape,
            material: m,
            initial_stress,
        })
    }

    /// A geometry entry's shape: finite coordinates, increasing ranges, a
    /// positive radius and wavelength, a polygon of 3 vertices or more with an
    /// area, a band of positive width along a segment of positive length.
    fn shape<'g>(&self, base: &str, g: &'g GeometryFile) -> Result<(&'g str, Shape)> {
        Ok(match g {
            GeometryFile::Everywhere { material, .. } => (material, Shape::Everywhere),
            GeometryFile::Layer { material, z, .. } => (
                material,
                Shape::Layer {
                    z: self.range(&format!("{base}.z"), *z)?,
                },
            ),
            GeometryFile::Rectangle { material, x, z, .. } => (
                material,
                Shape::Rectangle {
                    x: self.range(&format!("{base}.x"), *x)?,
                    z: self.range(&format!("{base}.z"), *z)?,
                },
            ),
            GeometryFile::Circle {
                material,
                centre,
                radius,
                ..
            } => {
                self.finite(&format!("{base}.centre"), centre[0])?;
                self.finite(&format!("{base}.centre"), centre[1])?;
                (
                    material,
                    Shape::Circle {
                        centre: *centre,
                        radius: self.positive(&format!("{base}.radius"), *radius, "the radius")?,
                    },
                )
            }
            GeometryFile::Polygon { material, vertices, .. } => {
                if vertices.len() < 3 {
                    return Err(self.err(&format!("{base}.vertices"), "a polygon needs at least 3 vertices"));
                }
                for v in vertices {
                    self.finite(&format!("{base}.vertices"), v[0])?;
                    self.finite(&format!("{base}.vertices"), v[1])?;
                }
                let shape = Shape::Polygon {
                    vertices: vertices.clone(),
                };
                if shape.area().unwrap_or(0.0) <= 0.0 {
                    return Err(self.err(&format!("{base}.vertices"), "the polygon has zero area"));
                }
                (material, shape)
            }
            GeometryFile::Band {
                material,
                from,
                to,
                width,
                ..
            } => {
                for (field, p) in [("from", from), ("to", to)] {
                    self.finite(&format!("{base}.{field}"), p[0])?;
                    self.finite(&format!("{base}.{field}"), p[1])?;
                }
                if from == to {
                    return Err(self.err(
                        &format!("{base}.to"),
                        "the band's ends coincide: a band needs a segment of positive length",
                    ));
                }
                (
                    material,
                    Shape::Band {
                        from: *from,
                        to: *to,
                        width: self.positive(&format!("{base}.width"), *width, "the width")?,
                    },
                )
            }
            GeometryFile::BelowCosine {
                material,
                z0,
                amplitude,
                wavelength,
                ..
            } => (
                material,
                Shape::BelowCosine {
                    z0: self.finite(&format!("{base}.z0"), *z0)?,
                    amplitude: self.finite(&format!("{base}.amplitude"), *amplitude)?,
                    wavelength: self.positive(&format!("{base}.wavelength"), *wavelength, "the wavelength")?,
                },
            ),
        })
    }
}
