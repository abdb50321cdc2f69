//! The model's state for a checkpoint ([`crate::checkpoint`]), and its
//! restoration into a model built from the same scene.
//!
//! Each field of [`Model`], state or not:
//!
//! ```text
//!   state (stored)                     from the scene (rebuilt by Model::new)
//!   mesh node lines (xs, zs; box)      mesh topology, relative node lines
//!   swarm: every column, history,      materials, boundary, gravity, particles,
//!     cell_start                       time_control, terms, elastic, nonlinear,
//!   yield_scale                        probes, plasticity, hydrostatic columns,
//!   time, step_count                   integration, the thermal constants
//!   solution, previous_solution
//!   last_max_speed, stabilization_dt   derived (rebuilt during or before a step)
//!   velocity_history, pressure_history solver factor and pattern, constraints,
//!   topography, topography_previous,   coefficients, table, stage_times,
//!   tracers
//!   thermal: nodal temperature         particle_viscosity (from T and depth),
//!   steady_steps, steady_last(_time)   the thermal work buffers
//!   solver: rate_reference, the matrix
//!     its factor is of (refactorised on
//!     restore), its CG back-off
//! ```
//!
//! What the window may change on a running model (material parameters,
//! `dt_e`, `dt_max`, the Rayleigh number, the boundary's push) is not stored: a headless run
//! never changes them, and a resumed one takes them from the scene.

use super::Model;
use crate::checkpoint::ModelState;
use crate::error::{Error, Result};

impl Model {
    /// The state a checkpoint stores (module docs).
    pub fn checkpoint_state(&self) -> ModelState {
        let (factored_matrix, factor_state) = self.solver.factor_state();
        ModelState {
            xs: self.mesh.xs.clone(),
            zs: self.mesh.zs.clone(),
            swarm: self.swarm.clone(),
            yield_scale: self.yield_scale.clone(),
            solution: self.solution.clone(),
            previous_solution: self.previous_solution.clone(),
            time: self.time,
            step_count: self.step_count,
            last_max_speed: self.last_max_speed,
            stabilization_dt: self.stabilization_dt,
            velocity_history: self.velocity_history.clone(),
            pressure_history: self.pressure_history.clone(),
            topography: self.topography.clone(),
            topography_previous: self.topography_previous.clone(),
            tracers: self.tracers.clone(),
            temperature: self.thermal.as_ref().map(|t| t.temperature().to_vec()),
            steady_steps: self.steady_steps,
            steady_last: self.steady_last.clone(),
            steady_last_time: self.steady_last_time,
            rate_reference: self.solver.rate_reference(),
            factored_matrix: factored_matrix.to_vec(),
            factor_state,
        }
    }

    /// Puts a checkpoint's state into this model, which must have been
    /// built from the checkpoint's scene; sizes that do not fit it are
    /// refused (a parameter error), and the model is unchanged then.
    pub fn restore_state(&mut self, s: ModelState) -> Result<()> {
        self.check_state(&s)
            .map_err(|m| Error::Parameter(format!("the checkpoint does not fit the scene: {m}")))?;
        let (nx, nz) = (self.mesh.nx, self.mesh.nz);
        self.mesh.set_box([s.xs[0], s.xs[nx]], [s.zs[0], s.zs[nz]]);
        self.mesh.xs = s.xs;
        self.mesh.zs = s.zs;
        self.swarm = s.swarm;
        self.yield_scale = s.yield_scale;
        self.solution = s.solution;
        self.previous_solution = s.previous_solution;
        self.time = s.time;
        self.step_count = s.step_count;
        self.last_max_speed = s.last_max_speed;
        self.stabilization_dt = s.stabilization_dt;
        self.velocity_history = s.velocity_history;
        self.pressure_history = s.pressure_history;
        self.topography = s.topography;
        self.topography_previous = s.topography_previous;
        self.tracers = s.tracers;
        if let (Some(th), Some(t)) = (self.thermal.as_mut(), s.temperature) {
            th.restore_temperature(t);
        }
        self.steady_steps = s.steady_steps;
        self.steady_last = s.steady_last;
        self.steady_last_time = s.steady_last_time;
        self.solver.set_rate_reference(s.rate_reference);
        self.solver
            .restore_factor_state(&s.factored_matrix, s.factor_state)
            .map_err(|e| Error::Parameter(format!("the checkpoint's solver state does not fit the scene: {e}")))?;
        // Derived: η(T, depth) of each particle, as the step before left it.
        self.set_particle_viscosity();
        Ok(())
    }

