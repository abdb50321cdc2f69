//! The analytic profiles beside plate flexure's `w`: the
//! Maxwell stress profile through a layered sample and the conductive
//! geotherm. Each compares the measured profile with its closed form
//! (src/analytic/), and checks how the error falls with the step or the
//! mesh.

use crate::common::run;
use vepic::StepReport;
use vepic::probe::ProfileValues;

/// `(relative L2, max |v − a|)` of a profile against its analytic curve,
/// over every point (each must have an analytic value).
fn profile_error(p: &ProfileValues) -> (f64, f64) {
    let (mut num, mut den, mut max) = (0.0, 0.0, 0.0f64);
    for (v, a) in p.values.iter().zip(&p.analytic) {
        let a = a.expect("an analytic value at every point");
        num += (v - a) * (v - a);
        den += a * a;
        max = max.max((v - a).abs());
    }
    ((num / den).sqrt(), max)
}

/// The worst relative L2 error of profile `k` over the run's steps.
fn worst_over_run(reports: &[StepReport], k: usize) -> f64 {
    reports
        .iter()
        .map(|r| profile_error(&r.profiles[k]).0)
        .fold(0.0, f64::max)
}

fn mean_step_ms(reports: &[StepReport]) -> f64 {
    1e3 * reports.iter().map(|r| r.times.total).sum::<f64>() / reports.len() as f64
}

