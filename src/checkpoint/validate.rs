//! The checks of a checkpoint's content that need no scene.

use super::{MAX_STEP, Meta, ModelState, history_columns};

/// The content checks of a checkpoint that need no scene (those that do are
/// the model's, `Model::restore_state`): every number finite and in its
/// range, the node lines increasing, the particles inside the box. The
/// message names the entry.
pub(super) fn validate(meta: &Meta, s: &ModelState) -> std::result::Result<(), String> {
    let scalar = |name: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(format!("meta.toml: `{name}` = {v} is not a finite number ≥ 0"))
        }
    };
    scalar("time", meta.time)?;
    scalar("last_max_speed", meta.last_max_speed)?;
    scalar("stabilization_dt", meta.stabilization_dt)?;
    scalar("rate_reference", meta.rate_reference)?;
    scalar("factor_state.energy_reference", meta.factor_state.energy_reference)?;
    if meta.step > MAX_STEP {
        return Err(format!(
            "meta.toml: `step` = {} is beyond any run (at most 2^53)",
            meta.step
        ));
    }
    if let Some(t) = meta.until
        && !(t.is_finite() && t > 0.0)
    {
        return Err(format!("meta.toml: `until` = {t} is not a positive time"));
    }
    if let Some(t) = meta.velocity_history_time
        && !t.is_finite()
    {
        return Err(format!("meta.toml: `velocity_history_time` = {t} is not finite"));
    }
    if let Some(t) = meta.steady_last_time
        && !t.is_finite()
    {
        return Err(format!("meta.toml: `steady_last_time` = {t} is not finite"));
    }
    let finite = |name: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(k) => Err(format!("`{name}` has {} at entry {k}", v[k])),
    };
    let w = &s.swarm;
    let mut arrays: Vec<(String, &[f64])> = vec![
        ("mesh/xs".into(), &s.xs),
        ("mesh/zs".into(), &s.zs),
        ("particles/x".into(), &w.x),
        ("particles/z".into(), &w.z),
        ("particles/weight".into(), &w.weight),
        ("particles/xi".into(), &w.xi),
        ("particles/eta".into(), &w.eta),
        ("solution/velocity".into(), &s.solution.velocity),
        ("solution/pressure".into(), &s.solution.pressure),
        ("previous_solution/velocity".into(), &s.previous_solution.velocity),
        ("previous_solution/pressure".into(), &s.previous_solution.pressure),
        ("state/yield_scale".into(), &s.yield_scale),
        ("state/topography".into(), &s.topography),
        ("state/steady_last".into(), &s.steady_last),
        ("solver/factored_matrix".into(), &s.factored_matrix),
    ];
    for (name, col) in history_columns(&w.history) {
        arrays.push((format!("particles/{name}"), col));
    }
    if let Some((_, v)) = &s.velocity_history {
        arrays.push(("state/velocity_history".into(), v));
    }
    if let Some((dt, h)) = &s.topography_previous {
        if !(dt.is_finite() && *dt > 0.0) {
            return Err(format!(
                "meta.toml: `topography_previous_dt` = {dt} is not a positive step"
            ));
        }
        arrays.push(("state/topography_previous".into(), h));
    }
    for (_, p) in &s.pressure_history.points {
        arrays.push(("state/pressure_history".into(), p));
    }
    if let Some(t) = &s.temperature {
        arrays.push(("nodes/temperature".into(), t));
    }
    for (name, v) in &arrays {
        finite(name, v)?;
    }
    if let Some(k) = s.tracers.iter().position(|t| !(t.x.is_finite() && t.z.is_finite())) {
        return Err(format!("`tracers/x`, `tracers/z`: tracer {k} is not at a finite point"));
    }
    for (name, lines) in [("mesh/xs", &s.xs), ("mesh/zs", &s.zs)] {
        if lines.len() < 2 || lines.windows(2).any(|p| p[1] <= p[0]) {
            return Err(format!("`{name}` is not an increasing sequence of node lines"));
        }
    }
    // The particles of a step's end lie in the box (those that leave it
    // are removed); a millionth of its size allows for rounding on a wall.
    for (name, col, lines) in [("particles/x", &w.x, &s.xs), ("particles/z", &w.z, &s.zs)] {
        let (lo, hi) = (lines[0], lines[lines.len() - 1]);
        let slack = 1e-6 * (hi - lo);
        if let Some(k) = col.iter().position(|&v| v < lo - slack || v > hi + slack) {
            return Err(format!(
                "`{name}`: particle {k} at {} lies outside the box [{lo}, {hi}]",
                col[k]
            ));
        }
    }
    // Local coordinates lie in the reference square [−1, 1]² (with the
    // same rounding slack); an integration weight is a part of its
    // element's area, so never negative and never more than the box's.
    for (name, col) in [("particles/xi", &w.xi), ("particles/eta", &w.eta)] {
        if let Some(k) = col.iter().position(|v| v.abs() > 1.0 + 1e-6) {
            return Err(format!(
                "`{name}`: particle {k} at local coordinate {} lies outside its element's [−1, 1]",
                col[k]
            ));
        }
    }
    let area = (s.xs[s.xs.len() - 1] - s.xs[0]) * (s.zs[s.zs.len() - 1] - s.zs[0]);
    if let Some(k) = w.weight.iter().position(|&v| !(0.0..=area * (1.0 + 1e-6)).contains(&v)) {
        return Err(format!(
            "`particles/weight`: particle {k} has weight {}, outside [0, {area}] (the box's area)",
            w.weight[k]
        ));
    }
    Ok(())
}
