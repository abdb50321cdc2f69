//! Painting materials on the running model: a brush along a path, a band
//! along a segment, a rectangle ([`Stroke`]); [`Model::paint`] gives every
//! particle inside the stroke a material of the scene's table.
//!
//! A painted particle starts as a fresh particle of its new material, as if
//! the scene had laid it there:
//!
//! ```text
//!   stored deviatoric stress τ_xx, τ_xz   0     the stress is the memory of the old material's strain
//!                                               (eq. 10): the new material has not been strained
//!   plastic strain, plastic fraction      0     likewise its damage and its yield state
//!   yield scale λ                         1     not yielding, until the next solve says otherwise
//!   stored pressure p (bulk elasticity)   kept  the pressure is the mean stress the surroundings
//!                                               hold the point at; zero would be a particle
//!                                               expanding against them (eq. 15)
//!   spin W_xz                             kept  the flow's rotation at the point, not the material's
//!   temperature                           kept  a nodal field, not carried by the particles
//! ```
//!
//! A particle that already has the painted material is left as it is: a
//! stroke changes only what it changes. Every material of the table was in
//! the scene the model was built from, so its terms (stress history,
//! pressure history, yield) are modelled; the check is kept so that a
//! material needing a history the particles lack is refused, not half
//! applied. The edit acts from the next step: the coefficient table and the
//! particles' viscosities are rebuilt at once, and no extrapolation of
//! velocity or pressure reaches back across it.

use super::{IntegrationPoints, Model};
use crate::error::{Error, Result};
use crate::geometry::Shape;
use crate::rheology::Terms;

/// One edit of the model's materials, in model coordinates `(x, z)`.
#[derive(Clone, Debug, PartialEq)]
pub enum Stroke {
    /// A brush of radius `radius` dragged along `path`: the points within
    /// `radius` of the path (a disc at each point, a band `2 radius` wide
    /// between consecutive points).
    Brush { path: Vec<[f64; 2]>, radius: f64 },
    /// A band of width `width` along the segment `from → to`, flat ends
    /// (a fault, a weak zone, a dyke).
    Line { from: [f64; 2], to: [f64; 2], width: f64 },
    /// The rectangle with corners `a` and `b` (in any order).
    Rectangle { a: [f64; 2], b: [f64; 2] },
}

/// What one [`Model::paint`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PaintReport {
    /// Particles inside the stroke.
    pub inside: usize,
    /// Of those, the particles whose material changed (the rest had it already).
    pub changed: usize,
}

impl Stroke {
    /// The stroke as scene shapes, whose union it is: a brush is a disc at
    /// each point and a band between consecutive points (the points within
    /// `radius` of a segment are those within `radius` of an end or in the
    /// band across it), a line one band, a rectangle one rectangle. A scene
    /// that appends these shapes lays out the same particles as the stroke
    /// paints ([`crate::scene::save`]).
    pub fn shapes(&self) -> Vec<Shape> {
        match self {
            Stroke::Brush { path, radius } => {
                let mut shapes: Vec<Shape> = path
                    .iter()
                    .map(|&centre| Shape::Circle {
                        centre,
                        radius: *radius,
                    })
                    .collect();
                shapes.extend(path.windows(2).filter(|w| w[0] != w[1]).map(|w| Shape::Band {
                    from: w[0],
                    to: w[1],
                    width: 2.0 * radius,
                }));
                shapes
            }
            Stroke::Line { from, to, width } => vec![Shape::Band {
                from: *from,
                to: *to,
                width: *width,
            }],
            Stroke::Rectangle { a, b } => vec![Shape::Rectangle {
                x: [a[0].min(b[0]), a[0].max(b[0])],
                z: [a[1].min(b[1]), a[1].max(b[1])],
            }],
        }
    }

    /// Whether `(x, z)` lies in the stroke (boundaries included).
    pub fn contains(&self, x: f64, z: f64) -> bool {
        self.shapes().iter().any(|s| s.contains(x, z))
    }

