//! The step length: the Courant limit `courant · h_min / |v|_max` of the
//! solve a step moves with, also where the step must be chosen before that
//! solve (free surface, stabilisation, elasticity without smoothing).

use crate::common::load;
use vepic::model::{COURANT_TOLERANCE, MAX_REDOS, StepWarning};
use vepic::scene::Scene;
use vepic::{Model, StepReport};

/// Plate flexure (free-surface top, so the step is chosen before the solve)
/// without elasticity and without `dt_max` (end 6): a viscous plate under
/// its load, on a coarse mesh to stay quick.
fn viscous_flexure(overrides: &[&str]) -> Scene {
    let mut o = vec!["mesh.nx=30", "mesh.nz=7", "particles.per_cell=4"];
    o.extend_from_slice(overrides);
    let mut scene = load("plate-flexure.toml", &o);
    for m in &mut scene.spec.materials {
        m.shear_modulus = None;
    }
    scene.spec.elastic = None;
    scene.spec.time.dt_max = None;
    scene
}

fn steps(scene: Scene, n: usize) -> (Model, Vec<StepReport>) {
    let mut model = Model::new(scene.spec).expect("model");
    let mut reports = Vec::new();
    while !model.finished() && reports.len() < n {
        reports.push(model.step().expect("step"));
    }
    (model, reports)
}

/// Every step keeps within the Courant limit of the solve it moves with.
fn assert_courant(model: &Model, reports: &[StepReport]) {
    let limit = |v: f64| model.time_control().courant * model.mesh().min_spacing() / v;
    for r in reports {
        assert!(
            r.dt <= (1.0 + COURANT_TOLERANCE) * limit(r.max_speed) * (1.0 + 1e-12),
            "step {}: dt {:.3e} over the Courant limit {:.3e}",
            r.step,
            r.dt,
            limit(r.max_speed)
        );
    }
}

/// On a closed (free-slip) base the instantaneous flow at t = 0, a solve
/// without the step-dependent surface term, is well posed: its speed sets
/// the Courant step. Before, the first step came from a speed of 0 and was
/// the whole run (dt = 6.0 = end). The plate and the load are made
/// fluid (η = 1) and the load denser (ρ = 5) so the flow is fast enough for
/// the Courant step to matter (as given, the η = 1e6 plate moves so slowly
/// that its Courant step is 870, and 6.0 is right). Measured: initial speed
/// 3.478e-2, Courant step 1.437; step 1 dt = 1.437 (one speed-estimating
/// solve), its solve's speed 2.722e-2.
#[test]
fn first_step_takes_the_courant_step_of_the_initial_flow() {
    let scene = viscous_flexure(&[
        "boundary.bottom=\"free_slip\"",
        "materials.plate.viscosity=1.0",
        "materials.load.viscosity=1.0",
        "materials.load.density=5.0",
    ]);
    let mut fresh = Model::new(scene.spec.clone()).expect("model");
    fresh.solve().expect("solve");
    let v0 = fresh.max_speed();
    let reference = fresh.courant_limit(v0);
    let (model, reports) = steps(scene, 8);
    let first = &reports[0];
    println!(
        "initial speed {v0:.3e}, its Courant step {reference:.3e}; step 1 dt {:.3e} (speed {:.3e}, redone {})",
        first.dt, first.max_speed, first.redone
    );
    assert!(
        first.dt <= reference * (1.0 + 1e-12),
        "step 1 dt {} against {reference}",
        first.dt
    );
    assert!(first.redone >= 1, "no speed estimate on the first step");
    assert_courant(&model, &reports);
}

/// A floating box (free surface over an open-hydrostatic base) has no flow
/// without the surface term (its rigid vertical mode is free), so the first
/// step starts at the longest the caps allow; the check after the solve
/// holds every step to the Courant limit of its own solve: the redos shorten
/// it, and where they do not converge (the rigid mode moves its isostatic
/// offset in any step, so a shorter step is a faster one) the step is
/// shortened after the last. Measured: step 1 dt 0.512 after 4 redos,
/// speed 9.76e-2 (limit 0.512); each later step within its limit.
#[test]
fn floating_box_steps_keep_the_courant_limit_of_their_solve() {
    let (model, reports) = steps(
        viscous_flexure(&[
            "materials.plate.viscosity=1.0",
            "materials.load.viscosity=1.0",
            "materials.load.density=5.0",
        ]),
        8,
    );
    for r in &reports {
        println!(
            "step {}: dt {:.3e} speed {:.3e} redone {}",
            r.step, r.dt, r.max_speed, r.redone
        );
    }
    assert_courant(&model, &reports);
}

