//! Maxwell visco-elasticity (eqs. 6–16) with stress-history smoothing:
//! the benchmarks of docs/benchmarks.md B2 and the paper's §4 visco-elastic case.

use crate::common::{changing_step, max_relative_error, relative_error, run, run_with_steps};

/// Max relative error of probe 0 over the rows with `t_min ≤ time ≤ t_max`.
fn window_error(reports: &[vepic::StepReport], t_min: f64, t_max: f64) -> f64 {
    relative_error(
        reports
            .iter()
            .filter(|r| r.time >= t_min * (1.0 - 1e-12) && r.time <= t_max),
        0,
    )
}

/// Maximum over `1 ≤ t ≤ 3` of the relative difference between the
/// build-up `τ_n` and the closed-form Maxwell stress `2ηε̇ (1 − e^{−t/α})`
/// (α = 1), at dt and dt/2, for the overrides `extra(dt)`.
fn buildup_errors(dt: f64, extra: impl Fn(f64) -> Vec<String>) -> [f64; 2] {
    [dt, dt / 2.0].map(|d| {
        let o = extra(d);
        let o: Vec<&str> = o.iter().map(String::as_str).collect();
        window_error(&run("stress-buildup.toml", &o).1, 1.0, 3.0)
    })
}

/// Build-up, first-order scheme without smoothing (the 2001 scheme,
/// dt_e = dt), against the closed-form Maxwell stress. Backward Euler gives
/// `τ_n = 2ηε̇ (1 − (1 + dt/α)^{−n})` and `(1 + dt/α)^{−t/dt} =
/// e^{−t/α} (1 + t dt/(2α²) + O(dt²))`, so the relative error is
/// `(t dt/2α²)/(e^{t/α} − 1)` to first order: largest at t = α, 0.0145 at
/// dt = 0.05 α. A wrong factor on D̂ or a wrong sign of eq. 16 is an O(1)
/// error. Measured: 1.4254e-2 at dt = 0.05 (2.0 % below the leading term
/// 1.4549e-2), 7.200e-3 at dt = 0.025 (ratio 1.980); bounds: within 3 % of
/// the leading term, ratio 1.94–2.06.
#[test]
fn buildup_first_order_converges_to_the_closed_form_at_first_order() {
    let [e1, e2] = buildup_errors(0.05, |dt| {
        vec![
            "elasticity.scheme=\"first_order\"".into(),
            "elasticity.smoothing=false".into(),
            "time.courant=10".into(),
            format!("elasticity.dt_e={dt}"),
        ]
    });
    let leading = 0.05 / 2.0 / (1f64.exp() - 1.0);
    println!(
        "first order, no smoothing: {e1:.4e} (leading term {leading:.4e}), {e2:.4e}, ratio {:.4}",
        e1 / e2
    );
    assert!(
        (e1 / leading - 1.0).abs() < 0.03,
        "error {e1} against the leading term {leading}"
    );
    assert!((1.94..2.06).contains(&(e1 / e2)), "ratio {}", e1 / e2);
}

/// Build-up with the 2003 smoothing, first-order scheme (dt = 0.4 dt_e):
/// the smoothed history relaxes with `α + dt_e` instead of α and the
/// recurrence `τ_n = 2ηε̇ (1 − (1 − dt/(α + dt_e))^n)` has
/// `(1 − dt/(α + dt_e))^{t/dt} ≈ e^{−t (1 − dt_e + dt/2)/α}` (α = 1), so
/// against the closed-form Maxwell stress the relative error is
/// `(dt_e − dt/2) t/(e^t − 1)` to first order, largest at t = α: 2.328e-2
/// at dt_e = 0.05. Measured: 2.2802e-2 (2.1 % below it) and 1.1519e-2 at
/// dt_e = 0.025 (ratio 1.980); bounds: within 3 % of the leading term,
/// ratio 1.94–2.06.
#[test]
fn buildup_with_smoothing_converges_to_the_closed_form_in_dt_e() {
    let [e1, e2] = buildup_errors(0.05, |dt_e| {
        vec![
            "elasticity.scheme=\"first_order\"".into(),
            format!("elasticity.dt_e={dt_e}"),
            format!("time.dt_max={}", 0.4 * dt_e),
        ]
    });
    let leading = (0.05 - 0.4 * 0.05 / 2.0) / (1f64.exp() - 1.0);
    println!(
        "first order, smoothing: {e1:.4e} (leading term {leading:.4e}), {e2:.4e}, ratio {:.4}",
        e1 / e2
    );
    assert!(
        (e1 / leading - 1.0).abs() < 0.03,
        "error {e1} against the leading term {leading}"
    );
    assert!((1.94..2.06).contains(&(e1 / e2)), "ratio {}", e1 / e2);
}

