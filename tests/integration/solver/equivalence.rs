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
// The affine equivalences: mirror, shift, units

/// An affine map of a scene: space `x' = s_x x + o_x`, `z' = L z + o_z`
/// with `s_x = ±L` (the sign mirrors the box in x), times scaled by `T`,
/// viscosities by `E`, gravity by `G`. Stresses then scale by `S = E/T`,
/// velocities by `L/T` (the x-component with the sign of `s_x`), strain
/// rates by `1/T`, densities by `S/(L G)` (so that `ρ g` scales as a
/// stress over a length, the equilibrium `∇·σ + ρg = 0`), κ by `L²/T`. A
/// mirror changes the sign of `τ_xz` and of the flow's off-diagonal
/// gradient: with `M = diag(−1, 1)`, `τ' = M τ M` and `∇v' = M ∇v M`.
#[derive(Clone, Copy, Debug)]
struct Affine {
    sx: f64,
    ox: f64,
    length: f64,
    oz: f64,
    time: f64,
    viscosity: f64,
    gravity: f64,
}

impl Affine {
    const IDENTITY: Affine = Affine {
        sx: 1.0,
        ox: 0.0,
        length: 1.0,
        oz: 0.0,
        time: 1.0,
        viscosity: 1.0,
        gravity: 1.0,
    };
    fn mirror(x: [f64; 2]) -> Affine {
        Affine {
            sx: -1.0,
            ox: x[0] + x[1],
            ..Self::IDENTITY
        }
    }
    fn shift(dx: f64, dz: f64) -> Affine {
        Affine {
            ox: dx,
            oz: dz,
            ..Self::IDENTITY
        }
    }
    fn units(length: f64, time: f64, viscosity: f64, gravity: f64) -> Affine {
        Affine {
            sx: length,
            length,
            time,
            viscosity,
            gravity,
            ..Self::IDENTITY
        }
    }
    fn mirrored(&self) -> bool {
        self.sx < 0.0
    }
    fn stress(&self) -> f64 {
        self.viscosity / self.time
    }
    fn density(&self) -> f64 {
        self.stress() / (self.length * self.gravity)
    }
    fn x(&self, x: f64) -> f64 {
        self.sx * x + self.ox
    }
    fn z(&self, z: f64) -> f64 {
        self.length * z + self.oz
    }
    fn point(&self, p: [f64; 2]) -> [f64; 2] {
        [self.x(p[0]), self.z(p[1])]
    }
    fn x_interval(&self, i: [f64; 2]) -> [f64; 2] {
        let (a, b) = (self.x(i[0]), self.x(i[1]));
        [a.min(b), a.max(b)]
    }
    fn z_interval(&self, i: [f64; 2]) -> [f64; 2] {
        [self.z(i[0]), self.z(i[1])]
    }
    /// A deviatoric stress `[τ_xx, τ_xz]`.
    fn deviator(&self, t: [f64; 2]) -> [f64; 2] {
        let s = self.stress();
        [s * t[0], s * self.sx.signum() * t[1]]
    }
    /// A formula in the old coordinates, written in the new ones.
    fn formula(&self, f: &str) -> String {
        let x = format!("(x-{})/{}", decimal(self.ox), decimal(self.sx));
        let z = format!("(z-{})/{}", decimal(self.oz), decimal(self.length));
        substitute(&substitute(f, "x", &x), "z", &z)
    }

    /// What a probe of `q` that read `v` reads in the mapped scene.
    fn probe(&self, q: Quantity, v: f64) -> f64 {
        let speed = self.length / self.time;
        match q {
            Quantity::Vx => self.sx / self.time * v,
            Quantity::Vz | Quantity::Speed | Quantity::Vrms | Quantity::SurfaceVrms | Quantity::SurfaceVmax => {
                speed * v
            }
            Quantity::Pressure | Quantity::TauXx | Quantity::SqrtJ2 => self.stress() * v,
            Quantity::TauXz => self.stress() * self.sx.signum() * v,
            Quantity::StrainRate => v / self.time,
            Quantity::X | Quantity::TopographyArgmax => self.x(v),
            Quantity::Z => self.z(v),
            Quantity::Topography | Quantity::TopographyMax => self.length * v,
            Quantity::PlasticStrain
            | Quantity::PlasticFraction
            | Quantity::Temperature
            | Quantity::NusseltTop
            | Quantity::NusseltBottom
            | Quantity::Mobility => v,
        }
    }

    /// The scene `doc` mapped.
    fn apply(&self, doc: &mut DocumentMut) {
        let mesh = doc["mesh"].as_table_like_mut().expect("[mesh]");
        map_pair(mesh, "x", |i| self.x_interval(i));
        map_pair(mesh, "z", |i| self.z_interval(i));
        if let Some(p) = doc.get_mut("physics").and_then(Item::as_table_like_mut) {
            map_pair(p, "gravity", |g| {
                [self.sx.signum() * self.gravity * g[0], self.gravity * g[1]]
            });
        }
        for (_, m) in doc["materials"].as_table_like_mut().expect("[materials]").iter_mut() {
            let m = m.as_table_like_mut().expect("a material");
            map_number(m, "density", |v| v * self.density());
            map_number(m, "viscosity", |v| v * self.viscosity);
            map_number(m, "bulk_viscosity", |v| v * self.viscosity);
            map_number(m, "shear_modulus", |v| v * self.stress());
            map_number(m, "bulk_modulus", |v| v * self.stress());
            if let Some(y) = m.get_mut("yield").and_then(Item::as_table_like_mut) {
                map_number(y, "cohesion", |v| v * self.stress());
                map_number(y, "composite_viscosity", |v| v * self.viscosity);
            }
            if let Some(law) = m.get_mut("viscosity_law").and_then(Item::as_table_like_mut) {
                map_number(law, "gamma_z", |v| v / self.length);
            }
        }
        for g in doc["geometry"]
            .as_array_of_tables_mut()
            .expect("[[geometry]]")
            .iter_mut()
        {
            self.shape(g);
        }
        self.boundary(doc["boundary"].as_table_like_mut().expect("[boundary]"));
        if let Some(t) = doc.get_mut("time").and_then(Item::as_table_like_mut) {
            map_number(t, "end", |v| v * self.time);
            map_number(t, "dt_max", |v| v * self.time);
        }
        if let Some(e) = doc.get_mut("elasticity").and_then(Item::as_table_like_mut) {
            map_number(e, "dt_e", |v| v * self.time);
        }
        if let Some(s) = doc.get_mut("solver").and_then(Item::as_table_like_mut) {
            map_number(s, "viscosity_floor", |v| v * self.viscosity);
        }
        if let Some(t) = doc.get_mut("temperature").and_then(Item::as_table_like_mut) {
            assert!(
                t.get("rayleigh").is_none() || (self.length == 1.0 && self.time == 1.0 && self.viscosity == 1.0),
                "a Rayleigh number's buoyancy has no units to rescale"
            );
            map_string(t, "initial", |f| self.formula(f));
            map_number(t, "diffusivity", |v| v * self.length * self.length / self.time);
            map_number(t, "heating", |v| v / self.time);
            if self.mirrored() {
                swap(t, "left", "right");
            }
        }
        if let Some(probes) = doc.get_mut("probes").and_then(Item::as_array_of_tables_mut) {
            for p in probes.iter_mut() {
                map_pair(p, "point", |q| self.point(q));
                map_pair(p, "tracer", |q| self.point(q));
                map_number(p, "surface_x", |x| self.x(x));
                map_pair(p, "surface_range", |i| self.x_interval(i));
                if let Some(r) = p.get_mut("region").and_then(Item::as_table_like_mut) {
                    map_pair(r, "x", |i| self.x_interval(i));
                    map_pair(r, "z", |i| self.z_interval(i));
                }
            }
        }
    }