/// The Rayleigh–Taylor box turned over, the dense layer below (a stable
/// stratification): the cosine interface sinks back and the flow decays.
/// Without `dt_max` the Courant step of so slow a flow (17–200) is as long
/// as the interface mode's decay time or longer, where the midpoint
/// velocity extrapolated from the last two solves is Adams–Bashforth 2 in
/// the decaying mode, unstable for `λdt < −1`. Unguarded, vrms burst to
/// 7.98 times its start at 32² (3.07 at 64²; the scene's own `dt_max = 5`
/// keeps `λdt` near −0.08, where the guard never acts). Guarded
/// (`MIDPOINT_DECAY_LIMIT`), the frozen field is used there. Measured at
/// 32² over t ≤ 5000 (41 steps): vrms starts at 1.867e-4 and its largest
/// value after the first step is 1.187e-4 (0.636 of the start; it then
/// decays, to 1.5e-5 at the end). Bound: 3× that ratio, below the burst.
#[test]
fn stable_stratification_stays_quiet() {
    let mut scene = load(
        "rayleigh-taylor.toml",
        &[
            "mesh.nx=32",
            "mesh.nz=32",
            "materials.dense.density=0.0",
            "materials.light.density=1.0",
            "time.end=5000.0",
        ],
    );
    scene.spec.time.dt_max = None;
    let (_, reports) = steps(scene, usize::MAX);
    let vrms: Vec<f64> = reports.iter().map(|r| r.probes[0]).collect();
    let largest = vrms[1..].iter().copied().fold(0.0, f64::max);
    println!(
        "{} steps: vrms {:.4e} at the start, largest after it {largest:.4e} ({:.3} of the start), last {:.4e}",
        vrms.len(),
        vrms[0],
        largest / vrms[0],
        vrms[vrms.len() - 1]
    );
    assert!(
        largest <= 3.0 * 0.636 * vrms[0],
        "vrms bursts to {largest:.3e} from {:.3e}",
        vrms[0]
    );
}

/// The floating box with a fluid elastic plate and no smoothing
/// (`dt_e = dt`, so the solve needs the step first and its elastic interval
/// cannot be shortened after it; `dt_e` = 6 so that it does not cap the
/// step): the redos do not bring step 1 within the Courant limit of its
/// solve (the rigid mode moves its isostatic offset in any step), so the
/// step is taken beyond it, and the report says so in the warnings `vepic
/// run` prints and the window shows. Measured: step 1 dt 0.7846 after 4
/// redos against a limit of 0.6080 (1.29 times it); steps 2–4 within their
/// limits, no warning. `vepic run` (its `dt_max` 100 and end 2 start the
/// first plan from another cap) warns for step 1 only, at 1.16 times.
#[test]
fn a_step_beyond_the_courant_limit_warns() {
    let set = [
        "mesh.nx=30",
        "mesh.nz=7",
        "particles.per_cell=4",
        "elasticity.smoothing=false",
        "elasticity.dt_e=6.0",
        "materials.plate.viscosity=1.0",
        "materials.load.viscosity=1.0",
        "materials.load.density=5.0",
    ];
    let mut scene = load("plate-flexure.toml", &set);
    scene.spec.time.dt_max = None;
    let (model, reports) = steps(scene, 4);
    let limit = |v: f64| model.time_control().courant * model.mesh().min_spacing() / v;
    for r in &reports {
        println!(
            "step {}: dt {:.4e}, Courant limit {:.4e}, redone {}, over {:?}",
            r.step,
            r.dt,
            limit(r.max_speed),
            r.redone,
            r.over_courant
        );
        let beyond = r.dt > (1.0 + COURANT_TOLERANCE) * limit(r.max_speed);
        assert_eq!(r.over_courant.is_some(), beyond, "step {}", r.step);
        if let Some(ratio) = r.over_courant {
            assert!(
                (ratio - r.dt / limit(r.max_speed)).abs() < 1e-12 * ratio,
                "step {}: {ratio}",
                r.step
            );
        }
        let warned = r
            .warnings(model.swarm().len(), 0)
            .iter()
            .any(|w| matches!(w, StepWarning::OverCourant { .. }));
        assert_eq!(warned, beyond, "step {}: warning", r.step);
    }
    assert!(
        reports[0].over_courant.is_some() && reports[0].redone == MAX_REDOS,
        "step 1 not beyond the Courant limit after the redos"
    );
    // The command line prints it (also with -q), for step 1 only.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vepic"))
        .arg("run")
        .arg(crate::common::scene_path("plate-flexure.toml"))
        .args(
            set.iter()
                .chain(&["time.dt_max=100", "time.end=2.0"])
                .flat_map(|s| ["--set", s]),
        )
        .arg("-q")
        .output()
        .expect("vepic");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let warnings: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("times the Courant limit"))
        .collect();
    println!("{warnings:#?}");
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(warnings[0].starts_with("warning: step 1 "), "{stderr}");
}