/// The default (exponential history over dt_e with exact smoothing) at
/// dt_e/α = 0.05: max relative error after one relaxation time measured at
/// 2.8e-15 with the Courant step (0.044) below dt_e and 3.5e-15 with a step
/// of dt_e/3: round-off, bounded at 45 ε = 1.0e-14.
#[test]
fn buildup_default_scheme_is_exact() {
    for extra in [None, Some("time.dt_max=0.016666666666666666")] {
        let mut o = vec![];
        o.extend(extra);
        let (_, reports) = run("stress-buildup.toml", &o);
        let e = window_error(&reports, 1.0, 3.0);
        println!("{extra:?}: {e:.3e}");
        for r in reports
            .iter()
            .filter(|r| r.analytic[0].is_some_and(|a| (r.probes[0] - a).abs() > 1e-6))
            .take(3)
        {
            println!(
                "  t {} dt {} probe {} analytic {:?}",
                r.time, r.dt, r.probes[0], r.analytic[0]
            );
        }
        assert!(e < 45.0 * f64::EPSILON, "{extra:?}: {e}");
    }
}

/// Relaxation (ASPECT's set-up): the first-order scheme without smoothing
/// converges at first order in dt; measured max relative error to 50 kyr:
/// 1.25 %, 0.63 %, 0.31 % at dt = 500, 250, 125 yr (ratio 2.0). The
/// exponential scheme is exact: 6.5e-15, round-off, bounded at
/// 85 ε = 1.9e-14.
#[test]
fn relaxation_error_is_first_order_in_dt_and_exact_by_default() {
    let errors: Vec<f64> = [500.0, 250.0, 125.0]
        .iter()
        .map(|dt| {
            let (_, r) = run(
                "stress-relaxation.toml",
                &[
                    "elasticity.scheme=\"first_order\"",
                    "elasticity.smoothing=false",
                    &format!("elasticity.dt_e={dt}"),
                ],
            );
            max_relative_error(&r, 0)
        })
        .collect();
    println!("first order: {errors:?}");
    for k in 1..3 {
        let ratio = errors[k - 1] / errors[k];
        assert!((1.8..2.2).contains(&ratio), "{errors:?}");
    }
    assert!(errors[0] < 0.015);
    let (_, r) = run("stress-relaxation.toml", &[]);
    let exact = max_relative_error(&r, 0);
    println!("exponential: {exact:.3e}");
    assert!(exact < 85.0 * f64::EPSILON, "exponential: {exact:e}");
}

