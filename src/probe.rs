//! Probes: named quantities read from the model each step, each optionally
//! with an analytic value to compare against.

use crate::analytic::Analytic;
use crate::mesh::{Location, Mesh};
use crate::model::Model;
use crate::rheology::{invariant, strain_rate};

pub use crate::quantity::Quantity;

/// Quantities carried by particles (stress, and pressure when the
/// particles carry its history), averaged over particles.
fn is_particle_quantity(q: Quantity, model: &Model) -> bool {
    matches!(
        q,
        Quantity::TauXx | Quantity::TauXz | Quantity::SqrtJ2 | Quantity::PlasticStrain | Quantity::PlasticFraction
    ) || (q == Quantity::Pressure && model.swarm().history.has_pressure())
}

/// Where a probe reads.
#[derive(Clone, Debug, PartialEq)]
pub enum Site {
    /// A fixed point.
    Point { x: f64, z: f64 },
    /// A point that moves with the material (a passive tracer), starting here;
    /// `index` is its place in [`Model::tracers`].
    Tracer { x: f64, z: f64, index: usize },
    /// The weighted mean over the particles inside a rectangle.
    Region { x: [f64; 2], z: [f64; 2] },
    /// The whole box.
    Domain,
    /// A stretch `x0 ≤ x ≤ x1` of the free surface (`x0 = x1`: a point).
    Surface { x0: f64, x1: f64 },
}

