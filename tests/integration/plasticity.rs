//! Brittle failure (paper §5.2, eqs. 31–36): von Mises yield in the
//! visco-elastic build-up, and the yield surface under a changing step.

use crate::common::{load, run};
use vepic::Model;

/// VEP build-up (pure shear at ε̇ = 0.01, η = μ = 1, τ_y = 0.015 below the
/// viscous 0.02): τ_xx = min(2ηε̇(1 − e^{−t/α}), τ_y). Measured max relative
/// error 3.4e-11 over the run; the prescribed flow makes the Picard loop
/// converge at its first check.
#[test]
fn vep_buildup_yields_at_exactly_tau_y_and_holds() {
    let (_, reports) = run("stress-buildup.toml", &["materials.body.yield={ cohesion = 0.015 }"]);
    let mut worst: f64 = 0.0;
    let mut yielded = false;
    for r in &reports {
        let exact = (0.02 * -(-r.time).exp_m1()).min(0.015);
        worst = worst.max((r.probes[0] - exact).abs() / exact);
        yielded |= r.nonlinear.yielding > 0;
        assert!(r.nonlinear.converged);
    }
    assert!(yielded);
    assert!(worst < 1e-9, "max relative error {worst}");
}

/// Every yielding particle lies on the yield surface to round-off after
/// the update, also when the step halves and doubles every step (a known
/// failure elsewhere drifted 30 % off the surface). Measured: largest
/// | |τ| − τ_y | / τ_y 2e-16.
#[test]
fn yielding_particles_lie_on_the_surface_under_changing_steps() {
    let scene = load(
        "stress-buildup.toml",
        &["materials.body.yield={ cohesion = 0.015 }", "time.end=3.0"],
    );
    let mut model = Model::new(scene.spec).unwrap();
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    let mut k = 0;
    while !model.finished() {
        model.time_control.dt_max = Some(if k % 2 == 0 { 0.01 } else { 0.04 });
        model.step().unwrap();
        let h = &model.swarm.history;
        for p in 0..model.swarm.len() {
            if h.plastic_fraction[p] > 0.0 {
                let t = h.tau_xx[p].hypot(h.tau_xz[p]);
                worst = worst.max((t - 0.015).abs() / 0.015);
                seen += 1;
            }
        }
        k += 1;
    }
    assert!(seen > 1000, "{seen} yielding particle-steps");
    assert!(worst < 1e-12, "off the yield surface by {worst}");
}

/// Angle (degrees from the shortening direction x) of the right-hand shear
/// band: a least-squares line z(x) through the yielding particles with
/// x > 0.15 (beyond the seed).
fn band_angle(model: &Model) -> f64 {
    let s = &model.swarm;
    let h = &s.history;
    let pts: Vec<(f64, f64)> = (0..s.len())
        .filter(|&p| h.plastic_fraction[p] > 0.0 && s.x[p] > 0.15)
        .map(|p| (s.x[p], s.z[p]))
        .collect();
    let n = pts.len() as f64;
    let (mx, mz) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxz: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - mz)).sum();
    (sxz / sxx).atan().to_degrees()
}

/// Shear bands from a weak seed in a von Mises layer leave the seed at 45°
/// (BENCHMARKS B6). Measured angle of the right band: 42.6° at 64×16, 43.2°
/// at 128×32 (the scene's), approaching 45° with resolution. The Picard loop
/// converges to 1e-4 in 8 and 10 iterations in the first step.
#[test]
fn von_mises_shear_bands_at_45_degrees() {
    for (n, bound) in [(64, 6.0), (128, 4.0)] {
        let scene = load(
            "shear-bands.toml",
            &[&format!("mesh.nx={n}"), &format!("mesh.nz={}", n / 4)],
        );
        let mut model = Model::new(scene.spec).unwrap();
        let mut iterations = 0;
        while !model.finished() {
            let r = model.step().unwrap();
            assert!(r.nonlinear.converged, "{:?}", r.nonlinear);
            iterations = iterations.max(r.nonlinear.iterations);
        }
        let angle = band_angle(&model);
        println!("{n}×{}: band at {angle:.1}°, {iterations} Picard iterations", n / 4);
        assert!((angle - 45.0).abs() < bound, "{n}: {angle}");
    }
}

/// The paper's §6 subduction initiation at 128 × 64, 16 particles per cell,
/// to 15 % shortening. Measured: the plate fails at the fault and the right
/// half is pushed under the left — a tracer in the right plate next to the
/// fault ends 0.153 (1.5 plate thicknesses) below one in the left plate
/// (bar 0.08); the plate's plastic strain localises — 90 % of the plate
/// particles with ε_p above a tenth of the maximum lie in an x-window 0.41
/// wide (bar 1.0, box 3.4 wide) — and the Picard loop converges every step.
#[test]
fn subduction_initiation_fails_and_one_plate_goes_under() {
    let (model, reports) = run("subduction-initiation.toml", &[]);
    assert!(reports.iter().all(|r| r.nonlinear.converged));
    let last = reports.last().unwrap();
    let k = |name: &str| model.probes.iter().position(|p| p.name == name).unwrap();
    let (zl, zr) = (last.probes[k("z_left_plate")], last.probes[k("z_right_plate")]);
    println!("left plate at z = {zl:.3}, right plate at z = {zr:.3}");
    assert!(zr < zl - 0.08, "left {zl}, right {zr}");
    let plate = model.materials.iter().position(|m| m.name == "plate").unwrap() as u16;
    let s = &model.swarm;
    let eps: Vec<(f64, f64)> = (0..s.len())
        .filter(|&p| s.material[p] == plate)
        .map(|p| (s.history.plastic_strain[p], s.x[p]))
        .collect();
    let max = eps.iter().map(|e| e.0).fold(0.0, f64::max);
    let mut xs: Vec<f64> = eps.iter().filter(|e| e.0 > 0.1 * max).map(|e| e.1).collect();
    xs.sort_by(f64::total_cmp);
    let width = xs[xs.len() * 95 / 100] - xs[xs.len() * 5 / 100];
    println!("max plastic strain {max:.3}, band width {width:.3}");
    assert!(max > 0.1 && width < 1.0, "max {max}, width {width}");
}

/// A yield stress changed on the running model (what a slider does) acts
/// from the next step: the VEP build-up drops to the new τ_y.
#[test]
fn changed_yield_stress_acts_on_the_next_step() {
    let scene = load("stress-buildup.toml", &["materials.body.yield={ cohesion = 0.015 }"]);
    let mut model = Model::new(scene.spec).unwrap();
    while model.time < 2.0 {
        model.step().unwrap();
    }
    let law = model.materials[0].yield_law.as_mut().unwrap();
    law.cohesion = 0.01;
    model.refresh_materials();
    let r = model.step().unwrap();
    assert!((r.probes[0] - 0.01).abs() < 1e-12, "{}", r.probes[0]);
}
