use std::path::{Path, PathBuf};

use vepic::scene::Scene;
use vepic::{Model, StepReport};

pub fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)
}

pub fn load(name: &str, overrides: &[&str]) -> Scene {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::load(&scene_path(name), &o).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs a scene to its end, returning every step's report.
pub fn run(name: &str, overrides: &[&str]) -> (Model, Vec<StepReport>) {
    let scene = load(name, overrides);
    let mut model = Model::new(scene.spec).expect("model");
    let mut reports = Vec::new();
    while !model.finished() {
        reports.push(model.step().unwrap_or_else(|e| panic!("{name}: {e}")));
    }
    (model, reports)
}

/// Max over the run of |probe − analytic| / |analytic| for probe `k`.
pub fn max_relative_error(reports: &[StepReport], k: usize) -> f64 {
    reports
        .iter()
        .filter_map(|r| r.analytic[k].map(|a| (r.probes[k] - a).abs() / a.abs()))
        .fold(0.0, f64::max)
}
