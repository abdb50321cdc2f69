//! Brittle failure (paper §5.2, eqs. 31–36): von Mises yield in the
//! visco-elastic build-up, and the yield surface under a changing step.

use crate::common::{changing_step, load, run, run_with_steps};
use vepic::Model;

/// The VEP build-up (`stress-buildup.toml` with von Mises τ_y = 0.015: pure
/// shear at ε̇ = 0.01, η = μ = 1, α = 1, dt_e = 0.05) run under a given
/// history scheme and a step sequence (`dt_max` of step k is `steps(k)`).
/// Returns each step's (time, dt, mean τ_xx, mean plastic strain).
fn vep_buildup(scheme: &str, smoothing: bool, steps: impl Fn(usize) -> f64, end: f64) -> Vec<(f64, f64, f64, f64)> {
    let (scheme, smoothing, end) = (
        format!("elasticity.scheme=\"{scheme}\""),
        format!("elasticity.smoothing={smoothing}"),
        format!("time.end={end}"),
    );
    let overrides = ["materials.body.yield={ cohesion = 0.015 }", &scheme, &smoothing, &end];
    let mut eps = Vec::new();
    let reports = run_with_steps(
        "stress-buildup.toml",
        &overrides,
        |_, k| steps(k),
        |model, r| {
            assert!(r.nonlinear.converged, "{:?}", r.nonlinear);
            let h = &model.swarm().history;
            eps.push(h.plastic_strain.iter().sum::<f64>() / model.swarm().len() as f64);
        },
    );
    reports
        .iter()
        .zip(eps)
        .map(|(r, eps)| (r.time, r.dt, r.probes[0], eps))
        .collect()
}

/// The scheme's own visco-elastic stress after each step of `rows` with no
/// yield, from its scalar recurrence for a constant strain rate
/// (independent of the particle code): exponential `τ ← e^{−dt/α} τ +
/// (1 − e^{−dt/α}) 2ηε̇` (the exact Maxwell stress); first order with
/// smoothing `τ ← τ + dt (2ηε̇ − τ)/(α + dt_e)` (2003); first order without
/// `τ ← (τ + 2ηε̇ dt/α)/(1 + dt/α)` (2001, eq. 13).
fn maxwell_recurrence(scheme: &str, smoothing: bool, rows: &[(f64, f64, f64, f64)]) -> Vec<f64> {
    let (alpha, dt_e, tau_ss) = (1.0, 0.05, 0.02);
    let mut tau: f64 = 0.0;
    rows.iter()
        .map(|&(_, dt, _, _)| {
            tau = match (scheme, smoothing) {
                ("exponential", _) => (-dt / alpha).exp() * tau - (-dt / alpha).exp_m1() * tau_ss,
                (_, true) => tau + dt * (tau_ss - tau) / (alpha + dt_e),
                _ => (tau + tau_ss * dt / alpha) / (1.0 + dt / alpha),
            };
            tau
        })
        .collect()
}

/// A yielding elastic material follows `min(τ_ve(t), τ_y)` at any step, for
/// both history schemes, with and without smoothing, at steps dt_e, dt_e/2,
/// dt_e/5, dt_e/10 and under a step that halves and doubles
/// (dt_e, dt_e/2, dt_e/4, dt_e/2, …): `τ_ve` is the scheme's own recurrence,
/// which for the exponential scheme is the exact Maxwell stress. The
/// yield test on the solve's trial stress (the stress after dt_e) made
/// yield start early with smoothing: 0.38 % at dt_e/2 up to 1.40 % at
/// dt_e/10. Measured now: at most 1.2e-14 of τ_y (round-off over 40–400
/// steps).
#[test]
fn vep_buildup_yields_exactly_where_the_maxwell_stress_reaches_tau_y() {
    let dt_e = 0.05;
    let mut yielded_steps = 0;
    for (scheme, smoothing) in [
        ("exponential", true),
        ("first_order", true),
        ("exponential", false),
        ("first_order", false),
    ] {
        for div in [1.0, 2.0, 5.0, 10.0, 0.0] {
            let steps = |k: usize| if div > 0.0 { dt_e / div } else { changing_step(dt_e, k) };
            let rows = vep_buildup(scheme, smoothing, steps, 2.0);
            let reference = maxwell_recurrence(scheme, smoothing, &rows);
            let mut worst: f64 = 0.0;
            for (row, tau_ve) in rows.iter().zip(&reference) {
                worst = worst.max((row.2 - tau_ve.min(0.015)).abs() / 0.015);
                yielded_steps += usize::from(*tau_ve > 0.015);
            }
            let case = if div > 0.0 {
                format!("dt_e/{div}")
            } else {
                "changing".into()
            };
            println!("{scheme}, smoothing {smoothing}, {case}: max |τ − min(τ_ve, τ_y)|/τ_y = {worst:.2e}");
            assert!(worst < 4e-14, "{scheme} smoothing {smoothing} {case}: {worst:.3e}");
        }
    }
    assert!(yielded_steps > 200, "{yielded_steps} steps at yield");
}

