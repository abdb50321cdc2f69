//! Temperature: the energy equation and thermal buoyancy against
//! the linear stability of a heated layer (closed form), Blankenbach et al.
//! (1989) case 1a and Tosi et al. (2015) case 1 (published steady states),
//! and the two end regimes of the lid-regimes scene by their mobility.
//!
//! Every bound is a measured error with a margin of at most 3×; each test's
//! comment gives what was measured (release build, this 2-core machine).

use std::f64::consts::PI;

use crate::common::run;
use vepic::StepReport;

/// The probe named `name`'s index in the scene's probe list.
fn probe(model: &vepic::Model, name: &str) -> usize {
    model.probes().iter().position(|p| p.name == name).expect("probe")
}

/// Growth rate of `vrms` between reports `a` and `b`: `ln(v_b/v_a)/(t_b − t_a)`.
fn growth_rate(reports: &[StepReport], k: usize, a: usize, b: usize) -> f64 {
    (reports[b].probes[k] / reports[a].probes[k]).ln() / (reports[b].time - reports[a].time)
}

/// Linear stability of a free-slip layer heated from below (Chandrasekhar
/// 1961): a mode `θ ∝ cos(kx) sin(πz)` grows at `σ = Ra k²/a² − a` with
/// `a = k² + π²` (from `σθ = w − aθ` and `a² w = Ra k² θ`). The scene's
/// initial perturbation is that mode with `k = π`, so `σ = Ra/(4π²) − 2π²`:
/// 233.56 at Ra = 1e4, −7.074 at Ra = 500 (below the mode's critical
/// Ra = 8π⁴ = 779.3). Measured at 32² over the first 10 steps: 232.19
/// (−0.59 %) and −7.0774 (+0.05 %), the amplitude still 3e-3 of the
/// base state.
#[test]
fn a_heated_layer_grows_and_decays_at_the_linear_stability_rates() {
    for (ra, bound) in [(1e4, 0.018), (500.0, 0.0015)] {
        let set = format!("temperature.rayleigh={ra}");
        let (model, reports) = run(
            "blankenbach-1a.toml",
            &["mesh.nx=32", "mesh.nz=32", &set, "time.end=0.003"],
        );
        let k = probe(&model, "vrms");
        let sigma = growth_rate(&reports, k, 1, 10);
        let want = ra / (4.0 * PI * PI) - 2.0 * PI * PI;
        let err = sigma / want - 1.0;
        println!("Ra = {ra}: σ = {sigma:.4} against {want:.4} ({:+.3} %)", 100.0 * err);
        assert!(err.abs() < bound, "Ra = {ra}: σ = {sigma} against {want}");
    }
}

/// Runs Blankenbach 1a at `n²` to a tight steady state (a relative change
/// of 1e-5 per unit time over 50 steps, Nu top and bottom within 1e-4) and
/// returns the relative errors of Nu and Vrms.
fn blankenbach_converged(n: usize) -> (f64, f64) {
    let (nx, nz) = (format!("mesh.nx={n}"), format!("mesh.nz={n}"));
    let (model, reports) = run(
        "blankenbach-1a.toml",
        &[&nx, &nz, "time.steady.rate=1e-5", "time.steady.window=50", "time.end=2"],
    );
    assert!(model.steady(), "{n}²: not steady by t = 2");
    let last = reports.last().expect("steps");
    let err = |name: &str| {
        let k = probe(&model, name);
        last.probes[k] / last.analytic[k].expect("reference") - 1.0
    };
    let (nu, vrms) = (err("nu"), err("vrms"));
    println!(
        "{n}²: Nu {:+.4} %, Vrms {:+.4} % after {} steps",
        100.0 * nu,
        100.0 * vrms,
        reports.len()
    );
    (nu, vrms)
}

