//! Rerun `.rrd` recordings of a run (feature `rerun`).
//!
//! One [`Recorder`] writes one file through the Rerun SDK's file sink; it is
//! a [`StepSink`], which the CLI's `run --record` and the window's worker
//! thread both drive. Every step is flushed to disk before the call
//! returns, so a run cut off by a signal or a failed step leaves a file that
//! holds every step logged before it.
//!
//! Entity paths:
//!
//! ```text
//!   scene                          TextDocument (static): the scene file as run
//!   model                          AnnotationContext (static): yield classes
//!   model/particles                Points2D, coloured by vepic::colour, class id = yield state
//!   model/mesh/outline             LineStrips2D: the box
//!   model/mesh/grid                LineStrips2D: the node lines (optional)
//!   model/velocity                 Arrows2D at a decimated set of nodes
//!   temperature                    Points2D at every mesh node, coloured by the nodal temperature
//!                                  (plasma over the fixed side temperatures), with the values
//!                                  themselves as the extra component `temperature` (one per node,
//!                                  x fastest; the viewer shows it for a selected point); scenes
//!                                  with temperature only, in a view of its own
//!   probes/<name>/value            Scalars
//!   probes/<name>/analytic         Scalars, where the probe has an analytic value
//!   profiles/<name>                LineStrips2D: one strip of (x, value) along the top, or
//!                                  (s, value) along a line, each logged step
//!   profiles/<name>/analytic       LineStrips2D: the same of the analytic curve, where present
//!   solver/nonlinear/{iterations,residual,velocity_change,yielding}
//!   solver/stokes/{pressure_iterations,divergence_residual,factorisations,cg_iterations}
//!   solver/times                   Scalars, one series per stage (ms), in step order: the names
//!                                  of `timing::Stage` (particle_pass … population), then total
//!   solver/step/{dt,max_speed,particles,added,removed,over_jaumann_bound}
//!                                  (the last: particles whose stress lies beyond the Jaumann
//!                                  bound √J₂ > μ, `StepReport::over_jaumann_bound`)
//! ```
//!
//! Timelines: `step` (sequence, 1 for the first step) and `model_time`, a
//! duration timeline on which one second stands for one scene time unit
//! (divided by a power of ten where the scene's end time would overflow
//! Rerun's nanosecond durations, which saturate near 9.2e9 s; the factor is
//! in the `scene` document). Model time in SI seconds or years of a
//! geological run would overflow a literal duration, hence the unit mapping.

use std::path::{Path, PathBuf};

use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextDocumentView, TimeSeriesView, Vertical,
};
use rerun::{EntityPath, EntityPathPart, RecordingStream, Rgba32};

use crate::colour::{ColourField, ColourMap, Colouring, yield_classes};
use crate::model::{Model, StepReport};
use crate::output::StepSink;
use crate::scene::Scene;

/// Class id of a particle below yield.
pub const CLASS_ELASTIC_VISCOUS: u16 = 0;
/// Class id of a particle at yield this step.
pub const CLASS_YIELDING: u16 = 1;

/// Largest model time, in logged units, a `model_time` duration can hold
/// with room to spare (i64 nanoseconds saturate at about 9.22e9 s).
const MAX_TIMELINE_SECONDS: f64 = 1e9;

/// What a recording holds and how densely.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordOptions {
    /// Log step 1 and every `every`-th step. Everything follows it, the
    /// scalars too: each entity of a flushed step is a chunk of 1–1.5 kB,
    /// so the ~20 small entities cost some 30 kB a step.
    pub every: u64,
    /// Log at most this many particles (an evenly strided subset), or all.
    pub max_particles: Option<usize>,
    /// Colouring of the particles for [`Recorder::log_step`].
    pub colouring: Colouring,
    /// Also log the mesh's node lines (the outline is always logged).
    pub grid: bool,
    /// Velocity arrows along the longer side of the box, at most.
    pub arrows: usize,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            every: 1,
            max_particles: None,
            colouring: Colouring::new(ColourField::SqrtJ2),
            grid: false,
            arrows: 32,
        }
    }
}