    fn shape(&self, g: &mut dyn TableLike) {
        let shape = g.get("shape").and_then(Item::as_str).expect("a shape").to_string();
        map_pair(g, "stress", |t| self.deviator(t));
        match shape.as_str() {
            "everywhere" => {}
            "layer" => map_pair(g, "z", |i| self.z_interval(i)),
            "rectangle" => {
                map_pair(g, "x", |i| self.x_interval(i));
                map_pair(g, "z", |i| self.z_interval(i));
            }
            "circle" => {
                map_pair(g, "centre", |c| self.point(c));
                map_number(g, "radius", |r| r * self.length);
            }
            "polygon" => {
                let item = g.get_mut("vertices").expect("vertices");
                let mut vs: Vec<[f64; 2]> = item
                    .as_array()
                    .expect("vertices")
                    .iter()
                    .map(|v| pair(&Item::Value(v.clone())))
                    .map(|v| self.point(v))
                    .collect();
                if self.mirrored() {
                    vs.reverse(); // keep the orientation
                }
                let array: toml_edit::Array = vs
                    .into_iter()
                    .map(|v| Value::Array(v.iter().copied().collect()))
                    .collect();
                *item = Item::Value(Value::Array(array));
            }
            "below_cosine" => {
                // z ≤ z0 + A cos(2π x/λ) with x = (x' − o_x)/s_x: the same
                // shape where the phase 2π o_x/(s_x λ) is k π, with A (−1)^k.
                let lambda = number(g.get("wavelength").expect("wavelength"));
                let k = 2.0 * self.ox / (self.sx * lambda);
                assert!(
                    (k - k.round()).abs() < 1e-9,
                    "a cosine of wavelength {lambda} does not map onto one under {self:?}"
                );
                let sign = if (k.round() as i64) % 2 == 0 { 1.0 } else { -1.0 };
                map_number(g, "z0", |z| self.z(z));
                map_number(g, "amplitude", |a| sign * a * self.length);
                map_number(g, "wavelength", |l| l * self.length);
            }
            other => panic!("no map for the shape `{other}`"),
        }
    }

    fn boundary(&self, b: &mut dyn TableLike) {
        if self.mirrored() {
            swap(b, "left", "right");
        }
        for side in SIDES {
            let Some(t) = b.get_mut(side).and_then(Item::as_table_like_mut) else {
                continue; // a plain name: free slip, no slip, open, periodic
            };
            let kind = t.get("type").and_then(Item::as_str).expect("a side's type").to_string();
            map_number(t, "vx", |v| v * self.sx / self.time);
            map_number(t, "vz", |v| v * self.length / self.time);
            map_number(t, "until", |v| v * self.time);
            map_number(t, "column_x", |x| self.x(x));
            map_string(t, "topography", |f| {
                format!("{}*({})", decimal(self.length), self.formula(f))
            });
            if kind == "flow" {
                // v = G (x − c): G' = s G s⁻¹ / T per component, c' = the mapped c.
                let g = t.get("gradient").expect("a gradient").as_array().expect("rows");
                let rows: Vec<[f64; 2]> = g.iter().map(|r| pair(&Item::Value(r.clone()))).collect();
                let s = [self.sx, self.length];
                let mapped: toml_edit::Array = (0..2)
                    .map(|i| {
                        let row: toml_edit::Array = (0..2).map(|j| s[i] * rows[i][j] / (s[j] * self.time)).collect();
                        Value::Array(row)
                    })
                    .collect();
                t.insert("gradient", Item::Value(Value::Array(mapped)));
                let centre = t.get("centre").map_or([0.0, 0.0], pair);
                t.insert("centre", pair_value(self.point(centre)));
            }
        }
    }
}

fn swap(t: &mut dyn TableLike, a: &str, b: &str) {
    let (ia, ib) = (t.remove(a), t.remove(b));
    if let Some(i) = ib {
        t.insert(a, i);
    }
    if let Some(i) = ia {
        t.insert(b, i);
    }
}

/// The affine maps of the matrix ([`Affine`] built from the scene).
#[derive(Clone, Copy, Debug)]
enum AffineMap {
    /// `x ↦ x0 + x1 − x`.
    Mirror,
    /// Two box widths right and three quarters of its height down (a
    /// cosine interface of wavelength twice the width, Rayleigh–Taylor's,
    /// maps onto itself).
    Shift,
    /// The §4 compression (m, s, MPa) in SI as a geological box: 100 km,
    /// Myr, 1e15 MPa·s → Pa·s (a sample of 1e21 Pa·s, a wall at 10 cm/yr).
    Geological,
    /// A nondimensional scene in SI: 1000 km, η = 1e21 Pa·s, g = 9.81
    /// m/s², Δρ = 1 ↦ 100 kg/m³, so the time unit is η/(Δρ g L) = 1.02e12 s.
    MantleSi,
    /// The relaxation scene in Pa·yr and yr, written in Pa·s and s.
    YearsToSeconds,
    /// The Spiegelman scene (SI) nondimensionalised by its own scales: the
    /// height 30 km, the weak viscosity 1e21 Pa·s, g = 9.81 m/s² and
    /// ρ = 2700 kg/m³, so the time unit is η/(ρ g H).
    SpiegelmanScales,
}

