//! Convergence of the Stokes solve against a manufactured solution with a
//! viscosity varying by four orders of magnitude across the box.
//!
//! Stream function `ψ = S(x) S(z)`, `S(t) = sin²(π t)`, so `u = ∂ψ/∂z`,
//! `w = −∂ψ/∂x` (divergence-free, zero on every wall: no-slip box);
//! `η = 10^(4 x z)`; `p = P₀ cos(π x) cos(π z)` (zero mean). The body force
//! is `f = −∇·τ + ∇p` with `τ = η (∇u + ∇uᵀ)`; its stress divergence is
//! taken by fourth-order central differences of the closed-form `τ`.

use std::f64::consts::PI;

use vepic::mesh::{Location, Mesh, shape};
use vepic::stokes::{
    ElementCoefficients, StokesSettings, StokesSolution, StokesSolver, VelocityConstraints, add_viscosity_moments,
};
use vepic::swarm::Swarm;

const P0: f64 = 1e4;

fn s(t: f64) -> f64 {
    (PI * t).sin().powi(2)
}
fn s1(t: f64) -> f64 {
    PI * (2.0 * PI * t).sin()
}
fn s2(t: f64) -> f64 {
    2.0 * PI * PI * (2.0 * PI * t).cos()
}
fn velocity(x: f64, z: f64) -> (f64, f64) {
    (s(x) * s1(z), -s1(x) * s(z))
}
fn viscosity(x: f64, z: f64) -> f64 {
    10f64.powf(4.0 * x * z)
}
fn pressure(x: f64, z: f64) -> f64 {
    P0 * (PI * x).cos() * (PI * z).cos()
}
/// `(τ_xx, τ_zz, τ_xz)`.
fn stress(x: f64, z: f64) -> (f64, f64, f64) {
    let eta = viscosity(x, z);
    let dudx = s1(x) * s1(z);
    let dudz = s(x) * s2(z);
    let dwdx = -s2(x) * s(z);
    let dwdz = -s1(x) * s1(z);
    (2.0 * eta * dudx, 2.0 * eta * dwdz, eta * (dudz + dwdx))
}
fn force(x: f64, z: f64) -> (f64, f64) {
    let h = 1e-4;
    let d = |f: &dyn Fn(f64) -> f64| (8.0 * (f(h) - f(-h)) - (f(2.0 * h) - f(-2.0 * h))) / (12.0 * h);
    let dtxx_dx = d(&|e| stress(x + e, z).0);
    let dtxz_dz = d(&|e| stress(x, z + e).2);
    let dtxz_dx = d(&|e| stress(x + e, z).2);
    let dtzz_dz = d(&|e| stress(x, z + e).1);
    let dp_dx = -P0 * PI * (PI * x).sin() * (PI * z).cos();
    let dp_dz = -P0 * PI * (PI * x).cos() * (PI * z).sin();
    (-(dtxx_dx + dtxz_dz) + dp_dx, -(dtxz_dx + dtzz_dz) + dp_dz)
}

/// L2 errors of velocity and pressure (both relative to the exact norms) at `n × n`.
fn errors(n: usize) -> (f64, f64) {
    let mesh = Mesh::uniform(n, n, [0.0, 1.0], [0.0, 1.0], false);
    let mut swarm = Swarm::regular(&mesh, 16, 0.0, 1);
    swarm.compute_weights(&mesh);
    let mut c = ElementCoefficients::zeros(mesh.n_elements());
    for e in 0..mesh.n_elements() {
        for p in swarm.cell_start[e]..swarm.cell_start[e + 1] {
            let (x, z, w, xi, et) = (swarm.x[p], swarm.z[p], swarm.weight[p], swarm.xi[p], swarm.eta[p]);
            add_viscosity_moments(&mut c.viscosity_moments[e], w * viscosity(x, z), xi, et);
            let (fx, fz) = force(x, z);
            let nsh = shape(xi, et);
            for (a, na) in nsh.iter().enumerate() {
                c.force[e][2 * a] += w * na * fx;
                c.force[e][2 * a + 1] += w * na * fz;
            }
        }
    }
    // No-slip box: every boundary node fixed at zero (the exact value).
    let mut bc = VelocityConstraints::free(&mesh);
    for j in 0..=n {
        for i in 0..=n {
            if i == 0 || j == 0 || i == n || j == n {
                let k = mesh.node(i, j);
                bc.fixed[2 * k] = Some(0.0);
                bc.fixed[2 * k + 1] = Some(0.0);
            }
        }
    }
    let mut solver = StokesSolver::new(&mesh, &bc).unwrap();
    solver.settings = StokesSettings {
        divergence_tolerance: 1e-10,
        ..Default::default()
    };
    let mut sol = StokesSolution {
        velocity: vec![0.0; 2 * mesh.n_nodes()],
        pressure: vec![0.0; mesh.n_elements()],
    };
    let stats = solver.solve(&mesh, &bc, &c, &mut sol).unwrap();
    assert!(stats.converged, "{stats:?}");
    // 3 × 3 Gauss.
    let g = [-(0.6f64).sqrt(), 0.0, (0.6f64).sqrt()];
    let gw = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    let (mut ev, mut nv, mut ep, mut np) = (0.0, 0.0, 0.0, 0.0);
    let area = |e: usize| {
        let (hx, hz) = mesh.element_size(e);
        hx * hz
    };
    let mean_p: f64 = (0..mesh.n_elements()).map(|e| sol.pressure[e] * area(e)).sum();
    for e in 0..mesh.n_elements() {
        for (a, &xi) in g.iter().enumerate() {
            for (b, &et) in g.iter().enumerate() {
                let w = gw[a] * gw[b] * area(e) / 4.0;
                let (x, z) = mesh.global_position(e, xi, et);
                let (u, v) = velocity(x, z);
                let (uh, vh) = mesh.interpolate_vector(
                    &sol.velocity,
                    Location {
                        element: e,
                        xi,
                        eta: et,
                    },
                );
                ev += w * ((u - uh).powi(2) + (v - vh).powi(2));
                nv += w * (u * u + v * v);
                let p = pressure(x, z);
                ep += w * (p - (sol.pressure[e] - mean_p)).powi(2);
                np += w * p * p;
            }
        }
    }
    ((ev / nv).sqrt(), (ep / np).sqrt())
}

