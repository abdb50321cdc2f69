//! Crameri et al. (2012), case 1: a cosine topography (7 km, λ = 2800 km)
//! relaxing on a free surface over a 100 km lid (1e23 Pa·s) on a 600 km
//! mantle (1e21 Pa·s), ρ = 3300 kg/m³, g = 10 m/s², free-slip sides and a
//! no-slip base (docs/benchmarks.md B10). The relaxation time is fitted to
//! the `h_max` probe (the crest) and compared with the propagator solution
//! (`vepic::analytic::relaxation_rate`: 14.8108 kyr) and with the
//! published 14.81 kyr.

use vepic::analytic::{ColumnBase, ViscousLayer, relaxation_rate, uniform_layer_relaxation_time};

use crate::common::load;

/// One kyr in seconds (Julian years, as the scene).
const KYR: f64 = 3.15576e10;
/// `2π/λ`, `ρ g`.
const K: f64 = 2.0 * std::f64::consts::PI / 2.8e6;
const RHO_G: f64 = 3300.0 * 10.0;

/// What a run of the shipped scene gives, in kyr.
struct Relaxation {
    /// Fitted to the crest: least squares of `ln h_max` against `t` over
    /// every step.
    model: f64,
    /// The largest relative difference over the run between the probe's
    /// analytic column and `h₀ e^{−t/τ}` with `τ = reference` (s).
    column: f64,
}

fn run(overrides: &[&str], amplitude: f64, reference: f64) -> Relaxation {
    let scene = load("crameri-relaxation.toml", overrides);
    let mut model = vepic::Model::new(scene.spec).expect("model");
    let k = model.probes().iter().position(|p| p.name == "h_max").expect("h_max");
    let (mut ts, mut ls, mut column) = (Vec::new(), Vec::new(), 0.0f64);
    while !model.finished() {
        let r = model.step().expect("step");
        ts.push(r.time);
        ls.push(r.probes[k].ln());
        let a = r.analytic[k].expect("the analytic column");
        column = column.max((a / (amplitude * (-r.time / reference).exp()) - 1.0).abs());
    }
    let n = ts.len() as f64;
    let (mt, ml) = (ts.iter().sum::<f64>() / n, ls.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, l) in ts.iter().zip(&ls) {
        sxy += (t - mt) * (l - ml);
        sxx += (t - mt) * (t - mt);
    }
    Relaxation {
        model: -sxx / sxy / KYR,
        column,
    }
}

const MANTLE: ViscousLayer = ViscousLayer {
    thickness: 6e5,
    viscosity: 1e21,
};
const LID: ViscousLayer = ViscousLayer {
    thickness: 1e5,
    viscosity: 1e23,
};

/// Case 1 at 56 × 28 (25 km rows, the lid's base on an element edge) and
/// the scene's 1 kyr step. Measured: τ = 14.8384 kyr against the
/// propagator's 14.8108 (+0.187 %; before the free surface's BDF2 step,
/// with backward Euler, 15.330 kyr, +3.51 %: `Δt/ln(1 + Δt/τ) ≈ τ + Δt/2`).
/// Bounds: 3× the measured error against the propagator, and the
/// requirement, 1 % of the published 14.81 kyr. The probe's analytic
/// column is the propagator's decay (measured difference ≤ 1e-15, round-off;
/// bound 3e-15).
#[test]
fn crameri_case_1_relaxes_at_the_propagator_rate() {
    let tau = 1.0 / relaxation_rate(K, &[MANTLE, LID], RHO_G, ColumnBase::NoSlip);
    let r = run(&["mesh.nx=56", "mesh.nz=28"], 7000.0, tau);
    let e = r.model / (tau / KYR) - 1.0;
    println!(
        "case 1: τ = {:.4} kyr against {:.4} ({:+.3} %), column {:.1e}",
        r.model,
        tau / KYR,
        100.0 * e,
        r.column
    );
    assert!(e.abs() < 5.6e-3, "against the propagator: {e:+e}");
    assert!(
        (r.model / 14.81 - 1.0).abs() < 0.01,
        "against the published 14.81 kyr: {}",
        r.model
    );
    assert!(r.column < 3e-15, "analytic column {:e}", r.column);
}