/// Blankenbach 1a converges at second order. Measured (converged steady
/// states): Nu −0.921 % at 16², −0.159 % at 32², −0.0345 % at 64²; Vrms
/// −0.538 %, −0.151 %, −0.039 %: error ratios 5.8 and 3.6 from 16² to 32².
/// The bounds are 3× the errors, and the ratios must beat first order (2).
#[test]
fn blankenbach_1a_converges_at_second_order() {
    let (nu16, v16) = blankenbach_converged(16);
    let (nu32, v32) = blankenbach_converged(32);
    assert!(nu16.abs() < 0.028 && v16.abs() < 0.016, "16²: {nu16} {v16}");
    assert!(nu32.abs() < 0.0048 && v32.abs() < 0.0045, "32²: {nu32} {v32}");
    assert!(nu16.abs() / nu32.abs() > 2.0, "Nu order: {nu16} → {nu32}");
    assert!(v16.abs() / v32.abs() > 2.0, "Vrms order: {v16} → {v32}");
}

/// The shipped scene (64², stopping when Nu and Vrms change by less than
/// 1e-3 of themselves per unit time over 20 steps and Nu top and bottom
/// agree to 1e-6) against Blankenbach's Table 9: Nu = 4.884409, Vrms =
/// 42.864947. Measured after 5262 steps (t = 0.321): Nu 4.882732
/// (−0.0343 %), Vrms 42.84852 (−0.0383 %), the converged state's errors
/// (−0.0345 %, −0.039 %; a stop at 1e-5 per step, after 3128 steps at
/// t = 0.191, left Vrms at +0.088 %). The bounds are 3× the measured
/// errors. Top and bottom fluxes agree at steady state (isoviscous, the
/// flow resolved: [`vepic::model::SteadyStop`]): measured to 8.2e-14 of Nu.
#[test]
fn blankenbach_1a_reaches_the_published_steady_state() {
    let (model, reports) = run("blankenbach-1a.toml", &[]);
    assert!(model.steady(), "stopped before steady state");
    let last = reports.last().expect("steps");
    let value = |name: &str| {
        let k = probe(&model, name);
        (last.probes[k], last.analytic[k].expect("reference"))
    };
    let (nu, nu_ref) = value("nu");
    let (nu_bottom, _) = value("nu_bottom");
    let (vrms, vrms_ref) = value("vrms");
    println!(
        "Nu {nu} (top), {nu_bottom} (bottom), Vrms {vrms} after {} steps",
        reports.len()
    );
    assert!((nu / nu_ref - 1.0).abs() < 1.03e-3, "Nu {nu}");
    assert!((vrms / vrms_ref - 1.0).abs() < 1.15e-3, "Vrms {vrms}");
    assert!((nu - nu_bottom).abs() < 2.5e-13 * nu, "top {nu} bottom {nu_bottom}");
}

/// The lid-regimes scene's two end regimes, by their mobility (surface rms
/// velocity over the box's rms velocity) over the last 200 of 600 steps.
/// Measured: with τ_yield = 100 the lid is stagnant, mobility 0.0074–0.0138;
/// with τ_yield = 0.3 it breaks into plates, mobility 0.82–0.98. The bounds:
/// stagnant below 0.037 (2.7× its largest), mobile above 0.27 (its smallest
/// over 3).
#[test]
fn lid_regimes_stagnant_with_a_strong_lid_and_mobile_with_a_weak_one() {
    let mobility = |cohesion: &str| {
        let set = format!("materials.mantle.yield.cohesion={cohesion}");
        let scene = crate::common::load("lid-regimes.toml", &[&set]);
        let mut model = vepic::Model::new(scene.spec).expect("model");
        let k = probe(&model, "mobility");
        let mut values = Vec::new();
        for _ in 0..600 {
            values.push(model.step().expect("step").probes[k]);
        }
        let tail = &values[400..];
        let lo = tail.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = tail.iter().copied().fold(0.0, f64::max);
        println!("τ_yield = {cohesion}: mobility {lo:.4}–{hi:.4}");
        (lo, hi)
    };
    let (_, stagnant_max) = mobility("100");
    assert!(stagnant_max < 0.037, "stagnant lid moves: {stagnant_max}");
    let (mobile_min, _) = mobility("0.3");
    assert!(mobile_min > 0.27, "weak lid does not move: {mobile_min}");
}