impl Site {
    pub fn tracer_start(&self) -> Option<(f64, f64)> {
        match *self {
            Site::Tracer { x, z, .. } => Some((x, z)),
            _ => None,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Probe {
    pub name: String,
    pub quantity: Quantity,
    pub site: Site,
    pub analytic: Option<Analytic>,
    /// A published value to compare with, where there is no closed form
    /// (a benchmark's steady state); it fills the analytic column.
    pub reference: Option<f64>,
}

impl Probe {
    /// Whether the probe is compared with a value: an analytic solution or
    /// a published reference (its outputs then carry a `_analytic` column).
    pub fn compared(&self) -> bool {
        self.analytic.is_some() || self.reference.is_some()
    }
}

/// A profile: one quantity sampled along a line or along the free surface
/// every step, with the analytic curve where the scene has one.
#[derive(Clone, Debug)]
pub struct Profile {
    pub name: String,
    pub quantity: Quantity,
    pub path: ProfilePath,
    pub analytic: Option<Analytic>,
}

/// Where a profile samples.
#[derive(Clone, Debug, PartialEq)]
pub enum ProfilePath {
    /// `points` evenly spaced points from `from` to `to` (ends included).
    Line {
        from: [f64; 2],
        to: [f64; 2],
        points: usize,
    },
    /// Every node of the top line with `x0 ≤ x ≤ x1` (the free surface's
    /// topography, or a field along the top).
    Surface { x0: f64, x1: f64 },
}

/// One profile at one step: the sample points' arc length `s` from the
/// start, their positions, the values and the analytic values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProfileValues {
    pub s: Vec<f64>,
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub values: Vec<f64>,
    pub analytic: Vec<Option<f64>>,
}

impl Profile {
    /// The sample points `(s, x, z)` on the current mesh.
    pub fn points(&self, mesh: &Mesh) -> Vec<(f64, f64, f64)> {
        match self.path {
            ProfilePath::Line { from, to, points } => {
                let n = points.max(2);
                let length = (to[0] - from[0]).hypot(to[1] - from[1]);
                (0..n)
                    .map(|k| {
                        let f = k as f64 / (n - 1) as f64;
                        (
                            f * length,
                            from[0] + f * (to[0] - from[0]),
                            from[1] + f * (to[1] - from[1]),
                        )
                    })
                    .collect()
            }
            ProfilePath::Surface { x0, x1 } => {
                let top = mesh.z_range()[1];
                mesh.xs
                    .iter()
                    .filter(|&&x| x >= x0 && x <= x1)
                    .map(|&x| (x - x0, x, top))
                    .collect()
            }
        }
    }

    /// The profile's values at the output time `time`; `surface` is the
    /// free surface's displacement then ([`Model::topography_after`]).
    pub fn evaluate(&self, model: &Model, surface: &[f64], time: f64) -> ProfileValues {
        let mut out = ProfileValues::default();
        for (s, x, z) in self.points(model.mesh()) {
            let value = match self.quantity {
                Quantity::Topography => surface_value(model, Quantity::Topography, x, x, surface),
                q => point_value(model, q, x, z),
            };
            out.s.push(s);
            out.x.push(x);
            out.z.push(z);
            out.values.push(value);
            out.analytic.push(
                self.analytic
                    .as_ref()
                    .and_then(|a| a.value(self.quantity, (x, z), false, time)),
            );
        }
        out
    }
}

/// A passive Lagrangian point.
#[derive(Clone, Copy, Debug)]
pub struct Tracer {
    pub x: f64,
    pub z: f64,
    /// False once it has left the box through an open side.
    pub inside: bool,
}

impl Tracer {
    pub fn new((x, z): (f64, f64)) -> Self {
        Tracer { x, z, inside: true }
    }
}

/// All probe values, and their analytic values at model time `time`; the
/// free surface is read `surface_dt` after the model's time (the step's
/// output time, [`crate::model`]: 0 in a viscous scene, `dt` in a
/// visco-elastic one).
pub fn evaluate_all(model: &Model, time: f64, surface_dt: f64) -> (Vec<f64>, Vec<Option<f64>>) {
    // The surface at the output time, once for all surface probes.
    let surface = model.topography_after(surface_dt);
    let values = model.probes().iter().map(|p| evaluate(model, p, &surface)).collect();
    let analytic = model
        .probes()
        .iter()
        .map(|p| {
            let Some(a) = p.analytic.as_ref() else {
                return p.reference;
            };
            // Homogeneous solutions do not depend on the position.
            let (start, lagrangian) = match p.site {
                Site::Tracer { x, z, .. } => ((x, z), true),
                Site::Point { x, z } => ((x, z), false),
                Site::Surface { x0, .. } => ((x0, 0.0), false),
                Site::Region { .. } | Site::Domain => ((0.0, 0.0), false),
            };
            a.value(p.quantity, start, lagrangian, time)
        })
        .collect();
    (values, analytic)
}

/// Why `probe` cannot be read now (its value is then NaN), or `None`
/// where it can: a tracer that left the box through an open side, a region
/// the particles have all left.
pub fn unreadable(model: &Model, probe: &Probe) -> Option<String> {
    match probe.site {
        Site::Tracer { index, .. } => {
            let t = model.tracers().get(index)?;
            (!t.inside).then(|| {
                format!(
                    "its tracer left the box (at ({:.4e}, {:.4e})) and is no longer followed",
                    t.x, t.z
                )
            })
        }
        Site::Region { x, z } => {
            let empty = model.swarm().in_rectangle(x, z).next().is_none();
            empty.then(|| "no particle is left in its region".to_string())
        }
        _ => None,
    }
}

/// One probe's value (NaN where it cannot be read, e.g. a tracer that left
/// the box: [`unreadable`] says why); `surface` is the free surface's
/// displacement at the output time ([`Model::topography_after`]).
pub fn evaluate(model: &Model, probe: &Probe, surface: &[f64]) -> f64 {
    let mesh = &model.mesh();
    match probe.site {
        Site::Surface { x0, x1 } => surface_value(model, probe.quantity, x0, x1, surface),
        Site::Point { x, z } => point_value(model, probe.quantity, x, z),
        Site::Tracer { index, .. } => {
            let t = &model.tracers()[index];
            if t.inside {
                point_value(model, probe.quantity, t.x, t.z)
            } else {
                f64::NAN
            }
        }
        Site::Region { x, z } => {
            let s = &model.swarm();
            let mut sum = 0.0;
            let mut wsum = 0.0;
            for p in s.in_rectangle(x, z) {
                let loc = Location {
                    element: s.element[p] as usize,
                    xi: s.xi[p],
                    eta: s.eta[p],
                };
                sum += s.weight[p] * particle_value(model, probe.quantity, p, loc);
                wsum += s.weight[p];
            }
            if wsum > 0.0 { sum / wsum } else { f64::NAN }
        }
        Site::Domain => match probe.quantity {
            q if q.is_global() => global_value(model, q),
            Quantity::Temperature => model.thermal().map_or(f64::NAN, |t| t.mean(mesh)),
            q => {
                let s = &model.swarm();
                let mut sum = 0.0;
                let mut wsum = 0.0;
                for p in 0..s.len() {
                    let loc = Location {
                        element: s.element[p] as usize,
                        xi: s.xi[p],
                        eta: s.eta[p],
                    };
                    sum += s.weight[p] * particle_value(model, q, p, loc);
                    wsum += s.weight[p];
                }
                sum / wsum
            }
        },
    }
}

/// The whole-box quantities ([`Quantity::is_global`]).
fn global_value(model: &Model, q: Quantity) -> f64 {
    let (mesh, velocity) = (model.mesh(), &model.solution().velocity);
    // The boundary flux advects with the velocity relative to the moving nodes.
    let nusselt = |side| {
        model
            .thermal()
            .map_or(f64::NAN, |t| t.nusselt(mesh, &model.velocity_relative_to_mesh(), side))
    };
    match q {
        Quantity::Vrms => vrms(mesh, velocity),
        Quantity::NusseltTop => nusselt(crate::boundary::Side::Top),
        Quantity::NusseltBottom => nusselt(crate::boundary::Side::Bottom),
        Quantity::SurfaceVrms => crate::thermal::surface_velocity(mesh, velocity).0,
        Quantity::SurfaceVmax => crate::thermal::surface_velocity(mesh, velocity).1,
        Quantity::Mobility => {
            let v = vrms(mesh, velocity);
            if v > 0.0 {
                crate::thermal::surface_velocity(mesh, velocity).0 / v
            } else {
                0.0
            }
        }
        _ => f64::NAN,
    }
}

/// Topography quantities along the free surface (NaN without one).
fn surface_value(model: &Model, q: Quantity, x0: f64, x1: f64, h: &[f64]) -> f64 {
    let xs = &model.mesh().xs;
    if h.is_empty() {
        return f64::NAN;
    }
    let at = |x: f64| -> f64 {
        let i = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1) - 1;
        let t = ((x - xs[i]) / (xs[i + 1] - xs[i])).clamp(0.0, 1.0);
        h[i] * (1.0 - t) + h[i + 1] * t
    };
    match q {
        Quantity::Topography => at(x0),
        Quantity::TopographyMax | Quantity::TopographyArgmax => {
            let Some(k) = (0..xs.len())
                .filter(|&k| xs[k] >= x0 && xs[k] <= x1)
                .max_by(|&a, &b| h[a].total_cmp(&h[b]))
            else {
                return f64::NAN;
            };
            // Parabola through the neighbours (when both exist in the mesh).
            let (mut x_max, mut h_max) = (xs[k], h[k]);
            if k > 0 && k + 1 < xs.len() {
                let (xa, xb, xc) = (xs[k - 1], xs[k], xs[k + 1]);
                let (ha, hb, hc) = (h[k - 1], h[k], h[k + 1]);
                let denom = (xa - xb) * (xa - xc) * (xb - xc);
                let a = (xc * (hb - ha) + xb * (ha - hc) + xa * (hc - hb)) / denom;
                let b = (xc * xc * (ha - hb) + xb * xb * (hc - ha) + xa * xa * (hb - hc)) / denom;
                if a < 0.0 {
                    let xv = -b / (2.0 * a);
                    if xv >= xa && xv <= xc {
                        x_max = xv;
                        h_max = hb + a * (xv - xb) * (xv - xb) + (2.0 * a * xb + b) * (xv - xb);
                    }
                }
            }
            if q == Quantity::TopographyMax { h_max } else { x_max }
        }
        _ => f64::NAN,
    }
}

fn point_value(model: &Model, q: Quantity, x: f64, z: f64) -> f64 {
    match q {
        Quantity::X => return x,
        Quantity::Z => return z,
        _ => {}
    }
    let Some(loc) = model.mesh().locate(x, z) else {
        return f64::NAN;
    };
    if is_particle_quantity(q, model) {
        // The weighted mean of the element's particles.
        let s = &model.swarm();
        let r = s.cell_start[loc.element]..s.cell_start[loc.element + 1];
        let mut sum = 0.0;
        let mut wsum = 0.0;
        for p in r {
            let l = Location {
                element: loc.element,
                xi: s.xi[p],
                eta: s.eta[p],
            };
            sum += s.weight[p] * particle_value(model, q, p, l);
            wsum += s.weight[p];
        }
        return if wsum > 0.0 { sum / wsum } else { f64::NAN };
    }
    field_value(model, q, loc)
}

/// Quantities of the mesh fields at a location.
fn field_value(model: &Model, q: Quantity, loc: Location) -> f64 {
    let mesh = &model.mesh();
    let vel = &model.solution().velocity;
    match q {
        Quantity::Vx => mesh.interpolate_vector(vel, loc).0,
        Quantity::Vz => mesh.interpolate_vector(vel, loc).1,
        Quantity::Speed => {
            let v = mesh.interpolate_vector(vel, loc);
            v.0.hypot(v.1)
        }
        Quantity::Pressure => model.solution().pressure[loc.element],
        Quantity::StrainRate => {
            let (dxx, dxz, _, _) = strain_rate(mesh.velocity_gradient(vel, loc));
            invariant(dxx, dxz)
        }
        Quantity::Temperature => model.thermal().map_or(f64::NAN, |t| t.at(mesh, loc)),
        _ => f64::NAN,
    }
}

/// A quantity at particle `p` of the model's swarm (for colouring and
/// recording every particle; probes average it over a site).
pub fn particle_quantity(model: &Model, q: Quantity, p: usize) -> f64 {
    let s = &model.swarm();
    let loc = Location {
        element: s.element[p] as usize,
        xi: s.xi[p],
        eta: s.eta[p],
    };
    particle_value(model, q, p, loc)
}

/// A quantity at particle `p`.
fn particle_value(model: &Model, q: Quantity, p: usize, loc: Location) -> f64 {
    match q {
        Quantity::X => return model.swarm().x[p],
        Quantity::Z => return model.swarm().z[p],
        _ => {}
    }
    if !is_particle_quantity(q, model) {
        return field_value(model, q, loc);
    }
    let h = &model.swarm().history;
    match q {
        Quantity::Pressure => return h.pressure[p],
        Quantity::PlasticStrain | Quantity::PlasticFraction if !h.has_plastic() => return 0.0,
        Quantity::PlasticStrain => return h.plastic_strain[p],
        Quantity::PlasticFraction => return h.plastic_fraction[p],
        _ => {}
    }
    let (txx, txz) = if h.has_stress() {
        (h.tau_xx[p], h.tau_xz[p])
    } else {
        // Viscous: `τ = 2 η D̂`, and where the material yields `λ` of it
        // (eqs. 33–35), the law evaluated at the particle's position in the
        // current velocity and pressure (so `√J₂ ≤ τ_y` in a shear band;
        // reporting `2 η D̂` with the unyielded η put it far above yield).
        let m = &model.materials()[model.swarm().material[p] as usize];
        let eta = model.particle_viscosity(p);
        let (dxx, dxz, _, _) = strain_rate(model.mesh().velocity_gradient(&model.solution().velocity, loc));
        let (txx, txz) = (2.0 * eta * dxx, 2.0 * eta * dxz);
        let lambda = m.yield_law.as_ref().map_or(1.0, |law| {
            let eps = if h.has_plastic() { h.plastic_strain[p] } else { 0.0 };
            let ty = law.yield_stress(model.solution().pressure[loc.element], eps);
            law.scale(txx, txz, ty, eta, model.nonlinear().viscosity_floor)
        });
        (lambda * txx, lambda * txz)
    };
    match q {
        Quantity::TauXx => txx,
        Quantity::TauXz => txz,
        Quantity::SqrtJ2 => invariant(txx, txz),
        _ => f64::NAN,
    }
}

/// `sqrt(∫ |v|² dΩ / |Ω|)` with 2 × 2 Gauss quadrature per element.
pub fn vrms(mesh: &Mesh, velocity: &[f64]) -> f64 {
    let g = 1.0 / 3f64.sqrt();
    let mut sum = 0.0;
    for e in 0..mesh.n_elements() {
        let (hx, hz) = mesh.element_size(e);
        for &(xi, eta) in &[(-g, -g), (g, -g), (g, g), (-g, g)] {
            let v = mesh.interpolate_vector(velocity, Location { element: e, xi, eta });
            sum += 0.25 * hx * hz * (v.0 * v.0 + v.1 * v.1);
        }
    }
    (sum / (mesh.width() * mesh.height())).sqrt()
}

/// A probe's error against its analytic value over a run, accumulated one
/// step at a time: the one definition of "relative error" that the CLI's
/// summary, the bench sweep, the window's probe panel and the tests read.
///
/// Each sample is a value `v` and its analytic value `a`, with error
/// `e = |v − a|`. Two normalisations are kept:
///
/// - **pointwise**, `e / |a|` per sample, for analytic values that stay away
///   from zero. Where `a = 0` the ratio is 0 if `v = 0` too and undefined
///   otherwise: such a sample is left out of the pointwise maximum and
///   counted in [`AnalyticError::undefined_relative`];
/// - **peak**, `e / max_t |a|`, for analytic values that start at zero
///   (stress build-up from rest).
///
/// A sample whose error is NaN (an unreadable probe) enters no maximum
/// (`f64::max` would skip it anyway); it is counted in
/// [`AnalyticError::nan_samples`], so a caller that must not skip it can tell.
#[derive(Clone, Copy, Debug)]
pub struct AnalyticError {
    samples: u64,
    nan: u64,
    undefined: u64,
    max_relative: f64,
    last_relative: f64,
    max_abs: f64,
    last_abs: f64,
    peak: f64,
}

impl Default for AnalyticError {
    fn default() -> Self {
        AnalyticError {
            samples: 0,
            nan: 0,
            undefined: 0,
            max_relative: 0.0,
            last_relative: f64::NAN,
            max_abs: 0.0,
            last_abs: f64::NAN,
            peak: 0.0,
        }
    }
}

impl AnalyticError {
    pub fn new() -> AnalyticError {
        AnalyticError::default()
    }