/// `erf` by its Taylor series (to ~1e-10 up to x = 3.54, the largest here), for half-space cooling.
fn erf(x: f64) -> f64 {
    let (mut term, mut sum) = (x, x);
    for n in 1..200 {
        term *= -x * x / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    2.0 / std::f64::consts::PI.sqrt() * sum
}

/// The τ_xx profile through the two layers of `layered-buildup.toml`
/// against each layer's `2 η_i ε̇ (1 − e^{−μ_i t/η_i})`, at every step.
/// Measured at 8², 16 ppc, dt = dt_e = 0.05 (80 steps to t = 4): relative L2
/// error at most 5.93e-9 over the run, 4.8e-10 absolute (the pressure
/// iteration's divergence tolerance, 1e-8: the exponential scheme
/// integrates a constant rate exactly; 1.56e-9 when every step took three
/// pressure iterations, before the first pressure was extrapolated in
/// time, and now takes one or two), 0.2–1.1 ms per step; the two layers
/// at −0.01963 and −0.06917 at the end (a 3.5× step at z = 0). Bound: 3×
/// the measured.
#[test]
fn layered_stress_profile_follows_each_layers_build_up() {
    let (model, reports) = run("layered-buildup.toml", &[]);
    let k = model
        .profiles()
        .iter()
        .position(|p| p.name == "tau_xx")
        .expect("profile tau_xx");
    let worst = worst_over_run(&reports, k);
    let last = &reports.last().expect("steps").profiles[k];
    let (l2, max) = profile_error(last);
    println!(
        "layered τ_xx profile: worst relative L2 {worst:.3e}, at t = 4 {l2:.3e} (max {max:.3e}); {:.2} ms per step",
        mean_step_ms(&reports)
    );
    assert!(worst < 1.8e-8, "{worst:e}");
    // The closed forms themselves, at the first and the last point.
    let t = reports.last().expect("steps").time;
    let lower = 2.0 * 1.0 * -0.01 * (1.0 - (-t).exp());
    let upper = 2.0 * 4.0 * -0.01 * (1.0 - (-t * 2.0 / 4.0).exp());
    let n = last.values.len();
    assert!(
        (last.values[0] - lower).abs() < 1e-8 * lower.abs(),
        "{} {lower}",
        last.values[0]
    );
    assert!(
        (last.values[n - 1] - upper).abs() < 1e-8 * upper.abs(),
        "{} {upper}",
        last.values[n - 1]
    );
}

/// How the layered profile's error falls with the elastic step. The paper's
/// first-order scheme (eqs. 13–14, smoothing on) is first order in dt_e:
/// measured worst relative L2 over the run 2.89e-2, 1.51e-2, 7.72e-3 at
/// dt_e = 0.1, 0.05, 0.025 (ratios 1.91, 1.96). The exponential scheme (the
/// default) stays at the solver tolerance at every dt_e, even 0.2 (measured
/// 6.0e-11; 1.64e-9 before each step's pressure iteration started from the
/// pressure extrapolated in time: where within its tolerance the iteration
/// stops moves this). Bounds: the finest first-order error within 3×, the
/// ratios above 1.8, the exponential within 3× its measured.
#[test]
fn layered_profile_error_falls_with_the_elastic_step() {
    let error = |scheme: &str, dt_e: f64| {
        let set = [
            format!("elasticity.scheme=\"{scheme}\""),
            format!("elasticity.dt_e={dt_e}"),
            format!("time.dt_max={dt_e}"),
        ];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let (_, reports) = run("layered-buildup.toml", &set);
        assert!(reports.iter().all(|r| (r.dt - dt_e).abs() < 1e-12), "dt follows dt_e");
        worst_over_run(&reports, 0)
    };
    let first: Vec<f64> = [0.1, 0.05, 0.025].iter().map(|&d| error("first_order", d)).collect();
    let exponential = error("exponential", 0.2);
    println!(
        "first order at dt_e = 0.1, 0.05, 0.025: {:.3e}, {:.3e}, {:.3e}; exponential at dt_e = 0.2: {exponential:.3e}",
        first[0], first[1], first[2]
    );
    assert!(first[2] < 2.3e-2, "{first:?}");
    assert!(
        first[0] / first[1] > 1.8 && first[1] / first[2] > 1.8,
        "order: {first:?}"
    );
    assert!(exponential < 1.8e-10, "{exponential:e}");
}

/// The temperature profile of `half-space-cooling.toml` at t = 0.02 against
/// conduction, which is half-space cooling `erf(d/2√(κt))` here (the test's
/// own erf: the box's base, 3.5 thermal lengths 2√(κt) down, shows as
/// erfc(3.54) ≈ 5.5e-7). Measured at 4 × 64
/// (h = 1/64), dt = 5.1e-5 (the diffusion number), 328 steps: max error
/// 1.66e-4 of ΔT, relative L2 9.1e-5; 0.2–0.4 ms per step. Bounds 3×.
#[test]
fn half_space_cooling_profile_follows_erf() {
    let (model, reports) = run("half-space-cooling.toml", &[]);
    let k = model.profiles().iter().position(|p| p.name == "T").expect("profile T");
    let last = reports.last().expect("steps");
    let p = &last.profiles[k];
    let (l2, max) = profile_error(p);
    let t = last.time;
    let mut from_erf = 0.0f64;
    for (z, a) in p.z.iter().zip(&p.analytic) {
        let hs = erf((1.0 - z) / (2.0 * t.sqrt()));
        from_erf = from_erf.max((a.expect("analytic") - hs).abs());
    }
    println!(
        "half-space cooling at t = {t:.4}: max error {max:.3e}, relative L2 {l2:.3e}; analytic against erf {from_erf:.1e}; {} steps, {:.3} ms per step",
        reports.len(),
        mean_step_ms(&reports)
    );
    assert!(
        from_erf < 1e-6,
        "the analytic curve is not half-space cooling: {from_erf:e}"
    );
    assert!(max < 5e-4, "{max:e}");
    assert!(l2 < 2.7e-4, "{l2:e}");
}

/// Second order in the mesh (the step follows h², the diffusion number),
/// at the 17 points that are nodes of every mesh (z = k/16; elsewhere a
/// coarse mesh's profile adds its linear interpolation): max error at
/// t = 0.02 measured 2.85e-3, 6.76e-4, 1.66e-4 at h = 1/16, 1/32, 1/64 (square
/// elements; ratios 4.21, 4.07). Bounds: ratios above 3.5.
#[test]
fn half_space_cooling_converges_at_second_order() {
    let error = |nx: usize, nz: usize| {
        let set = [format!("mesh.nx={nx}"), format!("mesh.nz={nz}")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let (_, reports) = run("half-space-cooling.toml", &set);
        nodal_max_error(&reports.last().expect("steps").profiles[0], 16)
    };
    let e = [error(1, 16), error(2, 32), error(4, 64)];
    println!(
        "half-space cooling, max error at h = 1/16, 1/32, 1/64: {:.3e}, {:.3e}, {:.3e} (ratios {:.2}, {:.2})",
        e[0],
        e[1],
        e[2],
        e[0] / e[1],
        e[1] / e[2]
    );
    assert!(e[0] / e[1] > 3.5 && e[1] / e[2] > 3.5, "order: {e:?}");
}

/// Max `|v − a|` over the profile's points that lie on the node rows of an
/// `nz`-row mesh of the unit box.
fn nodal_max_error(p: &ProfileValues, nz: usize) -> f64 {
    p.z.iter()
        .zip(p.values.iter().zip(&p.analytic))
        .filter(|(z, _)| ((*z * nz as f64) - (*z * nz as f64).round()).abs() < 1e-9)
        .map(|(_, (v, a))| (v - a.expect("analytic")).abs())
        .fold(0.0, f64::max)
}

/// Late, the internally heated steady geotherm `T = T_b d/L + (H/2κ) d(L − d)`
/// (H = 4: `T = d + 2d(1 − d)`), from the same hot start. Measured at
/// 1 × 16, t = 2 (2048 steps), at the nodes: max error 3.4e-10 against the
/// closed form (the slowest mode's e^{−π²t} = 2.7e-9 of its amplitude is
/// left, and Q1 with a lumped source is nodally exact at steady state;
/// between the nodes the profile's linear interpolation of the parabola is
/// off by |T''| h²/8 = 1/512). Bound 3×.
#[test]
fn internally_heated_geotherm_is_reached() {
    let (_, reports) = run(
        "half-space-cooling.toml",
        &["mesh.nx=1", "mesh.nz=16", "temperature.heating=4.0", "time.end=2.0"],
    );
    let p = &reports.last().expect("steps").profiles[0];
    let mut max = 0.0f64;
    for (z, v) in p.z.iter().zip(&p.values) {
        if ((z * 16.0) - (z * 16.0).round()).abs() > 1e-9 {
            continue;
        }
        let d = 1.0 - z;
        max = max.max((v - (d + 2.0 * d * (1.0 - d))).abs());
    }
    println!(
        "heated geotherm: max nodal error {max:.3e} after {} steps (against the series {:.3e})",
        reports.len(),
        nodal_max_error(p, 16)
    );
    assert!(max < 1e-9, "{max:e}");
}

/// Misuse of the conduction solution on the command line is bad input:
/// exit status 2, the message naming file, line and field.
#[test]
fn conduction_misuse_exits_2_naming_file_line_and_field() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vepic"))
        .arg("run")
        .arg(crate::common::scene_path("half-space-cooling.toml"))
        .args(["--steps", "1", "-q", "--set", "temperature.left=0.5"])
        .output()
        .expect("vepic");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let text = std::fs::read_to_string(crate::common::scene_path("half-space-cooling.toml")).expect("scene");
    // A key added by --set is placed after its table's last line.
    let line = text.lines().position(|l| l.starts_with("bottom = 1.0")).expect("line") + 2;
    assert!(err.contains(&format!("half-space-cooling.toml:{line}")), "{err}");
    assert!(
        err.contains("temperature.left") && err.contains("one-dimensional"),
        "{err}"
    );
}
