//! The nonlinear loop on its hard case (docs/benchmarks.md B7, Spiegelman, May &
//! Wilson 2016): residual histories of Picard, Anderson-accelerated Picard
//! and Picard–Newton on one step of `scenes/spiegelman.toml`.

use crate::common::load;
use vepic::Model;

/// The residual history (relative to the first iterate's, as Spiegelman et
/// al. report it) of one step with `method` and at most `max_it` iterations.
fn history(method: &str, max_it: usize) -> Vec<f64> {
    let m = format!("solver.nonlinear_method={method}");
    let it = format!("solver.max_nonlinear_iterations={max_it}");
    let scene = load(
        "spiegelman.toml",
        &[m.as_str(), it.as_str(), "solver.nonlinear_tolerance=1e-12"],
    );
    let mut model = Model::new(scene.spec).expect("model");
    let r = model.step().expect("step");
    let first = r.nonlinear.residuals[0];
    r.nonlinear.residuals.iter().map(|v| v / first).collect()
}

fn iterations_to(h: &[f64], tol: f64) -> Option<usize> {
    h.iter().position(|&r| r <= tol).map(|k| k + 1)
}

/// Measured (96 × 24, 16 ppc, η1 = 1e24, U0 = 2.5 mm/yr): Picard reaches a
/// relative residual of 3.0e-3 after 150 iterations (0.08 after 10, 0.011
/// after 50: it stalls, as Spiegelman et al. found); Anderson(5) is erratic
/// (1e-3 after 140, 4.6e-4 after 150); Picard–Newton reaches 1e-3 after 26 and 1e-6 after 53 iterations,
/// converging linearly at about 0.7 per iteration once the bands have
/// formed (the Drucker–Prager pressure dependence is not in its tangent).
#[test]
fn newton_beats_picard_on_the_spiegelman_case() {
    let picard = history("picard", 150);
    let anderson = history("anderson", 150);
    let newton = history("newton", 80);
    for (name, h) in [("picard", &picard), ("anderson", &anderson), ("newton", &newton)] {
        let every: Vec<String> = h.iter().step_by(5).map(|r| format!("{r:.1e}")).collect();
        eprintln!(
            "{name}: {} iterations, final {:.2e}, to 1e-3: {:?}, to 1e-6: {:?}; every 5th: {}",
            h.len(),
            h.last().copied().unwrap_or(f64::NAN),
            iterations_to(h, 1e-3),
            iterations_to(h, 1e-6),
            every.join(" ")
        );
    }
    let n6 = iterations_to(&newton, 1e-6).expect("newton reaches 1e-6");
    assert!(n6 <= 65, "newton took {n6} iterations to 1e-6");
    assert!(iterations_to(&picard, 1e-4).is_none(), "picard was expected to stall");
    assert!(
        *picard.last().expect("history") < 1e-2,
        "picard should still get below 1e-2"
    );
}

/// A step that stops short of its tolerances is accepted with a warning that
/// names the numbers, or stops the run with `strict_convergence`.
#[test]
fn unconverged_step_warns_or_stops() {
    let o = ["solver.max_nonlinear_iterations=3", "mesh.nx=48", "mesh.nz=12"];
    let mut model = Model::new(load("spiegelman.toml", &o).spec).expect("model");
    let r = model.step().expect("a lenient scene accepts the step");
    assert!(!r.nonlinear.converged);
    let w = r.nonlinear.warning.expect("a warning");
    assert!(w.contains("did not converge in 3 iterations"), "{w}");
    let strict = [&o[..], &["solver.strict_convergence=true"]].concat();
    let mut model = Model::new(load("spiegelman.toml", &strict).spec).expect("model");
    let e = model.step().expect_err("strict stops").to_string();
    assert!(e.contains("did not converge"), "{e}");
}
