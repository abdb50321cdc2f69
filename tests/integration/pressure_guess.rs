//! The pressure iteration's first pressure extrapolated in time
//! (`stokes::PressureHistory`, scene field `solver.extrapolate_pressure`):
//! fewer pressure iterations and passes over the factor where the flow is
//! smooth, no more than a few per cent more where the pressure is noisy,
//! and the same answers to the divergence tolerance.

use crate::common::{load, max_relative_error};
use vepic::model::{Model, StepReport};

/// The first `n` steps of a scene.
fn first_steps(scene: &str, overrides: &[&str], n: usize) -> Vec<StepReport> {
    let mut model = Model::new(load(scene, overrides).spec).expect("model");
    (0..n)
        .map(|_| model.step().unwrap_or_else(|e| panic!("{scene}: {e}")))
        .collect()
}

/// Totals of a run: pressure iterations, passes over the factor, factorisations.
fn totals(reports: &[StepReport]) -> (usize, u64, u64) {
    (
        reports.iter().map(|r| r.stokes.pressure_iterations).sum(),
        reports.iter().map(|r| r.linear.factor_passes).sum(),
        reports.iter().map(|r| r.linear.factorisations).sum(),
    )
}

/// Largest relative difference of any probe at any step between two runs.
fn probe_difference(a: &[StepReport], b: &[StepReport]) -> f64 {
    assert_eq!(a.len(), b.len(), "the same steps");
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(b) {
        for (u, v) in x.probes.iter().zip(&y.probes) {
            worst = worst.max((u - v).abs() / v.abs().max(1e-300));
        }
    }
    worst
}

/// `n` steps of a scene with the pressure extrapolated and with the last pressure.
fn both(scene: &str, overrides: &[&str], n: usize) -> (Vec<StepReport>, Vec<StepReport>) {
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
/// against 122 (664 per mille), 389 passes over the factor against 557
/// (698 per mille), 4 factorisations against 6; the probes differ by
/// 1.16e-8 (both runs stop once the divergence residual is below 1e-8,
/// now mostly after one iteration, and the pressure's relative error is
/// the residual's), and the error against the analytic solution is the
/// same to seven digits. Bounds: at least a fifth fewer iterations and
/// passes, the difference within 3× the measured.
#[test]
fn extrapolated_pressure_saves_iterations_in_the_compression() {
    let (a, b) = both("compression-viscous.toml", &[], 60);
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
    let (a, b) = both("blankenbach-1a.toml", &[], 40);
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
/// the last pressure over 40 steps. Measured: 181 pressure iterations
/// against 175 (+3.4 %); the probe (rms velocity) differs by 5.7e-10.
/// Bounds: at most 10 % more iterations, the difference within 3× the
/// measured.
#[test]
fn extrapolated_pressure_costs_little_where_the_pressure_is_noisy() {
    let (a, b) = both("rayleigh-taylor.toml", &[], 60);
    let ((it_a, _, _), (it_b, _, _)) = (totals(&a), totals(&b));
    let difference = probe_difference(&a, &b);
    println!(
        "Rayleigh–Taylor 64², {} steps: pressure iterations {it_a} against {it_b}; probe difference {difference:.2e}",
        a.len()
    );
    assert!(it_a * 10 <= it_b * 11, "pressure iterations {it_a} against {it_b}");
    assert!(difference < 1.7e-9, "probe difference {difference:e}");
}