/// Tosi et al. (2015) case 1, the stagnant lid (η = exp(−ln(1e5) T),
/// Ra = 1e2), at 64², against the centres of the ranges of the participating codes in the
/// paper's Table 2: ⟨T⟩ 0.7763 (0.7758–0.7768), Nu top 3.4198
/// (3.4091–3.4305), Nu bottom 3.4175 (3.4091–3.4259), Vrms 250.51
/// (248.93–252.09), surface Vrms 1.8649 (1.8298–1.8999). Measured (about
/// 4.5 minutes here): Nu top 3.41438 (−0.16 %), bottom 3.42243 (+0.14 %),
/// Vrms 249.520 (−0.40 %), ⟨T⟩ 0.775021 (−0.17 %), surface Vrms 1.88045
/// (+0.83 %): all but ⟨T⟩ inside the
/// codes' range (⟨T⟩ 0.11 % below its lower end); the bounds are 3× those
/// errors (Vrms capped at 1 %). Those values are of a stop at a change of 0.1
/// per unit time over 200 steps (`time.steady.rate=0.1`), where Nu top and
/// bottom still differ by 0.3 %; the scene's own stop (1e-3 per unit time)
/// comes later, in tens of minutes on two cores.
#[test]
fn tosi_case_1_reaches_the_published_stagnant_lid() {
    let (model, reports) = run("tosi-stagnant-lid.toml", &["time.steady.rate=0.1"]);
    assert!(model.steady(), "not steady by t = {}", model.time());
    let last = reports.last().expect("steps");
    for (name, bound) in [
        ("nu", 0.0048),
        ("nu_bottom", 0.0044),
        ("vrms", 0.01),
        ("mean_t", 0.005),
        ("surface_vrms", 0.025),
    ] {
        let k = probe(&model, name);
        let (v, r) = (last.probes[k], last.analytic[k].expect("reference"));
        println!("{name}: {v} against {r} ({:+.3} %)", 100.0 * (v / r - 1.0));
        assert!((v / r - 1.0).abs() < bound, "{name}: {v} against {r}");
    }
}