/// A recording that failed; each names the file and what was being done.
/// (The SDK's errors are boxed: they are large and errors travel by value.)
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created (an unwritable path, a missing folder).
    #[error("cannot create the recording {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: Box<rerun::RecordingStreamError>,
    },
    /// Logging an entity failed.
    #[error("recording {path}: logging {what} failed: {source}")]
    Log {
        path: PathBuf,
        what: String,
        #[source]
        source: Box<rerun::RecordingStreamError>,
    },
    /// Writing the logged data to disk failed.
    #[error("recording {path}: flushing to disk failed: {source}")]
    Flush {
        path: PathBuf,
        #[source]
        source: rerun::sink::SinkFlushError,
    },
    /// The options cannot make a recording.
    #[error("recording {path}: {message}")]
    Options { path: PathBuf, message: String },
}

impl RecordError {
    /// Whether the error is the user's input (a path or an option) rather
    /// than a failure during the run.
    pub fn is_input_error(&self) -> bool {
        matches!(self, RecordError::Create { .. } | RecordError::Options { .. })
    }
}

impl From<RecordError> for crate::Error {
    fn from(e: RecordError) -> Self {
        crate::Error::Sink {
            input: e.is_input_error(),
            message: e.to_string(),
        }
    }
}

/// Entity paths of one probe.
struct ProbePaths {
    value: EntityPath,
    analytic: Option<EntityPath>,
}

/// Writes a run to an `.rrd` file.
pub struct Recorder {
    rec: RecordingStream,
    path: PathBuf,
    options: RecordOptions,
    /// Model time is logged as `time / time_scale` seconds.
    time_scale: f64,
    probes: Vec<ProbePaths>,
    /// Whether the probe entities' series styles have been logged (on the
    /// first step, when the model's probes are known).
    styled: bool,
    // Scratch buffers kept between steps.
    values: Vec<f32>,
    colours: Vec<[u8; 4]>,
    classes: Vec<u16>,
}

/// Colours of the probe series, in turn (colorous' Tableau 10).
fn series_colour(k: usize) -> Rgba32 {
    let c = colorous::TABLEAU10[k % colorous::TABLEAU10.len()];
    Rgba32::from_rgb(c.r, c.g, c.b)
}

/// `probes/<name>/<leaf>`, with the probe name escaped as one path part
/// (probe names are free text in a scene).
fn probe_path(name: &str, leaf: &str) -> EntityPath {
    EntityPath::new(vec![
        EntityPathPart::new("probes"),
        EntityPathPart::new(name),
        EntityPathPart::new(leaf),
    ])
}

/// The power of ten that keeps `end` (in scene time units) within a duration
/// timeline; 1 for every scene shipped.
fn time_scale_for(end: Option<f64>) -> f64 {
    match end {
        Some(e) if e.is_finite() && e.abs() > MAX_TIMELINE_SECONDS => {
            10f64.powi((e.abs() / MAX_TIMELINE_SECONDS).log10().ceil() as i32)
        }
        _ => 1.0,
    }
}

fn blueprint(scene: &Scene) -> Blueprint {
    let probes: Vec<ContainerLike> = scene
        .spec
        .probes
        .iter()
        .map(|p| {
            TimeSeriesView::new(p.name.clone())
                .with_origin(EntityPath::new(vec![
                    EntityPathPart::new("probes"),
                    EntityPathPart::new(p.name.as_str()),
                ]))
                .into()
        })
        .collect();
    let solver = Tabs::new([
        TimeSeriesView::new("nonlinear iterations")
            .with_origin("solver/nonlinear/iterations")
            .into(),
        TimeSeriesView::new("nonlinear residual")
            .with_origin("solver/nonlinear/residual")
            .into(),
        TimeSeriesView::new("pressure iterations")
            .with_origin("solver/stokes")
            .into(),
        TimeSeriesView::new("time per phase (ms)")
            .with_origin("solver/times")
            .into(),
        TimeSeriesView::new("step").with_origin("solver/step").into(),
        TextDocumentView::new("scene").with_origin("scene").into(),
    ]);
    let mut spatial: Vec<ContainerLike> = vec![Spatial2DView::new("particles").with_origin("model").into()];
    if scene.spec.thermal.is_some() {
        spatial.push(Spatial2DView::new("temperature").with_origin("temperature").into());
    }
    if !scene.spec.profiles.is_empty() {
        spatial.push(Spatial2DView::new("profiles").with_origin("profiles").into());
    }
    let spatial: ContainerLike = if spatial.len() == 1 {
        spatial.remove(0)
    } else {
        Tabs::new(spatial).into()
    };
    let mut right: Vec<ContainerLike> = Vec::new();
    if !probes.is_empty() {
        right.push(Grid::new(probes).with_name("probes").into());
    }
    right.push(solver.into());
    Blueprint::new(Horizontal::new([spatial, Vertical::new(right).into()]).with_column_shares([3.0, 2.0]))
}

