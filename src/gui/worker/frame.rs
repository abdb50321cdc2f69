//! What the worker publishes for the window ([`PublishedFrame`]) and how a
//! frame is made from the model: the particles coloured and packed for the
//! GPU, the probe curves, the profiles.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use super::{Edit, Shared, State};
use crate::StepReport;
use crate::colour::{ColourField, Colouring, Range};
use crate::gui::particles::{Instance, lattice_spacing};
use crate::gui::timeline::{Parameters, RunCurves};
use crate::material::Material;
use crate::mesh::Mesh;
use crate::probe::AnalyticError;
use crate::rheology::ElasticSettings;
use crate::scene::Scene;
use crate::swarm::Swarm;
use crate::thermal::Thermal;

/// One probe's history.
#[derive(Clone, Debug, Default)]
pub struct ProbeSeries {
    pub name: String,
    pub times: Vec<f64>,
    pub values: Vec<f64>,
    pub analytic: Vec<Option<f64>>,
}

impl ProbeSeries {
    /// Largest error against the analytic curve so far, and the last one,
    /// relative to the curve's largest magnitude ([`AnalyticError::peak_relative`]).
    pub fn errors(&self) -> Option<(f64, f64)> {
        let e: AnalyticError = self
            .values
            .iter()
            .zip(&self.analytic)
            .filter_map(|(&v, a)| a.map(|a| (v, a)))
            .collect();
        e.peak_relative().zip(e.last_peak_relative())
    }
}

/// What the window shows, as the worker last published it.
pub struct PublishedFrame {
    /// Increases with every published frame.
    pub generation: u64,
    /// Increases whenever the model is rebuilt (load, reset): the UI then
    /// re-reads parameters from [`PublishedFrame::materials`].
    pub model_id: u64,
    /// Increases whenever the model goes back to a snapshot: the UI then
    /// re-reads parameters, as for a new model, but keeps its view.
    pub branch: u64,
    pub scene: Arc<Scene>,
    pub step: u64,
    pub time: f64,
    pub report: Option<StepReport>,
    pub playing: bool,
    pub finished: bool,
    /// Positions and colours of every particle, in the GPU's layout.
    pub instances: Vec<Instance>,
    pub range: Range,
    pub colouring: Colouring,
    /// Fields this scene has.
    pub available: Vec<ColourField>,
    /// Mesh lines (the mesh is rectilinear).
    pub mesh_xs: Vec<f64>,
    pub mesh_zs: Vec<f64>,
    /// Nodal velocities, `[x, z, vx, vz]`, on a subsampled grid of nodes.
    pub arrows: Vec<[f32; 4]>,
    pub max_speed: f64,
    /// Nodal temperature where the scene has one, node `(i, j)` at
    /// `i + (mesh_xs.len()) · j` (x fastest, as the mesh numbers them).
    pub temperature: Option<Vec<f64>>,
    /// The limits the isotherms are spaced between: the smallest and largest
    /// fixed side temperature where two sides differ, else the field's range.
    pub temperature_limits: Option<(f64, f64)>,
    /// The running model's Rayleigh number, where its buoyancy has one.
    pub rayleigh: Option<f64>,
    /// The running model's materials and time control (after slider edits).
    pub materials: Vec<Material>,
    pub elastic: Option<ElasticSettings>,
    pub dt_max: Option<f64>,
    /// The boundary's push ([`Model::push_speed`](crate::Model::push_speed); None: no side prescribes a velocity).
    pub push: Option<f64>,
    /// The experiment run under way (`"De = 0.1"`), where one is.
    pub experiment: Option<String>,
    pub probes: Vec<ProbeSeries>,
    /// The last failure (scene load, step, recorder), shown until cleared.
    pub message: Option<String>,
    /// The last step's warnings ([`crate::model::StepReport::warnings`]:
    /// nonlinear iteration not converged, pressure iteration stalled, a step
    /// beyond the Courant limit, the Jaumann bound), with its step and time
    /// as the command line prints it; shown until cleared or the model is
    /// rebuilt.
    pub warning: Option<String>,
    pub recording: Option<PathBuf>,
    /// Steps the recorder has taken.
    pub recorded_steps: u64,
    /// Seconds spent colouring and packing the particles for this frame.
    pub colour_seconds: f64,
    /// Each snapshot's step and time, oldest first.
    pub snapshots: Vec<(u64, f64)>,
    /// Bytes the snapshots take, of the budget; the newest one's size.
    pub snapshot_bytes: usize,
    pub snapshot_budget: usize,
    pub snapshot_last_bytes: usize,
    /// Steps between snapshots.
    pub snapshot_every: u64,
    /// The runs left by resets and rewinds (oldest first), for the plot.
    pub earlier_runs: Vec<RunCurves>,
    /// The last checkpoint saved or loaded from the window, as a sentence.
    pub checkpoint_note: Option<String>,
    /// The free surface's displacement at each top node (empty without a
    /// free surface).
    pub topography: Vec<f64>,
    /// The scene's profiles, in the order of the report's values.
    pub profiles: Vec<ProfileInfo>,
    /// Each particle's material, in the order of [`PublishedFrame::instances`].
    pub particle_materials: Vec<u16>,
    /// The edits of the run as it stands (a rewind drops those after it).
    pub edits: Vec<Edit>,
    /// The last edit, as a sentence.
    pub edit_note: Option<String>,
}