/// Plastic strain of the VEP build-up against its closed form: once at
/// yield the stress stays at τ_y, so the plastic rate is ε̇ − τ_y/(2η) and
/// ε_p(t) = (ε̇ − τ_y/2η)(t − t_y), t_y = α ln(2ηε̇/(2ηε̇ − τ_y)) = ln 4:
/// 4.03e-3 at t = 3. The old increment `dt (1 − λ)|D̂|` gave 2.58e-4 (15×
/// too small). Measured errors at t = 3, exponential scheme (with or
/// without smoothing): 1.6e-4 at dt_e, 7.2e-6 at dt_e/5, 1.6e-4 with a step
/// that halves and doubles; first order with smoothing, whose own yield time
/// is off by its first-order error in dt_e: 2.1 %, 3.9 %, 2.8 %.
#[test]
fn vep_buildup_plastic_strain_matches_its_closed_form() {
    let closed = (0.01 - 0.015 / 2.0) * (3.0 - 4f64.ln());
    let dt_e = 0.05;
    let cases = [
        ("exponential", true, [5e-4, 2.5e-5, 5e-4]),
        ("exponential", false, [5e-4, 2.5e-5, 5e-4]),
        ("first_order", true, [0.06, 0.1, 0.08]),
    ];
    for (scheme, smoothing, bounds) in cases {
        for (case, bound) in ["dt_e", "dt_e/5", "changing"].into_iter().zip(bounds) {
            let steps = |k: usize| match case {
                "dt_e" => dt_e,
                "dt_e/5" => dt_e / 5.0,
                _ => changing_step(dt_e, k),
            };
            let rows = vep_buildup(scheme, smoothing, steps, 3.0);
            let eps = rows.last().unwrap().3;
            let err = (eps - closed).abs() / closed;
            println!(
                "{scheme} (smoothing {smoothing}) {case}: ε_p(3) = {eps:.5e} (closed form {closed:.5e}), error {err:.2e}"
            );
            assert!(
                err < bound,
                "{scheme} {case}: ε_p = {eps:.4e}, closed form {closed:.4e}"
            );
        }
    }
}

/// Angle (degrees from the shortening direction x) of the right-hand shear
/// band: a least-squares line z(x) through the yielding particles with
/// x > 0.15 (beyond the seed).
fn band_angle(model: &Model) -> f64 {
    let s = &model.swarm();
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
/// (docs/benchmarks.md B6). Measured angle of the right band: 42.6° at 64×16, 43.2°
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
    let k = |name: &str| model.probes().iter().position(|p| p.name == name).unwrap();
    let (zl, zr) = (last.probes[k("z_left_plate")], last.probes[k("z_right_plate")]);
    println!("left plate at z = {zl:.3}, right plate at z = {zr:.3}");
    assert!(zr < zl - 0.08, "left {zl}, right {zr}");
    let plate = model.materials().iter().position(|m| m.name == "plate").unwrap() as u16;
    let s = &model.swarm();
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
    while model.time() < 2.0 {
        model.step().unwrap();
    }
    let change = vepic::model::MaterialChange {
        cohesion: Some(0.01),
        ..Default::default()
    };
    model.change_material(0, change).unwrap();
    let r = model.step().unwrap();
    assert!((r.probes[0] - 0.01).abs() < 1e-12, "{}", r.probes[0]);
}

