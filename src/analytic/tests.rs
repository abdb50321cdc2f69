//! The closed forms against textbook numbers, their limits and their
//! equations.

use super::*;
use crate::geometry::Region;

#[test]
fn flexure_matches_the_textbook_numbers() {
    // D = 93.75 · 0.2³ / 3 = 0.25, α = (4 · 0.25)^{1/4} = 1, w0 = 0.02/(8 · 0.25) = 0.01.
    let f = Flexure::new(93.75, 0.2, 1.0, 1.0, 0.02, 0.0, false);
    assert!((f.alpha - 1.0).abs() < 1e-12 && (f.w0 - 0.01).abs() < 1e-12);
    assert!((f.deflection(0.0) + 0.01).abs() < 1e-15);
    // First zero at 3πα/4, forebulge +0.0432 w0 at πα.
    assert!(f.deflection(0.75 * std::f64::consts::PI).abs() < 1e-15);
    let (xb, hb) = f.bulge();
    assert!((xb - std::f64::consts::PI).abs() < 1e-12 && (hb / f.w0 - 0.04321).abs() < 1e-4);
    let b = Flexure::new(93.75, 0.2, 1.0, 1.0, 0.02, 0.0, true);
    assert!((b.w0 - 0.02).abs() < 1e-12);
    assert!((b.bulge().1 / b.w0 - 0.0670).abs() < 1e-3);
}

/// The tracer path integrates the velocity: finite-difference check.
#[test]
fn tracer_path_integrates_velocity() {
    let c = Compression {
        speed: 1.0,
        h0: 1.0,
        z_base: 0.0,
        x_axis: 0.0,
        viscosity: 1e6,
        bulk_viscosity: Some(4e6),
        shear_modulus: None,
        bulk_modulus: None,
    };
    assert!((c.spreading_factor() - 0.6).abs() < 1e-15);
    let path = |t: f64| 0.25 * (1.0 / c.height(t)).powf(0.6);
    let (t, h) = (0.3, 1e-6);
    let fd = (path(t + h) - path(t - h)) / (2.0 * h);
    let v = c.value(Quantity::Vx, (0.25, 0.5), true, t).unwrap();
    assert!((fd - v).abs() < 1e-8 * v.abs(), "{fd} {v}");
}

/// The RK4 state of a visco-elastic sample against the paper's closed
/// form, eq. 25. As printed, eq. 25's exponent `(b/a)(h₀ − Vt)` lacks a
/// `1/V` (solve `a ṗ + b p = −2V/(h₀ − Vt)` with `u = h₀ − Vt` to see it);
/// with `k = b/(aV)`, `p = (2/a) e^{ku} [ln(u/h₀) + Σ_i (−k)^i (u^i − h₀^i)/(i·i!)]`.
#[test]
fn viscoelastic_state_matches_eq_25() {
    for (v, mu) in [(1.0, 1e4), (2.0, 1e5)] {
        let c = Compression {
            speed: v,
            h0: 1.0,
            z_base: 0.0,
            x_axis: 0.0,
            viscosity: 1e6,
            bulk_viscosity: Some(4e6),
            shear_modulus: Some(mu),
            bulk_modulus: Some(3e5),
        };
        let a = -(1.0 / 3e5 + 1.0 / mu);
        let b = -(1.0 / 4e6 + 1.0 / 1e6);
        let k = b / (a * v);
        let t = 0.2;
        let u = 1.0 - v * t;
        let mut series = (u / 1.0f64).ln();
        let mut fact = 1.0;
        for i in 1..30 {
            fact *= i as f64;
            series += (-k).powi(i) * (u.powi(i) - 1.0) / (i as f64 * fact);
        }
        let p25 = 2.0 / a * (k * u).exp() * series;
        let (p, _, _) = c.viscoelastic_state(t);
        assert!((p - p25).abs() < 1e-9 * p25.abs(), "{p} against eq. 25: {p25}");
    }
}

/// Underworld2's peak value of the simple-shear benchmark (docs/benchmarks.md B2).
#[test]
fn maxwell_shear_peak() {
    let m = MaxwellShear {
        speed: 0.05,
        height: 1.0,
        until: 1.0,
        viscosity: 100.0,
        shear_modulus: 100.0,
    };
    assert!((m.tau_xz(1.0) - 3.1596).abs() < 1e-4, "{}", m.tau_xz(1.0));
    assert_eq!(m.tau_xz(0.0), 0.0);
}