    /// Why the state does not fit this model (None: it does).
    fn check_state(&self, s: &ModelState) -> std::result::Result<(), String> {
        let m = &self.mesh;
        let fits = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("{what} has {got} entries, the scene's model {want}"))
            }
        };
        fits("mesh/xs", s.xs.len(), m.nx + 1)?;
        fits("mesh/zs", s.zs.len(), m.nz + 1)?;
        fits("solution/velocity", s.solution.velocity.len(), 2 * m.n_nodes())?;
        fits("solution/pressure", s.solution.pressure.len(), m.n_elements())?;
        if !s.previous_solution.velocity.is_empty() || !s.previous_solution.pressure.is_empty() {
            fits(
                "previous_solution/velocity",
                s.previous_solution.velocity.len(),
                2 * m.n_nodes(),
            )?;
            fits(
                "previous_solution/pressure",
                s.previous_solution.pressure.len(),
                m.n_elements(),
            )?;
        }
        // Yield scales only where something can yield (their count follows
        // the swarm of the last nonlinear loop, and is rebuilt before use).
        if !self.terms.plastic && !s.yield_scale.is_empty() {
            return Err(format!(
                "state/yield_scale has {} entries, but no material of the scene can yield",
                s.yield_scale.len()
            ));
        }
        fits("state/topography", s.topography.len(), self.topography.len())?;
        if let Some((_, h)) = &s.topography_previous {
            fits("state/topography_previous", h.len(), self.topography.len())?;
        }
        fits("tracers", s.tracers.len(), self.tracers.len())?;
        if s.steady_last.len() > self.probes.len() {
            return Err(format!(
                "state/steady_last has {} entries, more than the scene's probes",
                s.steady_last.len()
            ));
        }
        if let Some((_, v)) = &s.velocity_history {
            fits("state/velocity_history", v.len(), 2 * m.n_nodes())?;
        }
        for (_, p) in &s.pressure_history.points {
            fits("state/pressure_history (each point)", p.len(), m.n_elements())?;
        }
        match (&self.thermal, &s.temperature) {
            (Some(_), Some(t)) => fits("nodes/temperature", t.len(), m.n_nodes())?,
            (None, None) => {}
            (Some(_), None) => return Err("the scene has a temperature, the checkpoint none".into()),
            (None, Some(_)) => return Err("the checkpoint has a temperature, the scene none".into()),
        }
        let w = &s.swarm;
        let n = w.x.len();
        for (name, col) in [
            ("z", w.z.len()),
            ("weight", w.weight.len()),
            ("xi", w.xi.len()),
            ("eta", w.eta.len()),
        ]
        .into_iter()
        .chain([("material", w.material.len()), ("element", w.element.len())])
        {
            fits(&format!("particles/{name}"), col, n)?;
        }
        let ours = &self.swarm.history;
        for (name, col, present) in [
            ("tau_xx", &w.history.tau_xx, ours.has_stress()),
            ("tau_xz", &w.history.tau_xz, !ours.tau_xz.is_empty()),
            ("spin", &w.history.spin, !ours.spin.is_empty()),
            ("pressure", &w.history.pressure, ours.has_pressure()),
            ("plastic_strain", &w.history.plastic_strain, ours.has_plastic()),
            (
                "plastic_fraction",
                &w.history.plastic_fraction,
                !ours.plastic_fraction.is_empty(),
            ),
        ] {
            fits(&format!("particles/{name}"), col.len(), if present { n } else { 0 })?;
        }
        fits("cells/cell_start", w.cell_start.len(), m.n_elements() + 1)?;
        if w.cell_start.last() != Some(&n) || w.cell_start.windows(2).any(|c| c[0] > c[1]) {
            return Err("cells/cell_start does not index the particles".into());
        }
        if let Some(p) = w.element.iter().position(|&e| e as usize >= m.n_elements()) {
            return Err(format!(
                "particle {p} lies in element {}, beyond the mesh",
                w.element[p]
            ));
        }
        if let Some(p) = w.material.iter().position(|&k| k as usize >= self.materials.len()) {
            return Err(format!(
                "particle {p} has material {}, beyond the scene's",
                w.material[p]
            ));
        }
        Ok(())
    }
}
