//! Self-convergence

use super::*;

/// The velocity of each solve at the nodes of the coarsest mesh (every
/// `refine`-th node line of this one), keyed by the time of the
/// configuration solved.
pub(super) fn coarse_velocities(name: &str, doc: &DocumentMut, set: &[String], refine: usize) -> Vec<(f64, Vec<f64>)> {
    let scene = Scene::from_text(&scene_path(name), &doc.to_string(), set).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut model = Model::new(scene.spec).expect("model");
    let mut out = Vec::new();
    while !model.finished() {
        let t = model.time();
        model.step().unwrap_or_else(|e| panic!("{name}: {e}"));
        let mesh = model.mesh();
        let v = &model.solution().velocity;
        let mut sample = Vec::new();
        for j in (0..=mesh.nz).step_by(refine) {
            for i in (0..=mesh.nx).step_by(refine) {
                let n = mesh.node(i, j);
                sample.extend_from_slice(&v[2 * n..2 * n + 2]);
            }
        }
        out.push((t, sample));
    }
    out
}

/// The scene at `nx × nz` with steps of `dt`, and at twice and four times
/// the resolution with half and a quarter of the step, `steps` coarse steps
/// long: `e_1 = |u_h − u_{h/2}|`, `e_2 = |u_{h/2} − u_{h/4}|` in the
/// discrete L2 norm over the coarse nodes at the last coarse solve,
/// relative to `|u_{h/4}|`, and the observed order `p = log2(e_1/e_2)`.
/// `radius` replaces the radius of the scene's one circle.
pub(super) fn self_convergence(c: &Case, nx: usize, nz: usize, dt: f64, radius: Option<f64>) -> (f64, [f64; 2]) {
    let mut doc = prepared(c.scene);
    if let Some(r) = radius {
        let circles = doc["geometry"].as_array_of_tables_mut().expect("[[geometry]]");
        let mut circles = circles
            .iter_mut()
            .filter(|g| g.get("shape").and_then(Item::as_str) == Some("circle"));
        let circle = circles.next().expect("a circle");
        assert!(circles.next().is_none(), "{}: more than one circle", c.scene);
        circle["radius"] = Item::Value(r.into());
    }
    let end = c.steps as f64 * dt;
    let runs: Vec<Vec<(f64, Vec<f64>)>> = [1usize, 2, 4]
        .iter()
        .map(|&r| {
            let mut set: Vec<String> = c.set.iter().map(|s| s.to_string()).collect();
            set.push(format!("mesh.nx={}", nx * r));
            set.push(format!("mesh.nz={}", nz * r));
            set.push(format!("time.dt_max={}", dt / r as f64));
            set.push(format!("time.end={end}"));
            coarse_velocities(c.scene, &doc, &set, r)
        })
        .collect();
    let t = runs[0].last().expect("a step").0;
    let at = |run: &[(f64, Vec<f64>)]| -> Vec<f64> {
        run.iter()
            .find(|(s, _)| (s - t).abs() <= 1e-9 * end)
            .unwrap_or_else(|| panic!("{}: no solve at t = {t} (the steps are not the given dt)", c.scene))
            .1
            .clone()
    };
    let u: Vec<Vec<f64>> = runs.iter().map(|r| at(r)).collect();
    let norm = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    let scale = norm(&u[2], &vec![0.0; u[2].len()]);
    let e = [norm(&u[0], &u[1]) / scale, norm(&u[1], &u[2]) / scale];
    ((e[0] / e[1]).log2(), e)
}
