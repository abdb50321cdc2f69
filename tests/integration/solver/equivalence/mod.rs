//! Metamorphic tests: equivalences that hold across the shipped scenes.
//!
//! A benchmark checks one capability against a closed form; an equivalence
//! checks that two runs which must agree do agree, over every shipped scene
//! it applies to, so it catches what no single benchmark does (a switch on
//! "the scene has yield", an absolute tolerance in a dimensional scene, a
//! left–right bias). The cases are one matrix ([`MATRIX`]), a line per
//! scene and equivalence: the scene, the coarse settings it runs at, the
//! steps, the difference measured (release build) and the bound, at most
//! 3× that; one test per equivalence runs its column of the matrix and
//! prints a line per case (difference, bound, seconds). A case that a
//! known defect fails names it (`known_defect`) and is skipped with a
//! line that says so, unless `VEPIC_KNOWN_DEFECTS` names it ([`Case`]).
//!
//! The scene files are edited as documents ([`toml_edit`], as `--set` does)
//! and loaded with [`Scene::from_text`]. Every run first drops what is not
//! compared and would not follow a transformed box: the analytic column,
//! the profiles and the steady-state stop.
//!
//! The difference of two runs is, per probe, the largest difference over the
//! steps relative to the probe's largest magnitude over the run, and the
//! worst over the probes ([`probe_difference`]).
//!
//! Equivalences:
//! - **a yield law that never acts** (cohesion 1e30 on every material
//!   without one) changes no probe beyond the solver's tolerances;
//! - **a shear modulus whose relaxation time α is far below dt** (μ = η/α,
//!   α ≪ dt, and dt_e = dt) changes a viscous scene by O(α/dt) (the
//!   first-order history scheme) or by nothing but round-off (the
//!   exponential one, whose history factor `e^{−dt/α}` underflows);
//! - **mirroring the box in x, shifting it, rescaling its units**
//!   ([`Affine`]: the scene and its probes mapped by the same affine map of
//!   space, and of time, viscosity and gravity) give the same answer;
//! - **κ = 0 temperature is carried by the flow**: a tracer keeps the
//!   temperature it started with, with fixed and with moving walls;
//! - **halving h and dt converges** at the order the design gives for
//!   material interfaces inside elements (first order, `viscosity_jump`),
//!   and at order 1/2 for a velocity jump smeared over the mesh (a von
//!   Mises band), measured by self-convergence of the velocity on scenes
//!   without a closed form.

use toml_edit::{DocumentMut, Item, TableLike, Value};
use vepic::probe::Quantity;
use vepic::scene::Scene;
use vepic::{Model, StepReport};

use crate::common::scene_path;

mod affine;
mod carried;
mod convergence;
mod material;
mod matrix;

use affine::*;
use carried::*;
use convergence::*;
use material::*;
use matrix::*;

// ---------------------------------------------------------------------------
// Scene documents and runs

