//! Buoyancy-driven flow against the van Keken et al. (1997) Rayleigh–Taylor
//! reference: peak rms velocity 3.0916e-3 at t = 208.99.

use crate::common::run;
use vepic::StepReport;

/// The sampled peak of the rms velocity over the run: `(time, vrms)`.
fn peak(reports: &[StepReport]) -> (f64, f64) {
    reports
        .iter()
        .map(|r| (r.time, r.probes[0]))
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

/// Relative errors of the peak vrms and of its time against van Keken.
fn peak_errors(reports: &[StepReport]) -> (f64, f64) {
    let (t_peak, v_peak) = peak(reports);
    let dv = (v_peak - 3.0916e-3) / 3.0916e-3;
    let dt = (t_peak - 208.99) / 208.99;
    println!(
        "peak vrms {v_peak:.4e} ({:+.2} %) at t = {t_peak:.2} ({:+.2} %)",
        100.0 * dv,
        100.0 * dt
    );
    (dv, dt)
}

/// Measured at 64², 16 particles per cell: peak vrms 3.1195e-3 (+0.90 %) at
/// t = 210.6 (+0.79 %), sampled at the Courant steps (dt = 5 early, ≈ 0.74
/// near the peak). With the frozen velocity field through both RK2 stages
/// (first order in time: the buoyancy is explicit) it was 3.1522e-3
/// (+2.0 %) at t = 217.1 (+3.9 %); at a quarter of the step, +1.9 %; so
/// about 2.7 of the 3.9 points were the step's, which the mid-step velocity
/// extrapolated in time removes (see `Model::advect`). For comparison
/// Underworld2 reports 3.1447e-3 at t = 227.5 at 32² with 30 particles per
/// cell (docs/benchmarks.md B5).
#[test]
fn peak_rms_velocity_matches_van_keken() {
    let (model, reports) = run("rayleigh-taylor.toml", &[]);
    let (dv, dt) = peak_errors(&reports);
    assert!(dv.abs() < 0.015, "peak vrms ({dv:+.4})");
    assert!(dt.abs() < 0.02, "peak time ({dt:+.4})");
    // The light material's area is conserved by the incompressible flow
    // (particle weights sum to the element areas; the light layer's share
    // moves only through population control). Measured drift −0.132 %
    // (1.82598e-1 against 1.82840e-1); bound 0.4 %.
    let light = model.materials().iter().position(|m| m.name == "light").unwrap() as u16;
    let area: f64 = (0..model.swarm().len())
        .filter(|&p| model.swarm().material[p] == light)
        .map(|p| model.swarm().weight[p])
        .sum();
    let initial = 0.2 * 0.9142;
    println!("light area {area:.5e} against {initial:.5e}");
    assert!(
        ((area - initial) / initial).abs() < 4e-3,
        "light area {area} against {initial}"
    );
}

/// The peak within 1 % at 128² (2.5 min in a release build, so not in the
/// default run: `cargo test --release -- --ignored rayleigh`). Measured:
/// peak vrms 3.0859e-3 (−0.19 %) at t = 208.12 (−0.42 %); with the frozen
/// velocity field 3.1093e-3 (+0.57 %) at t = 212.86 (+1.85 %).
#[test]
#[ignore]
fn peak_time_within_one_percent_at_128() {
    let (_, reports) = run("rayleigh-taylor.toml", &["mesh.nx=128", "mesh.nz=128"]);
    let (dv, dt) = peak_errors(&reports);
    assert!(dv.abs() < 0.005, "peak vrms ({dv:+.4})");
    assert!(dt.abs() < 0.01, "peak time ({dt:+.4})");
}