impl Recorder {
    /// Creates the file (truncating one that exists), writes the blueprint,
    /// the scene text and the yield classes.
    pub fn create(path: &Path, scene: &Scene, options: RecordOptions) -> Result<Recorder, RecordError> {
        let opt_err = |message: &str| RecordError::Options {
            path: path.to_path_buf(),
            message: message.to_string(),
        };
        if options.every == 0 {
            return Err(opt_err("--record-every must be at least 1"));
        }
        if options.max_particles == Some(0) {
            return Err(opt_err("--record-particles must be at least 1"));
        }
        let create_err = |source: rerun::RecordingStreamError| RecordError::Create {
            path: path.to_path_buf(),
            source: Box::new(source),
        };
        // No footer: the file sink's footer is an index with one row per
        // chunk over every component column (about 1.5 kB a chunk), kept in
        // memory until the file closes. Each flushed step is some 20 chunks,
        // so a recording grew the process by 30 kB a step (3 GB over
        // 100,000 steps). Without it the file is still a complete .rrd,
        // read from the start like a stream; `rerun rrd optimize` adds the
        // index afterwards.
        let sink = rerun::sink::FileSink::with_options(path, rerun::sink::FileSinkOptions { write_footer: false })
            .map_err(|e| create_err(e.into()))?;
        // `enabled(true)`: a RERUN=off in the environment must not silently
        // turn an explicit --record into an empty file.
        let rec = rerun::RecordingStreamBuilder::new("vepic")
            .recording_name(scene.title.clone())
            .enabled(true)
            .with_blueprint(blueprint(scene))
            .set_sinks((sink,))
            .map_err(create_err)?;
        let time_scale = time_scale_for(scene.spec.time.end);
        let probes = scene
            .spec
            .probes
            .iter()
            .map(|p| ProbePaths {
                value: probe_path(&p.name, "value"),
                analytic: p.compared().then(|| probe_path(&p.name, "analytic")),
            })
            .collect();
        let r = Recorder {
            rec,
            path: path.to_path_buf(),
            options,
            time_scale,
            probes,
            styled: false,
            values: Vec::new(),
            colours: Vec::new(),
            classes: Vec::new(),
        };
        let unit = if scene.time_unit.is_empty() {
            "scene time unit".to_string()
        } else {
            format!("`{}`", scene.time_unit)
        };
        let scale_note = if time_scale == 1.0 {
            format!("1 s on the `model_time` timeline is 1 {unit}.")
        } else {
            format!("1 s on the `model_time` timeline is {time_scale:e} {unit}.")
        };
        let doc = format!(
            "# {}\n\nUnits: {}. {scale_note}\n\nParticles coloured by {}.\n\n```toml\n{}\n```\n",
            scene.title,
            scene.units,
            options.colouring.field.label(),
            scene.text
        );
        r.static_log("scene", &rerun::TextDocument::from_markdown(doc))?;
        r.static_log(
            "model",
            &rerun::AnnotationContext::new([
                (CLASS_ELASTIC_VISCOUS, "below yield", Rgba32::from_rgb(68, 1, 84)),
                (CLASS_YIELDING, "yielding", Rgba32::from_rgb(230, 30, 30)),
            ]),
        )?;
        r.flush()?;
        Ok(r)
    }

    /// Logs one step with the options' colouring.
    pub fn log_step(&mut self, model: &Model, report: &StepReport) -> Result<(), RecordError> {
        let colouring = self.options.colouring;
        self.log_step_coloured(model, report, &colouring)
    }

    /// Logs one step with the particles coloured by `colouring` (the
    /// window's current choice), then flushes it to disk.
    pub fn log_step_coloured(
        &mut self,
        model: &Model,
        report: &StepReport,
        colouring: &Colouring,
    ) -> Result<(), RecordError> {
        let step = i64::try_from(report.step).unwrap_or(i64::MAX);
        if !(report.step == 1 || report.step.is_multiple_of(self.options.every)) {
            return Ok(());
        }
        self.rec.set_time_sequence("step", step);
        self.rec.set_duration_secs("model_time", report.time / self.time_scale);
        if !self.styled {
            self.style_series(model)?;
            self.styled = true;
        }
        self.log_scalars(model, report)?;
        self.log_particles(model, colouring)?;
        self.log_mesh(model)?;
        self.log_velocity(model)?;
        self.log_temperature(model)?;
        self.log_profiles(model, report)?;
        self.flush()
    }