/// Simple shear with Jaumann rotation (Underworld2's benchmark), dt_e/α = 0.1
/// and dt = dt_e/3 as Underworld2 runs it, for μ/η = 1, 0.5 and 2 (a
/// Deborah-number factor error would be invisible at 1 alone). Measured peak
/// errors: first order with smoothing 4.65 % at μ = η (Underworld2: 4.6 %,
/// its bound 5 %); default scheme 1.9e-8, 2.5e-7 and 1.1e-8 at μ = 100, 50
/// and 200 (bound 7.5e-7; the rotation over each step, with the increment
/// turned over half of it, is second order in the spin). Relaxation
/// rate after t = 1 (default scheme) μ/η to round-off (4e-15: the exponential
/// scheme is exact once the strain rate is zero); the first-order smoothing
/// relaxes with α + dt_e instead, 9 % slow at dt_e/α = 0.1. The default scheme
/// also at dt = dt_e and under a step that halves and doubles: max relative
/// error over t ≤ 2 of 9.4e-7 and 9.4e-7 (bound 2.8e-6).
#[test]
fn maxwell_shear_peak_and_relaxation_rate() {
    for mu in [100.0, 50.0, 200.0] {
        let alpha = 100.0 / mu;
        let dt_e = 0.1 * alpha;
        let common = [
            format!("materials.layer.shear_modulus={mu}"),
            format!("elasticity.dt_e={dt_e}"),
            format!("time.dt_max={}", dt_e / 3.0),
            "time.end=2.0".to_string(),
        ];
        for (scheme, bound) in [("first_order", 0.05), ("exponential", 7.5e-7)] {
            if scheme == "first_order" && mu != 100.0 {
                // Underworld2's bound is for μ = η; at μ/η = 0.5 the peak
                // comes at t = α/2 and the first-order error is 6.0 %.
                continue;
            }
            let mut o: Vec<&str> = common.iter().map(String::as_str).collect();
            let s = format!("elasticity.scheme=\"{scheme}\"");
            o.push(&s);
            let (_, reports) = run("maxwell-shear.toml", &o);
            let peak = reports
                .iter()
                .min_by(|a, b| (a.time - 1.0).abs().total_cmp(&(b.time - 1.0).abs()))
                .unwrap();
            let a = peak.analytic[0].unwrap();
            let err = (peak.probes[0] - a).abs() / a;
            println!(
                "μ = {mu}, {scheme}: peak {:.7} against {a:.7} ({err:.2e})",
                peak.probes[0]
            );
            assert!((peak.time - 1.0).abs() < 1e-9);
            assert!(err < bound, "μ = {mu}, {scheme}: peak error {err}");
            if scheme == "first_order" {
                // Its smoothing relaxes with α + dt_e: the rate is 1/1.1 of μ/η.
                continue;
            }
            // Decay rate after the wall stops, from the stress at t = 1.2 and 2.
            let at = |t: f64| {
                reports
                    .iter()
                    .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
                    .unwrap()
            };
            let (r1, r2) = (at(1.2), at(2.0));
            let rate = (r1.probes[0] / r2.probes[0]).ln() / (r2.time - r1.time);
            let exact = mu / 100.0;
            println!(
                "μ = {mu}, {scheme}: relaxation rate {rate:.6} against {exact} ({:.2e})",
                (rate - exact).abs() / exact
            );
            assert!(
                (rate - exact).abs() < 1e-12 * exact,
                "μ = {mu}, {scheme}: rate {rate} against {exact}"
            );
        }
    }
    // The default scheme under a step that halves and doubles (dt_e, dt_e/2,
    // dt_e/4, …) and at the Courant step of the scene (dt = dt_e): the whole
    // history for t ≤ 2 against the analytic τ_xz(t).
    for case in ["dt_e", "changing"] {
        let reports = run_with_steps(
            "maxwell-shear.toml",
            &["time.end=2.0"],
            |dt_e, k| step_of(case, dt_e, k),
            |_, _| (),
        );
        let e = max_relative_error(&reports, 0);
        println!(
            "μ = 100, exponential, {case}: max relative error {e:.2e} over {} steps",
            reports.len()
        );
        assert!(e < 2.8e-6, "{case}: {e}");
    }
}

/// The paper's §4 visco-elastic compressible case at 64², dt = 1e-3 s
/// (sample η = 1e6, ξ = 4e6 MPa·s, K = 3e5 MPa), at the scene's dt_e = 1e-2 s.
/// Measured max relative error of Vx at I over the run: 0.42 % at
/// μ = 1e4 MPa and 1.23 % at μ = 1e5 MPa (the paper: below 3 %; at the
/// default dt_e, longer than the run, 0.80 % and 1.53 %).
#[test]
fn viscoelastic_compression_matches_analytic_vx() {
    for (mu, bound) in [("1e4", 0.012), ("1e5", 0.02)] {
        let (_, reports) = run("compression-viscoelastic.toml", &[&format!("materials.sample.mu={mu}")]);
        let e = max_relative_error(&reports, 0);
        println!("μ = {mu}: vx_I max relative error {e:.4}");
        assert!(e < bound, "μ = {mu}: {e}");
    }
}

