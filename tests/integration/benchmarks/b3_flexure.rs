//! Plate flexure against thin-plate theory (docs/benchmarks.md B3), and the
//! boundary conditions it rests on: the free-surface top and the
//! open-hydrostatic bottom.

use crate::common::{load, run};
use vepic::Model;

/// Measured at 120 × 21 (6 elements through the plate), 16 ppc, t = 6:
/// w_load −9.847e-3 against −1.0e-2 (1.53 %), forebulge 4.101e-4 against
/// 4.321e-4 (5.1 %) at x = 3.173 against π (0.99 %), w(1) within 0.11 %;
/// the last four steps (0.8 time units) changed w_load by 1.87e-5 of itself
/// (steady; bound 5.6e-5).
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
    // Bounds within 3× of the measured errors above.
    assert!(rel(w_load) < 0.02, "w_load {w_load:?}");
    assert!(rel(x_bulge) < 0.02, "x_bulge {x_bulge:?}");
    assert!(rel(w_bulge) < 0.07, "w_bulge {w_bulge:?}");
    assert!(rel(w_1) < 0.0035, "w_1 {w_1:?}");
    // Steady: the final row is the answer.
    let before = &reports[reports.len() - 5];
    let change = (before.probes[0] - last.probes[0]).abs() / w_load.1.abs();
    println!("w_load changed by {change:.3e} of itself over the last four steps");
    assert!(change < 5.6e-5, "w_load changed by {change:e}");
}

/// A layered column at rest under a free surface, on an open-hydrostatic
/// base, stays at rest: the base traction balances the column's weight and
/// the topography stays zero. Measured: max speed 2.0e-15–2.4e-15 and
/// |h| 3.9e-16–4.8e-16 (two runs), against a velocity scale ρ g H²/η and a
/// height of about 1: round-off, bounded at 27 ε = 6.0e-15 and
/// 5.4 ε = 1.2e-15 (2.5× the larger measured).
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
    assert!(worst < 27.0 * f64::EPSILON, "max speed {worst:e}");
    assert!(h < 5.4 * f64::EPSILON, "topography {h:e}");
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

/// A free-surface top given an initial topography by a formula:
/// `h = 0.01 cos(πx)` on a viscous layer (η = ρ = g = 1) of depth 2 with
/// free-slip sides and base relaxes as `h₀ e^{−t/τ}` with the half-space
/// time `τ = 2ηk/(ρg) = 2π` (k = π; the base at depth kH = 2π changes τ by
/// e^{−4π}). Measured at x = 0 after one τ (32 × 64) at dt = 0.2, 0.1,
/// 0.05: +0.092, +0.060, +0.052 %; the step's share is second order (the surface's BDF2
/// step): the self-convergence ratio `(e₁ − e₂)/(e₂ − e₃)` is 4.26, 4 for
/// second order, 2 for first (backward Euler gave 1.57, 0.83, 0.44 %). The
/// rest, 0.05 %, is the mesh's. Bounds: 3× the error at dt = 0.05, and
/// a ratio that first order cannot reach.
#[test]
fn initial_topography_relaxes_at_the_half_space_rate() {
    const ERROR_BOUND: f64 = 1.6e-3;
    const ORDER_BOUND: f64 = 3.0;
    const TEXT: &str = r#"title = "topography relaxation"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [-2.0, 0.0]
nx = 32
nz = 64
[physics]
gravity = [0.0, -1.0]
[materials.mantle]
density = 1.0
viscosity = 1.0
[[geometry]]
shape = "everywhere"
material = "mantle"
[boundary]
left = "free_slip"
right = "free_slip"
bottom = "free_slip"
top = { type = "free_surface", topography = "0.01*cos(pi*x)" }
[time]
end = 6.283185307179586
dt_max = 0.1
[[probes]]
name = "h0"
quantity = "topography"
surface_x = 0.0
"#;
    let error = |dt: f64| {
        let set = vec![format!("time.dt_max={dt}")];
        let scene = vepic::scene::Scene::from_text(std::path::Path::new("relax.toml"), TEXT, &set).expect("scene");
        let mut model = vepic::Model::new(scene.spec).expect("model");
        assert!((model.topography()[0] - 0.01).abs() < 1e-15, "initial h");
        let mut last = None;
        while !model.finished() {
            last = Some(model.step().expect("step"));
        }
        let r = last.expect("steps");
        let want = 0.01 * (-r.time / (2.0 * std::f64::consts::PI)).exp();
        let e = r.probes[0] / want - 1.0;
        println!(
            "dt = {dt}: h = {:.6e} against {want:.6e} ({:+.3} %)",
            r.probes[0],
            100.0 * e
        );
        e
    };
    let [e1, e2, e3] = [0.2, 0.1, 0.05].map(error);
    let order = (e1 - e2) / (e2 - e3);
    println!("self-convergence ratio {order:.3}");
    assert!(e3.abs() < ERROR_BOUND, "dt = 0.05: {e3}");
    assert!(order > ORDER_BOUND, "order: {e1} → {e2} → {e3}");
}