/// A viscous–plastic scene reports the yielded stress: `√J₂ = 2 λ η |D̂|`
/// stays on or below τ_y = 1 in the shear bands of `shear-bands.toml`
/// (64 × 16, after 3 steps, read where the particles are after the step, as
/// the window and the recorder read them), except where the viscosity floor
/// holds a particle. The old report, `2 η |D̂|` with the material's η, put
/// every band particle above yield (up to 1.32 τ_y here). Measured now:
/// largest √J₂/τ_y − 1 over the layer 2.2e-16, with 412 particles on the
/// surface.
#[test]
fn viscous_plastic_stress_reported_on_the_yield_surface() {
    use vepic::probe::{Quantity, particle_quantity};
    let scene = load("shear-bands.toml", &["mesh.nx=64", "mesh.nz=16"]);
    let mut model = Model::new(scene.spec).unwrap();
    for _ in 0..3 {
        model.step().unwrap();
    }
    let floor = model.nonlinear().viscosity_floor;
    let mut on_surface = 0;
    let mut worst: f64 = f64::NEG_INFINITY;
    let mut unyielded: f64 = 0.0;
    for p in 0..model.swarm().len() {
        let m = &model.materials()[model.swarm().material[p] as usize];
        let Some(law) = &m.yield_law else { continue };
        let j2 = particle_quantity(&model, Quantity::SqrtJ2, p);
        let rate = particle_quantity(&model, Quantity::StrainRate, p);
        unyielded = unyielded.max(2.0 * m.viscosity * rate / law.cohesion);
        // The floor's stress, where it is above yield, is the floor's.
        let floored = 2.0 * floor * rate;
        let bound = law.cohesion.max(floored);
        worst = worst.max(j2 / bound - 1.0);
        on_surface += usize::from(j2 >= law.cohesion * (1.0 - 1e-12));
    }
    println!(
        "{on_surface} particles on the yield surface, largest √J₂/τ_y − 1 = {worst:.2e} (the unyielded 2η|D̂| reaches {unyielded:.2} τ_y)"
    );
    assert!(on_surface > 50, "{on_surface} particles on the surface");
    assert!(worst < 1e-12, "√J₂ above yield by {worst:.3e}");
}

/// Tosi et al. (2015)'s composite viscoplastic law (their eqs. 7–8:
/// `η = 2(1/η_lin + 1/(η* + σ_y/ε̇))⁻¹`, `ε̇ = √(ε̇:ε̇)`), in a homogeneous
/// viscous square under the pure shear `v = (ε̇₀x, −ε̇₀z)`, ε̇₀ = 0.01:
/// `ε̇ = √2 ε̇₀`, and with η_lin = 1, σ_y = 0.005, η* = 1e-3 by hand
/// `η_pl = 1e-3 + 0.005/(0.01√2) = 0.354553`, `η = 2/(1 + 1/η_pl) = 0.523497`,
/// `τ_xx = 2 η ε̇₀ = 0.0104699`. Measured: the same to 1e-12 (the flow is
/// imposed on every side, so the law is all that is tested). With a large
/// σ_y the factor 2 shows: τ_xx → 2 · 2 η_lin ε̇₀.
#[test]
fn tosi_composite_law_gives_its_closed_form_stress() {
    const TEXT: &str = r#"title = "composite"
units = "nondimensional"
[mesh]
x = [-0.5, 0.5]
z = [-0.5, 0.5]
nx = 4
nz = 4
[materials.body]
viscosity = 1.0
yield = { cohesion = 0.005, composite_viscosity = 1e-3 }
[[geometry]]
shape = "everywhere"
material = "body"
[boundary]
left = { type = "flow", gradient = [[0.01, 0.0], [0.0, -0.01]] }
right = { type = "flow", gradient = [[0.01, 0.0], [0.0, -0.01]] }
bottom = { type = "flow", gradient = [[0.01, 0.0], [0.0, -0.01]] }
top = { type = "flow", gradient = [[0.01, 0.0], [0.0, -0.01]] }
[time]
end = 0.3
dt_max = 0.1
[[probes]]
name = "tau_xx"
quantity = "tau_xx"
domain = true
"#;
    let stress = |cohesion: f64| {
        let set = vec![format!("materials.body.yield.cohesion={cohesion}")];
        let scene = vepic::scene::Scene::from_text(std::path::Path::new("c.toml"), TEXT, &set).expect("scene");
        let mut model = vepic::Model::new(scene.spec).expect("model");
        let mut last = 0.0;
        while !model.finished() {
            last = model.step().expect("step").probes[0];
        }
        last
    };
    let rate = std::f64::consts::SQRT_2 * 0.01;
    let eta_pl = 1e-3 + 0.005 / rate;
    let want = 2.0 * (2.0 / (1.0 + 1.0 / eta_pl)) * 0.01;
    let got = stress(0.005);
    println!("τ_xx = {got:.9e} against {want:.9e}");
    assert!((got / want - 1.0).abs() < 1e-9, "{got} against {want}");
    let unyielded = stress(1e6);
    assert!(
        (unyielded / 0.04 - 1.0).abs() < 1e-6,
        "{unyielded} against 2 · 2 η ε̇ = 0.04"
    );
}

