use std::path::{Path, PathBuf};

use vepic::probe::AnalyticError;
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

/// Waits until the run `child` has written three steps to `csv` (the header
/// and three rows; within 60 s, and without ending by itself), then asks it
/// to stop with SIGTERM.
pub fn terminate_after_three_steps(child: &mut std::process::Child, csv: &Path) {
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(csv).map_or(0, |t| t.lines().count()) < 4 {
        assert!(t0.elapsed().as_secs() < 60, "the run took no steps");
        assert!(child.try_wait().unwrap().is_none(), "the run ended by itself");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
}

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

/// Largest relative difference of any probe at any step between two runs
/// of the same steps.
pub fn probe_difference(a: &[StepReport], b: &[StepReport]) -> f64 {
    assert_eq!(a.len(), b.len(), "the same steps");
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(b) {
        for (u, v) in x.probes.iter().zip(&y.probes) {
            worst = worst.max((u - v).abs() / v.abs().max(1e-300));
        }
    }
    worst
}

/// Max over the run of |probe − analytic| / |analytic| for probe `k`
/// ([`AnalyticError::max_relative`]).
pub fn max_relative_error(reports: &[StepReport], k: usize) -> f64 {
    relative_error(reports.iter(), k)
}

/// [`max_relative_error`] over some of the reports. A probe that misses a
/// zero analytic value has no relative error: that fails the test.
pub fn relative_error<'a>(reports: impl Iterator<Item = &'a StepReport>, k: usize) -> f64 {
    let e: AnalyticError = reports
        .filter_map(|r| r.analytic[k].map(|a| (r.probes[k], a)))
        .collect();
    assert_eq!(
        e.undefined_relative(),
        0,
        "probe {k} misses a zero analytic value: its relative error is undefined"
    );
    e.max_relative()
}

/// Runs a scene to its end with the step of step k capped at `steps(dt_e, k)`
/// (`dt_e` the scene's elastic step), calling `each` after every step.
pub fn run_with_steps(
    name: &str,
    overrides: &[&str],
    steps: impl Fn(f64, usize) -> f64,
    mut each: impl FnMut(&Model, &StepReport),
) -> Vec<StepReport> {
    let scene = load(name, overrides);
    let mut model = Model::new(scene.spec).expect("model");
    let dt_e = model.elastic().expect("elastic").dt_e;
    let mut reports = Vec::new();
    let mut k = 0;
    while !model.finished() {
        model.set_dt_max(Some(steps(dt_e, k))).expect("a positive step");
        let r = model.step().unwrap_or_else(|e| panic!("{name}: {e}"));
        each(&model, &r);
        reports.push(r);
        k += 1;
    }
    reports
}

/// A step that halves and doubles: dt_e, dt_e/2, dt_e/4, dt_e/2, dt_e, …
pub fn changing_step(dt_e: f64, k: usize) -> f64 {
    dt_e * [1.0, 0.5, 0.25, 0.5][k % 4]
}

/// Loads scene `text` as file `file` with `overrides`, expecting a refusal:
/// the error's (line, field, message), its file checked to be `file`.
pub fn scene_error(file: &str, text: &str, overrides: &[&str]) -> (Option<usize>, Option<String>, String) {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match Scene::from_text(Path::new(file), text, &o) {
        Ok(_) => panic!("accepted:\n{text}\n{overrides:?}"),
        Err(vepic::Error::Scene { location, message }) => {
            assert_eq!(location.file, Path::new(file));
            (location.line, location.field, message)
        }
        Err(e) => panic!("not a scene error: {e}"),
    }
}

/// The 1-based line of `text` holding `needle`.
pub fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect("needle") + 1
}
