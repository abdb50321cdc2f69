//! Plate flexure against thin-plate theory (docs/benchmarks.md B3), and the
//! boundary conditions it rests on: the free-surface top and the
//! open-hydrostatic bottom.

use crate::common::{load, run};
use vepic::Model;

/// Measured at 120 × 21 (6 elements through the plate), 16 ppc, t = 6:
/// w_load −9.847e-3 against −1.0e-2 (1.53 %), forebulge 4.101e-4 against
/// 4.321e-4 (5.1 %) at x = 3.173 against π (0.99 %), w(1) within 0.11 %;
/// the last 0.8 time units changed w_load by 2e-5 of itself (steady).
/// With 2, 4, 8 and 12 elements through the plate (elements of aspect 1.5)
/// the load deflection is 1.35, 1.23, 1.20 and 1.69 % off: the remaining
/// error is the thin-plate idealisation (h/α = 0.2; the load is 0.3 wide,
/// not a line), not the discretisation.
#[test]
fn plate_flexure_matches_thin_plate_theory() {
    let (_, reports) = run("plate-flexure.toml", &[]);
    let last = reports.last().expect("steps");
    let [w_load, w_bulge, x_bulge, w_1] = [0, 1, 2, 3].map(|k| (last.probes[k], last.analytic[k].expect("analytic")));
    let rel = |(v, a): (f64, f64)| (v - a).abs() / a.abs();
    // The bars: maximum deflection within 5 %, forebulge position within 10 %.
    assert!(rel(w_load) < 0.02, "w_load {w_load:?}");
    assert!(rel(x_bulge) < 0.02, "x_bulge {x_bulge:?}");
    assert!(rel(w_bulge) < 0.07, "w_bulge {w_bulge:?}");
    assert!(rel(w_1) < 0.0035, "w_1 {w_1:?}");
    // Steady: the final row is the answer.
    let before = &reports[reports.len() - 5];
    assert!((before.probes[0] - last.probes[0]).abs() < 1e-3 * w_load.1.abs());
}

/// A layered column at rest under a free surface, on an open-hydrostatic
/// base, stays at rest: the base traction balances the column's weight and
/// the topography stays zero. Measured: max speed 2.4e-15, |h| 4.8e-16.
#[test]
fn layered_column_on_an_open_base_stays_at_rest() {
    let scene = load(
        "plate-flexure.toml",
        &["materials.load.rho=1.0", "mesh.nx=30", "time.end=1.0"],
    );
    let mut model = Model::new(scene.spec).expect("model");
    let mut worst: f64 = 0.0;
    while !model.finished() {
        let r = model.step().expect("step");
        worst = worst.max(r.max_speed);
    }
    let h = model.topography().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    println!("max speed {worst:.2e}, topography {h:.2e}");
    // Round-off (the velocity scale ρ g H²/η is about 1): 4× and 20× the measured.
    assert!(worst < 1e-14, "max speed {worst:e}");
    assert!(h < 1e-14, "topography {h:e}");
}

/// Without the backward-Euler weight of the free surface, a step longer than
/// the isostatic relaxation time overshoots (the "drunken sailor"); with it,
/// a step 10× longer than the scene's still settles to the same deflection.
/// Measured at 120 × 21: dt = 2 (and dt_e = 2, still 2e-4 of the plate's
/// Maxwell time) settles to w_load −9.877e-3 (1.2 % off; dt = 0.2: −9.847e-3).
#[test]
fn free_surface_is_stable_with_long_steps() {
    let (_, reports) = run(
        "plate-flexure.toml",
        &["time.dt_max=2.0", "elasticity.dt_e=2.0", "time.end=20.0"],
    );
    assert!(reports.iter().all(|r| r.dt > 1.99), "the step is not 2");
    let last = reports.last().expect("steps");
    let (v, a) = (last.probes[0], last.analytic[0].expect("analytic"));
    assert!((v - a).abs() < 0.03 * a.abs(), "w_load {v} against {a}");
    for r in &reports {
        assert!(
            r.probes[0].abs() < 2.0 * a.abs(),
            "overshoot at t = {}: {}",
            r.time,
            r.probes[0]
        );
    }
}