    /// An edit of the model (the window's paint tool) as a line of the
    /// `edits` text log, at the step and model time it was made: a replay
    /// shows what was painted, where and when, beside the particles.
    pub fn log_edit(&mut self, model: &Model, what: &str) -> Result<(), RecordError> {
        let step = i64::try_from(model.step_count()).unwrap_or(i64::MAX);
        self.rec.set_time_sequence("step", step);
        self.rec.set_duration_secs("model_time", model.time() / self.time_scale);
        self.log("edits", &rerun::TextLog::new(what.to_string()))?;
        self.flush()
    }

    /// Each profile as one strip of (x or s, value); its analytic curve
    /// beside it, dashed in the window, grey here.
    fn log_profiles(&self, model: &Model, report: &StepReport) -> Result<(), RecordError> {
        for (k, (p, v)) in model.profiles().iter().zip(&report.profiles).enumerate() {
            let along = match p.path {
                crate::probe::ProfilePath::Surface { .. } => &v.x,
                crate::probe::ProfilePath::Line { .. } => &v.s,
            };
            let strip: Vec<[f32; 2]> = along
                .iter()
                .zip(&v.values)
                .map(|(&a, &y)| [a as f32, y as f32])
                .collect();
            let base = EntityPath::new(vec![
                EntityPathPart::new("profiles"),
                EntityPathPart::new(p.name.as_str()),
            ]);
            self.log(
                base.clone(),
                &rerun::LineStrips2D::new([strip]).with_colors([series_colour(k)]),
            )?;
            let analytic: Vec<[f32; 2]> = along
                .iter()
                .zip(&v.analytic)
                .filter_map(|(&a, y)| y.map(|y| [a as f32, y as f32]))
                .collect();
            if !analytic.is_empty() {
                self.log(
                    base.join(&EntityPath::new(vec![EntityPathPart::new("analytic")])),
                    &rerun::LineStrips2D::new([analytic]).with_colors([Rgba32::from_rgb(160, 160, 160)]),
                )?;
            }
        }
        Ok(())
    }

