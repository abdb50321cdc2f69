//! The affine equivalences: mirror, shift, units

use super::*;

/// An affine map of a scene: space `x' = s_x x + o_x`, `z' = L z + o_z`
/// with `s_x = ±L` (the sign mirrors the box in x), times scaled by `T`,
/// viscosities by `E`, gravity by `G`. Stresses then scale by `S = E/T`,
/// velocities by `L/T` (the x-component with the sign of `s_x`), strain
/// rates by `1/T`, densities by `S/(L G)` (so that `ρ g` scales as a
/// stress over a length, the equilibrium `∇·σ + ρg = 0`), κ by `L²/T`. A
/// mirror changes the sign of `τ_xz` and of the flow's off-diagonal
/// gradient: with `M = diag(−1, 1)`, `τ' = M τ M` and `∇v' = M ∇v M`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Affine {
    sx: f64,
    ox: f64,
    length: f64,
    oz: f64,
    time: f64,
    viscosity: f64,
    gravity: f64,
}

impl Affine {
    pub(super) const IDENTITY: Affine = Affine {
        sx: 1.0,
        ox: 0.0,
        length: 1.0,
        oz: 0.0,
        time: 1.0,
        viscosity: 1.0,
        gravity: 1.0,
    };
    pub(super) fn mirror(x: [f64; 2]) -> Affine {
        Affine {
            sx: -1.0,
            ox: x[0] + x[1],
            ..Self::IDENTITY
        }
    }
    pub(super) fn shift(dx: f64, dz: f64) -> Affine {
        Affine {
            ox: dx,
            oz: dz,
            ..Self::IDENTITY
        }
    }
    pub(super) fn units(length: f64, time: f64, viscosity: f64, gravity: f64) -> Affine {
        Affine {
            sx: length,
            length,
            time,
            viscosity,
            gravity,
            ..Self::IDENTITY
        }
    }
    pub(super) fn mirrored(&self) -> bool {
        self.sx < 0.0
    }
    pub(super) fn stress(&self) -> f64 {
        self.viscosity / self.time
    }
    pub(super) fn density(&self) -> f64 {
        self.stress() / (self.length * self.gravity)
    }
    pub(super) fn x(&self, x: f64) -> f64 {
        self.sx * x + self.ox
    }
    pub(super) fn z(&self, z: f64) -> f64 {
        self.length * z + self.oz
    }
    pub(super) fn point(&self, p: [f64; 2]) -> [f64; 2] {
        [self.x(p[0]), self.z(p[1])]
    }
    pub(super) fn x_interval(&self, i: [f64; 2]) -> [f64; 2] {
        let (a, b) = (self.x(i[0]), self.x(i[1]));
        [a.min(b), a.max(b)]
    }
    pub(super) fn z_interval(&self, i: [f64; 2]) -> [f64; 2] {
        [self.z(i[0]), self.z(i[1])]
    }
    /// A deviatoric stress `[τ_xx, τ_xz]`.
    pub(super) fn deviator(&self, t: [f64; 2]) -> [f64; 2] {
        let s = self.stress();
        [s * t[0], s * self.sx.signum() * t[1]]
    }
    /// A formula in the old coordinates, written in the new ones.
    pub(super) fn formula(&self, f: &str) -> String {
        let x = format!("(x-{})/{}", decimal(self.ox), decimal(self.sx));
        let z = format!("(z-{})/{}", decimal(self.oz), decimal(self.length));
        substitute(&substitute(f, "x", &x), "z", &z)
    }

    /// What a probe of `q` that read `v` reads in the mapped scene.
    pub(super) fn probe(&self, q: Quantity, v: f64) -> f64 {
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
    pub(super) fn apply(&self, doc: &mut DocumentMut) {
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

    pub(super) fn shape(&self, g: &mut dyn TableLike) {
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

    pub(super) fn boundary(&self, b: &mut dyn TableLike) {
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

pub(super) fn swap(t: &mut dyn TableLike, a: &str, b: &str) {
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
pub(super) enum AffineMap {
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
    pub(super) fn of(self, doc: &DocumentMut) -> Affine {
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
pub(super) fn affine_difference(c: &Case, map: AffineMap) -> (f64, String) {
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
