//! Mixed elements under additions that leave the material as it was: a
//! yield law that never acts, and a shear modulus whose relaxation time is
//! microseconds where the step is milliseconds. The mixed-element rule
//! (`vepic::particle_pass::gather_coefficients`, "Mixed elements") reads
//! only the particles' incremental laws, in which the first changes nothing
//! (`λ = 1`) and the second changes the memory by `e^{−h/α}`; so on the §4
//! visco-elastic compression either addition must leave Vx at the sample's
//! free side where it was, and within its error against eqs. 20–26.

use crate::common::{max_relative_error, run};
use vepic::StepReport;

/// A never-acting yield law on the background (von Mises, τ_y = 1e30 MPa).
const NEVER_YIELDS: &str = "materials.background.yield.cohesion=1e30";

/// The §4 visco-elastic compression (`compression-viscoelastic.toml`) at
/// 32² with the sample's shear modulus `mu`, the elastic interval `dt_e`,
/// run to `end`, plus `extra`.
fn compression(mu: &str, dt_e: &str, end: &str, extra: Option<&str>) -> Vec<StepReport> {
    let mut o = vec![
        "mesh.nx=32".to_string(),
        "mesh.nz=32".to_string(),
        format!("materials.sample.mu={mu}"),
        format!("elasticity.dt_e={dt_e}"),
        format!("time.end={end}"),
    ];
    o.extend(extra.map(str::to_string));
    let refs: Vec<&str> = o.iter().map(String::as_str).collect();
    run("compression-viscoelastic.toml", &refs).1
}

/// Largest relative difference of Vx at I between two runs of the same steps.
fn vx_difference(a: &[StepReport], b: &[StepReport]) -> f64 {
    assert_eq!(a.len(), b.len(), "the same steps");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.probes[0] - y.probes[0]).abs() / y.probes[0].abs())
        .fold(0.0, f64::max)
}

/// The elastic interval at the step (dt_e = dt = 1e-3 s), μ = 1e5 MPa, 32²,
/// the whole run (500 steps): the sample's effective viscosity μ dt_e = 100
/// is below the background's 1e3, where the mixed elements' weight jumps
/// would spike Vx under the arithmetic rule (595 % with the rule switched
/// off by a scene's yield law, or by a memory test that counted the
/// microsecond background as memory). Measured: Vx at I 1.3627e-2 off the
/// closed form alone and with each addition; against the plain run a
/// never-acting yield law 1.14e-10 (the Picard loop's solve), a background
/// μ = 7e7 MPa (α = 1.4e-5 s, memory e^{−70}) 4.0e-12, μ = 7e8 MPa
/// (memory e^{−700}) 0 (the same bits). At 64²: 5.73e-3 alone and with each
/// addition, differences 4.4e-11, 0, 0.
#[test]
fn step_long_elastic_interval_ignores_inert_additions() {
    let plain = compression("1e5", "1e-3", "0.5", None);
    let e = max_relative_error(&plain, 0);
    println!("plain: vx_I max relative error {e:.4e}");
    assert!(e < 0.04, "plain: vx_I max relative error {e}");
    let cases = [
        (NEVER_YIELDS, 3.5e-10),
        ("materials.background.shear_modulus=7e7", 1.2e-11),
        ("materials.background.shear_modulus=7e8", 0.0),
    ];
    for (extra, bound) in cases {
        let reports = compression("1e5", "1e-3", "0.5", Some(extra));
        let (e, d) = (max_relative_error(&reports, 0), vx_difference(&reports, &plain));
        println!("{extra}: vx_I max relative error {e:.4e}, against the plain run {d:.3e}");
        assert!(e < 0.04, "{extra}: vx_I max relative error {e}");
        assert!(d <= bound, "{extra}: vx_I differs from the plain run by {d:e}");
    }
}

/// The shipped set-up (μ = 1e4 MPa, dt_e = 1e-2 s) at 32² to t = 0.1 s
/// (100 steps), where the sample's μ dt_e = 100 is again the soft side.
/// Measured: Vx at I 2.056e-3 off the closed form alone and with each
/// addition (over the whole run 4.04e-3 at 32², 4.16e-3 at 64²); against
/// the plain run a never-acting yield law 4.0e-11, a background
/// μ = 7e7 MPa (memory e^{−700}, not zero) 0 (the same bits).
#[test]
fn shipped_compression_ignores_inert_additions() {
    let plain = compression("1e4", "1e-2", "0.1", None);
    let e = max_relative_error(&plain, 0);
    println!("plain: vx_I max relative error {e:.4e}");
    assert!(e < 6e-3, "plain: vx_I max relative error {e}");
    for (extra, bound) in [(NEVER_YIELDS, 1.2e-10), ("materials.background.shear_modulus=7e7", 0.0)] {
        let reports = compression("1e4", "1e-2", "0.1", Some(extra));
        let (e, d) = (max_relative_error(&reports, 0), vx_difference(&reports, &plain));
        println!("{extra}: vx_I max relative error {e:.4e}, against the plain run {d:.3e}");
        assert!(e < 6e-3, "{extra}: vx_I max relative error {e}");
        assert!(d <= bound, "{extra}: vx_I differs from the plain run by {d:e}");
    }
}
