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

use std::ops::ControlFlow;
use std::path::Path;

use anyhow::Context;

use crate::error::Error;
use crate::model::{Advance, Model, Stepper};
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
    let end = Stepper::new(Some(case.max_steps)).run(&mut model, |_, r, _| {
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
        ControlFlow::<()>::Continue(())
    });
    match end {
        Ok(_) => {}
        Err(Error::Run { message, .. }) if message.contains("not finite") => {
            (cell.status, cell.message) = ("unstable", message);
        }
        Err(e) => (cell.status, cell.message) = ("error", e.to_string()),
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
    crate::output::console::say_text(&md)?;
    Ok(())
}

// ---------------------------------------------------------------------------
// The lid-regime map.

/// `vepic stability --lid-regimes`: the lid-regime map of
/// `scenes/lid-regimes.toml` over the two sliders the window offers for it,
/// the yield stress (`materials.mantle.yield.cohesion`, [`LID_COHESIONS`])
/// and the shear modulus (`materials.mantle.shear_modulus`,
/// [`LID_MODULI`]), three decades each; `--quick` runs the corners and the
/// middle of the yield stress ([`lid_grid`]).
///
/// Each cell runs the scene for [`LID_STEPS`] steps (or until its
/// `time.end`) and is classified:
///
/// * *stable*: every step solved, every probe and the max speed finite,
///   and the max speed never above [`LID_SPEED_FACTOR`] times the median
///   max speed of the first [`LID_REFERENCE_STEPS`] steps;
/// * *unstable*: a non-finite value (a probe, the max speed, or a solve
///   that reports one), or the max speed above that bound;
/// * *error*: any other failure, with its message.
///
/// Each cell reports the regime from the `mobility` probe (surface rms
/// velocity over the whole box's) over the last third of its steps:
/// *episodic* where the mobility's max over that window is more than
/// [`LID_EPISODIC_RATIO`] times its min and its max reaches
/// [`LID_STAGNANT`] (the lid swings between stagnant and moving; a
/// stagnant lid's small mobility fluctuating by 2× is still stagnant),
/// else *stagnant* for a mean below [`LID_STAGNANT`], *mobile* for a mean
/// above [`LID_MOBILE`], and *transitional* between.
///
/// Measured (600 steps, t ≈ 0.014–0.018): every cell stable, the max speed
/// at most 1.4 times its reference; mobile (mobility ≈ 0.9) for τ_yield ≤ 1
/// and μ ≥ 100, episodic at τ_yield = 3, stagnant (≈ 0.007–0.009) for
/// τ_yield ≥ 10; at μ = 10 nothing yields in 600 steps (the lid's Maxwell
/// time 1/μ = 0.1 is longer than the run) and every τ_yield gives the same
/// stagnant lid (≈ 0.03). The full map takes about 10 minutes on 2 cores.
pub const LID_SCENE: &str = include_str!("../scenes/lid-regimes.toml");

/// Yield stresses (cohesion) of the lid map.
pub const LID_COHESIONS: [f64; 7] = [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0];
/// Shear moduli μ of the lid map.
pub const LID_MODULI: [f64; 4] = [10.0, 100.0, 1000.0, 10000.0];
/// Steps per cell.
pub const LID_STEPS: u64 = 600;
/// Steps whose median max speed is the reference of the blow-up bound.
pub const LID_REFERENCE_STEPS: usize = 50;
/// The blow-up bound, a factor on the reference max speed.
pub const LID_SPEED_FACTOR: f64 = 100.0;
/// Mean mobility below which the lid is stagnant.
pub const LID_STAGNANT: f64 = 0.1;
/// Mean mobility above which the lid is mobile.
pub const LID_MOBILE: f64 = 0.5;
/// Max/min mobility ratio over the window above which the lid is episodic.
pub const LID_EPISODIC_RATIO: f64 = 2.0;

/// One cell of the lid map.
#[derive(Clone, Debug)]
pub struct LidCell {
    pub cohesion: f64,
    pub shear_modulus: f64,
    pub status: &'static str,
    pub steps: u64,
    /// Model time reached.
    pub time: f64,
    /// Largest max speed over the reference (median of the first steps).
    pub speed_ratio: f64,
    /// Mean, min and max mobility over the last third of the steps run.
    pub mobility: Option<(f64, f64, f64)>,
    /// stagnant, mobile, episodic or transitional (empty where there is no window).
    pub regime: &'static str,
    pub message: String,
    /// Wall time of the cell, seconds.
    pub wall_s: f64,
}