impl AffineMap {
    fn of(self, doc: &DocumentMut) -> Affine {
        match self {
            AffineMap::Mirror => Affine::mirror(pair(&doc["mesh"]["x"])),
            AffineMap::Shift => {
                let (x, z) = (pair(&doc["mesh"]["x"]), pair(&doc["mesh"]["z"]));
                Affine::shift(2.0 * (x[1] - x[0]), -0.75 * (z[1] - z[0]))
            }
            AffineMap::Geological => Affine::units(1e5, 3.15576e13, 1e15, 1.0),
            AffineMap::MantleSi => {
                let (l, eta, g, rho) = (1e6, 1e21, 9.81, 100.0);
                Affine::units(l, eta / (rho * g * l), eta, g)
            }
            AffineMap::YearsToSeconds => {
                let yr = 3.15576e7;
                Affine::units(1.0, yr, yr, 1.0)
            }
            AffineMap::SpiegelmanScales => {
                let (h, eta, g, rho) = (30e3, 1e21, 9.81, 2700.0);
                Affine::units(1.0 / h, rho * g * h / eta, 1.0 / eta, 1.0 / g)
            }
        }
    }
}

/// The scene and the scene mapped, `steps` steps each; the difference of
/// the mapped run's probes from the first run's probes mapped, and of its
/// steps from the first run's steps mapped.
fn affine_difference(c: &Case, map: AffineMap) -> (f64, String) {
    let base = prepared(c.scene);
    let map = map.of(&base);
    let mut mapped = base.clone();
    map.apply(&mut mapped);
    let (model, a) = run_document(c.scene, &base, c.set, c.steps);
    let (mapped_model, b) = run_document(c.scene, &mapped, c.set, c.steps);
    assert_eq!(a.len(), c.steps, "{}: the scene ended early", c.scene);
    let want: Vec<Vec<f64>> = a
        .iter()
        .map(|r| {
            r.probes
                .iter()
                .zip(model.probes())
                .map(|(&v, p)| map.probe(p.quantity, v))
                .collect()
        })
        .collect();
    let (d, probe) = probe_difference(&mapped_model, &b, &want);
    let dt = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (y.dt / (x.dt * map.time) - 1.0).abs())
        .fold(0.0, f64::max);
    if dt > d { (dt, "dt".to_string()) } else { (d, probe) }
}

// ---------------------------------------------------------------------------
// Material equivalences: a yield law that never acts, a relaxation far
// below the step