    /// Flushes and closes the file.
    pub fn finish(self) -> Result<(), RecordError> {
        self.flush()
        // Dropping the stream closes the sink, which writes the footer.
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn flush(&self) -> Result<(), RecordError> {
        self.rec.flush_blocking().map_err(|source| RecordError::Flush {
            path: self.path.clone(),
            source,
        })
    }

    fn log_err(&self, what: &EntityPath, source: rerun::RecordingStreamError) -> RecordError {
        RecordError::Log {
            path: self.path.clone(),
            what: what.to_string(),
            source: Box::new(source),
        }
    }

    fn log(&self, path: impl Into<EntityPath>, data: &impl rerun::AsComponents) -> Result<(), RecordError> {
        let path = path.into();
        self.rec.log(path.clone(), data).map_err(|e| self.log_err(&path, e))
    }

    fn static_log(&self, path: impl Into<EntityPath>, data: &impl rerun::AsComponents) -> Result<(), RecordError> {
        let path = path.into();
        self.rec
            .log_static(path.clone(), data)
            .map_err(|e| self.log_err(&path, e))
    }

    /// Names and colours of the scalar series (static, once).
    fn style_series(&self, model: &Model) -> Result<(), RecordError> {
        for (k, (p, paths)) in model.probes().iter().zip(&self.probes).enumerate() {
            let line = |name: String, colour| rerun::SeriesLines::new().with_names([name]).with_colors([colour]);
            self.static_log(paths.value.clone(), &line(p.name.clone(), series_colour(k)))?;
            if let Some(a) = &paths.analytic {
                let grey = Rgba32::from_rgb(120, 120, 120);
                self.static_log(a.clone(), &line(format!("{} (analytic)", p.name), grey))?;
            }
        }
        self.static_log(
            "solver/times",
            &rerun::SeriesLines::new()
                .with_names(crate::timing::Stage::ALL.iter().map(|s| s.name()).chain(["total"]))
                .with_colors((0..=crate::timing::Stage::ALL.len()).map(series_colour)),
        )
    }

    fn scalar(&self, path: &str, value: f64) -> Result<(), RecordError> {
        self.log(path, &rerun::Scalars::single(value))
    }

    fn log_scalars(&self, model: &Model, r: &StepReport) -> Result<(), RecordError> {
        for (k, paths) in self.probes.iter().enumerate() {
            if let Some(&v) = r.probes.get(k) {
                self.log(paths.value.clone(), &rerun::Scalars::single(v))?;
            }
            if let (Some(path), Some(Some(a))) = (&paths.analytic, r.analytic.get(k)) {
                self.log(path.clone(), &rerun::Scalars::single(*a))?;
            }
        }
        let n = &r.nonlinear;
        self.scalar("solver/nonlinear/iterations", n.iterations as f64)?;
        self.scalar("solver/nonlinear/residual", n.residual)?;
        self.scalar("solver/nonlinear/velocity_change", n.velocity_change)?;
        self.scalar("solver/nonlinear/yielding", n.yielding as f64)?;
        self.scalar("solver/stokes/pressure_iterations", r.stokes.pressure_iterations as f64)?;
        self.scalar("solver/stokes/divergence_residual", r.stokes.divergence_residual)?;
        self.scalar("solver/stokes/factorisations", r.linear.factorisations as f64)?;
        self.scalar("solver/stokes/cg_iterations", r.linear.cg_iterations as f64)?;
        let t = &r.times;
        // One entity with a series per phase: one chunk a step instead of eight.
        let ms: Vec<f64> = t.iter().map(|(_, s)| 1e3 * s).chain([1e3 * t.total]).collect();
        self.log("solver/times", &rerun::Scalars::new(ms))?;
        self.scalar("solver/step/dt", r.dt)?;
        self.scalar("solver/step/max_speed", r.max_speed)?;
        self.scalar("solver/step/particles", model.swarm().len() as f64)?;
        self.scalar("solver/step/added", r.population.added as f64)?;
        self.scalar("solver/step/removed", r.population.removed as f64)?;
        self.scalar("solver/step/over_jaumann_bound", r.over_jaumann_bound as f64)?;
        Ok(())
    }

    fn log_particles(&mut self, model: &Model, colouring: &Colouring) -> Result<(), RecordError> {
        // Colour the whole swarm so the range is the one the window shows,
        // then keep the subset.
        colouring.apply(model, &mut self.values, &mut self.colours);
        yield_classes(model, &mut self.classes);
        let n = model.swarm().len();
        let stride = match self.options.max_particles {
            Some(m) if m < n => n.div_ceil(m),
            _ => 1,
        };
        let s = &model.swarm();
        let positions: Vec<[f32; 2]> = (0..n).step_by(stride).map(|p| [s.x[p] as f32, s.z[p] as f32]).collect();
        let colours: Vec<Rgba32> = self
            .colours
            .iter()
            .step_by(stride)
            .map(|c| Rgba32::from_unmultiplied_rgba(c[0], c[1], c[2], c[3]))
            .collect();
        let classes: Vec<u16> = self.classes.iter().copied().step_by(stride).collect();
        // A disc of about the area each logged particle stands for.
        let area = model.mesh().width() * model.mesh().height() / positions.len().max(1) as f64;
        let radius = 0.5 * area.sqrt() as f32;
        self.log(
            "model/particles",
            &rerun::Points2D::new(positions)
                .with_colors(colours)
                .with_class_ids(classes)
                .with_radii([radius]),
        )
    }

    fn log_mesh(&self, model: &Model) -> Result<(), RecordError> {
        let m = &model.mesh();
        let [x0, x1] = m.x_range();
        let [z0, z1] = m.z_range();
        let (x0, x1, z0, z1) = (x0 as f32, x1 as f32, z0 as f32, z1 as f32);
        let width = (0.002 * m.width().max(m.height())) as f32;
        self.log(
            "model/mesh/outline",
            &rerun::LineStrips2D::new([[[x0, z0], [x1, z0], [x1, z1], [x0, z1], [x0, z0]]])
                .with_radii([width])
                .with_colors([Rgba32::from_rgb(200, 200, 200)]),
        )?;
        if self.options.grid {
            let strips =
                m.xs.iter()
                    .map(|&x| [[x as f32, z0], [x as f32, z1]])
                    .chain(m.zs.iter().map(|&z| [[x0, z as f32], [x1, z as f32]]));
            self.log(
                "model/mesh/grid",
                &rerun::LineStrips2D::new(strips)
                    .with_radii([0.5 * width])
                    .with_colors([Rgba32::from_unmultiplied_rgba(160, 160, 160, 90)]),
            )?;
        }
        Ok(())
    }

    fn log_velocity(&self, model: &Model) -> Result<(), RecordError> {
        let m = &model.mesh();
        let v = &model.solution().velocity;
        if v.len() < 2 * m.n_nodes() {
            return Ok(());
        }
        // Node strides giving at most `arrows` arrows along the longer side
        // and square-ish spacing.
        let per_side = self.options.arrows.max(2);
        let step = (m.nx.max(m.nz) + 1).div_ceil(per_side).max(1);
        let mut origins = Vec::new();
        let mut vectors = Vec::new();
        let mut vmax = 0.0f64;
        for j in (0..=m.nz).step_by(step) {
            for i in (0..=m.nx).step_by(step) {
                let n = m.node(i, j);
                let (vx, vz) = (v[2 * n], v[2 * n + 1]);
                if vx.is_finite() && vz.is_finite() {
                    vmax = vmax.max(vx.hypot(vz));
                    origins.push([m.xs[i] as f32, m.zs[j] as f32]);
                    vectors.push((vx, vz));
                }
            }
        }
        // Arrows are drawn in model lengths: scale the fastest one to the
        // arrow spacing (the scale changes from step to step; the speed is
        // in solver/step/max_speed).
        let spacing = (m.width() / m.nx as f64).max(m.height() / m.nz as f64) * step as f64;
        let scale = if vmax > 0.0 { 0.9 * spacing / vmax } else { 0.0 };
        let vectors: Vec<[f32; 2]> = vectors
            .into_iter()
            .map(|(vx, vz)| [(vx * scale) as f32, (vz * scale) as f32])
            .collect();
        self.log(
            "model/velocity",
            &rerun::Arrows2D::from_vectors(vectors)
                .with_origins(origins)
                .with_radii([(0.05 * spacing) as f32])
                .with_colors([Rgba32::from_rgb(255, 255, 255)]),
        )
    }
}

impl Recorder {
    /// The nodal temperature, where the scene has one: a point per node
    /// coloured over [`crate::thermal::Thermal::limits`], carrying its value.
    fn log_temperature(&self, model: &Model) -> Result<(), RecordError> {
        let Some(t) = model.thermal() else {
            return Ok(());
        };
        let m = &model.mesh();
        let values = t.temperature();
        let (lo, hi) = t.limits();
        let nodes = (0..=m.nz).flat_map(|j| (0..=m.nx).map(move |i| (i, j)));
        let mut positions = Vec::with_capacity(m.n_nodes());
        let mut colours = Vec::with_capacity(m.n_nodes());
        let mut temps = Vec::with_capacity(m.n_nodes());
        for (i, j) in nodes {
            let v = values.get(m.node(i, j)).copied().unwrap_or(f64::NAN);
            positions.push([m.xs[i] as f32, m.zs[j] as f32]);
            let s = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
            let [r, g, b] = ColourMap::Plasma.rgb(if s.is_finite() { s.clamp(0.0, 1.0) } else { 0.0 });
            colours.push(Rgba32::from_rgb(r, g, b));
            temps.push(v);
        }
        // Discs a little wider than the node spacing, so they tile the box.
        let h = (m.width() / m.nx.max(1) as f64).max(m.height() / m.nz.max(1) as f64);
        self.log(
            "temperature",
            &rerun::Points2D::new(positions)
                .with_colors(colours)
                .with_radii([(0.6 * h) as f32]),
        )?;
        self.log(
            "temperature",
            &rerun::AnyValues::default().with_component::<rerun::components::Scalar>("temperature", temps),
        )
    }
}

/// Logs the steps [`RecordOptions::every`] selects, coloured by the options.
impl StepSink for Recorder {
    fn write(&mut self, model: &Model, report: &StepReport) -> crate::Result<()> {
        Ok(self.log_step(model, report)?)
    }

    fn edit(&mut self, model: &Model, what: &str) -> crate::Result<()> {
        Ok(self.log_edit(model, what)?)
    }

    fn finish(&mut self) -> crate::Result<()> {
        Ok(self.flush()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_time_fits_a_duration_timeline() {
        assert_eq!(time_scale_for(None), 1.0);
        assert_eq!(time_scale_for(Some(50e3)), 1.0);
        // 1 Gyr in years would overflow nanosecond durations once past 9.2e9.
        let s = time_scale_for(Some(3.2e16));
        assert_eq!(s, 1e8);
        assert!(3.2e16 / s <= MAX_TIMELINE_SECONDS);
    }

    #[test]
    fn probe_names_are_one_path_part() {
        let p = probe_path("σ_xx at a/b", "value");
        assert_eq!(p.len(), 3);
    }
}