/// Measured (16², 32², 64², 128², 16 particles per cell): velocity L2
/// errors 1.23e-2, 3.08e-3, 7.70e-4, 1.93e-4 (order 2.00), pressure
/// 8.26e-2, 4.04e-2, 2.01e-2, 1.00e-2 (order 1.03, 1.01, 1.00). The bounds
/// (1.8 and 0.9) are 10 % below the design orders 2 and 1.
#[test]
fn manufactured_solution_converges_at_design_order() {
    let ns = [16, 32, 64, 128];
    let errs: Vec<(f64, f64)> = ns.iter().map(|&n| errors(n)).collect();
    for (k, (n, (ev, ep))) in ns.iter().zip(&errs).enumerate() {
        let orders = if k > 0 {
            format!(
                "  orders {:.2} {:.2}",
                (errs[k - 1].0 / ev).log2(),
                (errs[k - 1].1 / ep).log2()
            )
        } else {
            String::new()
        };
        println!("{n:4}²  velocity {ev:.3e}  pressure {ep:.3e}{orders}");
    }
    for k in 1..ns.len() {
        let ov = (errs[k - 1].0 / errs[k].0).log2();
        let op = (errs[k - 1].1 / errs[k].1).log2();
        assert!(ov >= 1.8, "velocity order {ov} from {}² to {}²", ns[k - 1], ns[k]);
        assert!(op >= 0.9, "pressure order {op} from {}² to {}²", ns[k - 1], ns[k]);
    }
}

/// A constructed stall: a divergence tolerance (1e-17) below what double
/// precision reaches (measured: the residual stops at 4.6e-16 after 7
/// iterations on this 16² Rayleigh–Taylor step, within STALL_FACTOR × the
/// tolerance). Before, that was reported as converged; now it is a stalled
/// solve: not converged, a warning on the step, a 1 in the CSV's
/// `pressure_stalled`, and with `strict_convergence` the run stops.
#[test]
fn stalled_pressure_iteration_is_reported() {
    use crate::common::load;
    let overrides = [
        "mesh.nx=16",
        "mesh.nz=16",
        "solver.divergence_tolerance=1e-17",
        "solver.max_pressure_iterations=200",
    ];
    let scene = load("rayleigh-taylor.toml", &overrides);
    let mut model = vepic::Model::new(scene.spec).expect("model");
    let r = model.step().expect("a stalled step is accepted");
    println!("{:?}; warning {:?}", r.stokes, r.nonlinear.warning);
    assert!(r.stokes.stalled && !r.stokes.converged, "{:?}", r.stokes);
    assert!(
        r.stokes.divergence_residual > 1e-17 && r.stokes.divergence_residual <= vepic::stokes::STALL_FACTOR * 1e-17
    );
    let w = r.nonlinear.warning.as_deref().expect("a warning");
    assert!(w.contains("pressure iteration stalled"), "{w}");
    let path = std::env::temp_dir().join(format!("vepic-stall-{}.csv", std::process::id()));
    let mut csv = vepic::output::CsvWriter::create(&path, &model).expect("csv");
    csv.write(&model, &r).expect("row");
    drop(csv);
    let text = std::fs::read_to_string(&path).expect("read");
    std::fs::remove_file(&path).ok();
    let mut lines = text.lines().map(|l| l.split(',').collect::<Vec<_>>());
    let (header, row) = (lines.next().unwrap(), lines.next().unwrap());
    let k = header.iter().position(|&c| c == "pressure_stalled").expect("column");
    assert_eq!(row[k], "1");

    let mut strict = overrides.to_vec();
    strict.push("solver.strict_convergence=true");
    let mut model = vepic::Model::new(load("rayleigh-taylor.toml", &strict).spec).expect("model");
    let e = model.step().expect_err("strict stops on a stall").to_string();
    assert!(e.contains("stalled"), "{e}");
}
