//! `vepic stability`: the stability map of the stress-history schemes over
//! Deborah numbers `dt_e/α` and Courant numbers (the paper's §4.3 warns of a
//! loss of stability "when the Courant time becomes comparable to the
//! relaxation time").
//!
//! Each cell runs a scene for a bounded number of steps and is classified:
//! *stable* (finite, and no probe above twice the largest magnitude of its
//! analytic value), *unstable* (non-finite, or above that bound), or *error* (any
//! other failure, with its message). Stable cells report the max relative
//! error of the scene's first analytic probe.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

use crate::error::Error;
use crate::model::Model;
use crate::scene::Scene;

/// The schemes compared.
pub const SCHEMES: [(&str, &[&str]); 3] = [
    (
        "exponential + smoothing",
        &["elasticity.scheme=\"exponential\"", "elasticity.smoothing=true"],
    ),
    (
        "first order + smoothing (2003)",
        &["elasticity.scheme=\"first_order\"", "elasticity.smoothing=true"],
    ),
    (
        "first order, dt_e = dt (2001)",
        &["elasticity.scheme=\"first_order\"", "elasticity.smoothing=false"],
    ),
];

/// A test case: a scene with overrides, its relaxation time, how long to run.
pub struct Case {
    pub name: &'static str,
    pub text: &'static str,
    pub overrides: &'static [&'static str],
    pub relaxation_time: f64,
    pub max_steps: u64,
    /// Errors are measured from this time on.
    pub error_after: f64,
}

/// The build-up at α = 10 (η = 10, μ = 1, ε̇ = 0.01: elastic strain 10 %),
/// where the Courant step of the 8² box, 17.7 C, spans the relaxation time;
/// and the §4 visco-elastic compression at 32² with μ = 1e8 MPa (α = 0.01 s;
/// K = 3e9 MPa keeps the paper case's K/μ), whose Courant step 0.022 C s
/// straddles α.
pub fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "stress build-up",
            text: include_str!("../scenes/stress-buildup.toml"),
            overrides: &["materials.body.viscosity=10.0", "time.end=50.0"],
            relaxation_time: 10.0,
            max_steps: 400,
            error_after: 10.0,
        },
        Case {
            name: "visco-elastic compression",
            text: include_str!("../scenes/compression-viscoelastic.toml"),
            overrides: &[
                "mesh.nx=32",
                "mesh.nz=32",
                "materials.sample.shear_modulus=1e8",
                "materials.sample.bulk_modulus=3e9",
                "time.dt_max=1.0",
                "time.end=0.1",
            ],
            relaxation_time: 0.01,
            max_steps: 150,
            error_after: 0.0,
        },
    ]
}

/// One cell of the map.
#[derive(Clone, Debug)]
pub struct Cell {
    pub case: &'static str,
    pub scheme: &'static str,
    pub deborah: f64,
    pub courant: f64,
    pub status: &'static str,
    pub steps: u64,
    /// Max relative error of the first analytic probe over the steps run.
    pub error: Option<f64>,
    pub message: String,
}

