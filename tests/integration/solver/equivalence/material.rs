//! Material equivalences: a yield law that never acts, a relaxation far
//! below the step

use super::*;

/// An edit of a scene's materials that must not change its answer (beyond
/// the bound).
#[derive(Clone, Copy, Debug)]
pub(super) enum MaterialEdit {
    /// `yield = { cohesion = 1e30 }` on the material named, or on every
    /// material without a yield law.
    NeverYield(Option<&'static str>),
    /// A shear modulus `μ = η/α` with `α = ratio · dt` on the material
    /// named, or on every one without a modulus, and `dt_e = dt` where the
    /// scene has no elasticity (with the first-order history scheme where
    /// `first_order`, the exponential default otherwise).
    FastRelaxation {
        material: Option<&'static str>,
        ratio: f64,
        dt: f64,
        first_order: bool,
    },
}

impl MaterialEdit {
    pub(super) fn apply(&self, doc: &mut DocumentMut) {
        let (name, key) = match *self {
            MaterialEdit::NeverYield(m) => (m, "yield"),
            MaterialEdit::FastRelaxation { material, .. } => (material, "shear_modulus"),
        };
        for (material, m) in doc["materials"].as_table_like_mut().expect("[materials]").iter_mut() {
            let m = m.as_table_like_mut().expect("a material");
            if name.is_some_and(|n| n != material.get()) || (name.is_none() && m.get(key).is_some()) {
                continue;
            }
            match *self {
                MaterialEdit::NeverYield(_) => {
                    let mut y = toml_edit::InlineTable::new();
                    y.insert("cohesion", 1e30.into());
                    m.insert("yield", Item::Value(Value::InlineTable(y)));
                }
                MaterialEdit::FastRelaxation { ratio, dt, .. } => {
                    let eta = number(m.get("viscosity").expect("a viscosity"));
                    m.insert("shear_modulus", Item::Value((eta / (ratio * dt)).into()));
                }
            }
        }
        if let MaterialEdit::FastRelaxation { dt, first_order, .. } = *self {
            if doc.get("elasticity").is_none() {
                let mut e = toml_edit::Table::new();
                e.insert("dt_e", Item::Value(dt.into()));
                doc.insert("elasticity", Item::Table(e));
            } else {
                assert!(!first_order, "the scheme of a visco-elastic scene is its own");
            }
            if first_order {
                doc["elasticity"]["scheme"] = Item::Value("first_order".into());
            }
        }
    }
}

/// The scene and the scene edited, `steps` steps each: the difference of
/// their probes.
pub(super) fn material_difference(c: &Case, edit: MaterialEdit) -> (f64, String) {
    let base = prepared(c.scene);
    let (base_model, a) = run_document(c.scene, &base, c.set, c.steps);
    let mut edited = base.clone();
    edit.apply(&mut edited);
    // A scene whose dt_e defaults to a fraction of its shortest relaxation
    // time keeps the dt_e it had: the edit's modulus is not to shorten it.
    if let Some(e) = base_model.elastic() {
        edited["elasticity"]["dt_e"] = Item::Value(e.dt_e.into());
    }
    let (model, b) = run_document(c.scene, &edited, c.set, c.steps);
    assert_eq!(a.len(), c.steps, "{}: the scene ended early", c.scene);
    let want: Vec<Vec<f64>> = a.iter().map(|r| r.probes.clone()).collect();
    probe_difference(&model, &b, &want)
}