/// The §4 compression with the elastic interval down at the step (the
/// paper's 2001 scheme, dt_e = dt = 1e-3 s) and at the crossover
/// dt_e = 2e-2 s where the sample's μ dt_e passes the background's η, at
/// μ = 1e5 MPa and 32² (the defect shows as at 64², faster). Where the
/// sample's effective viscosity is below the background's, single-step
/// spikes of Vx at the free side came from the mixed elements' weight
/// jumps (`gather_coefficients`, "The uniform-stress share"). Measured max
/// relative error of Vx at I: 595 % before the uniform-stress share, 1.36 %
/// after (either scheme, with or without smoothing); at dt_e = 2e-2 s
/// 28.1 % before, 5.2 % after (64²: 0.57 % and 2.56 %).
#[test]
fn viscoelastic_compression_short_elastic_interval() {
    let cases = [
        ("1e-3", "exponential", "true", 0.04),
        ("1e-3", "first_order", "false", 0.04),
        ("2e-2", "exponential", "true", 0.12),
    ];
    for (dt_e, scheme, smoothing, bound) in cases {
        let (_, reports) = run(
            "compression-viscoelastic.toml",
            &[
                "mesh.nx=32",
                "mesh.nz=32",
                "materials.sample.mu=1e5",
                &format!("elasticity.dt_e={dt_e}"),
                &format!("elasticity.scheme=\"{scheme}\""),
                &format!("elasticity.smoothing={smoothing}"),
            ],
        );
        let e = max_relative_error(&reports, 0);
        println!("dt_e = {dt_e}, {scheme}, smoothing {smoothing}: vx_I max relative error {e:.4}");
        assert!(e < bound, "dt_e = {dt_e}, {scheme}, smoothing {smoothing}: {e}");
    }
}

/// A pre-stressed elastic box in rigid rotation: over a full turn (142
/// steps) the stress turns with the material, τ = (cos 2ωt, sin 2ωt), and its
/// invariant stays constant. Measured: the components lag the exact angle
/// by the Cayley rotation's phase error, 8.1e-3 rad after the turn; the
/// invariant stays constant to 1.2e-11 with every matrix factorised
/// (round-off over 142 steps: the Cayley rotation is orthogonal) and to
/// 2.1e-10 with the drifting matrices solved by CG on the old factor (its
/// tolerance, 1e-12 in the energy norm, leaves a strain rate of that order
/// in the rigid rotation, which the elastic update turns into stress;
/// 6.4e-11 before the pressure iteration started from the pressure
/// extrapolated in time: the pressure of a rigid rotation is round-off,
/// and its extrapolation moves the right-hand side by round-off, so CG
/// iterates to its tolerance where the last velocity used to pass as it
/// was).
#[test]
fn stress_rotates_with_the_material() {
    for (reuse, bound) in [("false", 3e-11), ("true", 6.4e-10)] {
        let (_, reports) = run("rotation.toml", &[&format!("solver.reuse_factor={reuse}")]);
        let mut j2: f64 = 0.0;
        let mut comp: f64 = 0.0;
        for r in &reports {
            j2 = j2.max((r.probes[0] - 1.0).abs());
            let (c, s) = ((2.0 * r.time).cos(), (2.0 * r.time).sin());
            comp = comp.max((r.probes[1] - c).abs()).max((r.probes[2] - s).abs());
        }
        println!("reuse {reuse}: invariant drift {j2:.2e}, component error {comp:.2e}");
        assert!(j2 < bound, "reuse {reuse}: invariant drift {j2}");
        assert!(comp < 1.5e-2, "reuse {reuse}: component error {comp}");
    }
}

/// The step sequences the visco-elastic tests run under: the Courant step
/// (at most dt_e), dt_e/3, and a step that halves and doubles (dt_e, dt_e/2,
/// dt_e/4, dt_e/2, …).
const STEP_CASES: [&str; 3] = ["dt_e", "dt_e/3", "changing"];

fn step_of(case: &str, dt_e: f64, k: usize) -> f64 {
    match case {
        "dt_e" => dt_e,
        "dt_e/3" => dt_e / 3.0,
        _ => changing_step(dt_e, k),
    }
}