    /// Adds one sample: the probe's `value` and its `analytic` value.
    pub fn add(&mut self, value: f64, analytic: f64) {
        self.samples += 1;
        let e = (value - analytic).abs();
        self.last_abs = e;
        if !analytic.is_nan() {
            self.peak = self.peak.max(analytic.abs());
        }
        if e.is_nan() {
            self.nan += 1;
            self.last_relative = f64::NAN;
            return;
        }
        self.max_abs = self.max_abs.max(e);
        let relative = if analytic != 0.0 {
            e / analytic.abs()
        } else if e == 0.0 {
            0.0
        } else {
            self.undefined += 1;
            return;
        };
        self.max_relative = self.max_relative.max(relative);
        self.last_relative = relative;
    }

    /// Samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Samples whose error was NaN (left out of every maximum).
    pub fn nan_samples(&self) -> u64 {
        self.nan
    }

    /// Samples with a zero analytic value and a non-zero error, whose
    /// relative error is undefined (left out of [`AnalyticError::max_relative`]).
    pub fn undefined_relative(&self) -> u64 {
        self.undefined
    }

    /// `max_t |v − a| / |a|` over the samples where it is defined; 0 with none.
    pub fn max_relative(&self) -> f64 {
        self.max_relative
    }

    /// `|v − a| / |a|` of the last sample where it was defined (NaN where
    /// that sample's error was NaN, or with none).
    pub fn last_relative(&self) -> f64 {
        self.last_relative
    }