/// The same column without the lid (its viscosity set to the mantle's) at
/// 56 × 28: one layer of 700 km, whose relaxation time has a closed form
/// (`uniform_layer_relaxation_time`, 8.9844 kyr; the propagator's to
/// 1e-14). Measured: 9.0090 kyr (+0.275 %; backward Euler gave 9.4957,
/// +5.69 %). Bound 3× the error.
#[test]
fn crameri_column_without_the_lid_relaxes_at_the_closed_form_rate() {
    let whole = 7e5;
    let tau = uniform_layer_relaxation_time(K, whole, 1e21, RHO_G, ColumnBase::NoSlip);
    let r = run(
        &["mesh.nx=56", "mesh.nz=28", "materials.lid.viscosity=1e21"],
        7000.0,
        tau,
    );
    let e = r.model / (tau / KYR) - 1.0;
    println!(
        "no lid: τ = {:.4} kyr against {:.4} ({:+.3} %), column {:.1e}",
        r.model,
        tau / KYR,
        100.0 * e,
        r.column
    );
    assert!(e.abs() < 8.3e-3, "{e:+e}");
    assert!(r.column < 3e-15, "analytic column {:e}", r.column);
}

/// The linear limit: 70 m instead of 7 km at 112 × 56. The propagator is
/// exact for infinitesimal topography; at 7 km the lid's base moves by up
/// to 7 km through the fixed mesh (the surface's top stays on the mesh's
/// top line) and changes the lid's thickness by ±δ cos kx, a finite-amplitude
/// effect that grows as the rows resolve it (measured at 7 km, 3.5 km,
/// 70 m: +0.56, +0.10, +0.048 % at 112 × 56; +0.84, +0.28, +0.040 % at
/// 224 × 112). Measured at 70 m: 14.8179 kyr, +0.048 %. Bound 3× the error.
#[test]
fn crameri_small_topography_converges_to_the_propagator() {
    let tau = 1.0 / relaxation_rate(K, &[MANTLE, LID], RHO_G, ColumnBase::NoSlip);
    let overrides = [
        "mesh.nx=112",
        "mesh.nz=56",
        "boundary.top={ type = \"free_surface\", topography = \"70*cos(2*pi*x/2800000)\" }",
        "analytic.amplitude=70.0",
    ];
    let r = run(&overrides, 70.0, tau);
    let e = r.model / (tau / KYR) - 1.0;
    println!(
        "70 m: τ = {:.4} kyr ({:+.4} %), column {:.1e}",
        r.model,
        100.0 * e,
        r.column
    );
    assert!(e.abs() < 1.5e-3, "{e:+e}");
    assert!(r.column < 3e-15, "analytic column {:e}", r.column);
}

/// The solution's conditions are checked against the scene: each
/// departure is refused at its field.
#[test]
fn crameri_scene_outside_the_solution_is_refused() {
    let path = crate::common::scene_path("crameri-relaxation.toml");
    let field_of = |o: &str| match vepic::scene::Scene::load(&path, &[o.to_string()]) {
        Ok(_) => panic!("accepted with {o}"),
        Err(vepic::Error::Scene { location, message }) => (location.field.unwrap_or_default(), message),
        Err(e) => panic!("{o}: not a scene error: {e}"),
    };
    for (o, field, says) in [
        ("materials.lid.density=3200.0", "materials.lid.density", "one density"),
        ("materials.lid.mu=1e10", "materials.lid", "shear_modulus"),
        ("analytic.amplitude=6000.0", "boundary.top.topography", "6000"),
        ("boundary.right=no_slip", "boundary", "crest or trough"),
        ("analytic.wavelength=2.0e6", "boundary.top.topography", "2000000"),
        ("boundary.bottom=open", "boundary.bottom", "no_slip or free_slip"),
        ("physics.gravity=[1.0,-10.0]", "physics.gravity", "straight down"),
    ] {
        let (f, m) = field_of(o);
        assert_eq!(f, field, "{o}: {m}");
        assert!(m.contains(says), "{o}: {m}");
    }
}