/// The CSV of `vepic run` carries each reference probe's published value in
/// its `_analytic` column, so its last row shows the benchmark's error; the
/// run stops at steady state, before the scene's end time (t = 1).
#[test]
fn the_csv_carries_the_published_values() {
    let dir = std::env::temp_dir().join(format!("vepic-thermal-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let csv = dir.join("b.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args([
            "run",
            "scenes/blankenbach-1a.toml",
            "--set",
            "mesh.nx=16",
            "--set",
            "mesh.nz=16",
            "--csv",
        ])
        .arg(&csv)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("vepic");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let last: Vec<f64> = lines
        .last()
        .expect("rows")
        .split(',')
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    assert_eq!(last[col("nu_analytic")], 4.884409);
    assert_eq!(last[col("vrms_analytic")], 42.864947);
    assert!(
        last[col("time")] < 0.5,
        "did not stop at steady state: t = {}",
        last[col("time")]
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("at steady state"), "{stdout}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The compression scene (paper §4: the top wall moving down at V = 1, the
/// mesh compressing with it) at 32² with a temperature `initial` carried
/// by the flow, κ = 0 and no buoyancy, and temperature probes on tracers
/// starting at `tracers`; run to t = `end`. Returns each probe's value after
/// the first step and its largest departure from it over the run.
fn carried_temperature(initial: &str, tracers: &[(f64, f64)], end: f64) -> Vec<(f64, f64)> {
    let path = crate::common::scene_path("compression-viscous.toml");
    let mut text = std::fs::read_to_string(&path).expect("scene");
    text.push_str(&format!(
        "\n[temperature]\ninitial = \"{initial}\"\ndiffusivity = 0.0\nexpansivity = 0.0\n"
    ));
    for (k, (x, z)) in tracers.iter().enumerate() {
        text.push_str(&format!(
            "\n[[probes]]\nname = \"t{k}\"\nquantity = \"temperature\"\ntracer = [{x}, {z}]\n"
        ));
    }
    let end = format!("time.end={end}");
    let overrides: Vec<String> = ["mesh.nx=32", "mesh.nz=32", &end]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let scene = vepic::scene::Scene::from_text(&path, &text, &overrides).expect("scene");
    let mut model = vepic::Model::new(scene.spec).expect("model");
    let ks: Vec<usize> = (0..tracers.len()).map(|k| probe(&model, &format!("t{k}"))).collect();
    let mut first: Option<Vec<f64>> = None;
    let mut worst = vec![0.0f64; tracers.len()];
    while !model.finished() {
        let r = model.step().expect("step");
        let values: Vec<f64> = ks.iter().map(|&k| r.probes[k]).collect();
        let start = first.get_or_insert_with(|| values.clone());
        for ((w, v), s) in worst.iter_mut().zip(&values).zip(start.iter()) {
            *w = w.max((v - s).abs());
        }
    }
    let first = first.expect("steps");
    println!("T = {initial}: {} steps to t = {}", model.step_count(), model.time());
    for ((x, z), (s, w)) in tracers.iter().zip(first.iter().zip(&worst)) {
        println!("  tracer from ({x}, {z}): T {s:.6}, largest change {w:.3e}");
    }
    first.into_iter().zip(worst).collect()
}

/// κ = 0: a tracer keeps its temperature while the top wall compresses the
/// column and the mesh with it (the energy equation on the moving mesh
/// advects with `u − w`, [`vepic::thermal`], "Moving mesh"). The fields
/// `T = z` and `cos(2z)` (which its bilinear interpolant does not
/// reproduce) vary only along the compression, where the flow and the
/// nodes move alike, so the nodal values stay on their moving nodes and each
/// tracer's temperature is kept to round-off. Measured to t = 0.49 (the
/// column nearly halved), over tracers in the sample and in the
/// compressible background: largest change 5.7e-14 (`T = z`) and 1.1e-13
/// (`cos(2z)`); advecting with `u`, as if the nodes stood, the tracer from
/// (0.125, 0.5) went from 0.5 by up to 0.408 and the one from (0.25, 0.5) by
/// 0.417. The bound is 1e-6, the scale the energy equation must keep
/// (round-off itself varies with the platform's arithmetic; this is far
/// above it and far below the old error).
#[test]
fn a_tracer_keeps_its_temperature_in_a_compressed_column() {
    let tracers = [(0.125, 0.5), (0.25, 0.5), (0.1, 0.9), (0.6, 0.5), (0.9, 0.3)];
    for initial in ["z", "cos(2*z)"] {
        for ((x, z), (_, change)) in tracers.iter().zip(carried_temperature(initial, &tracers, 0.49)) {
            assert!(
                change < 1e-6,
                "T = {initial}, tracer from ({x}, {z}): changed by {change}"
            );
        }
    }
}

/// Blankenbach 1a at `n²` (the shipped scene with `overrides` on top): the
/// model, not yet stepped.
fn blankenbach(n: usize, overrides: &[String]) -> vepic::Model {
    let mut o = vec![format!("mesh.nx={n}"), format!("mesh.nz={n}")];
    o.extend(overrides.iter().cloned());
    let o: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
    vepic::Model::new(crate::common::load("blankenbach-1a.toml", &o).spec).expect("model")
}

/// The side walls moving at `v` (their normal velocity, free slip along
/// them) until the time `until`, with no steady-state stop.
fn sides_moving(v: f64, until: f64) -> Vec<String> {
    vec![
        format!("boundary.left={{ type = \"moving_wall\", vx = {v}, until = {until} }}"),
        format!("boundary.right={{ type = \"moving_wall\", vx = {v}, until = {until} }}"),
        "time.steady.rate=1e-300".into(),
    ]
}

/// Continues `model` (Blankenbach 1a at `n²`) in a scene built from
/// `overrides`, as a resumed run does ([`vepic::Model::checkpoint_state`]):
/// the last solve's velocity, of the walls as they were, is not
/// extrapolated across, and the steady-state count starts again.
fn continued(model: &vepic::Model, n: usize, overrides: &[String]) -> vepic::Model {
    let mut state = model.checkpoint_state();
    state.velocity_history = None;
    state.steady_steps = 0;
    let mut next = blankenbach(n, overrides);
    next.restore_state(state).expect("restore");
    next
}

/// Steps `model` to `until` (a wall event, so the last step lands on it).
fn step_to(model: &mut vepic::Model, until: f64) -> Vec<StepReport> {
    let mut reports = Vec::new();
    while model.time() < until * (1.0 - 1e-12) {
        reports.push(model.step().expect("step"));
    }
    reports
}

/// Largest nodal temperature difference between two models.
fn temperature_difference(a: &vepic::Model, b: &vepic::Model) -> f64 {
    let (ta, tb) = (
        a.thermal().expect("T").temperature(),
        b.thermal().expect("T").temperature(),
    );
    ta.iter().zip(tb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Blankenbach 1a at 16² in a box whose side walls move and come back:
/// from the state at t = 0.4 (near steady: Nu changes by 9e-5 over the
/// next 0.22 in a fixed box), both side
/// walls move right at v = 10 for 0.01 (a tenth of the box) and back at
/// −10 for 0.01, each leg a scene whose walls stop at their `until` (a
/// scene gives a wall one velocity) continued from the last leg's state;
/// then the walls stand to t = 0.62. A twin run takes the same time with
/// the walls standing. Every run integrates on particles, as a scene with
/// moving walls does.
///
/// The translation is exact: free-slip walls, insulating sides and the
/// Boussinesq equations are Galilean invariant, so the solution is the
/// steady cell carried with the box, `u = u₀ + v`; on the mesh that moves
/// with it the problem is the fixed box's (`u − w = u₀`). So during the
/// motion Nu stays at its steady value and Vrms is `√(Vrms₀² + v²)`, and
/// once the walls are back the temperature is the twin's, but for the
/// runs' different steps (the Courant step sees the box's speed, and the
/// particles that integrate the Stokes equations follow it). Measured (this
/// scheme; advecting with `u` as if the nodes stood, in brackets): nodal
/// temperature against the twin's at the walls' return 2.65e-5 (7.9e-2) and
/// 0.2 later 1.67e-5 (3.7e-4); during the motion Nu within 1.43e-4 of the
/// steady 4.839607 (4.3e-1) and Vrms within 6.75e-3 of 43.794 (1.05); at
/// t = 0.62 Nu 4.8396753 and Vrms 42.638681 against the twin's 4.8396975 and
/// 42.638756 (−2.2e-5 and −7.5e-5; −1.8e-3 and +1.5e-3), −0.916 % and
/// −0.528 % from the published 4.884409 and 42.864947 (the 16² scene's own
/// error, −0.92 % and −0.54 % in
/// `blankenbach_1a_converges_at_second_order`). The box is back at [0, 1]
/// to round-off. Every bound is 3× its measured value.
#[test]
fn blankenbach_1a_in_a_box_whose_side_walls_move_and_come_back() {
    let n = 16;
    let (v, leg) = (10.0, 0.01);
    // Walls that stop at t = 0: they stand, but the scene integrates on
    // particles as a scene with moving walls does, so that every leg and
    // the twin integrate alike.
    let standing = |more: &[&str]| {
        let mut o = sides_moving(1.0, 0.0);
        o.pop();
        o.extend(more.iter().map(|s| s.to_string()));
        o
    };
    let no_stop = "time.steady.rate=1e-300";
    let mut start = blankenbach(n, &standing(&[no_stop, "time.end=0.4"]));
    let (nu, vrms) = (probe(&start, "nu"), probe(&start, "vrms"));
    let steady = step_to(&mut start, 0.4).pop().expect("steps");
    let (nu0, vrms0) = (steady.probes[nu], steady.probes[vrms]);
    let (t0, t1, t2) = (start.time(), start.time() + leg, start.time() + 2.0 * leg);

    let mut moved = continued(&start, n, &sides_moving(v, t1));
    let mut during = step_to(&mut moved, t1);
    moved = continued(&moved, n, &sides_moving(-v, t2));
    during.extend(step_to(&mut moved, t2));
    let end = format!("time.end={t2}");
    let mut twin = continued(&start, n, &standing(&[no_stop, &end]));
    step_to(&mut twin, t2);

    let box_back = moved.mesh().x_range();
    let dt_back = temperature_difference(&moved, &twin);
    let want_vrms = (vrms0 * vrms0 + v * v).sqrt();
    let dnu = during.iter().map(|r| (r.probes[nu] - nu0).abs()).fold(0.0, f64::max);
    let dvrms = during
        .iter()
        .map(|r| (r.probes[vrms] - want_vrms).abs())
        .fold(0.0, f64::max);

    let t3 = t2 + 0.2;
    let end = format!("time.end={t3}");
    let mut moved = continued(&moved, n, &standing(&[no_stop, &end]));
    let after = step_to(&mut moved, t3).pop().expect("steps");
    let mut twin = continued(&twin, n, &standing(&[no_stop, &end]));
    let twin_after = step_to(&mut twin, t3).pop().expect("steps");
    let dt_end = temperature_difference(&moved, &twin);
    let (nu1, vrms1) = (after.probes[nu], after.probes[vrms]);
    let (nu2, vrms2) = (twin_after.probes[nu], twin_after.probes[vrms]);
    println!(
        "steady at t = {t0:.4}: Nu {nu0:.7} Vrms {vrms0:.6}; {} steps of moving walls, box back at {box_back:?}",
        during.len()
    );
    println!("at the walls' return (t = {t2:.4}): |T − T_twin| ≤ {dt_back:.3e}");
    println!("during the motion: |Nu − Nu₀| ≤ {dnu:.3e}, |Vrms − √(Vrms₀² + v²)| ≤ {dvrms:.3e} ({want_vrms:.4})");
    println!("at t = {t3:.4}: |T − T_twin| ≤ {dt_end:.3e}");
    println!(
        "then: Nu {nu1:.7} Vrms {vrms1:.6} (t = {:.4}); twin Nu {nu2:.7} Vrms {vrms2:.6} (t = {:.4}); differences {:.3e} {:.3e}; published {:+.4} % {:+.4} %",
        after.time,
        twin_after.time,
        nu1 - nu2,
        vrms1 - vrms2,
        100.0 * (nu1 / 4.884409 - 1.0),
        100.0 * (vrms1 / 42.864947 - 1.0)
    );
    assert!(
        box_back[0].abs() < 1e-12 && (box_back[1] - 1.0).abs() < 1e-12,
        "box {box_back:?}"
    );
    assert!(dt_back < 8e-5, "at the return: {dt_back}");
    assert!(dnu < 4.3e-4 && dvrms < 2e-2, "during: Nu {dnu}, Vrms {dvrms}");
    assert!(dt_end < 5e-5, "after: {dt_end}");
    assert!(
        (nu1 - nu2).abs() < 6.6e-5 && (vrms1 - vrms2).abs() < 2.2e-4,
        "after: Nu {nu1} against {nu2}, Vrms {vrms1} against {vrms2}"
    );
    assert!(
        (nu1 / 4.884409 - 1.0).abs() < 0.027 && (vrms1 / 42.864947 - 1.0).abs() < 0.0158,
        "published: Nu {nu1}, Vrms {vrms1}"
    );
}
