//! Sharp viscosity jumps of 1e6: layered simple shear (Couette flow), whose
//! exact velocity is piecewise linear with a kink at the interface.

use std::path::Path;

use vepic::Model;
use vepic::scene::Scene;

/// A periodic box sheared by its top wall at U = 1 over a no-slip base,
/// the lower layer `z < h1` of viscosity `eta1`, the upper of `eta2`.
fn layered(h1: f64, eta1: f64, eta2: f64, n: usize) -> (Model, f64) {
    let text = format!(
        r#"
title = "layered shear"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 4
nz = {n}
[materials.lower]
viscosity = {eta1:e}
[materials.upper]
viscosity = {eta2:e}
[[geometry]]
shape = "everywhere"
material = "upper"
[[geometry]]
shape = "layer"
material = "lower"
z = [0.0, {h1}]
[boundary]
left = "periodic"
right = "periodic"
bottom = "no_slip"
top = {{ type = "velocity", vx = 1.0, vz = 0.0 }}
[time]
dt_max = 1e-3
"#
    );
    let scene = Scene::from_text(Path::new("layered.toml"), &text, &[]).unwrap();
    let mut model = Model::new(scene.spec).unwrap();
    let (stats, _) = model.solve().unwrap();
    assert!(stats.converged);
    // Exact: uniform shear stress τ = U / (h1/η1 + h2/η2).
    let tau = 1.0 / (h1 / eta1 + (1.0 - h1) / eta2);
    let exact = |z: f64| {
        if z <= h1 {
            tau * z / eta1
        } else {
            tau * h1 / eta1 + tau * (z - h1) / eta2
        }
    };
    let mut worst: f64 = 0.0;
    for k in 0..model.mesh().n_nodes() {
        let (_, z) = model.mesh().node_position(k);
        worst = worst.max((model.solution().velocity[2 * k] - exact(z)).abs());
        worst = worst.max(model.solution().velocity[2 * k + 1].abs());
    }
    (model, worst)
}

/// Interface on a node line: Q1 holds the kinked profile exactly. Measured
/// max nodal error 1.5e-13 (stiff base) and 1.3e-12 (soft base): round-off
/// of the 1e6 contrast.
#[test]
fn jump_on_a_node_line_is_exact() {
    for (e1, e2) in [(1e6, 1.0), (1.0, 1e6)] {
        let (_, err) = layered(0.5, e1, e2, 16);
        println!("η1 = {e1:e}, η2 = {e2:e}: max nodal error {err:.2e}");
        assert!(err < 4e-12, "η1 = {e1}, η2 = {e2}: max error {err}");
    }
}

/// Interface through the middle of an element row (h1 = 0.5 + h/2, so the
/// interface element holds half of each material at every resolution).
/// Particle quadrature averages the viscosity arithmetically inside that
/// element, so the stiff side effectively gains half an element and the
/// error is first order in h. Measured max nodal error relative to U at
/// 16, 32, 64 element rows: stiff base 6.7e-2, 3.2e-2, 1.6e-2; soft base
/// 5.9e-2, 3.0e-2, 1.5e-2 (order 1.0).
#[test]
fn jump_inside_an_element_converges() {
    for (e1, e2) in [(1e6, 1.0), (1.0, 1e6)] {
        let errs: Vec<f64> = [16usize, 32, 64]
            .iter()
            .map(|&n| layered(0.5 + 0.5 / n as f64, e1, e2, n).1)
            .collect();
        println!("η1 = {e1:e}: {errs:?}");
        assert!(errs[0] < 0.08, "η1 = {e1}: {errs:?}");
        for k in 1..errs.len() {
            let order = (errs[k - 1] / errs[k]).log2();
            assert!(order > 0.9, "η1 = {e1}: order {order} ({errs:?})");
        }
    }
}

/// An `open_hydrostatic` side holds a layered fluid at rest: its traction is
/// the lithostatic pressure of the initial column, constant on each edge as
/// the P0 pressure represents it. Measured max speed after a solve
/// 4.5e-16–4.6e-16 (the velocity scale ρ g H²/η is 1).
#[test]
fn open_hydrostatic_side_holds_a_fluid_at_rest() {
    let text = r#"
title = "hydrostatic column"
units = "nondimensional"
[mesh]
x = [0.0, 2.0]
z = [0.0, 1.0]
nx = 16
nz = 12
[physics]
gravity = [0.0, -1.0]
[materials.mantle]
density = 1.0
viscosity = 1.0
[materials.plate]
density = 1.3
viscosity = 100.0
[materials.air]
density = 0.0
viscosity = 1e-2
[[geometry]]
shape = "everywhere"
material = "mantle"
[[geometry]]
shape = "layer"
material = "plate"
z = [0.5, 0.75]
[[geometry]]
shape = "layer"
material = "air"
z = [0.75, 1.0]
[boundary]
left = "free_slip"
right = "open_hydrostatic"
bottom = "free_slip"
top = "free_slip"
[time]
dt_max = 0.1
"#;
    let scene = Scene::from_text(Path::new("column.toml"), text, &[]).unwrap();
    let mut model = Model::new(scene.spec).unwrap();
    model.solve().unwrap();
    let v = model.max_speed();
    println!("max speed {v:.3e}");
    // Round-off: bounded at 6.5 ε = 1.4e-15 (3× the measured).
    assert!(v < 6.5 * f64::EPSILON, "max speed {v}");
}
