//! Building a [`Model`] from a [`ModelSpec`]: the initial particles, the
//! solver's pattern and factorisation, the lithostatic columns.

use super::{IntegrationPoints, LithostaticColumn, Model, ModelSpec, ParticleSettings};
use crate::boundary::{Boundary, Side, SideCondition};
use crate::error::{Error, Phase, Result};
use crate::geometry::{Region, material_at};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::plasticity::Plasticity;
use crate::probe::Tracer;
use crate::rheology::{MaterialTable, Terms};
use crate::stokes::{ElementCoefficients, PressureHistory, StokesSolution, StokesSolver};
use crate::swarm::Swarm;
use crate::thermal::Thermal;
use crate::timing::StageTimes;

impl Model {
    /// Lays out the particles, assigns materials and prepares the solver
    /// (sparsity pattern and symbolic factorisation, once).
    pub fn new(spec: ModelSpec) -> Result<Model> {
        let ModelSpec {
            mesh,
            materials,
            regions,
            boundary,
            gravity,
            particles,
            time,
            stokes,
            probes,
            profiles,
            elastic,
            nonlinear,
            thermal,
            initial_topography,
        } = spec;
        let terms = Terms::from_materials(&materials);
        let integration = IntegrationPoints::for_scene(&materials, &boundary);
        let swarm = lay_out_particles(&mesh, &regions, &particles, &terms, integration)?;
        let thermal = thermal.map(|t| Thermal::new(&mesh, t));
        let constraints = boundary.constraints(&mesh, 0.0);
        let mut solver = StokesSolver::new(&mesh, &constraints).map_err(|e| Error::Run {
            step: 0,
            time: 0.0,
            phase: Phase::Assembly,
            message: e.to_string(),
        })?;
        solver.settings = stokes;
        let pressure_level_free = solver.constant_pressure_is_free(&mesh);
        let table = MaterialTable::viscous(&materials);
        let materials_laws = materials.iter().map(|m| m.yield_law.clone()).collect();
        let hydrostatic = lithostatic_columns(&mesh, &boundary, &regions, &materials, gravity);
        let tracers = probes
            .iter()
            .filter_map(|p| p.site.tracer_start())
            .map(Tracer::new)
            .collect();
        let solution = StokesSolution::zeros(mesh.n_nodes(), mesh.n_elements());
        let coefficients = ElementCoefficients::zeros(mesh.n_elements());
        let topography = if boundary.top == SideCondition::FreeSurface {
            initial_topography.unwrap_or_else(|| vec![0.0; mesh.nx + 1])
        } else {
            Vec::new()
        };
        Ok(Model {
            mesh,
            swarm,
            materials,
            boundary,
            gravity,
            particles,
            time_control: time,
            terms,
            elastic,
            nonlinear,
            probes,
            profiles,
            tracers,
            time: 0.0,
            step_count: 0,
            solution,
            solver,
            constraints,
            coefficients,
            table,
            last_max_speed: 0.0,
            plasticity: Plasticity {
                laws: materials_laws,
                viscosity_floor: nonlinear.viscosity_floor,
            },
            yield_scale: Vec::new(),
            hydrostatic,
            stabilization_dt: 0.0,
            previous_solution: StokesSolution::zeros(0, 0),
            pressure_history: PressureHistory::default(),
            pressure_level_free,
            topography,
            topography_previous: None,
            velocity_history: None,
            stage_times: StageTimes::default(),
            integration,
            thermal,
            particle_viscosity: Vec::new(),
            steady_steps: 0,
            steady_last: Vec::new(),
            steady_last_time: None,
        }
        .with_particle_viscosity())
    }

    fn with_particle_viscosity(mut self) -> Self {
        self.set_particle_viscosity();
        self.table = self.material_table(0.0);
        self
    }
}

/// The initial particle layout (regular, jittered by `particles.jitter`
/// sub-cells), each particle's material from the geometry (every particle
/// needs one), the integration weights, the history columns the scene's
/// terms need and the regions' initial stresses.
fn lay_out_particles(
    mesh: &Mesh,
    regions: &[Region],
    particles: &ParticleSettings,
    terms: &Terms,
    integration: IntegrationPoints,
) -> Result<Swarm> {
    let mut swarm = match integration {
        IntegrationPoints::Particles => {
            Swarm::regular(mesh, particles.population.target, particles.jitter, particles.seed)
        }
        IntegrationPoints::Gauss => Swarm::gauss_points(mesh),
    };
    for p in 0..swarm.len() {
        swarm.material[p] = material_at(regions, swarm.x[p], swarm.z[p]).unwrap_or(u16::MAX);
    }
    if let Some(p) = swarm.material.iter().position(|&m| m == u16::MAX) {
        return Err(Error::Scene {
            location: crate::error::SceneLocation {
                file: Default::default(),
                line: None,
                column: None,
                field: Some("geometry".into()),
            },
            message: format!(
                "no geometry region covers the point ({:.4e}, {:.4e}): every particle needs a material (start with shape = \"everywhere\")",
                swarm.x[p], swarm.z[p]
            ),
        });
    }
    swarm.compute_weights(mesh);
    swarm.enable_history(terms.elastic, terms.bulk_elastic, terms.plastic);
    if terms.elastic {
        for p in 0..swarm.len() {
            if let Some(r) = regions.iter().rev().find(|r| r.shape.contains(swarm.x[p], swarm.z[p]))
                && let Some([txx, txz]) = r.initial_stress
            {
                let h = &mut swarm.history;
                (h.tau_xx[p], h.tau_xz[p]) = (txx, txz);
            }
        }
    }
    Ok(swarm)
}

/// The lithostatic reference column of each open-hydrostatic side, from the
/// initial material column at (just inside) that side, or at `column_x` for
/// the bottom.
fn lithostatic_columns(
    mesh: &Mesh,
    boundary: &Boundary,
    regions: &[Region],
    materials: &[Material],
    gravity: [f64; 2],
) -> Vec<(Side, LithostaticColumn)> {
    let [bx0, bx1] = mesh.x_range();
    let eps = 1e-9 * mesh.width();
    [Side::Left, Side::Right, Side::Bottom]
        .into_iter()
        .filter_map(|s| match (s, boundary.side(s)) {
            (Side::Left, SideCondition::OpenHydrostatic { .. }) => Some((s, bx0 + eps)),
            (Side::Right, SideCondition::OpenHydrostatic { .. }) => Some((s, bx1 - eps)),
            (Side::Bottom, SideCondition::OpenHydrostatic { column_x }) => {
                Some((s, column_x.unwrap_or(0.5 * (bx0 + bx1)).clamp(bx0 + eps, bx1 - eps)))
            }
            _ => None,
        })
        .map(|(s, x)| {
            (
                s,
                LithostaticColumn::new(regions, materials, x, mesh.z_range(), -gravity[1], 64 * mesh.nz),
            )
        })
        .collect()
}
