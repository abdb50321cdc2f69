//! The cross-field rules of a scene, one function per section, in the
//! order the [`ModelSpec`] is built: mesh and particles (with the memory
//! estimate), materials, the elastic time control, boundary, regions (with
//! the trial swarm), time, solver, the nonlinear loop, the analytic
//! solution and probes. The rules of one field alone are in its type
//! ([`super::checked`]); the rules here relate fields to each other, and check
//! the values inside internally tagged tables, which serde reads without
//! positions.
//!
//! The elastic terms follow Moresi, Dufour & Mühlhaus (2001): a material
//! with a shear modulus μ (or a bulk modulus K) carries a stress history
//! observed over the elastic interval Δt_e, which is checked against the
//! shortest Maxwell relaxation time η/μ.

use std::collections::BTreeMap;
use std::path::Path;

use crate::colour::ColourField;
use crate::error::{Error, Result};
use crate::material::{Material, Softening, YieldLaw};
use crate::mesh::Mesh;
use crate::model::{ModelSpec, NonlinearSettings, ParticleSettings, TimeControl};
use crate::nonlinear::NonlinearMethod;
use crate::rheology::{ElasticSettings, HistoryScheme};
use crate::stokes::{FactorReuse, StokesSettings};
use crate::swarm::Population;

mod analytic;
mod boundary;
mod geometry;
mod probes;
mod thermal;

use analytic::Sections;
use probes::ProbeContext;

use super::checked::{ColourName, Iterations, MethodName, Positive};
use super::file::{
    AnalyticFile, ElasticityFile, MaterialFile, ParticlesFile, ProbeFile, SceneFile, SolverFile, TimeFile, ViewFile,
    YieldFile,
};
use super::locate::{locate, scene_error};
use super::{available_memory, estimated_memory};

/// The materials by name, with their index in [`ModelSpec::materials`].
type Index = BTreeMap<String, u16>;

/// Checks a deserialised scene and builds its [`ModelSpec`]; errors are
/// located in `text`, warnings collected.
pub(super) struct Validator<'a> {
    pub path: &'a Path,
    pub text: &'a str,
    pub overridden: &'a [String],
    pub warnings: Vec<String>,
}

