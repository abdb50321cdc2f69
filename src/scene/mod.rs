//! Scene files (TOML): geometry, materials, boundary conditions, time
//! control, probes and the analytic solution a scene is compared with.
//!
//! Loading is three steps: overrides (`--set a.b.c=v`) are applied to the
//! document with `toml_edit`, which keeps the layout and so the line numbers
//! (`overrides`); the text is deserialised with unknown fields denied, and
//! every rule of a single field is checked by that field's type as it is
//! read, so `toml` reports its line and column (`file`, `checked`); the cross-field
//! rules are then checked section by section while the [`ModelSpec`] is
//! built (`validate`). Every problem names the file, the line and the
//! dotted field (`locate`). The format is documented in `scenes/README.md`.

mod checked;
mod file;
mod lesson;
mod locate;
mod overrides;
pub mod save;
mod validate;

use std::path::{Path, PathBuf};

use crate::colour::ColourField;
use crate::error::{Error, Result, SceneLocation};
use crate::model::ModelSpec;

pub use lesson::{Lesson, LessonStep, reflow};

pub use file::{
    AnalyticFile, BoundaryFile, ElasticityFile, GeometryFile, MaterialFile, MeshFile, ParticlesFile, PhysicsFile,
    ProbeFile, RegionFile, SceneFile, SideFile, SofteningFile, SolverFile, TimeFile, YieldFile,
};

/// A validated scene: the model specification plus what the outputs need.
#[derive(Clone, Debug)]
pub struct Scene {
    pub path: PathBuf,
    pub title: String,
    pub description: String,
    pub units: String,
    pub time_unit: String,
    pub spec: ModelSpec,
    /// The colour field the scene opens with (`[view] colour`), where it names one.
    pub opening_colour: Option<ColourField>,
    /// Warnings found while validating (shown by `vepic check` and the run log).
    pub warnings: Vec<String>,
    /// The scene text after overrides (what was run).
    pub text: String,
    /// What the scene teaches, with its "try this" steps (`[lesson]`).
    pub lesson: Option<Lesson>,
}

/// Memory the machine can give a run, in bytes (MemAvailable, else 8 GiB).
pub fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(8 << 30)
}

/// Estimated peak memory of a run: particles, mesh fields, the matrix and its
/// Cholesky factor. The factor estimate `nnz(L) ≈ 9 n log2 n` was fitted to
/// faer's AMD factors of these meshes (measured at 64², 128², 256²) with a
/// margin.
pub fn estimated_memory(nx: u64, nz: u64, per_cell: u64) -> u64 {
    let elements = nx.saturating_mul(nz);
    let particles = elements.saturating_mul(per_cell) as f64;
    let dofs = (2 * (nx + 1) * (nz + 1)) as f64;
    let factor = 9.0 * dofs * dofs.max(2.0).log2();
    let bytes = particles * 160.0 + dofs * 18.0 * 12.0 + factor * 8.0 * 1.5 + elements as f64 * (512.0 + 256.0 + 200.0);
    bytes.min(u64::MAX as f64) as u64
}

impl Scene {
    /// Reads, overrides and validates a scene file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene> {
        let text = read_scene_text(path)?;
        Self::from_text(path, &text, overrides)
    }

    /// As [`Scene::load`], from text (`path` is used in messages).
    pub fn from_text(path: &Path, text: &str, overrides: &[String]) -> Result<Scene> {
        let (text, overridden) = overrides::apply_overrides(path, text, overrides)?;
        file::check_tagged_array_lengths(path, &text, &overridden)?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| {
            let at = e.span().map(|s| locate::line_col(&text, s.start)).unzip();
            let field = e.span().and_then(|s| locate::field_at(&text, s.start));
            locate::scene_error(path, &overridden, at, field, e.message().trim().to_string())
        })?;
        let mut v = validate::Validator {
            path,
            text: &text,
            overridden: &overridden,
            warnings: Vec::new(),
        };
        let spec = v.build(&file)?;
        let opening_colour = v.view(&file.view, &spec.materials)?;
        let warnings = v.warnings;
        let lesson = file
            .lesson
            .map(|l| l.validate(&spec.probes, path, &text, &overridden))
            .transpose()?;
        Ok(Scene {
            path: path.to_path_buf(),
            title: file.title,
            description: file.description,
            units: file.units,
            time_unit: file.time_unit,
            spec,
            opening_colour,
            warnings,
            text,
            lesson,
        })
    }
}

/// The largest magnitude a scene's temperatures, heating and the scales
/// derived from them (buoyancy, velocity, the energy equation's rates) may
/// reach: √(f64::MAX) ≈ 1.3e154 rounded down, so that the product of two
/// of them, as the solve and the energy equation form (a velocity that
/// buoyancy makes proportional to T times a temperature gradient), stays a
/// finite double.
pub const MAX_MAGNITUDE: f64 = 1e150;

/// The largest scene file read, in bytes. Scenes are a few kB of TOML;
/// the limit keeps `vepic check /dev/zero` (or a large file named by
/// mistake) from reading until memory runs out.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;

/// Reads a scene file of at most [`MAX_SCENE_BYTES`] (also from a device
/// or a pipe, which have no length to check first).
fn read_scene_text(path: &Path) -> Result<String> {
    use std::io::Read;
    let io = |e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_SCENE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_SCENE_BYTES {
        return Err(Error::Scene {
            location: SceneLocation {
                file: path.to_path_buf(),
                line: None,
                column: None,
                field: None,
            },
            message: format!(
                "the file is larger than {} MiB: not a scene (scenes are a few kB of TOML)",
                MAX_SCENE_BYTES >> 20
            ),
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        let (line, column) = locate::line_col_bytes(e.as_bytes(), e.utf8_error().valid_up_to());
        Error::Scene {
            location: SceneLocation {
                file: path.to_path_buf(),
                line: Some(line),
                column: Some(column),
                field: None,
            },
            message: "the file is not UTF-8 text".into(),
        }
    })
}
