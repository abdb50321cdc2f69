//! The yielding scenes converge their nonlinear loop: each of the first
//! steps of `lid-regimes`, `subduction-initiation`, `shear-bands` and
//! `spiegelman`, at the scene's own resolution and settings, ends with its
//! residual and its velocity change within the scene's tolerances (a step
//! accepted short of them is a defect, not a warning to live with).

use crate::common::load;
use vepic::nonlinear::NonlinearMethod;
use vepic::{Model, StepReport};

/// Runs `steps` steps of `name` with `set` and checks every one converged
/// to the scene's tolerances in at most `max_iterations` iterations; returns
/// the reports.
fn converged_steps(name: &str, set: &[&str], steps: usize, max_iterations: usize) -> Vec<StepReport> {
    let scene = load(name, set);
    let settings = scene.spec.nonlinear;
    let mut model = Model::new(scene.spec).expect("model");
    let mut reports = Vec::new();
    for _ in 0..steps {
        let r = model.step().unwrap_or_else(|e| panic!("{name}: {e}"));
        let nl = &r.nonlinear;
        eprintln!(
            "{name} step {}: {} {} iterations, residual {:.3e}, velocity change {:.3e}, {} yielding",
            r.step,
            settings.method.name(),
            nl.iterations,
            nl.residual,
            nl.velocity_change,
            nl.yielding
        );
        assert!(nl.converged, "{name} step {}: {:?}", r.step, nl.warning);
        assert!(nl.warning.is_none(), "{name} step {}: {:?}", r.step, nl.warning);
        assert!(
            nl.residual <= settings.residual_tolerance,
            "{name} step {}: residual {:e} over {:e}",
            r.step,
            nl.residual,
            settings.residual_tolerance
        );
        assert!(
            nl.velocity_change <= settings.velocity_tolerance,
            "{name} step {}: velocity change {:e} over {:e}",
            r.step,
            nl.velocity_change,
            settings.velocity_tolerance
        );
        // The residual checked last is the one the loop stopped on.
        assert_eq!(
            nl.residuals.last().copied(),
            Some(nl.residual),
            "{name} step {}",
            r.step
        );
        assert!(nl.yielding > 0, "{name} step {}: nothing yields", r.step);
        assert!(
            nl.iterations <= max_iterations,
            "{name} step {}: {} iterations",
            r.step,
            nl.iterations
        );
        reports.push(r);
    }
    reports
}

/// The lid-regime scene with Anderson(3) mixing: measured 17 iterations in
/// the first step, 6–9 in the next nine (6.6 on average over the first
/// 40), every one to 1e-4. Picard capped at 4 iterations stops short in
/// every step (residual 0.44, 0.036 and 0.035 in the first three against
/// 1e-4; 6e-4 at best over 40 steps).
#[test]
fn lid_regimes_converges_every_step() {
    let scene = load("lid-regimes.toml", &[]);
    assert!(matches!(scene.spec.nonlinear.method, NonlinearMethod::Anderson { .. }));
    converged_steps("lid-regimes.toml", &[], 10, 51);
    let old = ["solver.nonlinear_method=picard", "solver.max_nonlinear_iterations=4"];
    let mut model = Model::new(load("lid-regimes.toml", &old).spec).expect("model");
    for _ in 0..3 {
        let r = model.step().expect("a lenient scene accepts the step");
        assert!(!r.nonlinear.converged, "step {}: Picard converged in 4", r.step);
        assert!(
            r.nonlinear.residual > 1e-4,
            "step {}: {:e}",
            r.step,
            r.nonlinear.residual
        );
    }
}

/// Subduction initiation (Picard to 1e-2): measured 2–4 iterations a step
/// over the first 8 steps.
#[test]
fn subduction_initiation_converges_every_step() {
    converged_steps("subduction-initiation.toml", &[], 4, 12);
}

/// Shear bands (Picard to 1e-4): measured 10 iterations in each of its
/// two steps.
#[test]
fn shear_bands_converges_every_step() {
    converged_steps("shear-bands.toml", &[], 2, 30);
}

/// The Spiegelman case with Picard–Newton: measured 54 iterations to a
/// residual of 4.1e-13 and a velocity change below 1e-6; Anderson(5) stops
/// at 200 iterations with the velocity still changing by 2.4e-6.
#[test]
fn spiegelman_converges_with_newton() {
    let scene = load("spiegelman.toml", &[]);
    assert_eq!(scene.spec.nonlinear.method, NonlinearMethod::Newton);
    let r = converged_steps("spiegelman.toml", &[], 1, 160);
    assert!(r[0].nonlinear.iterations >= 18, "{}", r[0].nonlinear.iterations);
}