/// The deflection profile along the whole surface (the scene's `w`
/// profile) against thin-plate theory at the end of the run:
/// measured relative L2 error 1.46 % over the 121 top nodes (the load's
/// own 1.5 %: the thin-plate idealisation); its value at x = 0 is the
/// `w_load` probe's. The bound is 3× the error.
#[test]
fn deflection_profile_follows_thin_plate_theory() {
    let (model, reports) = run("plate-flexure.toml", &[]);
    let last = reports.last().expect("steps");
    let k = model.profiles().iter().position(|p| p.name == "w").expect("profile w");
    let w = &last.profiles[k];
    assert_eq!(w.values.len(), model.mesh().nx + 1);
    let (mut num, mut den) = (0.0, 0.0);
    for (v, a) in w.values.iter().zip(&w.analytic) {
        let a = a.expect("analytic curve");
        num += (v - a) * (v - a);
        den += a * a;
    }
    let l2 = (num / den).sqrt();
    println!("deflection profile: relative L2 error {l2:.4e}");
    assert!(l2 < 0.044, "{l2}");
    let load = model.probes().iter().position(|p| p.name == "w_load").expect("w_load");
    assert_eq!(w.x[0], 0.0);
    assert!(
        (w.values[0] - last.probes[load]).abs() < 1e-15,
        "{} against {}",
        w.values[0],
        last.probes[load]
    );
}

/// The plate-flexure overrides that move the box, its geometry, the base's
/// reference column, the load's position and the probes by `(dx, dz)`.
fn shifted(dx: f64, dz: f64) -> Vec<String> {
    vec![
        format!("mesh.x=[{dx:?}, {:?}]", 6.0 + dx),
        format!("mesh.z=[{dz:?}, {:?}]", 0.7 + dz),
        format!("geometry.1.z=[{:?}, {:?}]", 0.5 + dz, 0.7 + dz),
        format!("geometry.2.x=[{dx:?}, {:?}]", 0.15 + dx),
        format!("geometry.2.z=[{:?}, {:?}]", 0.55 + dz, 0.65 + dz),
        format!(
            "boundary.bottom={{ type = \"open_hydrostatic\", column_x = {:?} }}",
            6.0 + dx
        ),
        format!("analytic.x_load={dx:?}"),
        format!("probes.0.surface_x={dx:?}"),
        format!("probes.1.surface_range=[{:?}, {:?}]", 1.5 + dx, 6.0 + dx),
        format!("probes.2.surface_range=[{:?}, {:?}]", 1.5 + dx, 6.0 + dx),
        format!("probes.3.surface_x={:?}", 1.0 + dx),
    ]
}

/// The plate-flexure run on an `nx × nz` mesh shifted by `(dx, dz)`, to `end`.
fn flexure_run(nx: usize, nz: usize, (dx, dz): (f64, f64), end: f64) -> Vec<vepic::StepReport> {
    let mut o = shifted(dx, dz);
    o.extend([
        format!("mesh.nx={nx}"),
        format!("mesh.nz={nz}"),
        format!("time.end={end}"),
    ]);
    let o: Vec<&str> = o.iter().map(String::as_str).collect();
    let mut model = Model::new(load("plate-flexure.toml", &o).spec).expect("model");
    let mut reports = Vec::new();
    while !model.finished() {
        reports.push(
            model
                .step()
                .unwrap_or_else(|e| panic!("{nx} × {nz} shifted by ({dx}, {dz}): {e}")),
        );
    }
    reports
}