/// An edit of a scene's materials that must not change its answer (beyond
/// the bound).
#[derive(Clone, Copy, Debug)]
enum MaterialEdit {
    /// `yield = { cohesion = 1e30 }` on the material named, or on every
    /// material without a yield law.
    NeverYield(Option<&'static str>),
    /// A shear modulus `μ = η/α` with `α = ratio · dt` on the material
    /// named, or on every one without a modulus, and `dt_e = dt` where the
    /// scene has no elasticity (with the first-order history scheme where
    /// `first_order`, the exponential default otherwise).
    FastRelaxation {
        material: Option<&'static str>,
        ratio: f64,
        dt: f64,
        first_order: bool,
    },
}

impl MaterialEdit {
    fn apply(&self, doc: &mut DocumentMut) {
        let (name, key) = match *self {
            MaterialEdit::NeverYield(m) => (m, "yield"),
            MaterialEdit::FastRelaxation { material, .. } => (material, "shear_modulus"),
        };
        for (material, m) in doc["materials"].as_table_like_mut().expect("[materials]").iter_mut() {
            let m = m.as_table_like_mut().expect("a material");
            if name.is_some_and(|n| n != material.get()) || (name.is_none() && m.get(key).is_some()) {
                continue;
            }
            match *self {
                MaterialEdit::NeverYield(_) => {
                    let mut y = toml_edit::InlineTable::new();
                    y.insert("cohesion", 1e30.into());
                    m.insert("yield", Item::Value(Value::InlineTable(y)));
                }
                MaterialEdit::FastRelaxation { ratio, dt, .. } => {
                    let eta = number(m.get("viscosity").expect("a viscosity"));
                    m.insert("shear_modulus", Item::Value((eta / (ratio * dt)).into()));
                }
            }
        }
        if let MaterialEdit::FastRelaxation { dt, first_order, .. } = *self {
            if doc.get("elasticity").is_none() {
                let mut e = toml_edit::Table::new();
                e.insert("dt_e", Item::Value(dt.into()));
                doc.insert("elasticity", Item::Table(e));
            } else {
                assert!(!first_order, "the scheme of a visco-elastic scene is its own");
            }
            if first_order {
                doc["elasticity"]["scheme"] = Item::Value("first_order".into());
            }
        }
    }
}

/// The scene and the scene edited, `steps` steps each: the difference of
/// their probes.
fn material_difference(c: &Case, edit: MaterialEdit) -> (f64, String) {
    let base = prepared(c.scene);
    let (base_model, a) = run_document(c.scene, &base, c.set, c.steps);
    let mut edited = base.clone();
    edit.apply(&mut edited);
    // A scene whose dt_e defaults to a fraction of its shortest relaxation
    // time keeps the dt_e it had: the edit's modulus is not to shorten it.
    if let Some(e) = base_model.elastic() {
        edited["elasticity"]["dt_e"] = Item::Value(e.dt_e.into());
    }
    let (model, b) = run_document(c.scene, &edited, c.set, c.steps);
    assert_eq!(a.len(), c.steps, "{}: the scene ended early", c.scene);
    let want: Vec<Vec<f64>> = a.iter().map(|r| r.probes.clone()).collect();
    probe_difference(&model, &b, &want)
}

// ---------------------------------------------------------------------------
// κ = 0: temperature carried by the flow

/// The scene with a passive temperature (κ = 0, no heating; no buoyancy
/// where the scene has none, its own where it has) started from `initial`
/// (where given) and a temperature probe on each tracer: the largest change
/// of a tracer's temperature over the steps.
fn carried_difference(c: &Case, initial: Option<&str>, tracers: &[[f64; 2]]) -> (f64, String) {
    let mut doc = prepared(c.scene);
    if doc.get("temperature").is_none() {
        let mut t = toml_edit::Table::new();
        t.insert("initial", Item::Value(initial.expect("an initial temperature").into()));
        t.insert("expansivity", Item::Value(0.0.into()));
        doc.insert("temperature", Item::Table(t));
    } else if let Some(f) = initial {
        doc["temperature"]["initial"] = Item::Value(f.into());
    }
    doc["temperature"]["diffusivity"] = Item::Value(0.0.into());
    doc["temperature"]
        .as_table_like_mut()
        .expect("[temperature]")
        .remove("heating");
    if doc.get("probes").is_none() {
        doc.insert("probes", Item::ArrayOfTables(toml_edit::ArrayOfTables::new()));
    }
    let probes = doc["probes"].as_array_of_tables_mut().expect("[[probes]]");
    let first = probes.len();
    for (k, &tr) in tracers.iter().enumerate() {
        let mut p = toml_edit::Table::new();
        p.insert("name", Item::Value(format!("carried_{k}").into()));
        p.insert("quantity", Item::Value("temperature".into()));
        p.insert("tracer", pair_value(tr));
        probes.push(p);
    }
    let (_, r) = run_document(c.scene, &doc, c.set, c.steps);
    assert_eq!(r.len(), c.steps, "{}: the scene ended early", c.scene);
    // The first output is before the first advection: the tracers'
    // starting temperatures.
    let mut worst = (0.0_f64, String::new());
    for rep in &r {
        for k in 0..tracers.len() {
            let d = (rep.probes[first + k] - r[0].probes[first + k]).abs();
            if d > worst.0 || worst.1.is_empty() {
                worst = (d, format!("carried_{k}"));
            }
        }
    }
    worst
}

// ---------------------------------------------------------------------------
// Self-convergence

/// The velocity of each solve at the nodes of the coarsest mesh (every
/// `refine`-th node line of this one), keyed by the time of the
/// configuration solved.
fn coarse_velocities(name: &str, doc: &DocumentMut, set: &[String], refine: usize) -> Vec<(f64, Vec<f64>)> {
    let scene = Scene::from_text(&scene_path(name), &doc.to_string(), set).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut model = Model::new(scene.spec).expect("model");
    let mut out = Vec::new();
    while !model.finished() {
        let t = model.time();
        model.step().unwrap_or_else(|e| panic!("{name}: {e}"));
        let mesh = model.mesh();
        let v = &model.solution().velocity;
        let mut sample = Vec::new();
        for j in (0..=mesh.nz).step_by(refine) {
            for i in (0..=mesh.nx).step_by(refine) {
                let n = mesh.node(i, j);
                sample.extend_from_slice(&v[2 * n..2 * n + 2]);
            }
        }
        out.push((t, sample));
    }
    out
}

/// The scene at `nx × nz` with steps of `dt`, and at twice and four times
/// the resolution with half and a quarter of the step, `steps` coarse steps
/// long: `e_1 = |u_h − u_{h/2}|`, `e_2 = |u_{h/2} − u_{h/4}|` in the
/// discrete L2 norm over the coarse nodes at the last coarse solve,
/// relative to `|u_{h/4}|`, and the observed order `p = log2(e_1/e_2)`.
/// `radius` replaces the radius of the scene's one circle.
fn self_convergence(c: &Case, nx: usize, nz: usize, dt: f64, radius: Option<f64>) -> (f64, [f64; 2]) {
    let mut doc = prepared(c.scene);
    if let Some(r) = radius {
        let circles = doc["geometry"].as_array_of_tables_mut().expect("[[geometry]]");
        let mut circles = circles
            .iter_mut()
            .filter(|g| g.get("shape").and_then(Item::as_str) == Some("circle"));
        let circle = circles.next().expect("a circle");
        assert!(circles.next().is_none(), "{}: more than one circle", c.scene);
        circle["radius"] = Item::Value(r.into());
    }
    let end = c.steps as f64 * dt;
    let runs: Vec<Vec<(f64, Vec<f64>)>> = [1usize, 2, 4]
        .iter()
        .map(|&r| {
            let mut set: Vec<String> = c.set.iter().map(|s| s.to_string()).collect();
            set.push(format!("mesh.nx={}", nx * r));
            set.push(format!("mesh.nz={}", nz * r));
            set.push(format!("time.dt_max={}", dt / r as f64));
            set.push(format!("time.end={end}"));
            coarse_velocities(c.scene, &doc, &set, r)
        })
        .collect();
    let t = runs[0].last().expect("a step").0;
    let at = |run: &[(f64, Vec<f64>)]| -> Vec<f64> {
        run.iter()
            .find(|(s, _)| (s - t).abs() <= 1e-9 * end)
            .unwrap_or_else(|| panic!("{}: no solve at t = {t} (the steps are not the given dt)", c.scene))
            .1
            .clone()
    };
    let u: Vec<Vec<f64>> = runs.iter().map(|r| at(r)).collect();
    let norm = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    let scale = norm(&u[2], &vec![0.0; u[2].len()]);
    let e = [norm(&u[0], &u[1]) / scale, norm(&u[1], &u[2]) / scale];
    ((e[0] / e[1]).log2(), e)
}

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

/// Coarse settings, one per scene: few elements, so that the matrix runs
/// in seconds.
const COMPRESSION: &[&str] = &["mesh.nx=10", "mesh.nz=10"];
const SQUARE_8: &[&str] = &["mesh.nx=8", "mesh.nz=8"];
const SQUARE_16: &[&str] = &["mesh.nx=16", "mesh.nz=16"];
/// Plate flexure at 40 × 14.
const FLEXURE: &[&str] = &["mesh.nx=40", "mesh.nz=14"];
const HALF_SPACE: &[&str] = &["mesh.nz=16"];
const LID: &[&str] = &["mesh.nx=16", "mesh.nz=8"];
const BANDS: &[&str] = &["mesh.nx=32", "mesh.nz=8"];
/// The shear bands with the nonlinear loop converged far below the scene's
/// 1e-4 (where a run that starts its loop from a better iterate stops
/// elsewhere: 8.3e-3 in the yielding fraction).
const BANDS_TIGHT: &[&str] = &["mesh.nx=32", "mesh.nz=8", "solver.nonlinear_tolerance=1e-8"];
const SUBDUCTION: &[&str] = &["mesh.nx=32", "mesh.nz=16"];
const SPIEGELMAN: &[&str] = &["mesh.nx=24", "mesh.nz=6"];
/// Crameri's relaxation at 28 × 14 (50 km rows: the lid's base on an
/// element edge).
const CRAMERI: &[&str] = &["mesh.nx=28", "mesh.nz=14"];
/// The §4 variant with a stiffer sample and dt_e = dt (relaxation time
/// 1e6/1e5 = 10 s, 1e4 steps).
const STIFF_SAMPLE: &[&str] = &[
    "mesh.nx=32",
    "mesh.nz=32",
    "materials.sample.mu=1e5",
    "elasticity.dt_e=1e-3",
];

const MIRROR: Equivalence = Equivalence::Affine(AffineMap::Mirror);
const SHIFT: Equivalence = Equivalence::Affine(AffineMap::Shift);
const GEOLOGICAL: Equivalence = Equivalence::Affine(AffineMap::Geological);
const MANTLE_SI: Equivalence = Equivalence::Affine(AffineMap::MantleSi);
const NEVER: Equivalence = Equivalence::Material(MaterialEdit::NeverYield(None));
const NEVER_ON_BACKGROUND: Equivalence = Equivalence::Material(MaterialEdit::NeverYield(Some("background")));

/// A shear modulus `μ = η/α`, `α = 1e-6 dt` (the history factor
/// `e^{−1e6}` underflows to 0) on every viscous material, or on the one
/// named.
const fn fast(material: Option<&'static str>, dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material,
        ratio: 1e-6,
        dt,
        first_order: false,
    })
}