/// The Drucker–Prager build-up: `stress-buildup.toml` (η = μ = 1,
/// dt_e = 0.05) made compressible with a bulk modulus K = 1, yield
/// C = 0.005, φ = 30°, and the prescribed flow `v = G x` with
/// `G = [[0.005, 0], [0, −0.015]]`: `D̂_xx = 0.01`, divergence −0.01, so the
/// pressure grows as `p = 0.01 t` and the yield stress with it. Returns each
/// step's (time, mean τ_xx, mean plastic strain, mean pressure).
fn dp_buildup(steps: impl Fn(usize) -> f64, end: f64) -> Vec<(f64, f64, f64, f64)> {
    // The scene without its von Mises-free closed form (whose flow is
    // incompressible) and with a whole-box probe of τ_xx.
    let path = crate::common::scene_path("stress-buildup.toml");
    let text = std::fs::read_to_string(&path).expect("scene");
    let (body, _) = text.split_once("[[probes]]").expect("the scene has probes");
    let text = format!("{body}[[probes]]\nname = \"tau_xx\"\nquantity = \"tau_xx\"\ndomain = true\n");
    let flow = "{ type = \"flow\", gradient = [[0.005, 0.0], [0.0, -0.015]] }";
    let mut overrides: Vec<String> = ["left", "right", "bottom", "top"]
        .iter()
        .map(|s| format!("boundary.{s}={flow}"))
        .collect();
    overrides.extend([
        "materials.body.yield={ cohesion = 0.005, friction_angle = 30.0 }".to_string(),
        "materials.body.bulk_modulus=1.0".to_string(),
        format!("time.end={end}"),
    ]);
    let scene = vepic::scene::Scene::from_text(&path, &text, &overrides).expect("scene");
    let mut model = Model::new(scene.spec).expect("model");
    let mut rows = Vec::new();
    let mut k = 0;
    while !model.finished() {
        model.set_dt_max(Some(steps(k))).expect("a positive step");
        let r = model.step().expect("step");
        assert!(r.nonlinear.converged, "{:?}", r.nonlinear);
        let h = &model.swarm().history;
        let n = model.swarm().len() as f64;
        rows.push((
            r.time,
            r.probes[0],
            h.plastic_strain.iter().sum::<f64>() / n,
            h.pressure.iter().sum::<f64>() / n,
        ));
        k += 1;
    }
    rows
}

/// The closed form of [`dp_buildup`]'s sample.
fn dp_closed_form() -> vepic::analytic::DruckerPragerBuildup {
    vepic::analytic::DruckerPragerBuildup {
        strain_rate: 0.01,
        divergence: -0.01,
        viscosity: 1.0,
        shear_modulus: 1.0,
        bulk_modulus: 1.0,
        cohesion: 0.005,
        friction_angle: 30f64.to_radians(),
    }
}

