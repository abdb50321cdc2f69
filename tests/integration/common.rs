use std::path::{Path, PathBuf};

use vepic::scene::Scene;
use vepic::{Model, StepReport};

/// `vepic run compression-viscous.toml` arguments under which the top wall
/// (V = 1) reaches the base at t = 1: with dt = 0.3 the fourth step would
/// close the box, and that step fails.
pub const CLOSING_BOX: [&str; 10] = [
    "--until",
    "2.0",
    "--set",
    "mesh.nx=4",
    "--set",
    "mesh.nz=4",
    "--set",
    "time.dt_max=0.3",
    "--set",
    "time.courant=100",
];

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