/// `α = dt/700`: the history factor `e^{−700}` = 1e-304 is still not zero.
const fn nearly_fast(material: Option<&'static str>, dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material,
        ratio: 1.0 / 700.0,
        dt,
        first_order: false,
    })
}

/// `α = 1e-3 dt` on every material with the first-order history scheme,
/// whose effective viscosity departs from η by O(α/dt).
const fn first_order(dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material: None,
        ratio: 1e-3,
        dt,
        first_order: true,
    })
}

macro_rules! case {
    ($scene:expr, $eq:expr, $set:expr, $steps:expr, $measured:expr, $bound:expr) => {
        case!($scene, $eq, $set, $steps, $measured, $bound, None)
    };
    ($scene:expr, $eq:expr, $set:expr, $steps:expr, $measured:expr, $bound:expr, $defect:expr) => {
        Case {
            scene: $scene,
            equivalence: $eq,
            set: $set,
            steps: $steps,
            measured: $measured,
            bound: $bound,
            known_defect: $defect,
        }
    };
}

/// The matrix: scene × equivalence, with the difference measured in a
/// release build and its bound.
#[rustfmt::skip]
const MATRIX: &[Case] = &[
    // Mirroring the box in x: every side, shape, probe site and flow mapped
    // by x ↦ x0 + x1 − x; v_x and τ_xz change sign. The particles start on
    // a mirror-symmetric lattice (no shipped scene jitters them), so the
    // runs agree to round-off and the solver tolerances.
    case!("compression-viscous.toml", MIRROR, COMPRESSION, 10, 2.2e-11, 6.7e-11),
    case!("compression-compressible.toml", MIRROR, COMPRESSION, 10, 5.3e-15, 1.6e-14),
    case!("compression-viscoelastic.toml", MIRROR, COMPRESSION, 10, 1.5e-13, 4.6e-13),
    case!("rayleigh-taylor.toml", MIRROR, SQUARE_16, 5, 3.5e-12, 1.1e-11),
    case!("maxwell-shear.toml", MIRROR, SQUARE_8, 10, 2.0e-15, 6.0e-15),
    case!("deborah.toml", MIRROR, SQUARE_8, 10, 1.1e-15, 3.5e-15),
    case!("stress-buildup.toml", MIRROR, SQUARE_8, 10, 0.0, 1e-15),
    case!("layered-buildup.toml", MIRROR, SQUARE_8, 10, 2.1e-13, 6.5e-13),
    case!("rotation.toml", MIRROR, SQUARE_8, 10, 3.3e-11, 9.9e-11),
    case!("stress-relaxation.toml", MIRROR, &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", MIRROR, FLEXURE, 5, 3.8e-9, 1.2e-8),
    case!("crameri-relaxation.toml", MIRROR, CRAMERI, 5, 7.6e-12, 2.3e-11),
    case!("half-space-cooling.toml", MIRROR, HALF_SPACE, 10, 0.0, 1e-15),
    case!("blankenbach-1a.toml", MIRROR, SQUARE_16, 10, 4.1e-15, 1.3e-14),
    case!("tosi-stagnant-lid.toml", MIRROR, SQUARE_16, 10, 4.1e-12, 1.3e-11),
    case!("lid-regimes.toml", MIRROR, LID, 5, 5.0e-12, 1.5e-11),
    case!("shear-bands.toml", MIRROR, BANDS, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", MIRROR, SUBDUCTION, 3, 1.4e-9, 4.3e-9),
    case!("spiegelman.toml", MIRROR, SPIEGELMAN, 1, 0.0, 1e-15),

    // Shifting the box two widths right and three quarters of its height
    // down, with everything in it: the runs agree to the round-off of the
    // larger coordinates and the solver tolerances.
    case!("compression-viscous.toml", SHIFT, COMPRESSION, 10, 1.3e-11, 4.0e-11),
    case!("compression-compressible.toml", SHIFT, COMPRESSION, 10, 7.5e-15, 2.3e-14),
    case!("compression-viscoelastic.toml", SHIFT, COMPRESSION, 10, 4.3e-13, 1.3e-12),
    case!("rayleigh-taylor.toml", SHIFT, SQUARE_16, 5, 2.0e-12, 6.2e-12),
    case!("maxwell-shear.toml", SHIFT, SQUARE_8, 10, 1.4e-15, 4.3e-15),
    case!("deborah.toml", SHIFT, SQUARE_8, 10, 2.1e-15, 6.4e-15),
    case!("stress-buildup.toml", SHIFT, SQUARE_8, 10, 7.7e-16, 2.4e-15),
    case!("layered-buildup.toml", SHIFT, SQUARE_8, 10, 1.5e-13, 4.5e-13),
    case!("rotation.toml", SHIFT, SQUARE_8, 10, 7.8e-16, 2.4e-15),
    case!("stress-relaxation.toml", SHIFT, &[], 10, 0.0, 1e-15),
    case!("half-space-cooling.toml", SHIFT, HALF_SPACE, 10, 0.0, 1e-15),
    case!("blankenbach-1a.toml", SHIFT, SQUARE_16, 10, 2.9e-13, 8.8e-13),
    case!("tosi-stagnant-lid.toml", SHIFT, SQUARE_16, 10, 6.5e-12, 2.0e-11),
    case!("lid-regimes.toml", SHIFT, LID, 5, 6.0e-12, 1.8e-11),
    case!("shear-bands.toml", SHIFT, BANDS, 2, 8.0e-11, 2.4e-10),
    case!("subduction-initiation.toml", SHIFT, SUBDUCTION, 3, 4.7e-9, 1.5e-8),
    case!("spiegelman.toml", SHIFT, SPIEGELMAN, 1, 7.9e-11, 2.4e-10),
    // Plate flexure shifted: a floating box (free surface over an
    // open-hydrostatic base) has a rigid vertical mode in the solve without
    // the surface's weight, so its first step starts at the cap instead of
    // from that solve (`Model::estimate_step`); from a singular solve the
    // shifted box's first step was 4.1e-9 long and its probes 4.8 of their
    // largest value off.
    case!("plate-flexure.toml", SHIFT, FLEXURE, 5, 5.1e-9, 1.6e-8),
    case!("crameri-relaxation.toml", SHIFT, CRAMERI, 5, 6.1e-12, 1.9e-11),

    // The same scene in two systems of units, a dimensional and a
    // nondimensional form: the answers agree to the solver tolerances (the
    // pressure iteration's and the nonlinear loop's tolerances are
    // relative).
    case!("compression-viscous.toml", GEOLOGICAL, COMPRESSION, 10, 2.2e-11, 6.6e-11),
    case!("compression-compressible.toml", GEOLOGICAL, COMPRESSION, 10, 7.0e-15, 2.1e-14),
    case!("compression-viscoelastic.toml", GEOLOGICAL, COMPRESSION, 10, 3.2e-13, 9.7e-13),
    case!("rayleigh-taylor.toml", MANTLE_SI, SQUARE_16, 5, 2.0e-12, 6.0e-12),
    case!("maxwell-shear.toml", MANTLE_SI, SQUARE_8, 10, 3.3e-15, 1.0e-14),
    case!("stress-buildup.toml", MANTLE_SI, SQUARE_8, 10, 9.7e-16, 2.9e-15),
    case!("stress-relaxation.toml", Equivalence::Affine(AffineMap::YearsToSeconds), &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", MANTLE_SI, FLEXURE, 5, 1.4e-8, 4.2e-8),
    case!("shear-bands.toml", MANTLE_SI, BANDS, 2, 5.8e-11, 1.8e-10),
    case!("subduction-initiation.toml", MANTLE_SI, SUBDUCTION, 3, 1.2e-9, 3.7e-9),
    case!("spiegelman.toml", Equivalence::Affine(AffineMap::SpiegelmanScales), SPIEGELMAN, 1, 2.4e-10, 7.2e-10),

    // A yield law that never acts (cohesion 1e30 on every material without
    // one) changes no probe beyond the solver tolerances.
    case!("compression-viscous.toml", NEVER, COMPRESSION, 2, 5.2e-11, 1.6e-10),
    case!("compression-compressible.toml", NEVER, COMPRESSION, 2, 2.3e-15, 7.0e-15),
    case!("rayleigh-taylor.toml", NEVER, SQUARE_16, 2, 2.0e-9, 6.1e-9),
    case!("maxwell-shear.toml", NEVER, SQUARE_8, 10, 1.4e-15, 4.3e-15),
    case!("deborah.toml", NEVER, SQUARE_8, 10, 1.1e-15, 3.5e-15),
    case!("stress-buildup.toml", NEVER, SQUARE_8, 10, 1.5e-15, 4.7e-15),
    case!("layered-buildup.toml", NEVER, SQUARE_8, 10, 9.2e-11, 2.8e-10),
    case!("rotation.toml", NEVER, SQUARE_8, 10, 2.0e-10, 6.1e-10),
    case!("stress-relaxation.toml", NEVER, &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", NEVER, FLEXURE, 5, 4.1e-9, 1.3e-8),
    case!("crameri-relaxation.toml", NEVER, CRAMERI, 5, 8.1e-10, 2.5e-9),
    case!("shear-bands.toml", NEVER, BANDS, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", NEVER, SUBDUCTION, 3, 0.0, 1e-15),
    case!("spiegelman.toml", NEVER, SPIEGELMAN, 1, 0.0, 1e-15),
    // Over more steps: the advection's midpoint stage reads the law the
    // solve used (`Model::extrapolation_eligible`: no memory, no particle at
    // yield), so a law that does not act keeps the second-order advection
    // (when it tested the presence of a law, 4.0e-6, 2.3e-6 and 7.6e-3).
    case!("compression-viscous.toml", NEVER, COMPRESSION, 10, 1.2e-9, 3.6e-9),
    case!("compression-compressible.toml", NEVER, COMPRESSION, 10, 5.6e-15, 1.7e-14),
    case!("rayleigh-taylor.toml", NEVER, SQUARE_16, 5, 2.7e-9, 8.2e-9),
    // Blankenbach 1a: without a yield law, a scene with one material and
    // no history integrates at fixed 2 × 2 Gauss points; with one, at its
    // particles (which carry the plastic strain). The two quadratures
    // differ by 2.6e-4 in vrms over the first two steps at 16², 6.9e-4 by
    // step 10: the difference of two integration rules, not of the law
    // (0.14 when the advection also switched to first order).
    case!("blankenbach-1a.toml", NEVER, SQUARE_16, 2, 2.6e-4, 7.8e-4),
    case!("blankenbach-1a.toml", NEVER, SQUARE_16, 10, 6.9e-4, 2.1e-3),
    // The §4 visco-elastic compression with a yield law that never acts on
    // the background: the mixed elements' share reads each particle's
    // memory m = max(λa, b) (`particle_pass.rs`), and λ = 1 leaves it as it
    // was. Measured 8.9e-14 for the shipped sample (μ = 1e4, dt_e = 1e-2) at
    // 10², 10 steps, and 2.2e-11 for the stiff sample (μ = 1e5,
    // dt_e = dt = 1e-3) at 32² over 50 steps (a rule that switched on "the
    // scene has a yield law" gave 8.6e-3 and 1.8e-2).
    case!("compression-viscoelastic.toml", NEVER_ON_BACKGROUND, COMPRESSION, 10, 2.3e-13, 6.9e-13),
    case!("compression-viscoelastic.toml", NEVER_ON_BACKGROUND, STIFF_SAMPLE, 50, 5.4e-11, 1.7e-10),

    // A shear modulus whose relaxation time α is far below the step: on
    // every material of a viscous scene (and dt_e = dt), or on the viscous
    // materials of a visco-elastic one. With the exponential history scheme
    // (the default) η_eff = η (1 − e^{−dt_e/α}) and a = e^{−dt_e/α}: at
    // α = 1e-6 dt both are η and 0 exactly, so what is left is the code
    // path's and the solver tolerances (at α = dt/700, a = 1e-304, the
    // differences are the same). With the first-order scheme (eq. 13)
    // η_eff = η dt_e/(α + dt_e) = η (1 − r + O(r²)) and a = r/(1 + r),
    // r = α/dt_e: the first solve's viscosity is a fraction r low, and the
    // difference is O(r), measured at r = 1e-3 (the `first_order` lines).
    case!("compression-viscous.toml", fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("compression-compressible.toml", fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", fast(None, 5.0), SQUARE_16, 2, 0.0, 1e-15),
    case!("shear-bands.toml", fast(None, 5e-3), BANDS_TIGHT, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", fast(Some("mantle"), 0.5), SUBDUCTION, 3, 0.0, 1e-15),
    case!("compression-viscous.toml", nearly_fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", nearly_fast(None, 5.0), SQUARE_16, 2, 0.0, 1e-15),
    case!("compression-viscoelastic.toml", nearly_fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("spiegelman.toml", fast(None, 3.156e10), SPIEGELMAN, 1, 0.0, 1e-15),
    case!("compression-viscoelastic.toml", fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("plate-flexure.toml", fast(Some("mantle"), 0.2), FLEXURE, 5, 0.0, 1e-15),
    case!("compression-viscous.toml", first_order(1e-3), COMPRESSION, 2, 1.0e-3, 3.0e-3),
    case!("compression-compressible.toml", first_order(1e-3), COMPRESSION, 2, 8.0e-4, 2.4e-3),
    case!("rayleigh-taylor.toml", first_order(5.0), SQUARE_16, 2, 9.4e-4, 2.9e-3),
    case!("shear-bands.toml", first_order(5e-3), BANDS_TIGHT, 2, 2.1e-2, 6.5e-2),
    case!("spiegelman.toml", first_order(3.156e10), SPIEGELMAN, 1, 3.2e-5, 9.7e-5),
    // Over more steps: a history factor of 0 is a viscous law, so the
    // advection's midpoint velocity is the viscous scene's (with a test for
    // a shear modulus instead: 4.0e-6, 2.3e-6, 7.6e-3).
    case!("compression-viscous.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("compression-compressible.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", fast(None, 5.0), SQUARE_16, 5, 0.0, 1e-15),
    // A relaxation time of dt/700 on the background beside the stiff §4
    // sample (μ_background = 7e5 MPa at dt_e = dt = 1e-3): its history
    // factor e^{−700} = 1e-304 is not zero, and enters the mixed elements'
    // share as the particle's memory m, continuously: the runs agree bit
    // for bit (a rule that tested a ≠ 0 gave 1.8e-2 in vx_I).
    case!("compression-viscoelastic.toml", nearly_fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("spiegelman.toml", fast(None, 3.156e10), SPIEGELMAN, 1, 0.0, 1e-15),
    case!("compression-viscoelastic.toml", fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("plate-flexure.toml", fast(Some("mantle"), 0.2), FLEXURE, 5, 0.0, 1e-15),
    case!("compression-viscous.toml", first_order(1e-3), COMPRESSION, 2, 1.0e-3, 3.0e-3),
    case!("compression-compressible.toml", first_order(1e-3), COMPRESSION, 2, 8.0e-4, 2.4e-3),
    case!("rayleigh-taylor.toml", first_order(5.0), SQUARE_16, 2, 9.4e-4, 2.9e-3),
    case!("shear-bands.toml", first_order(5e-3), BANDS_TIGHT, 2, 2.1e-2, 6.5e-2),
    case!("spiegelman.toml", first_order(3.156e10), SPIEGELMAN, 1, 3.2e-5, 9.7e-5),
    // Over more steps: a history factor of 0 is a viscous law, so the
    // advection's midpoint velocity is the viscous scene's (with a test for
    // a shear modulus instead: 4.0e-6, 2.3e-6, 7.6e-3).
    case!("compression-viscous.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("compression-compressible.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", fast(None, 5.0), SQUARE_16, 5, 0.0, 1e-15),
    // A relaxation time of dt/700 on the background beside the stiff §4
    // sample (μ_background = 7e5 MPa at dt_e = dt = 1e-3): its history
    // factor e^{−700} = 1e-304 is not zero, and the mixed elements' rule
    // tests "the particle has memory" (a ≠ 0 or b ≠ 0), so the rule of
    // every mixed element changes (at α = 1e-6 dt the factor underflows
    // to 0, and nothing changes: the lines above). Measured 1.8e-2 in vx_I
    // at 32² over 50 steps, as with a yield law that never acts. The bound
    // is α/dt = 1.4e-3.
    case!("compression-viscoelastic.toml", nearly_fast(Some("background"), 1e-3), STIFF_SAMPLE, 50, 0.0, 1e-15),

    // κ = 0 temperature is carried by the flow: a tracer keeps its starting
    // temperature (of ΔT = 1) to the advection's error. The initial fields
    // are linear, so the Q1 field holds them exactly and, in the linear
    // flows (pure shear, rotation, simple shear), would keep holding the
    // exact solution; what is left is the scheme's: its SUPG term is the
    // streamline diffusion τ (u·∇N)(u·∇T) of the steady residual (the
    // lumped mass leaves out the ∂T/∂t part), which a linear field in a
    // rotation feels (3.1e-2 in 20 steps at 16²) and one along a simple
    // shear does not. Where walls move, the mesh moves with them; the
    // fields here vary across that motion only (T = x beside a wall moving
    // in z, T = z beside one moving in x), so the mesh's motion does not
    // enter.
    case!("stress-buildup.toml", Equivalence::Carried { initial: Some("0.5 + x + 0.5*z"), tracers: &[[0.2, 0.1], [-0.3, 0.25]] }, SQUARE_8, 20, 4.0e-4, 1.3e-3),
    case!("layered-buildup.toml", Equivalence::Carried { initial: Some("0.5 + 0.5*x + z"), tracers: &[[0.2, 0.1], [-0.1, -0.3]] }, SQUARE_8, 20, 5.3e-4, 1.7e-3),
    case!("rotation.toml", Equivalence::Carried { initial: Some("x"), tracers: &[[0.7, 0.5], [0.5, 0.3]] }, SQUARE_16, 20, 3.1e-2, 9.4e-2),
    case!("maxwell-shear.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.3, 0.6], [0.7, 0.2]] }, SQUARE_8, 10, 5.6e-16, 1.7e-15),
    case!("rayleigh-taylor.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.1, 0.25], [0.8, 0.5]] }, SQUARE_16, 10, 3.6e-4, 1.1e-3),
    case!("blankenbach-1a.toml", Equivalence::Carried { initial: None, tracers: &[[0.2, 0.3], [0.7, 0.6]] }, SQUARE_16, 20, 4.3e-2, 1.4e-1),
    case!("compression-viscous.toml", Equivalence::Carried { initial: Some("x"), tracers: &[[0.25, 0.5], [0.1, 0.3]] }, COMPRESSION, 20, 9.3e-4, 2.8e-3),
    case!("subduction-initiation.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[1.5, 0.75], [3.0, 0.4]] }, SUBDUCTION, 5, 2.5e-3, 7.4e-3),
    // Where walls move and the field varies along their motion: the energy
    // equation advects with u − w, w the mesh velocity (ALE). The §4
    // compression's column is compressed homogeneously, so with T = z the
    // mesh moves with the material and the advection is exact: round-off
    // (advected with u it was 9.9e-3 off). The subduction's right wall moves
    // in x, where T = x/4 varies (2.4e-2 advected with u).
    case!("compression-viscous.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.25, 0.5], [0.1, 0.3]] }, COMPRESSION, 20, 3.0e-15, 9.0e-15),
    case!("subduction-initiation.toml", Equivalence::Carried { initial: Some("x/4"), tracers: &[[1.5, 0.75], [3.0, 0.4]] }, SUBDUCTION, 5, 7.0e-4, 2.1e-3),

    // Self-convergence where no closed form exists. The design's orders
    // are for the velocity in L2: second order for smooth viscosity
    // (`stokes_convergence`), first order where material interfaces cross
    // elements (`viscosity_jump`), and the frozen-field advection of
    // elastic and yielding scenes is first order in time; the least order
    // accepted is the design's first order (with a margin of 0.2 where the
    // measured order is well above it), and the finer difference is
    // bounded by 3× its value.
    //
    // The lid regimes (a Frank-Kamenetskii lid with yield and elasticity
    // over convection) at 16 × 8, 32 × 16, 64 × 32 with steps 2e-5, 1e-5,
    // 5e-6 to t = 1e-4: order 1.73 (differences 7.9e-2, 2.37e-2).
    case!("lid-regimes.toml", Equivalence::Converges { nx: 16, nz: 8, dt: 2e-5, radius: None, order: 1.73, least: 1.2 }, &[], 5, 2.37e-2, 7.1e-2),
    // Subduction initiation at 32 × 8, 64 × 16, 128 × 32 with steps 1,
    // 0.5, 0.25 to t = 2 (a plate 0.8 elements thick on the coarsest
    // mesh): order 1.22 (differences 1.23e-1, 5.25e-2).
    case!("subduction-initiation.toml", Equivalence::Converges { nx: 32, nz: 8, dt: 1.0, radius: None, order: 1.22, least: 1.0 }, &[], 2, 5.25e-2, 0.158),
    // The shear bands at 32 × 8, 64 × 16, 128 × 32, steps 2e-3, 1e-3,
    // 5e-4 to t = 4e-3, the nonlinear loop to 1e-8, with the seed's radius
    // 0.25 (two elements of the coarsest mesh). A von Mises band has the
    // width of the mesh (nothing regularises it), so the velocity's jump
    // across it is smeared over O(h) and its L2 error is O(h^{1/2}): the
    // least order accepted is 1/2. Measured: order 0.726 (differences
    // 2.90e-2, 1.756e-2). With the shipped seed (radius 0.1, 0.8 elements
    // of the coarsest mesh) the runs are not yet in the asymptotic range:
    // order −0.41 from 32 × 8 (4.03e-3, 5.36e-3) and 0.56 from 64 × 16;
    // Tosi's composite viscosity (0.1 or 1) does not change that (−0.64,
    // −0.62): what converges slowly is the unresolved seed, not the band.
    case!("shear-bands.toml", Equivalence::Converges { nx: 32, nz: 8, dt: 2e-3, radius: Some(0.25), order: 0.726, least: 0.5 }, &["solver.nonlinear_tolerance=1e-8"], 2, 1.756e-2, 5.3e-2),
];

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