/// The closed form itself: it satisfies the Maxwell law with the plastic
/// rate it states (`τ̇/2μ + τ/2η + ε̇_p = ε̇`, central differences with
/// `h = 1e-5`: residual at most 1.4e-13 measured, the differences'
/// round-off), stays on the yield surface between onset and unloading, and
/// reduces to the von Mises onset `t₁ = α ln(T/(T − C))` when φ = 0 (one
/// ulp, 5.6e-17, measured).
#[test]
fn drucker_prager_closed_form_satisfies_its_laws() {
    let dp = dp_closed_form();
    let (t1, t2) = (dp.yield_time().expect("yields"), dp.unloading_time());
    println!("onset t₁ = {t1:.6}, unloading t₂ = {t2:.6}");
    assert!(0.0 < t1 && t1 < t2);
    let h = 1e-5;
    for t in [0.5 * t1, 0.5 * (t1 + t2), t2 - 0.1, t2 + 0.5] {
        let rate = |f: &dyn Fn(f64) -> f64| (f(t + h) - f(t - h)) / (2.0 * h);
        let residual = rate(&|t| dp.tau_xx(t)) / 2.0 + dp.tau_xx(t) / 2.0 + rate(&|t| dp.plastic_strain(t)) - 0.01;
        assert!(residual.abs() < 4e-13, "t = {t}: Maxwell residual {residual:.3e}");
        assert!(
            dp.tau_xx(t) <= dp.yield_stress(t) * (1.0 + 1e-15),
            "t = {t}: above yield"
        );
    }
    assert_eq!(dp.tau_xx(0.5 * (t1 + t2)), dp.yield_stress(0.5 * (t1 + t2)));
    let von_mises = vepic::analytic::DruckerPragerBuildup {
        friction_angle: 0.0,
        ..dp
    };
    let t1_vm = von_mises.yield_time().expect("yields");
    assert!((t1_vm - (0.02f64 / 0.015).ln()).abs() < 1.6e-16, "{t1_vm}");
}

/// Drucker–Prager in the build-up follows its closed form at any step:
/// τ_y is evaluated at the pressure of the end of the step (the one the
/// stored stress is returned at). With the pressure of the start of the
/// step the stress lagged by `s dt` (`s = K|d| sin φ`): 3.9, 2.0, 0.81,
/// 0.40 % of τ_y low at dt_e, dt_e/2, dt_e/5, dt_e/10, and the plastic
/// strain at t = 2 8.5, 4.3, 1.7, 0.85 % high (first order). Measured now
/// over the 40–400 steps: stress within 7.6e-15, 9.6e-15, 8.0e-15, 1.1e-14
/// of τ_y (round-off), the pressure within 3.1e-14 of `p = 0.01 t`, and the
/// plastic strain at t = 2 off by 1.2e-4, 7.2e-6, 5.6e-6, 7.1e-7: second
/// order overall, mostly from the onset step, whose share depends on where
/// `t₁` falls in it (so the errors between are not monotone; the von Mises
/// build-up's are of the same size). At steady yield the increment
/// `dt (|τ_ve| − τ_y)/(2G)` with `τ_y` growing at rate `s` differs from
/// the exact `∫ D_p` by `s α² (dt/α)³/(24 η)` per step
/// (`dt/(1 − e^{−dt/α}) = α + dt/2 + dt²/(12α) + …`).
#[test]
fn drucker_prager_buildup_follows_its_closed_form_at_any_step() {
    let dp = dp_closed_form();
    let dt_e = 0.05;
    let end = 2.0;
    assert!(end + dt_e < dp.unloading_time(), "the run ends at yield");
    let mut yielded = 0;
    for (div, eps_bound) in [(1.0, 3.5e-4), (2.0, 2e-5), (5.0, 1.6e-5), (10.0, 2e-6)] {
        let rows = dp_buildup(|_| dt_e / div, end);
        let (mut stress, mut pressure): (f64, f64) = (0.0, 0.0);
        for &(t, tau, _, p) in &rows {
            stress = stress.max((tau - dp.tau_xx(t)).abs() / dp.yield_stress(t));
            pressure = pressure.max((p - dp.pressure(t)).abs() / dp.pressure(t));
            yielded += usize::from(t > dp.yield_time().unwrap_or(f64::INFINITY));
        }
        let &(t, _, eps, _) = rows.last().expect("steps");
        let eps_err = (eps - dp.plastic_strain(t)).abs() / dp.plastic_strain(t);
        println!(
            "dt_e/{div}: max |τ − τ_exact|/τ_y = {stress:.2e}, pressure {pressure:.2e}, ε_p({t:.3}) = {eps:.6e} against {:.6e} ({eps_err:.2e})",
            dp.plastic_strain(t)
        );
        assert!(stress < 3e-14, "dt_e/{div}: stress {stress:.3e} of τ_y");
        assert!(pressure < 9e-14, "dt_e/{div}: pressure {pressure:.3e}");
        assert!(eps_err < eps_bound, "dt_e/{div}: plastic strain {eps_err:.3e}");
    }
    assert!(yielded > 300, "{yielded} steps at yield");
}