/// The Deborah-number scene: the probe follows its analytic curve, at dt_e,
/// at dt_e/3 and under a changing step (measured max relative errors 9.9e-7,
/// 1.1e-7 and 9.9e-7; bound 3e-6), and changing μ moves the response between
/// the limits: the stress at the end of loading against the Jaumann-rate
/// Maxwell value (`analytic::MaxwellShear`), which is the viscous ηV/h at
/// De = 0.1 and the elastic μVT/h less 5.0 % at De = 10 (relaxation and
/// rotation). Measured errors 1.0e-8 (De = 0.1; bound 3.1e-8) and 9.4e-5
/// (De = 10, where dt = dt_e = 0.5: eight steps to the release; bound
/// 2.8e-4).
#[test]
fn deborah_number_moves_the_response_between_limits() {
    for case in STEP_CASES {
        let bound = 3e-6;
        let reports = run_with_steps("deborah.toml", &[], |dt_e, k| step_of(case, dt_e, k), |_, _| ());
        let e = max_relative_error(&reports, 0);
        println!(
            "De = 1, {case}: max relative error {e:.2e} over {} steps",
            reports.len()
        );
        assert!(e < bound, "{case}: {e}");
    }
    let at_release = |reports: &[vepic::StepReport]| {
        reports
            .iter()
            .min_by(|a, b| (a.time - 1.0).abs().total_cmp(&(b.time - 1.0).abs()))
            .unwrap()
            .probes[0]
    };
    // At the release (V = 0.1, h = η = 1) the Jaumann-rate Maxwell stress is
    // the viscous limit ηV/h = 0.1 to 1.5e-4 at De = 0.1, and the elastic
    // μVT/h = 0.01 less 5.0 % at De = 10 (the layer relaxes, and its stress
    // turns, while it is loaded).
    for (mu, de, bound) in [(10.0, 0.1f64, 3.1e-8), (0.1, 10.0, 2.8e-4)] {
        let (_, reports) = run("deborah.toml", &[&format!("materials.layer.mu={mu}")]);
        let v = at_release(&reports);
        let exact = vepic::analytic::MaxwellShear {
            speed: 0.1,
            height: 1.0,
            until: 1.0,
            viscosity: 1.0,
            shear_modulus: mu,
        }
        .tau_xz(1.0);
        let limit = if de < 1.0 { 0.1 } else { 0.1 / de };
        let err = (v - exact).abs() / exact;
        println!(
            "De = {de}: τ(1) = {v:.6e}, Maxwell {exact:.6e} (error {err:.2e}), {:.2e} from the limit {limit}",
            (v - limit).abs() / limit
        );
        assert!(err < bound, "De = {de}: {v} against {exact}");
    }
}

/// The fast subset of `vepic stability` (dt_e/α ∈ {0.01, 1, 100} × Courant
/// ∈ {0.1, 1}, build-up and visco-elastic compression, all three schemes):
/// with smoothing on, no cell blows up. Measured: every
/// cell of the full 5 × 4 map is stable for all three schemes.
#[test]
fn stability_map_has_no_blow_up_with_smoothing() {
    let cells = vepic::stability::map(true);
    assert_eq!(cells.len(), 2 * 3 * 3 * 2);
    for c in &cells {
        println!(
            "{} | {} | {} | {} | {} | {:?}",
            c.case, c.scheme, c.deborah, c.courant, c.status, c.error
        );
        if c.scheme.contains("smoothing") {
            assert_eq!(c.status, "stable", "{c:?}");
        }
        assert_ne!(c.status, "error", "{c:?}");
    }
}