/// The shipped scene `name` as a document, without its analytic column,
/// profiles, steady-state stop and view (what the equivalences do not
/// compare, and what a transformed box would not follow).
fn prepared(name: &str) -> DocumentMut {
    let text = std::fs::read_to_string(scene_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut doc: DocumentMut = text.parse().unwrap_or_else(|e| panic!("{name}: {e}"));
    doc.remove("analytic");
    doc.remove("profiles");
    doc.remove("view");
    if let Some(t) = doc.get_mut("time").and_then(Item::as_table_like_mut) {
        t.remove("steady");
    }
    if let Some(probes) = doc.get_mut("probes").and_then(Item::as_array_of_tables_mut) {
        for p in probes.iter_mut() {
            p.remove("analytic");
            p.remove("reference");
        }
    }
    doc
}

/// Loads `doc` (as the scene `name`) with `set` overrides and takes up to
/// `steps` steps (fewer where the scene ends first).
fn run_document(name: &str, doc: &DocumentMut, set: &[&str], steps: usize) -> (Model, Vec<StepReport>) {
    let overrides: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let scene =
        Scene::from_text(&scene_path(name), &doc.to_string(), &overrides).unwrap_or_else(|e| panic!("{name}: {e}"));
    run_model(name, Model::new(scene.spec).expect("model"), steps)
}

fn run_model(name: &str, mut model: Model, steps: usize) -> (Model, Vec<StepReport>) {
    let mut reports = Vec::with_capacity(steps);
    while reports.len() < steps && !model.finished() {
        reports.push(model.step().unwrap_or_else(|e| panic!("{name}: {e}")));
    }
    (model, reports)
}

/// Per probe, `max_steps |got − want| / max_steps |want|`; the worst over
/// the probes, with the probe's name. A probe NaN in one run and not in the
/// other is an infinite difference.
fn probe_difference(model: &Model, got: &[StepReport], want: &[Vec<f64>]) -> (f64, String) {
    assert_eq!(got.len(), want.len(), "the same number of steps");
    let mut worst = (0.0_f64, String::new());
    for (k, probe) in model.probes().iter().enumerate() {
        let scale = want
            .iter()
            .map(|w| w[k].abs())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let mut d: f64 = 0.0;
        for (g, w) in got.iter().zip(want) {
            let (g, w) = (g.probes[k], w[k]);
            d = match (g.is_nan(), w.is_nan()) {
                (true, true) => d,
                (false, false) if scale > 0.0 => d.max((g - w).abs() / scale),
                (false, false) => d.max((g - w).abs()),
                _ => f64::INFINITY,
            };
        }
        if d > worst.0 || worst.1.is_empty() {
            worst = (d, probe.name.clone());
        }
    }
    worst
}

// ---------------------------------------------------------------------------
// Document edits

fn number(item: &Item) -> f64 {
    item.as_float()
        .or_else(|| item.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("not a number: {item}"))
}

fn pair(item: &Item) -> [f64; 2] {
    let a = item.as_array().unwrap_or_else(|| panic!("not a pair: {item}"));
    let v: Vec<f64> = a
        .iter()
        .map(|v| {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .expect("a number")
        })
        .collect();
    [v[0], v[1]]
}

fn pair_value(p: [f64; 2]) -> Item {
    Item::Value(Value::Array(p.iter().copied().collect()))
}

/// Replaces the number at `key` of `t` (where present) by `f` of it.
fn map_number(t: &mut dyn TableLike, key: &str, f: impl Fn(f64) -> f64) {
    if let Some(item) = t.get_mut(key) {
        let v = f(number(item));
        *item = Item::Value(v.into());
    }
}

fn map_pair(t: &mut dyn TableLike, key: &str, f: impl Fn([f64; 2]) -> [f64; 2]) {
    if let Some(item) = t.get_mut(key) {
        let v = f(pair(item));
        *item = pair_value(v);
    }
}

fn map_string(t: &mut dyn TableLike, key: &str, f: impl Fn(&str) -> String) {
    if let Some(item) = t.get_mut(key) {
        let s = f(item.as_str().expect("a string"));
        *item = Item::Value(s.into());
    }
}

/// `formula` with each variable `var` (a whole identifier, so the `x` of
/// `exp` stays) replaced by `(by)`.
fn substitute(formula: &str, var: &str, by: &str) -> String {
    let mut out = String::new();
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        if word == var {
            out.push_str(&format!("({by})"));
        } else {
            out.push_str(word);
        }
        word.clear();
    };
    for c in formula.chars() {
        if c.is_alphanumeric() || c == '_' || (c == '.' && !word.is_empty()) {
            word.push(c);
        } else {
            flush(&mut word, &mut out);
            out.push(c);
        }
    }
    flush(&mut word, &mut out);
    out
}

/// A number as the formula parser reads it (plain decimals: no exponent).
fn decimal(v: f64) -> String {
    let s = format!("{v:.20}");
    if v < 0.0 { format!("({s})") } else { s }
}

/// The side tables' names, in order.
const SIDES: [&str; 4] = ["left", "right", "bottom", "top"];

// ---------------------------------------------------------------------------
// The matrix

/// What a case checks.
#[derive(Clone, Copy, Debug)]
enum Equivalence {
    /// The scene and the scene mapped give the same answer, mapped.
    Affine(AffineMap),
    /// The scene and the scene with its materials edited agree.
    Material(MaterialEdit),
    /// κ = 0: a tracer keeps its starting temperature. `initial` replaces
    /// the scene's initial temperature (where it has one) or gives one.
    Carried {
        initial: Option<&'static str>,
        tracers: &'static [[f64; 2]],
    },
    /// Self-convergence from `nx × nz` and steps of `dt` (with the radius
    /// of the scene's circle `radius` where given): the observed order
    /// (measured, and the least accepted); the case's difference is the
    /// finer pair's, `|u_{h/2} − u_{h/4}|`.
    Converges {
        nx: usize,
        nz: usize,
        dt: f64,
        radius: Option<f64>,
        order: f64,
        least: f64,
    },
}

impl Equivalence {
    fn describe(&self) -> String {
        match *self {
            Equivalence::Affine(m) => format!("{m:?}"),
            Equivalence::Material(MaterialEdit::NeverYield(None)) => "never-acting yield".to_string(),
            Equivalence::Material(MaterialEdit::NeverYield(Some(m))) => format!("never-acting yield on {m}"),
            Equivalence::Material(MaterialEdit::FastRelaxation {
                material,
                ratio,
                first_order,
                ..
            }) => format!(
                "α = {ratio:.1e} dt{} on {}",
                if first_order { " (1st order)" } else { "" },
                material.unwrap_or("all")
            ),
            Equivalence::Carried { initial, .. } => format!("κ = 0, T0 = {}", initial.unwrap_or("scene's")),
            Equivalence::Converges { nx, nz, dt, radius, .. } => format!(
                "h, dt halved from {nx}×{nz}, {dt:e}{}",
                radius.map_or(String::new(), |r| format!(", r = {r}"))
            ),
        }
    }
}

