//! The pressure iteration's first pressure extrapolated in time
//! (`stokes::PressureHistory`, scene field `solver.extrapolate_pressure`):
//! fewer pressure iterations and passes over the factor where the flow is
//! smooth, no more than a few per cent more where the pressure is noisy,
//! and the same answers to the divergence tolerance.

use crate::common::{load, max_relative_error, probe_difference};
use vepic::model::{MaterialChange, Model, StepReport};

/// The first `n` steps of a scene, and the model after them.
fn first_steps(scene: &str, overrides: &[&str], n: usize) -> (Model, Vec<StepReport>) {
    let mut model = Model::new(load(scene, overrides).spec).expect("model");
    let reports = (0..n)
        .map(|_| model.step().unwrap_or_else(|e| panic!("{scene}: {e}")))
        .collect();
    (model, reports)
}

/// The mean element pressure (the meshes here are uniform) and its range.
fn mean_and_range(model: &Model) -> (f64, f64) {
    let p = &model.solution().pressure;
    let (lo, hi) = p
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    (p.iter().sum::<f64>() / p.len() as f64, hi - lo)
}

/// Totals of a run: pressure iterations, passes over the factor, factorisations.
fn totals(reports: &[StepReport]) -> (usize, u64, u64) {
    (
        reports.iter().map(|r| r.stokes.pressure_iterations).sum(),
        reports.iter().map(|r| r.linear.factor_passes).sum(),
        reports.iter().map(|r| r.linear.factorisations).sum(),
    )
}

/// A run's model after its steps, and their reports.
type Run = (Model, Vec<StepReport>);

/// `n` steps of a scene with the pressure extrapolated and with the last
/// pressure.
fn both_models(scene: &str, overrides: &[&str], n: usize) -> (Run, Run) {
    let with: Vec<&str> = overrides
        .iter()
        .copied()
        .chain(["solver.extrapolate_pressure=true"])
        .collect();
    let without: Vec<&str> = overrides
        .iter()
        .copied()
        .chain(["solver.extrapolate_pressure=false"])
        .collect();
    (first_steps(scene, &with, n), first_steps(scene, &without, n))
}

/// §4 viscous compression at 64² over 60 steps, a smooth flow but for the
/// elements the sample's front enters. Measured: 81 pressure iterations
/// against 122 (664 per mille), 371 passes over the factor against 563
/// (659 per mille), 5 factorisations against 6; the probes differ by
/// 1.16e-8 (both runs stop once the divergence residual is below 1e-8,
/// now mostly after one iteration, and the pressure's relative error is
/// the residual's), and the error against the analytic solution is the
/// same to seven digits. Bounds: at least a fifth fewer iterations and
/// passes, the difference within 3× the measured.
#[test]
fn extrapolated_pressure_saves_iterations_in_the_compression() {
    let ((_, a), (_, b)) = both_models("compression-viscous.toml", &[], 60);
    let ((it_a, passes_a, f_a), (it_b, passes_b, f_b)) = (totals(&a), totals(&b));
    let difference = probe_difference(&a, &b);
    let (error_a, error_b) = (max_relative_error(&a, 0), max_relative_error(&b, 0));
    println!(
        "compression 64², 60 steps: pressure iterations {it_a} against {it_b}, factor passes {passes_a} against \
         {passes_b}, factorisations {f_a} against {f_b}; probe difference {difference:.2e}; analytic error \
         {error_a:.6e} against {error_b:.6e}"
    );
    assert!(it_a * 5 <= it_b * 4, "pressure iterations {it_a} against {it_b}");
    assert!(
        passes_a * 5 <= passes_b * 4,
        "factor passes {passes_a} against {passes_b}"
    );
    assert!(f_a <= f_b, "factorisations {f_a} against {f_b}");
    assert!(difference < 3.5e-8, "probe difference {difference:e}");
    assert!(
        (error_a - error_b).abs() < 1e-6 * error_b,
        "{error_a:e} against {error_b:e}"
    );
}