/// Moving the floating box (free surface over an open base) changes no
/// answer. The box has a rigid vertical mode that only the free surface's
/// weight over the step resists, so the first step's speed cannot be
/// estimated by a solve without that term: that solve is singular, and its
/// factorisation failed or returned an arbitrary speed by round-off. Shifted
/// by (0.5, 0.25) at 40 × 14 the first step was 2.6e-9 long and w_bulge
/// −1.56e-3 against 3.85e-4 unshifted. Measured now: every step 0.2 long;
/// the largest relative probe difference over 5 steps 1.86e-9, 2.13e-9 and
/// 2.96e-9 for the three shifts (the round-off of the shifted coordinates).
#[test]
fn shifted_floating_box_gives_the_unshifted_answer() {
    let reference = flexure_run(40, 14, (0.0, 0.0), 1.0);
    assert_eq!(reference.len(), 5, "steps");
    for shift in [(0.5, 0.25), (2.0, -1.0), (10.0, 5.0)] {
        let moved = flexure_run(40, 14, shift, 1.0);
        assert_eq!(moved.len(), reference.len(), "steps, shifted by {shift:?}");
        let mut worst: f64 = 0.0;
        for (a, b) in moved.iter().zip(&reference) {
            // 0.2 up to the round-off of landing on the end time.
            assert!(
                (a.dt - 0.2).abs() < 1e-12,
                "step {} shifted by {shift:?}: dt {}",
                a.step,
                a.dt
            );
            assert!((b.dt - 0.2).abs() < 1e-12, "step {} unshifted: dt {}", b.step, b.dt);
            for k in 0..4 {
                // The forebulge's position moves with the box.
                let (u, v) = if k == 2 {
                    (a.probes[k] - shift.0, b.probes[k])
                } else {
                    (a.probes[k], b.probes[k])
                };
                worst = worst.max((u - v).abs() / v.abs());
            }
        }
        println!("shifted by {shift:?}: largest relative probe difference {worst:.3e}");
        assert!(worst < 5e-9, "shifted by {shift:?}: {worst:e}");
    }
}

/// On coarse meshes the floating box's steps are the scene's dt_max = 0.2
/// (the Courant limit of their solves is longer), and the deflection at
/// t = 6 follows thin-plate theory to the mesh's accuracy. Before, the
/// singular speed-estimating solve gave first steps of 1.9e-9 (30 × 7),
/// 2.0e-9 (30 × 14) and 1.3e-8 (60 × 21) at speeds of 1e5–1e6, and at
/// 60 × 14 the second solve failed. Measured now: first-step speeds
/// 4.12e-2, 3.57e-2, 3.64e-2, 3.46e-2; w_load at t = 6 off by 12.86 %,
/// 3.77 %, 0.84 % and 6.71 % (2, 4, 4 and 6 elements through the plate).
#[test]
fn coarse_floating_box_takes_the_capped_first_step() {
    for (nx, nz, bound) in [(30, 7, 0.26), (30, 14, 0.076), (60, 14, 0.017), (60, 21, 0.135)] {
        let reports = flexure_run(nx, nz, (0.0, 0.0), 6.0);
        let first = &reports[0];
        let last = reports.last().expect("steps");
        let (w, a) = (last.probes[0], last.analytic[0].expect("analytic"));
        let error = (w - a).abs() / a.abs();
        println!(
            "{nx} × {nz}: first dt {:.3e} (speed {:.3e}), {} steps; w_load {w:.4e} against {a:.4e} ({:.2} %)",
            first.dt,
            first.max_speed,
            reports.len(),
            100.0 * error
        );
        assert!(
            reports.iter().all(|r| (r.dt - 0.2).abs() < 1e-12),
            "{nx} × {nz}: a step is not 0.2"
        );
        assert!(first.max_speed < 0.1, "{nx} × {nz}: first speed {}", first.max_speed);
        assert!(error < bound, "{nx} × {nz}: w_load {w} against {a}");
    }
}

/// A floating box with no cap on its step (viscous, no dt_max, no end
/// time) has no first step to take: only the surface's weight over a step
/// holds it. The run says what to set instead of solving a singular system.
#[test]
fn floating_box_without_a_step_cap_is_refused() {
    let mut scene = load("plate-flexure.toml", &["mesh.nx=30", "mesh.nz=7"]);
    for m in &mut scene.spec.materials {
        m.shear_modulus = None;
    }
    scene.spec.elastic = None;
    scene.spec.time.dt_max = None;
    scene.spec.time.end = None;
    let mut model = Model::new(scene.spec).expect("model");
    let message = model.step().expect_err("a first step").to_string();
    assert!(message.contains("time.dt_max"), "{message}");
}