impl Validator<'_> {
    /// The model of the scene: each section's rules in turn.
    pub(super) fn build(&mut self, f: &SceneFile) -> Result<ModelSpec> {
        let (nx, nz) = (f.mesh.nx.get(), f.mesh.nz.get());
        let (box_x, box_z) = (f.mesh.x.get(), f.mesh.z.get());
        let population = self.particles(&f.particles)?;
        self.memory(nx, nz, population.max)?;
        let (mut materials, index) = self.materials(&f.materials)?;
        let elastic = self.elasticity(f.elasticity.as_ref(), &materials)?;
        let boundary = self.boundary(&f.boundary, box_x, nx)?;
        let mesh = Mesh::uniform(nx, nz, box_x, box_z, boundary.periodic_x());
        let regions = self.regions(&f.geometry, &index, &materials)?;
        let swarm = self.trial_swarm(&mesh, &regions, &f.particles)?;
        let mut time = self.time(&f.time, elastic.as_ref(), f.elasticity.as_ref());
        let gravity = f.physics.gravity.get();
        let thermal = match &f.temperature {
            None => None,
            Some(t) => Some(self.temperature(t, &mesh, &boundary, gravity)?),
        };
        let initial_topography = self.initial_topography(&f.boundary.top, &mesh)?;
        let lowest_viscosity = self.viscosity_laws(&f.materials, &mut materials, thermal.as_ref(), &mesh)?;
        if let (Some(file), Some(spec)) = (&f.temperature, &thermal) {
            self.thermal_scales(file, spec, &mesh, &materials, lowest_viscosity, (gravity, time.end))?;
        }
        let stokes = stokes(&f.solver);
        let nonlinear = self.nonlinear(&f.solver, &materials, lowest_viscosity)?;
        let analytic = match &f.analytic {
            None => None,
            Some(a) => Some(self.analytic(
                a,
                Sections {
                    boundary: &boundary,
                    mesh: &mesh,
                    materials: &materials,
                    regions: &regions,
                    index: &index,
                    gravity,
                    thermal: thermal.as_ref(),
                    topography: initial_topography.as_deref(),
                },
            )?),
        };
        if let Some(a) = &analytic {
            self.analytic_without_yield(a, &materials);
        }
        let probe_context = ProbeContext {
            box_x,
            box_z,
            nx,
            nz,
            per_cell: population.target,
            swarm: &swarm,
            boundary: &boundary,
            analytic: analytic.as_ref(),
            analytic_file: f.analytic.as_ref(),
            regions: &regions,
            materials: &materials,
            temperature: thermal.is_some(),
            temperature_contrast: thermal
                .as_ref()
                .is_some_and(|t| crate::thermal::contrast(&t.sides).is_some()),
        };
        let probes = self.probes(&f.probes, &probe_context)?;
        let profiles = self.profiles(&f.profiles, &probe_context)?;
        if let Some(s) = &f.time.steady {
            time.steady = Some(self.steady(s, &probes)?);
        }
        Ok(ModelSpec {
            mesh,
            materials,
            regions,
            boundary,
            gravity,
            particles: ParticleSettings {
                population,
                jitter: f.particles.jitter.get(),
                seed: f.particles.seed,
            },
            time,
            stokes,
            probes,
            profiles,
            elastic,
            nonlinear,
            thermal,
            initial_topography,
        })
    }

    /// An error at the dotted `field`, located in the text (noting a `--set` value).
    /// The `[view]` section: the opening colour field, which must exist in
    /// the scene (the plastic fields need a material with a yield law).
    pub(super) fn view(&self, view: &ViewFile, materials: &[Material]) -> Result<Option<ColourField>> {
        let Some(ColourName(field)) = view.colour else {
            return Ok(None);
        };
        let plastic = matches!(field, ColourField::YieldState | ColourField::PlasticStrain);
        if plastic && materials.iter().all(|m| m.yield_law.is_none()) {
            return Err(self.err(
                "view.colour",
                format!(
                    "`{}` needs a material with a yield law, and this scene has none",
                    field.name()
                ),
            ));
        }
        Ok(Some(field))
    }

    fn err(&self, field: &str, message: impl Into<String>) -> Error {
        scene_error(
            self.path,
            self.overridden,
            locate(self.text, field),
            Some(field.to_string()),
            message.into(),
        )
    }

    /// `v` at `field` is positive and finite, at most
    /// [`MAX_MAGNITUDE`](crate::scene::MAX_MAGNITUDE) (a value inside a tagged table).
    fn positive(&self, field: &str, v: f64, what: &str) -> Result<f64> {
        if !(v.is_finite() && v > 0.0) {
            Err(self.err(field, format!("{what} must be positive and finite, got {v}")))
        } else {
            self.finite(field, v)
        }
    }

    /// `v` at `field` is finite, at most
    /// [`MAX_MAGNITUDE`](crate::scene::MAX_MAGNITUDE) in magnitude (a value
    /// inside a tagged table), so that products of two stay finite.
    fn finite(&self, field: &str, v: f64) -> Result<f64> {
        if !v.is_finite() {
            Err(self.err(field, format!("must be finite, got {v}")))
        } else if v.abs() > crate::scene::MAX_MAGNITUDE {
            Err(self.err(
                field,
                format!(
                    "must be at most {:e} in magnitude, got {v:e}",
                    crate::scene::MAX_MAGNITUDE
                ),
            ))
        } else {
            Ok(v)
        }
    }

    /// A wall's velocity at `field`: finite, of any size (the step's
    /// speed is taken with `hypot`, which does not overflow where vx² would).
    fn wall_velocity(&self, field: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be finite, got {v}")))
        }
    }

    /// `r` at `field` is an increasing pair of finite numbers (inside a tagged table).
    fn range(&self, field: &str, r: [f64; 2]) -> Result<[f64; 2]> {
        self.finite(field, r[0])?;
        self.finite(field, r[1])?;
        if r[1] > r[0] {
            Ok(r)
        } else {
            Err(self.err(
                field,
                format!("must be an increasing pair [min, max], got [{}, {}]", r[0], r[1]),
            ))
        }
    }

    /// Particles: the population bounds bracket `per_cell` (defaults 1/2 and 5/2 of it).
    fn particles(&self, p: &ParticlesFile) -> Result<Population> {
        let target = p.per_cell.get();
        let min = p.min_per_cell.unwrap_or(((target as i64) / 2).max(1));
        let max = p
            .max_per_cell
            .unwrap_or(((target as i64 * 5 + 1) / 2).max(target as i64 + 1));
        if min < 1 || min > target as i64 {
            return Err(self.err(
                "particles.min_per_cell",
                format!("must be between 1 and per_cell = {target}, got {min}"),
            ));
        }
        if max < target as i64 {
            return Err(self.err(
                "particles.max_per_cell",
                format!("must be at least per_cell = {target}, got {max}"),
            ));
        }
        Ok(Population {
            target,
            min: min as usize,
            max: max as usize,
        })
    }

    /// Memory: the run's [`estimated_memory`] fits in what the machine has free.
    fn memory(&self, nx: usize, nz: usize, max_per_cell: usize) -> Result<()> {
        let need = estimated_memory(nx as u64, nz as u64, max_per_cell as u64);
        let have = available_memory();
        if need > have {
            return Err(self.err(
                "mesh.nx",
                format!(
                    "{nx} × {nz} elements with up to {max_per_cell} particles per cell need about {:.1} GiB, more than the {:.1} GiB this machine has free",
                    need as f64 / (1u64 << 30) as f64,
                    have as f64 / (1u64 << 30) as f64
                ),
            ));
        }
        Ok(())
    }

    /// Materials: at least one, fewer than 2¹⁶, each with its yield law.
    fn materials(&self, files: &BTreeMap<String, MaterialFile>) -> Result<(Vec<Material>, Index)> {
        if files.is_empty() {
            return Err(self.err("materials", "the scene defines no material"));
        }
        if files.len() >= u16::MAX as usize {
            return Err(self.err("materials", "too many materials"));
        }
        let mut materials = Vec::new();
        let mut index = BTreeMap::new();
        for (name, m) in files {
            index.insert(name.clone(), materials.len() as u16);
            let yield_law = match &m.yield_law {
                None => None,
                Some(y) => Some(self.yield_law(&format!("materials.{name}.yield"), y)?),
            };
            if m.yield_law.as_ref().is_some_and(|y| y.composite_viscosity.is_some()) && m.shear_modulus.is_some() {
                return Err(self.err(
                    &format!("materials.{name}.yield.composite_viscosity"),
                    "Tosi's composite law is for viscous materials: this one has a shear modulus (use the stress cap, without composite_viscosity)",
                ));
            }
            materials.push(Material {
                name: name.clone(),
                density: m.density.get(),
                viscosity: m.viscosity.get(),
                bulk_viscosity: m.bulk_viscosity.map(Positive::get),
                shear_modulus: m.shear_modulus.map(Positive::get),
                bulk_modulus: m.bulk_modulus.map(Positive::get),
                yield_law,
                viscosity_law: None,
            });
        }
        Ok((materials, index))
    }

    /// Yield: softening, when given, runs over 0 ≤ start < end with a factor in (0, 1].
    fn yield_law(&self, field: &str, y: &YieldFile) -> Result<YieldLaw> {
        let softening = match &y.softening {
            None => None,
            Some(sf) => {
                let f = format!("{field}.softening");
                if !(sf.start >= 0.0 && sf.end > sf.start && sf.end.is_finite()) {
                    return Err(self.err(&f, "softening needs 0 ≤ start < end (plastic strains)"));
                }
                if !(sf.factor > 0.0 && sf.factor <= 1.0) {
                    return Err(self.err(&f, format!("the softening factor must be in (0, 1], got {}", sf.factor)));
                }
                Some(Softening {
                    start: sf.start,
                    end: sf.end,
                    factor: sf.factor,
                })
            }
        };
        Ok(YieldLaw {
            composite_viscosity: y.composite_viscosity.map(Positive::get),
            cohesion: y.cohesion.get(),
            friction_angle: y.friction_angle.radians(),
            softening,
        })
    }

    /// Elasticity: present exactly when some material has a shear or bulk
    /// modulus; Δt_e given, or `dt_e_fraction` × the shortest relaxation time,
    /// warned when it under-resolves that time.
    fn elasticity(&mut self, e: Option<&ElasticityFile>, materials: &[Material]) -> Result<Option<ElasticSettings>> {
        let shortest = materials
            .iter()
            .flat_map(|m| [m.relaxation_time(), m.bulk_relaxation_time()])
            .flatten()
            .fold(f64::INFINITY, f64::min);
        let any = materials
            .iter()
            .any(|m| m.shear_modulus.is_some() || m.bulk_modulus.is_some());
        if !any {
            if e.is_some() {
                return Err(self.err(
                    "elasticity",
                    "the scene sets [elasticity] but no material has a shear or bulk modulus; a viscous scene carries no elastic terms",
                ));
            }
            return Ok(None);
        }
        let dt_e = match e.and_then(|e| e.dt_e) {
            Some(v) => v.get(),
            None => {
                let frac = e.and_then(|e| e.dt_e_fraction).unwrap_or(0.1);
                let frac = self.positive("elasticity.dt_e_fraction", frac, "dt_e_fraction")?;
                if !shortest.is_finite() {
                    return Err(self.err(
                        "elasticity.dt_e",
                        "no material has a finite relaxation time (elastic bulk without bulk viscosity): give dt_e",
                    ));
                }
                frac * shortest
            }
        };
        let scheme = e
            .and_then(|e| e.scheme)
            .map_or(HistoryScheme::Exponential, HistoryScheme::from);
        let smoothing = e.and_then(|e| e.smoothing).unwrap_or(true);
        if shortest.is_finite() && dt_e > 0.2 * shortest {
            self.warnings.push(format!(
                "dt_e = {dt_e:e} exceeds 0.2 × the shortest relaxation time ({shortest:e}): the elastic history is under-resolved"
            ));
        }
        Ok(Some(ElasticSettings {
            dt_e,
            scheme,
            smoothing,
        }))
    }

    /// Time: warns of a Courant number above 1 and of a Δt_e longer than the run.
    fn time(&mut self, t: &TimeFile, elastic: Option<&ElasticSettings>, e: Option<&ElasticityFile>) -> TimeControl {
        let courant = t.courant.get();
        if courant > 1.0 {
            self.warnings.push(format!(
                "time.courant = {courant} exceeds 1: particles may cross more than one element per step"
            ));
        }
        let end = t.end.map(Positive::get);
        if let (Some(elastic), Some(end)) = (elastic, end)
            && elastic.dt_e > end
        {
            let source = if e.and_then(|e| e.dt_e).is_some() {
                "dt_e".to_string()
            } else {
                let frac = e.and_then(|e| e.dt_e_fraction).unwrap_or(0.1);
                format!("the default dt_e ({frac} × the shortest relaxation time)")
            };
            self.warnings.push(format!(
                "{source} = {:e} is longer than the whole run (time.end = {end:e}): the whole run is less than one elastic \
                 interval (the solve's effective viscosity is that of a step longer than the run); set elasticity.dt_e \
                 to a fraction of time.end",
                elastic.dt_e
            ));
        }
        TimeControl {
            courant,
            dt_max: t.dt_max.map(Positive::get),
            end,
            stabilization: t.stabilization.map_or(0.0, |s| s.get()),
            steady: None,
        }
    }

    /// The nonlinear (yield) loop: its method (Anderson's depth in 1..=50),
    /// warned when set on a scene where nothing yields.
    fn nonlinear(
        &mut self,
        s: &SolverFile,
        materials: &[Material],
        lowest_viscosity: f64,
    ) -> Result<NonlinearSettings> {
        let defaults = NonlinearSettings::default();
        let min_visc = materials.iter().map(|m| m.viscosity).fold(lowest_viscosity, f64::min);
        let tol = s.nonlinear_tolerance.map_or(defaults.velocity_tolerance, Positive::get);
        let method = match (s.nonlinear_method, s.anderson_depth) {
            (None | Some(MethodName::Picard), None) => NonlinearMethod::Picard,
            (Some(MethodName::Picard), Some(_)) => {
                self.warnings
                    .push("solver.anderson_depth is ignored: nonlinear_method is \"picard\"".into());
                NonlinearMethod::Picard
            }
            (Some(MethodName::Newton), _)
                if materials
                    .iter()
                    .any(|m| m.yield_law.as_ref().is_some_and(|y| y.composite_viscosity.is_some())) =>
            {
                return Err(self.err(
                    "solver.nonlinear_method",
                    "Tosi's composite law (yield.composite_viscosity) has no Newton tangent: use \"picard\" or \"anderson\"",
                ));
            }
            (Some(MethodName::Newton), _) => NonlinearMethod::Newton,
            (Some(MethodName::Anderson), d) | (None, d @ Some(_)) => NonlinearMethod::Anderson {
                depth: match d {
                    None => 5,
                    Some(d) if (1..=50).contains(&d) => d as usize,
                    Some(d) => {
                        return Err(self.err("solver.anderson_depth", format!("must be between 1 and 50, got {d}")));
                    }
                },
            },
        };
        if !materials.iter().any(|m| m.yield_law.is_some())
            && (s.nonlinear_tolerance.is_some() || s.max_nonlinear_iterations.is_some())
        {
            self.warnings
                .push("solver.nonlinear_* is set but no material can yield: the scene runs no nonlinear loop".into());
        }
        Ok(NonlinearSettings {
            velocity_tolerance: tol,
            residual_tolerance: tol,
            max_iterations: s
                .max_nonlinear_iterations
                .map_or(defaults.max_iterations, Iterations::get),
            strict: s.strict_convergence,
            viscosity_floor: s.viscosity_floor.map_or(1e-3 * min_visc, Positive::get),
            method,
        })
    }
}

/// The pressure iteration's settings (each field checked by its type).
fn stokes(s: &SolverFile) -> StokesSettings {
    StokesSettings {
        penalty: s.penalty.get(),
        divergence_tolerance: s.divergence_tolerance.get(),
        max_iterations: s.max_pressure_iterations.get(),
        reuse: FactorReuse {
            enabled: s.reuse_factor,
            ..FactorReuse::default()
        },
        extrapolate_pressure: s.extrapolate_pressure,
    }
}