/// The regime of a mobility window's mean, min and max (see [`LID_SCENE`]).
pub fn lid_regime(mean: f64, min: f64, max: f64) -> &'static str {
    if max >= LID_STAGNANT && max > LID_EPISODIC_RATIO * min {
        "episodic"
    } else if mean < LID_STAGNANT {
        "stagnant"
    } else if mean > LID_MOBILE {
        "mobile"
    } else {
        "transitional"
    }
}

/// What the lid map reads off a run's max speeds and mobilities, the one
/// rule of [`run_lid_cell`] and of a sweep's merged lid columns.
#[derive(Clone, Debug, PartialEq)]
pub struct LidVerdict {
    /// The peak max speed over the median of the first
    /// [`LID_REFERENCE_STEPS`] steps.
    pub speed_ratio: f64,
    /// Why the run counts as unstable by its speeds (a peak that is not
    /// finite or over [`LID_SPEED_FACTOR`] times that median).
    pub unstable: Option<String>,
    /// The mobility's mean, min and max over the last third of the steps,
    /// where the run is not unstable and has mobilities.
    pub mobility: Option<(f64, f64, f64)>,
}

/// The lid map's verdict on a run's per-step max speeds and mobilities.
pub fn lid_verdict(speeds: &[f64], mobility: &[f64]) -> LidVerdict {
    let n_ref = speeds.len().min(LID_REFERENCE_STEPS);
    let reference = median(&speeds[..n_ref]);
    let peak = speeds.iter().copied().fold(0.0, f64::max);
    let unstable = (!peak.is_finite() || peak > LID_SPEED_FACTOR * reference).then(|| {
        format!(
            "max speed {peak:.3e}, over {LID_SPEED_FACTOR} times the median {reference:.3e} of the first {n_ref} steps"
        )
    });
    let mobility = (unstable.is_none() && !mobility.is_empty()).then(|| {
        let window = &mobility[mobility.len() * 2 / 3..];
        let mean = window.iter().sum::<f64>() / window.len() as f64;
        let min = window.iter().copied().fold(f64::INFINITY, f64::min);
        let max = window.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (mean, min, max)
    });
    LidVerdict {
        speed_ratio: peak / reference,
        unstable,
        mobility,
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Runs one cell of the lid map for at most `max_steps` steps.
pub fn run_lid_cell(cohesion: f64, shear_modulus: f64, max_steps: u64) -> LidCell {
    let start = std::time::Instant::now();
    let mut cell = LidCell {
        cohesion,
        shear_modulus,
        status: "stable",
        steps: 0,
        time: 0.0,
        speed_ratio: f64::NAN,
        mobility: None,
        regime: "",
        message: String::new(),
        wall_s: 0.0,
    };
    let o = vec![
        format!("materials.mantle.yield.cohesion={cohesion:e}"),
        format!("materials.mantle.shear_modulus={shear_modulus:e}"),
    ];
    let done = |mut cell: LidCell, status, message: String| {
        (cell.status, cell.message) = (status, message);
        cell.wall_s = start.elapsed().as_secs_f64();
        cell
    };
    let scene = match Scene::from_text(Path::new("scenes/lid-regimes.toml"), LID_SCENE, &o) {
        Ok(s) => s,
        Err(e) => return done(cell, "error", e.to_string()),
    };
    let mut model = match Model::new(scene.spec) {
        Ok(m) => m,
        Err(e) => return done(cell, "error", e.to_string()),
    };
    let Some(k) = model.probes().iter().position(|p| p.name == "mobility") else {
        return done(cell, "error", "the scene has no probe named mobility".into());
    };
    let mut speeds = Vec::new();
    let mut mobility = Vec::new();
    let end = Stepper::new(Some(max_steps)).run(&mut model, |_, r, _| {
        speeds.push(r.max_speed);
        mobility.push(r.probes[k]);
        match r
            .probes
            .iter()
            .find(|v| !v.is_finite())
            .or((!r.max_speed.is_finite()).then_some(&r.max_speed))
        {
            Some(v) => ControlFlow::Break(format!("a probe or the max speed is {v} at step {}", r.step)),
            None => ControlFlow::Continue(()),
        }
    });
    match end {
        Ok(Advance::Broke(message)) => (cell.status, cell.message) = ("unstable", message),
        Ok(Advance::Stopped(_)) => {}
        Err(Error::Run { message, .. }) if message.contains("not finite") => {
            (cell.status, cell.message) = ("unstable", message);
        }
        Err(e) => (cell.status, cell.message) = ("error", e.to_string()),
    }
    cell.steps = model.step_count();
    cell.time = model.time();
    let verdict = lid_verdict(&speeds, &mobility);
    cell.speed_ratio = verdict.speed_ratio;
    if cell.status == "stable" {
        if let Some(message) = verdict.unstable {
            (cell.status, cell.message) = ("unstable", message);
        } else if let Some((mean, min, max)) = verdict.mobility {
            cell.mobility = Some((mean, min, max));
            cell.regime = lid_regime(mean, min, max);
        }
    }
    cell.wall_s = start.elapsed().as_secs_f64();
    cell
}

/// The cohesions and shear moduli of the lid map.
pub fn lid_grid(quick: bool) -> (Vec<f64>, Vec<f64>) {
    if quick {
        (vec![0.1, 3.0, 100.0], vec![10.0, 10000.0])
    } else {
        (LID_COHESIONS.to_vec(), LID_MODULI.to_vec())
    }
}

/// Every cell of the lid map, `steps` steps each, one after the other (as
/// [`map`]; each model's assembly, particle passes and energy equation
/// already share the cores through rayon). `progress` sees each cell done.
pub fn lid_map(quick: bool, steps: u64, mut progress: impl FnMut(&LidCell)) -> Vec<LidCell> {
    let (cohesions, moduli) = lid_grid(quick);
    let mut cells = Vec::new();
    for &c in &cohesions {
        for &mu in &moduli {
            let cell = run_lid_cell(c, mu, steps);
            progress(&cell);
            cells.push(cell);
        }
    }
    cells
}

/// The markdown table of a lid map: cohesion (rows) × μ (columns).
pub fn lid_markdown(cells: &[LidCell], quick: bool, steps: u64) -> String {
    let (cohesions, moduli) = lid_grid(quick);
    let mut md = format!(
        "Lid regimes of scenes/lid-regimes.toml after {steps} steps: status, regime and mean mobility over the last third of the steps \
         (stagnant < {LID_STAGNANT}, mobile > {LID_MOBILE}, episodic where max/min > {LID_EPISODIC_RATIO} and max ≥ {LID_STAGNANT}; \
         stable: finite, and max speed within {LID_SPEED_FACTOR}× its first-{LID_REFERENCE_STEPS}-step median).\n\n| τ_yield \\ μ |"
    );
    for mu in &moduli {
        md.push_str(&format!(" {mu} |"));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(moduli.len()));
    md.push('\n');
    for &c in &cohesions {
        md.push_str(&format!("| {c} |"));
        for &mu in &moduli {
            let text = match cells.iter().find(|x| x.cohesion == c && x.shear_modulus == mu) {
                Some(x) => match x.mobility {
                    Some((mean, _, _)) => format!("{}, {}, {mean:.3}", x.status, x.regime),
                    None => format!("{} (step {})", x.status, x.steps),
                },
                None => String::new(),
            };
            md.push_str(&format!(" {text} |"));
        }
        md.push('\n');
    }
    md
}

/// The lid map's CSV: one row per cell, the header first.
pub fn lid_csv(cells: &[LidCell]) -> String {
    let mut csv = String::from(
        "cohesion,shear_modulus,status,steps,time,max_speed_over_reference,mobility_mean,mobility_min,mobility_max,regime,wall_s,message\n",
    );
    for c in cells {
        let (mean, min, max) = c
            .mobility
            .map_or((String::new(), String::new(), String::new()), |(a, b, m)| {
                (format!("{a:.4e}"), format!("{b:.4e}"), format!("{m:.4e}"))
            });
        csv.push_str(&format!(
            "{},{},{},{},{:.6e},{:.3e},{mean},{min},{max},{},{:.2},\"{}\"\n",
            c.cohesion,
            c.shear_modulus,
            c.status,
            c.steps,
            c.time,
            c.speed_ratio,
            c.regime,
            c.wall_s,
            c.message.replace('"', "'")
        ));
    }
    csv
}