    /// `max_t |v − a|`; 0 with no sample.
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }

    /// `max_t |a|`.
    pub fn peak(&self) -> f64 {
        self.peak
    }

    /// `max_t |v − a| / max_t |a|`; `None` with no sample or where every
    /// analytic value is zero.
    pub fn peak_relative(&self) -> Option<f64> {
        (self.samples > 0 && self.peak > 0.0).then(|| self.max_abs / self.peak)
    }

    /// The last sample's `|v − a| / max_t |a|` (NaN where its error was);
    /// `None` as for [`AnalyticError::peak_relative`].
    pub fn last_peak_relative(&self) -> Option<f64> {
        (self.samples > 0 && self.peak > 0.0).then(|| self.last_abs / self.peak)
    }
}

impl Extend<(f64, f64)> for AnalyticError {
    fn extend<I: IntoIterator<Item = (f64, f64)>>(&mut self, samples: I) {
        for (value, analytic) in samples {
            self.add(value, analytic);
        }
    }
}

impl FromIterator<(f64, f64)> for AnalyticError {
    /// From `(value, analytic)` pairs.
    fn from_iter<I: IntoIterator<Item = (f64, f64)>>(samples: I) -> Self {
        let mut e = AnalyticError::new();
        e.extend(samples);
        e
    }
}

