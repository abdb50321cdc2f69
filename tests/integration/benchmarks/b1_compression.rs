//! The paper's §4 compression benchmark, viscous limits (B1).

use crate::common::{max_relative_error, run};

/// Incompressible sample at the paper's 64² and dt = 1e-3 s, compressed to
/// half its height (500 steps). Measured: max relative error of vx at I
/// 6.4e-4 over the run; the pressure in the sample matches to 4.3e-8
/// (bound 1.3e-7).
#[test]
fn viscous_incompressible_matches_analytic_vx() {
    let (model, reports) = run("compression-viscous.toml", &[]);
    assert_eq!(reports.len(), 500);
    let vx = max_relative_error(&reports, 0);
    assert!(vx < 2e-3, "vx_I max relative error {vx}");
    let p = max_relative_error(&reports, 1);
    println!("sample pressure max relative error {p:.3e}");
    assert!(p < 1.3e-7, "sample pressure max relative error {p}");
    // The box height followed the wall (RK2 of a constant velocity is exact).
    assert!((model.mesh().height() - 0.5).abs() < 1e-12);
    // Population control kept every element within its limits.
    let pop = model.particles().population;
    assert!(model.swarm().counts().all(|c| c >= pop.min && c <= pop.max));
}

/// Compressible sample (ξ = 4e6, η = 1e6: Vx = 0.6 V x/H). Measured: max
/// relative error of vx at I 5.05e-3 over the run.
#[test]
fn viscous_compressible_matches_analytic_vx() {
    let (_, reports) = run("compression-compressible.toml", &[]);
    let vx = max_relative_error(&reports, 0);
    assert!(vx < 8e-3, "vx_I max relative error {vx}");
    let p = max_relative_error(&reports, 1);
    assert!(p < 1e-6, "sample pressure max relative error {p}");
}

/// The error falls with resolution (32² against 64², to t = 0.25 s).
/// Measured max relative error of vx at I: 4.4e-4 at 32², 3.2e-4 at 64².
#[test]
fn compression_error_falls_with_resolution() {
    let coarse = max_relative_error(
        &run(
            "compression-viscous.toml",
            &["mesh.nx=32", "mesh.nz=32", "time.end=0.25"],
        )
        .1,
        0,
    );
    let fine = max_relative_error(&run("compression-viscous.toml", &["time.end=0.25"]).1, 0);
    assert!(fine < coarse, "64²: {fine}, 32²: {coarse}");
}