/// The sign of the history force (eq. 16) where the history stress is not
/// uniform: an elastic slab (η = 1e4, μ = 1, α = 1e4; periodic sides, no-slip
/// base, free-slip top) whose layer 0.4 < z < 0.6 starts with a shear stress
/// τ_xz = τ0 = 1e-4. The stress jump at the layer's faces is not in
/// equilibrium; with a traction-free top the equilibrium stress is zero, so
/// the layer springs back elastically by the shear strain γ = −τ0/μ: the
/// material above the layer moves by Δx = −τ0 · 0.2/μ = −2e-5, the middle of
/// the layer by half of it, below nothing, and then everything rests. The
/// discrete jump over one interval h is `−(τ0/μ) a/(η_eff/μ h)` per unit
/// height: exactly −τ0/μ for the first-order scheme, `x/(e^x − 1)` of it for
/// the exponential one (x = h/α = 1e-5; summed over smoothed steps below). With the history force's sign
/// reversed the slab moves the other way and the stress doubles every step.
/// With dt = dt_e/4 the smoothing spreads the spring-back over a few dt_e
/// (each step takes φ ≈ 1/4 of what is left), so the run lasts 20 dt_e.
/// Measured: tracer displacements within 1.5e-8 of the closed form (the
/// layer faces lie on element edges, so Q1 holds the kinked profile), and the
/// stress left in the layer is the smoothing's (1 − φ)^n to 1e-4 (at dt = dt_e
/// 5e-18 τ0), for both schemes, with dt = dt_e and dt = dt_e/4.
#[test]
fn nonuniform_history_stress_springs_back_elastically() {
    let text = r#"
title = "elastic spring-back of a pre-stressed layer"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 8
nz = 10
[materials.slab]
viscosity = 1e4
shear_modulus = 1.0
[[geometry]]
shape = "everywhere"
material = "slab"
[[geometry]]
shape = "layer"
material = "slab"
z = [0.4, 0.6]
stress = [0.0, 1e-4]
[boundary]
left = "periodic"
right = "periodic"
bottom = "no_slip"
top = "free_slip"
[elasticity]
dt_e = 0.1
[time]
end = 2.0
[[probes]]
name = "x_below"
quantity = "x"
tracer = [0.5, 0.2]
[[probes]]
name = "x_middle"
quantity = "x"
tracer = [0.5, 0.5]
[[probes]]
name = "x_above"
quantity = "x"
tracer = [0.5, 0.8]
[[probes]]
name = "layer_tau_xz"
quantity = "tau_xz"
region = { x = [0.0, 1.0], z = [0.42, 0.58] }
"#;
    let (tau0, mu) = (1e-4, 1.0);
    for scheme in ["exponential", "first_order"] {
        for dt_max in [0.1, 0.025] {
            let scene = vepic::scene::Scene::from_text(
                std::path::Path::new("spring-back.toml"),
                text,
                &[
                    format!("elasticity.scheme=\"{scheme}\""),
                    format!("time.dt_max={dt_max}"),
                ],
            )
            .unwrap();
            let mut model = vepic::Model::new(scene.spec).unwrap();
            let mut last = None;
            while !model.finished() {
                last = Some(model.step().unwrap());
            }
            let r = last.unwrap();
            // The exponential scheme's spring-back, summed over the steps
            // (each leaves 1 − φ of the stress): `y e^{−x}/(1 − e^{−y})` of
            // −τ0/μ, x = dt_e/α, y = dt/α (`x/(e^x − 1)` at dt = dt_e).
            let (x, y): (f64, f64) = (0.1 / 1e4, dt_max / 1e4);
            let factor = if scheme == "exponential" {
                y * (-x).exp() / -(-y).exp_m1()
            } else {
                1.0
            };
            let full = -tau0 * 0.2 / mu * factor;
            let mut worst: f64 = 0.0;
            for (k, expected) in [(0, 0.0), (1, 0.5 * full), (2, full)] {
                let moved = r.probes[k] - 0.5;
                worst = worst.max((moved - expected).abs() / full.abs());
            }
            // What the smoothing leaves of τ0 after n steps: (1 − φ)^n, with
            // φ = dt/dt_e (first order) or (1 − e^{−y})/(1 − e^{−x}).
            let phi = if scheme == "exponential" {
                (-y).exp_m1() / (-x).exp_m1()
            } else {
                dt_max / 0.1
            };
            let expected_left = (1.0 - phi).powi(r.step as i32);
            let left = r.probes[3] / tau0;
            println!(
                "{scheme}, dt = {dt_max}: displacement error {worst:.2e} of τ0 h/μ, layer stress {left:.3e} τ0 (expected {expected_left:.3e})"
            );
            assert!(worst < 5e-8, "{scheme} dt {dt_max}: displacement off by {worst:.3e}");
            assert!(
                (left - expected_left).abs() < 1e-3 * expected_left + 1e-15,
                "{scheme} dt {dt_max}: stress left {left:.3e} τ0, expected {expected_left:.3e}"
            );
        }
    }
}