/// Blankenbach case 1a (isoviscous convection, Ra = 10⁴, 64²) over 40
/// steps, a linear scene whose matrix never changes (every solve a direct
/// one). Measured: 45 pressure iterations against 81 (556 per mille), 90
/// passes over the factor against 162; the probes (Nusselt number, rms
/// velocity) differ by 7.3e-11. Bounds: at most 70 % of the iterations,
/// the difference within 3× the measured.
#[test]
fn extrapolated_pressure_saves_iterations_in_convection() {
    let ((_, a), (_, b)) = both_models("blankenbach-1a.toml", &[], 40);
    let ((it_a, passes_a, _), (it_b, passes_b, _)) = (totals(&a), totals(&b));
    let difference = probe_difference(&a, &b);
    println!(
        "Blankenbach 1a, 40 steps: pressure iterations {it_a} against {it_b}, factor passes {passes_a} against \
         {passes_b}; probe difference {difference:.2e}"
    );
    assert!(it_a * 10 <= it_b * 7, "pressure iterations {it_a} against {it_b}");
    assert!(
        passes_a * 10 <= passes_b * 7,
        "factor passes {passes_a} against {passes_b}"
    );
    assert!(difference < 2.2e-10, "probe difference {difference:e}");
}

/// Rayleigh–Taylor at 64² over 60 steps: a slow flow under a large
/// hydrostatic pressure that every particle crossing an element jolts, the
/// hard case for any extrapolation: without the smoothness test of each
/// element's history the quadratic guess took 12 % more iterations than
/// the last pressure over 40 steps. Measured: 182 pressure iterations
/// against 175 (+4.0 %); the probe (rms velocity) differs by 5.7e-10.
/// The box is closed and incompressible, so nothing fixes the pressure's
/// constant but its start: the guess keeps the last pressure's mean, which
/// stays at round-off as without extrapolation (it moved by 6.7e-4 in 60
/// steps before the guess kept it, where the pressure's range is 0.86).
/// Bounds: at most 10 % more iterations, the probe difference within 3×
/// the measured, the means within 1e-12 of the range.
#[test]
fn extrapolated_pressure_costs_little_where_the_pressure_is_noisy() {
    let ((model_a, a), (model_b, b)) = both_models("rayleigh-taylor.toml", &[], 60);
    let ((mean_a, range), (mean_b, _)) = (mean_and_range(&model_a), mean_and_range(&model_b));
    println!("Rayleigh–Taylor mean pressure {mean_a:.2e} against {mean_b:.2e} (range {range:.3})");
    assert!(
        (mean_a - mean_b).abs() < 1e-12 * range,
        "mean pressure {mean_a:e} against {mean_b:e}"
    );
    let ((it_a, _, _), (it_b, _, _)) = (totals(&a), totals(&b));
    let difference = probe_difference(&a, &b);
    println!(
        "Rayleigh–Taylor 64², {} steps: pressure iterations {it_a} against {it_b}; probe difference {difference:.2e}",
        a.len()
    );
    assert!(it_a * 10 <= it_b * 11, "pressure iterations {it_a} against {it_b}");
    assert!(difference < 1.7e-9, "probe difference {difference:e}");
}

/// The history never reaches across a change of the flow. `deborah.toml`'s
/// top wall stops at t = 1 (steps land on it): the step that starts there
/// extrapolates from no point before it, so afterwards every kept point is
/// at or after t = 1, where without the trimming two of the three would be
/// before it. A changed viscosity (the window's slider) empties it.
#[test]
fn the_pressure_history_starts_again_after_a_wall_stops_or_a_parameter_changes() {
    let mut model = Model::new(load("deborah.toml", &[]).spec).expect("model");
    let event = 1.0;
    while model.time() < event - 1e-12 {
        model.step().expect("step");
    }
    assert_eq!(
        model.pressure_history().points.len(),
        3,
        "three points before the event"
    );
    assert!(model.pressure_history().points.iter().all(|(t, _)| *t < event));
    model.step().expect("the step at the event");
    let times: Vec<f64> = model.pressure_history().points.iter().map(|(t, _)| *t).collect();
    println!("pressure history after the step at t = 1: {times:?}");
    assert!(times.iter().all(|&t| t >= event - 1e-12), "{times:?}");
    model.step().expect("step");
    assert_eq!(model.pressure_history().points.len(), 2);

    let change = MaterialChange {
        viscosity: Some(2.0 * model.materials()[0].viscosity),
        shear_modulus: None,
        cohesion: None,
    };
    model.change_material(0, change).expect("a new viscosity");
    assert!(model.pressure_history().points.is_empty(), "cleared by the change");
}
