//! The energy equation against closed forms: steady conduction and the
//! decay of a sine mode.

use super::*;

/// κ = 1, insulating sides, fixed `(bottom, top)` temperatures.
fn spec(initial: Vec<f64>, (bottom, top): (f64, f64)) -> ThermalSpec {
    ThermalSpec {
        diffusivity: 1.0,
        heating: 0.0,
        sides: [
            ThermalSide::Insulating,
            ThermalSide::Insulating,
            ThermalSide::Fixed(bottom),
            ThermalSide::Fixed(top),
        ],
        initial,
        buoyancy: Buoyancy::Rayleigh {
            rayleigh: 1.0,
            reference: 0.0,
        },
        diffusion_number: 0.25,
    }
}

fn conductive(n: usize) -> (Mesh, Thermal) {
    let mesh = Mesh::uniform(n, n, [0.0, 1.0], [0.0, 1.0], false);
    let initial = (0..mesh.n_nodes())
        .map(|k| {
            let j = k / (n + 1);
            1.0 - mesh.zs[j]
        })
        .collect();
    let t = Thermal::new(&mesh, spec(initial, (1.0, 0.0)));
    (mesh, t)
}

/// The conductive state is steady and has Nu = 1 at both sides.
#[test]
fn conduction_is_steady_with_unit_nusselt() {
    let (mesh, mut t) = conductive(8);
    let v = vec![0.0; 2 * mesh.n_nodes()];
    let before = t.temperature().to_vec();
    t.advance(&mesh, &mesh, &v, &v, t.diffusion_limit(&mesh));
    let change = before
        .iter()
        .zip(t.temperature())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(change < 1e-14, "{change}");
    assert!((t.nusselt(&mesh, &v, Side::Top) - 1.0).abs() < 1e-12);
    assert!((t.nusselt(&mesh, &v, Side::Bottom) - 1.0).abs() < 1e-12);
    assert!((t.mean(&mesh) - 0.5).abs() < 1e-14);
}

/// A sine mode between fixed zero ends decays at the rate κπ²: the
/// explicit scheme matches it to the mesh's O(h²) and the step's O(dt²).
#[test]
fn diffusion_of_a_sine_mode() {
    let n = 32;
    let mesh = Mesh::uniform(4, n, [0.0, 1.0], [0.0, 1.0], false);
    let initial = (0..mesh.n_nodes())
        .map(|k| (std::f64::consts::PI * mesh.zs[k / 5]).sin())
        .collect();
    let mut t = Thermal::new(&mesh, spec(initial, (0.0, 0.0)));
    let v = vec![0.0; 2 * mesh.n_nodes()];
    let dt = t.diffusion_limit(&mesh);
    let steps = 200;
    for _ in 0..steps {
        t.advance(&mesh, &mesh, &v, &v, dt);
    }
    let time = dt * steps as f64;
    let want = (-std::f64::consts::PI.powi(2) * time).exp();
    let mid = t.temperature()[mesh.node(2, n / 2)];
    // After a decay to e^{−0.48}: measured 3.9e-4 relative at 32
    // elements (the mesh's O(h²) and the step's O(dt²)); the bound is 3× that.
    let err = (mid / want - 1.0).abs();
    assert!(err < 1.2e-3, "decay {mid} against {want}: {err}");
}