/// What the profile plot needs to know of a profile besides its values.
#[derive(Clone, Debug)]
pub struct ProfileInfo {
    pub name: String,
    /// The quantity's name (`topography`, `sqrt_j2`…).
    pub quantity: String,
    /// Along the top (plotted against x) rather than a line (against s).
    pub surface: bool,
}

impl State {
    pub(super) fn publish(&mut self, shared: &Shared) {
        let f = Arc::new(self.frame());
        match shared.latest.lock() {
            Ok(mut l) => *l = f,
            Err(p) => *p.into_inner() = f,
        }
        if let Ok(c) = shared.ctx.lock()
            && let Some(ctx) = c.as_ref()
        {
            ctx.request_repaint();
        }
    }

    pub(super) fn frame(&mut self) -> PublishedFrame {
        self.generation += 1;
        let t0 = Instant::now();
        let range = self.colouring.apply(&self.model, &mut self.values, &mut self.rgba);
        let instances = instances(self.model.mesh(), self.model.swarm(), &self.rgba);
        let colour_seconds = t0.elapsed().as_secs_f64();
        let mesh = &self.model.mesh();
        let v = &self.model.solution().velocity;
        let every = |n: usize| (n / 24).max(1);
        let (si, sj) = (every(mesh.nx), every(mesh.nz));
        let mut arrows = Vec::new();
        for j in (0..=mesh.nz).step_by(sj) {
            for i in (0..=mesh.nx).step_by(si) {
                let n = mesh.node(i, j);
                let (x, z) = mesh.node_position(n);
                let (vx, vz) = (
                    v.get(2 * n).copied().unwrap_or(0.0),
                    v.get(2 * n + 1).copied().unwrap_or(0.0),
                );
                arrows.push([x as f32, z as f32, vx as f32, vz as f32]);
            }
        }
        let thermal = self.model.thermal();
        let temperature = thermal.map(|t| {
            let values = t.temperature();
            (0..=mesh.nz)
                .flat_map(|j| (0..=mesh.nx).map(move |i| (i, j)))
                .map(|(i, j)| values.get(mesh.node(i, j)).copied().unwrap_or(f64::NAN))
                .collect()
        });
        let temperature_limits = thermal.map(Thermal::limits);
        let rayleigh = thermal.and_then(Thermal::rayleigh);
        PublishedFrame {
            generation: self.generation,
            model_id: self.model_id,
            branch: self.branch,
            scene: self.scene.clone(),
            step: self.model.step_count(),
            time: self.model.time(),
            report: self.report.clone(),
            playing: self.playing,
            finished: self.model.finished(),
            instances,
            range,
            colouring: self.colouring,
            available: ColourField::ALL
                .into_iter()
                .filter(|f| f.available(&self.model))
                .collect(),
            mesh_xs: mesh.xs.clone(),
            mesh_zs: mesh.zs.clone(),
            arrows,
            max_speed: self.model.max_speed(),
            temperature,
            temperature_limits,
            rayleigh,
            materials: self.model.materials().to_vec(),
            elastic: self.model.elastic(),
            dt_max: self.model.time_control().dt_max,
            push: self.model.push_speed(),
            experiment: self.experiment.running(),
            probes: self.probes.clone(),
            message: self.message.clone(),
            warning: self.warning.clone(),
            recording: self.recorder.as_ref().map(|(p, _)| p.clone()),
            recorded_steps: self.recorded_steps,
            colour_seconds,
            snapshots: self.timeline.marks(),
            snapshot_bytes: self.timeline.used(),
            snapshot_budget: self.timeline.budget,
            snapshot_last_bytes: self.timeline.last_bytes(),
            snapshot_every: self.timeline.every,
            earlier_runs: {
                let now = Parameters::of(&self.model);
                self.earlier.iter().map(|r| r.curves(&now)).collect()
            },
            checkpoint_note: self.checkpoint_note.clone(),
            topography: self.model.topography().to_vec(),
            profiles: self
                .model
                .profiles()
                .iter()
                .map(|p| ProfileInfo {
                    name: p.name.clone(),
                    quantity: p.quantity.name().to_string(),
                    surface: matches!(p.path, crate::probe::ProfilePath::Surface { .. }),
                })
                .collect(),
            particle_materials: self.model.swarm().material.clone(),
            edits: self.edits.clone(),
            edit_note: self.edit_note.clone(),
        }
    }
}

