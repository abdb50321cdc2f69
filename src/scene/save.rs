//! "Save as scene": the text of a scene that reproduces a model painted
//! before its first step ([`crate::model::Stroke`], [`crate::model::Model::paint`]).
//!
//! Each stroke becomes the `[[geometry]]` entries of its shapes
//! ([`crate::model::Stroke::shapes`]), appended after the scene's own, so
//! that they override it where they overlap, in the order they were
//! painted: the particles laid out from the saved scene get the materials
//! the strokes gave them, and no initial stress (a painted particle starts
//! unstressed). Coordinates are written in Rust's shortest round-trip form,
//! so each shape reads back to the same `f64`s and contains the same
//! particles. The entries carry no `stress`: a painted particle has none.
//!
//! Not carried: the lithostatic reference column of an open-hydrostatic
//! side is built from the geometry, so a stroke across that column changes
//! it in the saved scene but not in the painted model (which keeps the
//! column it was built with).

use crate::error::{Error, Result};
use crate::geometry::Shape;
use crate::model::Stroke;
use crate::swarm::Swarm;

use super::Scene;

/// The scene's text as run ([`Scene::text`]) with the strokes, each with
/// the index of its material in the scene's table, appended as
/// `[[geometry]]` entries; a material outside the table is refused.
///
/// A scene gives every entry some particle (an entry that owns none is an
/// error, `scenes/README.md`), and painting can cover an entry wholly (a
/// weak zone painted over) or repeat one (a brush dabbed twice in one
/// place): entries, the scene's or the strokes', that own no particle of
/// the starting layout are left out. That changes no particle: each takes
/// its material from the last entry that contains it, which owns it.
pub fn with_strokes(scene: &Scene, strokes: &[(Stroke, usize)]) -> Result<String> {
    let materials = &scene.spec.materials;
    let mut shapes: Vec<(Shape, usize)> = scene
        .spec
        .regions
        .iter()
        .map(|r| (r.shape.clone(), r.material as usize))
        .collect();
    let scene_entries = shapes.len();
    for (stroke, material) in strokes {
        if *material >= materials.len() {
            return Err(Error::Parameter(format!(
                "there is no material {material} ({} in the scene)",
                materials.len()
            )));
        }
        shapes.extend(stroke.shapes().into_iter().map(|s| (s, *material)));
    }
    // The starting layout the scene's validation and the model both lay out.
    let p = &scene.spec.particles;
    let swarm = Swarm::regular(&scene.spec.mesh, p.population.target, p.jitter, p.seed);
    let mut owned = vec![false; shapes.len()];
    for q in 0..swarm.len() {
        if let Some(k) = shapes.iter().rposition(|(s, _)| s.contains(swarm.x[q], swarm.z[q])) {
            owned[k] = true;
        }
    }
    let mut text = scene.text.clone();
    if owned[..scene_entries].contains(&false) {
        let mut doc: toml_edit::DocumentMut = text
            .parse()
            .map_err(|e| Error::Parameter(format!("the scene's text does not parse: {e}")))?;
        if let Some(entries) = doc
            .get_mut("geometry")
            .and_then(toml_edit::Item::as_array_of_tables_mut)
        {
            for k in (0..scene_entries).rev().filter(|&k| !owned[k]) {
                entries.remove(k);
            }
        }
        text = doc.to_string();
    }
    let mut out = text.trim_end().to_string();
    out.push('\n');
    let mut k = scene_entries;
    for (stroke, material) in strokes {
        let name = &materials[*material].name;
        out.push_str(&format!("\n# painted: {} with {name}\n", stroke.describe()));
        let quoted = toml_edit::Value::from(name.as_str()).to_string();
        for shape in stroke.shapes() {
            if owned[k] {
                out.push_str(&geometry_entry(&shape, quoted.trim()));
            }
            k += 1;
        }
    }
    Ok(out)
}

/// One `[[geometry]]` entry of `shape` with the (quoted) material name.
fn geometry_entry(shape: &Shape, material: &str) -> String {
    let pair = |p: &[f64; 2]| format!("[{:?}, {:?}]", p[0], p[1]);
    let body = match shape {
        Shape::Everywhere => "shape = \"everywhere\"\n".to_string(),
        Shape::Layer { z } => format!("shape = \"layer\"\nz = {}\n", pair(z)),
        Shape::Rectangle { x, z } => format!("shape = \"rectangle\"\nx = {}\nz = {}\n", pair(x), pair(z)),
        Shape::Circle { centre, radius } => {
            format!("shape = \"circle\"\ncentre = {}\nradius = {radius:?}\n", pair(centre))
        }
        Shape::Polygon { vertices } => format!(
            "shape = \"polygon\"\nvertices = [{}]\n",
            vertices.iter().map(pair).collect::<Vec<_>>().join(", ")
        ),
        Shape::Band { from, to, width } => format!(
            "shape = \"band\"\nfrom = {}\nto = {}\nwidth = {width:?}\n",
            pair(from),
            pair(to)
        ),
        Shape::BelowCosine {
            z0,
            amplitude,
            wavelength,
        } => format!("shape = \"below_cosine\"\nz0 = {z0:?}\namplitude = {amplitude:?}\nwavelength = {wavelength:?}\n"),
    };
    format!("\n[[geometry]]\n{body}material = {material}\n")
}