/// `erf` by its Taylor series (to ~1e-10 for x ≤ 3.5; tests only).
fn erf(x: f64) -> f64 {
    let (mut term, mut sum) = (x, x);
    for n in 1..200 {
        term *= -x * x / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    2.0 / std::f64::consts::PI.sqrt() * sum
}

fn cooling(bottom: Option<f64>, heating: f64) -> Conduction {
    Conduction {
        diffusivity: 1.0,
        heating,
        top: 1.0,
        depth: 1.0,
        surface: 0.0,
        bottom,
        initial: [1.0, 0.0, 0.0],
    }
}

/// Early on, the series is half-space cooling `erf(d/2√(κt))` (the base
/// is 7 thermal lengths away at t = 0.005).
#[test]
fn conduction_is_half_space_cooling_early() {
    assert!((erf(1.0) - 0.842_700_792_949_714_9).abs() < 1e-14);
    for bottom in [Some(1.0), None] {
        let c = cooling(bottom, 0.0);
        for t in [1e-4f64, 5e-3] {
            for k in 0..=20 {
                let d = 0.02 * k as f64;
                // Past x = 3.5 the series loses its digits; erfc(3.5) = 7.4e-7.
                let x = d / (2.0 * t.sqrt());
                let (hs, tol) = if x <= 3.5 { (erf(x), 1e-8) } else { (1.0, 1e-6) };
                let v = c.temperature(1.0 - d, t);
                assert!((v - hs).abs() < tol, "t {t} d {d}: {v} against {hs}");
            }
        }
    }
}

/// Late, the steady geotherms: linear, and with internal heating.
#[test]
fn conduction_reaches_the_steady_geotherm() {
    for (bottom, h, t) in [(Some(1.0), 0.0, 5.0), (Some(1.0), 3.0, 5.0), (None, 3.0, 20.0)] {
        let c = cooling(bottom, h);
        for k in 0..=10 {
            let d = 0.1 * k as f64;
            let steady = match bottom {
                Some(tb) => tb * d + h / 2.0 * d * (1.0 - d),
                None => h / 2.0 * d * (2.0 - d),
            };
            let v = c.temperature(1.0 - d, t);
            assert!((v - steady).abs() < 1e-9, "{bottom:?} H {h}: {v} against {steady}");
        }
    }
}

/// The series solves `T_t = κ T_dd + H` with its boundary conditions
/// (finite differences at an intermediate time), from a quadratic start.
#[test]
fn conduction_solves_the_heat_equation() {
    for bottom in [Some(0.5), None] {
        let c = Conduction {
            diffusivity: 0.7,
            heating: 2.0,
            top: 0.5,
            depth: 2.0,
            surface: 0.2,
            bottom,
            initial: [1.0, -0.3, 0.4],
        };
        let t = 0.05;
        let (ht, hz) = (1e-5, 1e-3);
        for z in [-1.2, -0.5, 0.1] {
            let tt = (c.temperature(z, t + ht) - c.temperature(z, t - ht)) / (2.0 * ht);
            let tzz = (c.temperature(z + hz, t) - 2.0 * c.temperature(z, t) + c.temperature(z - hz, t)) / (hz * hz);
            let residual = tt - (0.7 * tzz + 2.0);
            assert!(residual.abs() < 1e-4, "{bottom:?} z {z}: residual {residual}");
        }
        assert!((c.temperature(0.5, t) - 0.2).abs() < 1e-12);
        match bottom {
            Some(tb) => assert!((c.temperature(-1.5, t) - tb).abs() < 1e-12),
            None => {
                let slope = (c.temperature(-1.5 + hz, t) - c.temperature(-1.5, t)) / hz;
                assert!(slope.abs() < 1e-2, "flux at the base {slope}");
            }
        }
        // Before the first step: the initial quadratic below the top.
        assert!((c.temperature(-0.5, 0.0) - (1.0 - 0.3 + 0.4)).abs() < 1e-15);
    }
}

/// Two layers sheared together: each builds up its own stress, and the
/// material a fixed point holds is traced back along the flow.
#[test]
fn layered_buildup_reads_each_layer() {
    use crate::geometry::Shape;
    let l = LayeredBuildup {
        strain_rate: -0.01,
        centre: [0.0, 0.0],
        box_x: [-0.5, 0.5],
        box_z: [-0.5, 0.5],
        regions: vec![
            Region {
                shape: Shape::Everywhere,
                material: 0,
                initial_stress: None,
            },
            Region {
                shape: Shape::Layer { z: [0.2, 0.5] },
                material: 1,
                initial_stress: None,
            },
        ],
        materials: vec![(1.0, 1.0), (4.0, 2.0)],
    };
    let t: f64 = 2.0;
    let lower = 2.0 * 1.0 * -0.01 * -(-t).exp_m1();
    let upper = 2.0 * 4.0 * -0.01 * -(-t * 0.5).exp_m1();
    assert_eq!(l.tau_xx((0.0, -0.3), false, t), Some(lower));
    assert_eq!(l.tau_xx((0.0, 0.3), false, t), Some(upper));
    // Extension in z: the face at 0.2 has moved up to 0.2 e^{0.02}.
    assert_eq!(l.tau_xx((0.0, 0.2035), false, t), Some(lower));
    assert_eq!(l.tau_xx((0.0, 0.2035), true, t), Some(upper));
    // Shortening in x: near the side the material flowed in after t = 0.
    assert_eq!(l.tau_xx((0.495, 0.0), false, t), None);
}