/// The particles in the GPU's layout: position, colour, the quad of the
/// lattice its element holds ([`lattice_spacing`]) and its displacement from
/// its reference height (0 where the swarm has none).
fn instances(mesh: &Mesh, sw: &Swarm, rgba: &[[u8; 4]]) -> Vec<Instance> {
    let z0 = &sw.history.reference_z;
    let mut out = Vec::with_capacity(sw.len());
    for (e, cell) in sw.cell_start.windows(2).enumerate() {
        let (hx, hz) = mesh.element_size(e);
        let r = cell[0]..cell[1].min(sw.len());
        let (dx, dz) = lattice_spacing(&sw.xi[r.clone()], &sw.eta[r.clone()], hx, hz);
        let half = [(0.5 * dx) as f32, (0.5 * dz) as f32];
        let stretch = vertical_strain(&sw.z[r.clone()], z0.get(r.clone()).unwrap_or(&[])) as f32;
        for p in r {
            out.push(Instance {
                pos: [sw.x[p] as f32, sw.z[p] as f32],
                half,
                dz: z0.get(p).map_or(0.0, |&z0| (sw.z[p] - z0) as f32),
                stretch,
                colour: rgba.get(p).copied().unwrap_or([0, 0, 0, 255]),
            });
        }
    }
    out
}

/// The least-squares slope of the displacement `z − z₀` against `z` over
/// one element's particles (0 without reference heights, or with all the
/// particles at one height).
fn vertical_strain(z: &[f64], z0: &[f64]) -> f64 {
    let n = z.len().min(z0.len());
    if n < 2 {
        return 0.0;
    }
    let mz = z[..n].iter().sum::<f64>() / n as f64;
    let md = (0..n).map(|p| z[p] - z0[p]).sum::<f64>() / n as f64;
    let (mut cov, mut var) = (0.0, 0.0);
    for p in 0..n {
        let a = z[p] - mz;
        cov += a * (z[p] - z0[p] - md);
        var += a * a;
    }
    let s = cov / var;
    if s.is_finite() { s } else { 0.0 }
}