/// Runs one cell.
pub fn run_cell(case: &Case, scheme: usize, deborah: f64, courant: f64) -> Cell {
    let mut o: Vec<String> = case.overrides.iter().map(|s| s.to_string()).collect();
    o.extend(SCHEMES[scheme].1.iter().map(|s| s.to_string()));
    o.push(format!("elasticity.dt_e={:e}", deborah * case.relaxation_time));
    o.push(format!("time.courant={courant}"));
    let mut cell = Cell {
        case: case.name,
        scheme: SCHEMES[scheme].0,
        deborah,
        courant,
        status: "stable",
        steps: 0,
        error: None,
        message: String::new(),
    };
    let scene = match Scene::from_text(Path::new(case.name), case.text, &o) {
        Ok(s) => s,
        Err(e) => {
            (cell.status, cell.message) = ("error", e.to_string());
            return cell;
        }
    };
    let mut model = match Model::new(scene.spec) {
        Ok(m) => m,
        Err(e) => {
            (cell.status, cell.message) = ("error", e.to_string());
            return cell;
        }
    };
    let mut bound: f64 = 0.0;
    let mut worst_error: f64 = 0.0;
    let mut peak: f64 = 0.0;
    while !model.finished() && model.step_count() < case.max_steps {
        match model.step() {
            Ok(r) => {
                if let Some((k, a)) = r.analytic.iter().enumerate().find_map(|(k, a)| a.map(|a| (k, a)))
                    && r.time >= case.error_after
                    && a != 0.0
                {
                    worst_error = worst_error.max((r.probes[k] - a).abs() / a.abs());
                }
                // Each probe with an analytic value against twice its largest
                // analytic magnitude so far.
                for (v, a) in r.probes.iter().zip(&r.analytic) {
                    if let Some(a) = a {
                        bound = bound.max(a.abs());
                        peak = peak.max(v.abs());
                        if !v.is_finite() {
                            peak = f64::INFINITY;
                        }
                    }
                }
            }
            Err(Error::Run { message, .. }) if message.contains("not finite") => {
                (cell.status, cell.message) = ("unstable", message);
                break;
            }
            Err(e) => {
                (cell.status, cell.message) = ("error", e.to_string());
                break;
            }
        }
    }
    cell.steps = model.step_count();
    if cell.status == "stable" {
        if !peak.is_finite() || peak > 2.0 * bound {
            cell.status = "unstable";
            cell.message = format!("a probe reached {peak:.3e}, over twice its analytic maximum {bound:.3e}");
        } else {
            cell.error = Some(worst_error);
        }
    }
    cell
}

/// The Deborah and Courant numbers of the map.
pub fn grid(quick: bool) -> (Vec<f64>, Vec<f64>) {
    if quick {
        (vec![0.01, 1.0, 100.0], vec![0.1, 1.0])
    } else {
        (vec![0.01, 0.1, 1.0, 10.0, 100.0], vec![0.1, 0.25, 0.5, 1.0])
    }
}

/// Every cell of the map.
pub fn map(quick: bool) -> Vec<Cell> {
    let (des, cs) = grid(quick);
    let mut cells = Vec::new();
    for case in cases() {
        for s in 0..SCHEMES.len() {
            for &de in &des {
                for &c in &cs {
                    cells.push(run_cell(&case, s, de, c));
                }
            }
        }
    }
    cells
}

/// `vepic stability`.
pub fn run_stability(quick: bool, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cells = map(quick);
    let (des, cs) = grid(quick);
    let mut csv = String::from("case,scheme,dt_e_over_alpha,courant,status,steps,max_rel_error,message\n");
    for c in &cells {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},\"{}\"\n",
            c.case,
            c.scheme,
            c.deborah,
            c.courant,
            c.status,
            c.steps,
            c.error.map_or(String::new(), |e| format!("{e:.3e}")),
            c.message.replace('"', "'")
        ));
    }
    let mut md = String::from(
        "Each cell: status and max relative error of the analytic probe (after one relaxation time for the build-up).\n",
    );
    for case in cases() {
        for (scheme, _) in SCHEMES.iter() {
            md.push_str(&format!("\n**{} — {}**\n\n| dt_e/α \\ Courant |", case.name, scheme));
            for c in &cs {
                md.push_str(&format!(" {c} |"));
            }
            md.push_str("\n|---|");
            md.push_str(&"---|".repeat(cs.len()));
            md.push('\n');
            for &de in &des {
                md.push_str(&format!("| {de} |"));
                for &co in &cs {
                    let cell = cells
                        .iter()
                        .find(|x| x.case == case.name && x.scheme == *scheme && x.deborah == de && x.courant == co);
                    let text = match cell {
                        Some(x) if x.status == "stable" => format!("stable, {:.1e}", x.error.unwrap_or(f64::NAN)),
                        Some(x) => x.status.to_string(),
                        None => String::new(),
                    };
                    md.push_str(&format!(" {text} |"));
                }
                md.push('\n');
            }
        }
    }
    std::fs::write(out.join("stability.csv"), &csv)?;
    std::fs::write(out.join("stability.md"), &md)?;
    std::io::stdout().write_all(md.as_bytes())?;
    Ok(())
}