#[cfg(test)]
mod tests {
    use super::AnalyticError;

    #[test]
    fn analytic_error_normalisations() {
        let e: AnalyticError = [(1.1, 1.0), (1.5, 2.0), (0.0, 0.0)].into_iter().collect();
        assert!((e.max_relative() - 0.25).abs() < 1e-15);
        assert_eq!(e.last_relative(), 0.0);
        assert!((e.peak_relative().unwrap() - 0.25).abs() < 1e-15);
        assert_eq!(e.last_peak_relative(), Some(0.0));
        assert_eq!((e.samples(), e.nan_samples(), e.undefined_relative()), (3, 0, 0));
    }

    #[test]
    fn zero_analytic_and_nan_are_counted_not_maximised() {
        let e: AnalyticError = [(0.5, 0.0), (f64::NAN, 1.0), (1.0, 1.0)].into_iter().collect();
        assert_eq!(e.max_relative(), 0.0);
        assert_eq!((e.undefined_relative(), e.nan_samples()), (1, 1));
        assert_eq!(e.max_abs(), 0.5);
        assert_eq!(e.peak_relative(), Some(0.5));
        assert_eq!(AnalyticError::new().peak_relative(), None);
        assert_eq!(AnalyticError::new().max_relative(), 0.0);
    }
}
