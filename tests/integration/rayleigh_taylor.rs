//! Buoyancy-driven flow against the van Keken et al. (1997) Rayleigh–Taylor
//! reference: peak rms velocity 3.0916e-3 at t = 208.99.

use crate::common::run;

/// Measured at 64², 16 particles per cell: peak vrms 3.1522e-3 (+2.0 %) at
/// t = 217.1 (+3.9 %), sampled at the Courant steps (dt ≈ 1.5 near the
/// peak). For comparison Underworld2 reports 3.1447e-3 at t = 227.5 at 32²
/// with 30 particles per cell (BENCHMARKS B5).
#[test]
fn peak_rms_velocity_matches_van_keken() {
    let (model, reports) = run("rayleigh-taylor.toml", &[]);
    let (t_peak, v_peak) = reports
        .iter()
        .map(|r| (r.time, r.probes[0]))
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let dv = (v_peak - 3.0916e-3) / 3.0916e-3;
    let dt = (t_peak - 208.99) / 208.99;
    println!(
        "peak vrms {v_peak:.4e} ({:+.2} %) at t = {t_peak:.1} ({:+.2} %)",
        100.0 * dv,
        100.0 * dt
    );
    assert!(dv.abs() < 0.03, "peak vrms {v_peak} ({dv:+.3})");
    assert!(dt.abs() < 0.05, "peak time {t_peak} ({dt:+.3})");
    // The light material's area is conserved by the incompressible flow
    // (particle weights sum to the element areas; the light layer's share
    // moves only through population control). Measured drift −0.07 %.
    let light = model.materials.iter().position(|m| m.name == "light").unwrap() as u16;
    let area: f64 = (0..model.swarm.len())
        .filter(|&p| model.swarm.material[p] == light)
        .map(|p| model.swarm.weight[p])
        .sum();
    let initial = 0.2 * 0.9142;
    println!("light area {area:.5e} against {initial:.5e}");
    assert!(
        ((area - initial) / initial).abs() < 5e-3,
        "light area {area} against {initial}"
    );
}
