//! Solving changed matrices with the last factor as the preconditioner of
//! conjugate gradients (`stokes::FactorReuse`): the same answers as
//! factorising every matrix, fewer factorisations where the matrix drifts,
//! and no CG where it would not pay.

use crate::common::{max_relative_error, probe_difference, run};

/// Per-step CSV numbers of two runs of one scene, reuse on and off.
fn compare(scene: &str, overrides: &[&str]) -> (f64, f64, f64, u64, u64) {
    let with: Vec<&str> = overrides.iter().copied().chain(["solver.reuse_factor=true"]).collect();
    let without: Vec<&str> = overrides.iter().copied().chain(["solver.reuse_factor=false"]).collect();
    let (_, a) = run(scene, &with);
    let (_, b) = run(scene, &without);
    let factorisations = |r: &[vepic::model::StepReport]| r.iter().map(|s| s.linear.factorisations).sum::<u64>();
    let cg = a.iter().map(|s| s.linear.cg_iterations).sum::<u64>();
    (
        probe_difference(&a, &b),
        max_relative_error(&a, 0),
        max_relative_error(&b, 0),
        factorisations(&a) * 1000 / factorisations(&b).max(1),
        cg,
    )
}

/// §4 visco-elastic compression at 32² over 60 steps: the particles drift,
/// so every step's matrix differs from the last, by little. Measured: 3
/// factorisation instead of 30 (33 per mille), 42 CG iterations in all;
/// the probes agree with the factorising run to 1.76e-12 (2.13e-12 with
/// CG's stopping number taken from a full substitution instead of the
/// forward half; the CG tolerance is 1e-12 in the energy norm), and the
/// error against the analytic solution is the same to seven digits.
#[test]
fn drifting_matrices_are_solved_with_the_old_factor() {
    let (difference, error_with, error_without, per_mille, cg) = compare(
        "compression-viscoelastic.toml",
        &["mesh.nx=32", "mesh.nz=32", "time.end=0.03"],
    );
    println!(
        "probe difference {difference:.2e}; analytic error {error_with:.6e} with, {error_without:.6e} without; \
         factorisations {per_mille} per mille; CG iterations {cg}"
    );
    assert!(difference < 5e-12, "probe difference {difference}");
    assert!((error_with - error_without).abs() < 1e-6 * error_without);
    assert!(
        per_mille <= 100,
        "factorisations {per_mille} per mille of the factorising run's"
    );
    assert!(cg > 0, "CG was used");
}

/// Subduction initiation at 64 × 32 over 40 steps (Picard, yield): the yield scales change the matrix a lot
/// between iterations, CG fails, and the back-off stops trying. Measured:
/// as many factorisations as the factorising run (every Picard matrix),
/// 20 CG iterations wasted in all (one solve's budget is 4), and
/// the same probes (every velocity came from a direct solve).
#[test]
fn yielding_matrices_back_off_to_factorising() {
    let (difference, _, _, per_mille, cg) = compare(
        "subduction-initiation.toml",
        &["mesh.nx=64", "mesh.nz=32", "time.end=30"],
    );
    println!("probe difference {difference:.2e}; factorisations {per_mille} per mille; CG iterations {cg}");
    assert!(difference < 1e-10, "probe difference {difference}");
    assert!(
        per_mille <= 1000,
        "factorisations {per_mille} per mille of the factorising run's"
    );
    assert!(cg <= 30, "CG iterations wasted: {cg}");
}

/// §4 viscous compression at 64² over 60 steps: the mesh compresses and
/// the particles cross elements every step, so the factor drifts until CG
/// needs more than its budget (4 iterations). A factor that served
/// CG solves and then fails is replaced by the one just factorised, with
/// no back-off. Measured: 4 factorisations instead of 60 (66 per mille;
/// with a back-off after every failure, as before, most steps
/// factorised), 148 CG iterations. The probes agree with the factorising
/// run's to 1.15e-8 (the pressure): the pressure iteration stops once the
/// divergence residual is below 1e-8, and the two runs stop at different
/// iterates within it. Since each step starts from the pressure
/// extrapolated in time (`stokes::PressureHistory`) most steps stop after
/// one iteration, just under the tolerance, where they took two or three
/// and ended far below it (5.6e-10 then).
#[test]
fn drifted_factor_is_refreshed_without_backing_off() {
    let (difference, _, _, per_mille, cg) = compare("compression-viscous.toml", &["time.end=0.06"]);
    println!("probe difference {difference:.2e}; factorisations {per_mille} per mille; CG iterations {cg}");
    assert!(difference < 3.5e-8, "probe difference {difference}");
    assert!(
        per_mille <= 250,
        "factorisations {per_mille} per mille of the factorising run's"
    );
    assert!(cg > 0, "CG was used");
}