/// `vepic run` of the viscous plate-flexure variant (the scene without its
/// shear moduli and elastic step, `dt_max = 6`) to `end`, on a coarse mesh:
/// the CSV's header and rows.
fn viscous_flexure_csv(end: f64) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(crate::common::scene_path("plate-flexure.toml")).expect("scene");
    // Without the thin-plate solution, which is for a Maxwell plate.
    let (a, b) = (
        text.find("[analytic]").expect("analytic"),
        text.find("[[probes]]").expect("probes"),
    );
    let text = format!("{}{}", &text[..a], &text[b..]);
    let viscous: String = text
        .lines()
        .filter(|l| !l.starts_with("shear_modulus") && !l.starts_with("dt_e =") && !l.starts_with("analytic ="))
        .map(|l| if l.starts_with("dt_max") { "dt_max = 6.0" } else { l })
        .collect::<Vec<_>>()
        .join("\n")
        .replace("[elasticity]\n", "");
    let dir = std::env::temp_dir().join(format!("vepic-end-state-{}-{end}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (scene, csv) = (dir.join("viscous-flexure.toml"), dir.join("out.csv"));
    std::fs::write(&scene, &viscous).expect("scene");
    let end = format!("time.end={end}");
    let set = ["mesh.nx=30", "mesh.nz=7", "particles.per_cell=4", &end];
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vepic"))
        .arg("run")
        .arg(&scene)
        .args(set.iter().flat_map(|s| ["--set", s]))
        .args(["-q", "--csv"])
        .arg(&csv)
        .output()
        .expect("vepic");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).expect("csv");
    std::fs::remove_dir_all(&dir).ok();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("header").split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    (header, rows)
}

/// The viscous plate-flexure variant with `dt_max = 6` takes its one step
/// (dt = 6.0, the end: the η = 1e6 plate's Courant step is 870). Its CSV
/// row holds the state at the step's start (a viscous scene: flat, w = 0);
/// the end time's row (t = 6, dt 0) holds the deflection after the step.
/// Its probes are compared with the row at t = 6 of an independent run to
/// t = 12, the start of that run's second step, which solves the same
/// configuration (the end row's solve is its own, from the last step's
/// flow as initial guess). Measured: w_load −1.5609713138e-3 in both, all
/// four probes the same to the CSV's 11 significant digits; the bound,
/// 1e-10 relative, is that printing's resolution.
#[test]
fn a_viscous_run_writes_the_end_state() {
    let (header, rows) = viscous_flexure_csv(6.0);
    let (_, longer) = viscous_flexure_csv(12.0);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (step, time, dt) = (col("step"), col("time"), col("dt"));
    for r in rows.iter().chain(&longer) {
        println!(
            "step {} t {} dt {} w_load {:.6e}",
            r[step],
            r[time],
            r[dt],
            r[col("w_load")]
        );
    }
    assert_eq!(rows.len(), 2, "the step's row and the end time's");
    assert_eq!((rows[0][step], rows[0][time], rows[0][dt]), (1.0, 0.0, 6.0));
    assert_eq!((rows[1][step], rows[1][time], rows[1][dt]), (1.0, 6.0, 0.0));
    assert_eq!(rows[0][col("w_load")], 0.0, "the start is flat");
    assert_eq!((longer[1][step], longer[1][time], longer[1][dt]), (2.0, 6.0, 6.0));
    assert!(
        rows[1][col("w_load")] < 0.0,
        "the load pushes the plate down: {}",
        rows[1][col("w_load")]
    );
    let mut worst: f64 = 0.0;
    for name in ["w_load", "w_bulge", "x_bulge", "w_1"] {
        let (end, run) = (rows[1][col(name)], longer[1][col(name)]);
        worst = worst.max((end - run).abs() / run.abs());
        println!("{name}: end row {end:.10e}, longer run at t = 6 {run:.10e}");
    }
    println!("largest relative difference {worst:.3e}");
    assert!(
        worst <= 1e-10,
        "the end row differs from the longer run at t = 6 by {worst:.3e}"
    );
}

