//! The boundary's push on the running model (`Model::set_push_speed`): the
//! wall moves at the new speed from the next step, a viscous flow driven by
//! its walls alone scales with them, and a refused change leaves the model
//! as it was.

use vepic::Model;
use vepic::boundary::{Side, SideCondition};

use crate::common::load;

/// The viscous compression test (no gravity: the walls alone drive a
/// linear Stokes flow), coarse.
const COARSE: &[&str] = &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"];

fn compression() -> Model {
    Model::new(load("compression-viscous.toml", COARSE).spec).expect("model")
}

/// The top wall's height.
fn top(m: &Model) -> f64 {
    m.mesh().z_range()[1]
}

/// Doubling the push doubles the top wall's speed from the next step: the
/// wall's height changes by `dt · 2V` over that step (V = −1, the scene's),
/// read from the mesh the step moved, not from the boundary the push set.
/// Measured: `dt V` and `dt · 2V` to 9e-16 relative in both steps (the
/// mesh moves by the prescribed speed times dt, to round-off).
#[test]
fn doubled_push_moves_the_wall_twice_as_fast() {
    let mut m = compression();
    assert_eq!(m.push_speed(), Some(1.0));
    let z0 = top(&m);
    let r = m.step().expect("step 1");
    let v1 = (top(&m) - z0) / r.dt;
    eprintln!("wall speed at 1×: {v1:e}");
    assert!((v1 + 1.0).abs() < 3e-15, "wall speed at 1×: {v1}");
    m.set_push_speed(2.0).expect("push 2×");
    assert_eq!(m.push_speed(), Some(2.0));
    assert_eq!(m.boundary().wall_velocity(Side::Top, m.time()), -2.0);
    let z1 = top(&m);
    let r = m.step().expect("step 2");
    let v2 = (top(&m) - z1) / r.dt;
    eprintln!("wall speed at 2×: {v2:e}");
    assert!((v2 + 2.0).abs() < 6e-15, "wall speed at 2×: {v2}");
}

/// In a viscous scene without gravity the flow is linear in the wall
/// speeds, so doubling the push doubles the velocity field: two models run
/// one step alike, then one's push is doubled, and the next step's solves
/// (at the same configuration) are compared node by node. The equality
/// holds only as far as the pressure iteration's tolerance, which is
/// relative, so the doubled flow is solved as accurately.
/// Measured: `max |v₂ − 2 v₁| / max |2 v₁|` = 2.5e-9 (16 × 16).
#[test]
fn doubled_push_doubles_a_viscous_flow() {
    let (mut a, mut b) = (compression(), compression());
    a.step().expect("a, step 1");
    b.step().expect("b, step 1");
    b.set_push_speed(2.0).expect("push 2×");
    a.step().expect("a, step 2");
    b.step().expect("b, step 2");
    let (va, vb) = (&a.solution().velocity, &b.solution().velocity);
    let scale = va.iter().fold(0.0_f64, |m, v| m.max(2.0 * v.abs()));
    let diff = va.iter().zip(vb).fold(0.0_f64, |m, (x, y)| m.max((y - 2.0 * x).abs()));
    eprintln!("max |v2 - 2 v1| / max |2 v1| = {:.3e}", diff / scale);
    assert!(scale > 0.5, "no flow: {scale}");
    assert!(
        diff / scale < 7.5e-9,
        "the doubled flow is not twice the flow: {:.3e}",
        diff / scale
    );
}

/// A refused push changes nothing: a scene whose sides prescribe no
/// velocity (plate flexure: free slip, open bottom, free surface) has no
/// push to set, a speed that is not positive and finite is refused, and so
/// is a boundary whose sides change kind; after each refusal the model's
/// next step is the same, bit for bit, as an untouched model's.
#[test]
fn refused_push_changes_nothing() {
    let flexure = ["mesh.nx=30", "particles.per_cell=4"];
    let mut m = Model::new(load("plate-flexure.toml", &flexure).spec).expect("model");
    assert_eq!(m.push_speed(), None);
    let e = m.set_push_speed(2.0).expect_err("nothing to push");
    assert!(e.to_string().contains("no side prescribes a velocity"), "{e}");

    let mut refused = compression();
    let before = *refused.boundary();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = refused.set_push_speed(bad).expect_err("bad speed");
        assert!(e.to_string().contains("positive, finite"), "{e}");
    }
    let mut stopped = before;
    stopped.top = SideCondition::FreeSlip;
    let e = refused.set_prescribed_velocities(stopped).expect_err("a wall stopped");
    assert!(e.to_string().contains("top side would change"), "{e}");
    let mut reversed = before;
    reversed.top = SideCondition::MovingWall {
        normal_velocity: -1.0,
        until: Some(0.1),
    };
    assert!(refused.set_prescribed_velocities(reversed).is_err(), "an `until` added");
    assert_eq!(*refused.boundary(), before);

    let mut untouched = compression();
    refused.step().expect("refused, step");
    untouched.step().expect("untouched, step");
    let bits = |m: &Model| m.solution().velocity.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&refused), bits(&untouched), "a refused push changed the next step");
    assert_eq!(top(&refused).to_bits(), top(&untouched).to_bits());
}