/// One line of the matrix: a scene, an equivalence, the coarse settings
/// and steps it runs at, the difference measured (release build) and its
/// bound, at most 3× the measured value (at least 1e-15 where the runs
/// agree bit for bit).
///
/// `known_defect` names a defect the case catches (its `measured` is the
/// difference with the defect, its bound the equivalence's once the defect
/// is cured): the case is skipped, and says so, unless the environment
/// variable `VEPIC_KNOWN_DEFECTS` lists the name (comma-separated, or
/// `all`). No case names one now.
struct Case {
    scene: &'static str,
    equivalence: Equivalence,
    set: &'static [&'static str],
    steps: usize,
    measured: f64,
    bound: f64,
    known_defect: Option<&'static str>,
}

impl Case {
    /// The difference, where it lies, and whether the case holds.
    fn run(&self) -> (f64, String, bool) {
        match self.equivalence {
            Equivalence::Affine(map) => {
                let (d, at) = affine_difference(self, map);
                (d, at, d <= self.bound)
            }
            Equivalence::Material(edit) => {
                let (d, at) = material_difference(self, edit);
                (d, at, d <= self.bound)
            }
            Equivalence::Carried { initial, tracers } => {
                let (d, at) = carried_difference(self, initial, tracers);
                (d, at, d <= self.bound)
            }
            Equivalence::Converges {
                nx,
                nz,
                dt,
                radius,
                order,
                least,
            } => {
                let (p, e) = self_convergence(self, nx, nz, dt, radius);
                let at = format!(
                    "|u_h − u_h/2| {:.3e}, order {p:.3} (measured {order}, least {least})",
                    e[0]
                );
                (e[1], at, p >= least && e[1] <= self.bound)
            }
        }
    }
}

/// Runs the matrix's cases that `select` picks, prints one line each
/// (scene, equivalence, settings, difference, bound, seconds), and fails
/// with every case beyond its bound.
fn check(select: impl Fn(&Equivalence) -> bool) {
    let enabled: Vec<String> = std::env::var("VEPIC_KNOWN_DEFECTS")
        .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
        .unwrap_or_default();
    let mut failed = Vec::new();
    for (row, c) in MATRIX.iter().enumerate().filter(|(_, c)| select(&c.equivalence)) {
        let what = format!(
            "#{row:<3} {:<30} {:<32} {:>3} steps {:?}",
            c.scene,
            c.equivalence.describe(),
            c.steps,
            c.set
        );
        if let Some(defect) = c.known_defect
            && !enabled.iter().any(|e| e == defect || e == "all")
        {
            println!(
                "{what}: SKIPPED, known defect `{defect}` (measured {:.1e}; bound {:.1e} once cured)",
                c.measured, c.bound
            );
            continue;
        }
        let t0 = std::time::Instant::now();
        let (d, at, ok) = c.run();
        println!(
            "{what}: {d:.3e} ({at}); bound {:.1e} (measured {:.1e}); {:.2} s{}",
            c.bound,
            c.measured,
            t0.elapsed().as_secs_f64(),
            if ok { "" } else { "  FAILED" }
        );
        if !ok {
            failed.push(format!("{what}: {d:e} ({at}) > {:e}", c.bound));
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

#[test]
fn mirroring_the_box_in_x_mirrors_the_answer() {
    check(|e| matches!(e, Equivalence::Affine(AffineMap::Mirror)));
}

#[test]
fn shifting_the_box_shifts_the_answer() {
    check(|e| matches!(e, Equivalence::Affine(AffineMap::Shift)));
}

#[test]
fn a_scene_in_other_units_gives_the_same_answer() {
    check(|e| matches!(e, Equivalence::Affine(m) if !matches!(m, AffineMap::Mirror | AffineMap::Shift)));
}

#[test]
fn a_yield_law_that_never_acts_changes_nothing() {
    check(|e| matches!(e, Equivalence::Material(MaterialEdit::NeverYield(_))));
}

#[test]
fn a_relaxation_far_below_the_step_keeps_a_scene_viscous() {
    check(|e| matches!(e, Equivalence::Material(MaterialEdit::FastRelaxation { .. })));
}

#[test]
fn temperature_without_diffusion_is_carried_by_the_flow() {
    check(|e| matches!(e, Equivalence::Carried { .. }));
}

#[test]
fn halving_h_and_dt_converges() {
    check(|e| matches!(e, Equivalence::Converges { .. }));
}

/// Every shipped scene has a line in the matrix, and every line names a
/// shipped scene.
#[test]
fn every_shipped_scene_is_in_the_matrix() {
    let dir = scene_path("rotation.toml")
        .parent()
        .expect("the scenes' folder")
        .to_path_buf();
    let mut shipped: Vec<String> = std::fs::read_dir(&dir)
        .expect("scenes/")
        .map(|e| e.expect("an entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    shipped.sort();
    let missing: Vec<&String> = shipped
        .iter()
        .filter(|s| !MATRIX.iter().any(|c| c.scene == s.as_str()))
        .collect();
    assert!(missing.is_empty(), "scenes without a line in the matrix: {missing:?}");
    for c in MATRIX {
        assert!(shipped.iter().any(|s| s == c.scene), "{}: not a shipped scene", c.scene);
    }
}