/// Blankenbach et al. (1989) case 2a, from the stagnant-lid scene:
/// η = exp(−6.907755 T) (a contrast of 1000), Ra = 1e4 with the surface
/// viscosity; published steady state Nu = 10.0660, Vrms = 480.4334.
fn blankenbach_2a(n: usize, end: f64) -> (Model, Vec<StepReport>) {
    let (nx, nz, end) = (
        format!("mesh.nx={n}"),
        format!("mesh.nz={n}"),
        format!("time.end={end}"),
    );
    let scene = load(
        "tosi-stagnant-lid.toml",
        &[
            &nx,
            &nz,
            &end,
            "temperature.rayleigh=1e4",
            "materials.mantle.viscosity_law.gamma_t=6.907755",
        ],
    );
    steps(scene, usize::MAX)
}

/// The steady-state stop of [`blankenbach_2a`] at `n²`, then the same run
/// continued over `more` time units: the relative errors of Nu top, Nu
/// bottom and Vrms at the stop against the published values, and the
/// largest relative change of the three from the stop to the end of the
/// continuation (how far from steady the stop was).
fn blankenbach_2a_stop(n: usize, more: f64) -> ([f64; 3], f64) {
    let (mut model, reports) = blankenbach_2a(n, 2.0);
    let k = |name: &str| model.probes().iter().position(|p| p.name == name).expect(name);
    let ks = [k("nu"), k("nu_bottom"), k("vrms")];
    let at = |r: &StepReport| ks.map(|k| r.probes[k]);
    let last = reports.last().expect("steps");
    let stop = at(last);
    assert!(model.steady(), "{n}²: not steady by t = {}", model.time());
    let t_stop = model.time();
    let mut after = stop;
    while model.time() < t_stop + more {
        after = at(&model.step().expect("step"));
    }
    let drift = (0..3).map(|i| (after[i] / stop[i] - 1.0).abs()).fold(0.0, f64::max);
    let published = [10.0660, 10.0660, 480.4334];
    let err: [f64; 3] = std::array::from_fn(|i| stop[i] / published[i] - 1.0);
    println!(
        "{n}²: stopped at t = {t_stop:.4} after {} steps: Nu top {:.6} ({:+.3} %), bottom {:.6} ({:+.3} %), \
         Vrms {:.4} ({:+.3} %); over {more} more: Nu top {:.6}, bottom {:.6}, Vrms {:.4}, largest change {drift:.3e}",
        reports.len(),
        stop[0],
        100.0 * err[0],
        stop[1],
        100.0 * err[1],
        stop[2],
        100.0 * err[2],
        after[0],
        after[1],
        after[2],
    );
    (err, drift)
}

/// Blankenbach 2a at 16² (coarse, for speed) stops at its steady state by
/// the change per unit time (1e-3 of each of Nu top, Nu bottom and Vrms,
/// over 200 steps): the same run continued by 0.5 (28 000 more steps)
/// changes them by 3.6e-5 at most (the stop per step, 1e-6 over 200 steps,
/// stopped this run at t = 0.302 with Vrms 2.0e-3 below its steady value).
/// Measured: the stop at t = 0.4608 after 24 707 steps, Nu top 10.145014
/// (+0.785 % of 10.0660), bottom 7.693381 (−23.57 %), Vrms 599.3842
/// (+24.76 % of 480.4334; 16² is coarse for a contrast of 1000: 32² gives
/// −0.15 %, −6.6 % and +4.9 %). At 16² the flux
/// through the bottom is 24 % off its top's at the steady state (the Q1–P0
/// divergence error: [`vepic::model::SteadyStop`]), so their agreement is
/// not asked for. Bounds: 3× the measured drift and errors.
#[test]
fn blankenbach_2a_stops_at_its_steady_state() {
    let (err, drift) = blankenbach_2a_stop(16, 0.5);
    assert!(drift <= 3.0 * 3.616e-5, "the stop is {drift:.3e} from steady");
    for (e, bound) in err.iter().zip([0.00785, 0.2357, 0.2476]) {
        assert!(e.abs() <= 3.0 * bound, "errors {err:?}");
    }
}
