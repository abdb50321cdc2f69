//! κ = 0: temperature carried by the flow

use super::*;

/// The scene with a passive temperature (κ = 0, no heating; no buoyancy
/// where the scene has none, its own where it has) started from `initial`
/// (where given) and a temperature probe on each tracer: the largest change
/// of a tracer's temperature over the steps.
pub(super) fn carried_difference(c: &Case, initial: Option<&str>, tracers: &[[f64; 2]]) -> (f64, String) {
    let mut doc = prepared(c.scene);
    if doc.get("temperature").is_none() {
        let mut t = toml_edit::Table::new();
        t.insert("initial", Item::Value(initial.expect("an initial temperature").into()));
        t.insert("expansivity", Item::Value(0.0.into()));
        doc.insert("temperature", Item::Table(t));
    } else if let Some(f) = initial {
        doc["temperature"]["initial"] = Item::Value(f.into());
    }
    doc["temperature"]["diffusivity"] = Item::Value(0.0.into());
    doc["temperature"]
        .as_table_like_mut()
        .expect("[temperature]")
        .remove("heating");
    if doc.get("probes").is_none() {
        doc.insert("probes", Item::ArrayOfTables(toml_edit::ArrayOfTables::new()));
    }
    let probes = doc["probes"].as_array_of_tables_mut().expect("[[probes]]");
    let first = probes.len();
    for (k, &tr) in tracers.iter().enumerate() {
        let mut p = toml_edit::Table::new();
        p.insert("name", Item::Value(format!("carried_{k}").into()));
        p.insert("quantity", Item::Value("temperature".into()));
        p.insert("tracer", pair_value(tr));
        probes.push(p);
    }
    let (_, r) = run_document(c.scene, &doc, c.set, c.steps);
    assert_eq!(r.len(), c.steps, "{}: the scene ended early", c.scene);
    // The first output is before the first advection: the tracers'
    // starting temperatures.
    let mut worst = (0.0_f64, String::new());
    for rep in &r {
        for k in 0..tracers.len() {
            let d = (rep.probes[first + k] - r[0].probes[first + k]).abs();
            if d > worst.0 || worst.1.is_empty() {
                worst = (d, format!("carried_{k}"));
            }
        }
    }
    worst
}