/// A stress-driven Drucker–Prager sample: the unit square squeezed by its
/// top wall at V = 0.01 (free-slip base and axis x = 0), spreading through
/// its open, traction-free side x = 1, η = μ = K = 1, C = 0.0045, φ = 30°,
/// dt_e = 0.05. Its lateral rate is not prescribed: the load (σ_xx = 0 on the
/// free side) decides it.
struct FreeSideRow {
    t: f64,
    /// The solve's Vx at (1, 0.5).
    vx: f64,
    /// The mean stored pressure.
    p: f64,
    /// Particles the solve weakens (`λ < 1`).
    solve_yielding: usize,
    /// Particles whose stored stress was returned to the yield surface.
    stored_yielding: usize,
}

fn dp_free_side(dt: f64, end: f64) -> Vec<FreeSideRow> {
    let text = format!(
        r#"title = "free side"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 4
nz = 4
[materials.body]
viscosity = 1.0
shear_modulus = 1.0
bulk_modulus = 1.0
yield = {{ cohesion = 0.0045, friction_angle = 30.0 }}
[[geometry]]
shape = "everywhere"
material = "body"
[boundary]
left = "free_slip"
right = "open"
bottom = "free_slip"
top = {{ type = "moving_wall", vz = -0.01 }}
[elasticity]
dt_e = 0.05
[time]
end = {end}
dt_max = {dt}
courant = 100.0
[[probes]]
name = "vx"
quantity = "vx"
point = [1.0, 0.5]
"#
    );
    let scene = vepic::scene::Scene::from_text(std::path::Path::new("free-side.toml"), &text, &[]).expect("scene");
    let mut model = Model::new(scene.spec).expect("model");
    let mut rows = Vec::new();
    while !model.finished() {
        let r = model.step().expect("step");
        assert!(r.nonlinear.converged, "{:?}", r.nonlinear);
        let h = &model.swarm().history;
        rows.push(FreeSideRow {
            t: r.time,
            vx: r.probes[0],
            p: h.pressure.iter().sum::<f64>() / h.pressure.len() as f64,
            solve_yielding: r.nonlinear.yielding,
            stored_yielding: h.plastic_fraction.iter().filter(|&&f| f > 0.0).count(),
        });
    }
    rows
}