    /// The stroke's bounding box `([x_min, x_max], [z_min, z_max])`.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let (points, pad): (Vec<[f64; 2]>, f64) = match self {
            Stroke::Brush { path, radius } => (path.clone(), *radius),
            Stroke::Line { from, to, width } => (vec![*from, *to], 0.5 * width),
            Stroke::Rectangle { a, b } => (vec![*a, *b], 0.0),
        };
        let mut x = [f64::INFINITY, f64::NEG_INFINITY];
        let mut z = x;
        for [px, pz] in points {
            (x[0], x[1]) = (x[0].min(px - pad), x[1].max(px + pad));
            (z[0], z[1]) = (z[0].min(pz - pad), z[1].max(pz + pad));
        }
        (x, z)
    }

    /// What is wrong with the stroke's own numbers, if anything: finite
    /// coordinates, a brush with a point and a positive radius, a line of
    /// positive length and width, a rectangle of positive area.
    pub fn check(&self) -> std::result::Result<(), String> {
        let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
        let positive = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("the {what} must be positive and finite, not {v}"))
            }
        };
        match self {
            Stroke::Brush { path, radius } => {
                if path.is_empty() {
                    return Err("a brush stroke needs at least one point".into());
                }
                if !path.iter().all(finite) {
                    return Err("the brush's points must be finite".into());
                }
                positive(*radius, "brush radius")
            }
            Stroke::Line { from, to, width } => {
                if !(finite(from) && finite(to)) {
                    return Err("the line's ends must be finite".into());
                }
                if from == to {
                    return Err("the line's ends coincide: a band needs a direction".into());
                }
                positive(*width, "line width")
            }
            Stroke::Rectangle { a, b } => {
                if !(finite(a) && finite(b)) {
                    return Err("the rectangle's corners must be finite".into());
                }
                if a[0] == b[0] || a[1] == b[1] {
                    return Err("the rectangle has zero area".into());
                }
                Ok(())
            }
        }
    }

    /// One line saying what and where, for the log and the recordings.
    pub fn describe(&self) -> String {
        let n = |v: f64| {
            if v == 0.0 || (1e-3..1e4).contains(&v.abs()) {
                format!("{:.4}", v)
            } else {
                format!("{v:.3e}")
            }
        };
        match self {
            Stroke::Brush { path, radius } => {
                let (x, z) = self.bounds();
                format!(
                    "brush of radius {} along {} points within x in [{}, {}], z in [{}, {}]",
                    n(*radius),
                    path.len(),
                    n(x[0]),
                    n(x[1]),
                    n(z[0]),
                    n(z[1])
                )
            }
            Stroke::Line { from, to, width } => format!(
                "band {} wide from ({}, {}) to ({}, {})",
                n(*width),
                n(from[0]),
                n(from[1]),
                n(to[0]),
                n(to[1])
            ),
            Stroke::Rectangle { a, b } => format!(
                "rectangle x in [{}, {}], z in [{}, {}]",
                n(a[0].min(b[0])),
                n(a[0].max(b[0])),
                n(a[1].min(b[1])),
                n(a[1].max(b[1]))
            ),
        }
    }
}

impl Model {
    /// Gives every particle inside `stroke` the material `material` (an
    /// index into [`Model::materials`]), as a fresh particle of it (module
    /// docs), and keeps the coefficient table and the particles'
    /// viscosities consistent, so the edit acts from the next step.
    ///
    /// Refused, with the model unchanged: a material outside the table; one
    /// needing a history the particles do not carry; a scene integrated at
    /// fixed Gauss points (one material, nothing carried, so nothing to
    /// paint); a stroke with bad numbers ([`Stroke::check`]); a stroke
    /// wholly outside the box.
    pub fn paint(&mut self, stroke: &Stroke, material: usize) -> Result<PaintReport> {
        let bad = |message: String| Err(Error::Parameter(message));
        let Some(m) = self.materials.get(material) else {
            return bad(format!(
                "there is no material {material} ({} in the scene)",
                self.materials.len()
            ));
        };
        let name = &m.name;
        if self.integration == IntegrationPoints::Gauss {
            return bad(format!(
                "the scene is integrated at fixed Gauss points (one material, nothing carried): there are no \
                 particles to carry `{name}`"
            ));
        }
        let needs = Terms::from_materials(std::slice::from_ref(m));
        let h = &self.swarm.history;
        for (need, has, what) in [
            (
                needs.elastic,
                h.has_stress(),
                "a shear modulus, and the model was built without elasticity",
            ),
            (
                needs.bulk_elastic,
                h.has_pressure(),
                "a bulk modulus, and the model was built without a pressure history",
            ),
            (
                needs.plastic,
                h.has_plastic(),
                "a yield law, and the model was built without plasticity",
            ),
        ] {
            if need && !has {
                return bad(format!("`{name}` has {what}: that needs a new model"));
            }
        }
        stroke.check().map_err(Error::Parameter)?;
        let (sx, sz) = stroke.bounds();
        let ([bx0, bx1], [bz0, bz1]) = (self.mesh.x_range(), self.mesh.z_range());
        if sx[1] < bx0 || sx[0] > bx1 || sz[1] < bz0 || sz[0] > bz1 {
            return bad(format!(
                "the stroke (x in [{:.4e}, {:.4e}], z in [{:.4e}, {:.4e}]) lies wholly outside the box (x in \
                 [{bx0:.4e}, {bx1:.4e}], z in [{bz0:.4e}, {bz1:.4e}])",
                sx[0], sx[1], sz[0], sz[1]
            ));
        }
        let shapes = stroke.shapes();
        let index = material as u16;
        let mut report = PaintReport::default();
        let swarm = &mut self.swarm;
        for p in 0..swarm.len() {
            let (x, z) = (swarm.x[p], swarm.z[p]);
            if !shapes.iter().any(|s| s.contains(x, z)) {
                continue;
            }
            report.inside += 1;
            if swarm.material[p] == index {
                continue;
            }
            report.changed += 1;
            swarm.material[p] = index;
            let h = &mut swarm.history;
            if h.has_stress() {
                (h.tau_xx[p], h.tau_xz[p]) = (0.0, 0.0);
            }
            if h.has_plastic() {
                (h.plastic_strain[p], h.plastic_fraction[p]) = (0.0, 0.0);
            }
            if let Some(l) = self.yield_scale.get_mut(p) {
                *l = 1.0;
            }
        }
        if report.changed > 0 {
            self.materials_changed();
        }
        Ok(report)
    }
}