/// The free-side sample's exact continuum solution. Before yield it is the
/// visco-elastic compression ([`vepic::analytic::Compression`]); σ_xx = 0
/// makes `τ_xx = p`, so it yields where `p = τ_y(p) = C cos φ + p sin φ`,
/// at `p* = C cos φ/(1 − sin φ)`. From then on `p = p*` (a larger p would
/// need `τ_xx = p > τ_y(p)`), so `ṗ = 0`, the sample deforms at constant
/// volume with `D_xx = −D_zz = V/H`, and the plastic rate
/// `V/H − p*/(2η)` stays positive (loading). Returns `(t_y, p*)` and the
/// compression.
fn dp_free_side_exact() -> (f64, f64, vepic::analytic::Compression) {
    let c = vepic::analytic::Compression {
        speed: 0.01,
        h0: 1.0,
        z_base: 0.0,
        x_axis: 0.0,
        viscosity: 1.0,
        bulk_viscosity: None,
        shear_modulus: Some(1.0),
        bulk_modulus: Some(1.0),
    };
    let (sin, cos) = 30f64.to_radians().sin_cos();
    let p_yield = 0.0045 * cos / (1.0 - sin);
    let (mut lo, mut hi) = (0.0, 2.0);
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if c.viscoelastic_state(mid).0 < p_yield {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (hi, p_yield, c)
}

/// A stress-driven sample ([`dp_free_side`]), whose flow the yield decides:
/// the solve yields on its trial stress over dt_e, the stored stress on its
/// own (`vepic::plasticity`, module docs). Measured:
///
/// - the solve weakens the sample 0, 0, 2, 5 steps before its stored stress
///   yields at dt = dt_e, /2, /5, /10 (up to dt_e/2 early);
/// - the fine-step run (dt_e/40) yields at 0.960, 0.021 before the
///   continuum onset t_y = 0.980875 (the smoothing's own error is 8.8e-4:
///   the rest is the solve's early yield, which reaches the answer there);
///   dt_e, /2, /5, /10 yield at 1.000, 0.975, 0.970, 0.965;
/// - against the fine run at the multiples of dt_e (the onset step left
///   out), Vx off by 1.6e-2, 1.9e-1, 7.8e-2, 3.0e-2 of V before yield and
///   5.8e-2, 3.5e-2, 9.4e-3, 3.9e-3 after, the pressure by 6.8e-4, 2.6e-3,
///   1.1e-3, 4.3e-4 of p* before and 3.7e-3, 3.8e-3, 1.3e-3, 5.5e-4 after;
/// - at t = 2 the continuum's plastic state: Vx against V/H off by 8.1e-4,
///   7.1e-6, 1.0e-4, 5.2e-5 of V, the pressure against p* by 4.9e-6,
///   1.5e-5, 9.3e-9, 9.4e-10.
///
/// Bounds are at most 3× these.
#[test]
fn drucker_prager_free_side_yields_early_in_the_solve_and_settles_on_the_surface() {
    let dt_e = 0.05;
    let (t_y, p_star, c) = dp_free_side_exact();
    let onset = |rows: &[FreeSideRow]| rows.iter().find(|r| r.stored_yielding > 0).expect("it yields").t;
    let reference = dp_free_side(dt_e / 40.0, 2.0);
    let t_ref = onset(&reference);
    println!("fine-step onset {t_ref} against {t_y}");
    assert!(
        0.0 < t_y - t_ref && t_y - t_ref < 6.3e-2,
        "fine-step onset {t_ref} against {t_y}"
    );
    let at = |t: f64| {
        let r = reference
            .iter()
            .find(|r| (r.t - t).abs() < 1e-9)
            .expect("a step ends at t");
        (r.vx, r.p)
    };
    // (dt_e/dt, Vx before and after yield, p before and after, Vx and p at
    // the end against the continuum)
    let bounds = [
        (1.0, 0, [4.9e-2, 1.75e-1], [2.1e-3, 1.12e-2], [2.4e-3, 1.47e-5]),
        (2.0, 0, [5.7e-1, 1.05e-1], [7.8e-3, 1.14e-2], [2.2e-5, 4.5e-5]),
        (5.0, 2, [2.3e-1, 2.8e-2], [3.2e-3, 4.0e-3], [3.1e-4, 2.8e-8]),
        (10.0, 5, [8.9e-2, 1.17e-2], [1.29e-3, 1.66e-3], [1.56e-4, 2.83e-9]),
    ];
    for (div, early_steps, v_bound, p_bound, end_bound) in bounds {
        let dt = dt_e / div;
        let rows = dp_free_side(dt, 2.0);
        let early = rows
            .iter()
            .filter(|r| r.solve_yielding > 0 && r.stored_yielding == 0)
            .count();
        let t_on = onset(&rows);
        println!("dt_e/{div}: {early} steps with the solve yielding before the stored stress");
        assert_eq!(early, early_steps, "dt_e/{div}: steps the solve yields early");
        let (mut ev, mut ep) = ([0.0f64; 2], [0.0f64; 2]);
        for r in &rows {
            let k = (r.t / dt_e).round();
            if k < 1.0 || (r.t - k * dt_e).abs() > 1e-9 || (t_on - dt < r.t && r.t <= t_on + 1e-9) {
                continue;
            }
            let after = usize::from(r.t > t_on);
            let (v, p) = at(r.t);
            ev[after] = ev[after].max((r.vx - v).abs() / 0.01);
            ep[after] = ep[after].max((r.p - p).abs() / p_star);
        }
        let last = rows.last().expect("steps");
        let end_v = (last.vx - 0.01 / c.height(last.t)).abs() / 0.01;
        let end_p = (last.p - p_star).abs() / p_star;
        println!(
            "dt_e/{div}: onset {t_on:.4} (fine {t_ref:.4}); against the fine run Vx {:.2e} / {:.2e}, p {:.2e} / {:.2e} (before / after yield); at t = 2 Vx {end_v:.2e}, p {end_p:.2e}",
            ev[0], ev[1], ep[0], ep[1]
        );
        for (i, ((e_v, b_v), (e_p, b_p))) in ev.iter().zip(v_bound).zip(ep.iter().zip(p_bound)).enumerate() {
            assert!(e_v < &b_v, "dt_e/{div}: Vx {e_v:.3e} ({i})");
            assert!(e_p < &b_p, "dt_e/{div}: p {e_p:.3e} ({i})");
        }
        assert!(end_v < end_bound[0], "dt_e/{div}: Vx at the end {end_v:.3e}");
        assert!(end_p < end_bound[1], "dt_e/{div}: p at the end {end_p:.3e}");
    }
}
