//! Checkpoints: the whole state of a running model in one file, from which
//! `vepic run --resume FILE` continues the run exactly (bit for bit the
//! steps the uninterrupted run would have taken).
//!
//! Format: a NumPy `.npz` archive (a zip of `.npy` arrays, stored
//! uncompressed), which `numpy.load` reads as a dictionary of arrays:
//!
//! ```text
//!   meta.toml                      format, vepic version, scene text as run, scalars
//!   mesh/xs, mesh/zs               node-line coordinates (the box is their ends)
//!   particles/x, z, material, weight, element, xi, eta
//!   particles/tau_xx, tau_xz, spin, pressure, plastic_strain, plastic_fraction
//!                                  (the history columns the scene models)
//!   cells/cell_start               particles of element e: cell_start[e] .. cell_start[e + 1]
//!   solution/velocity, pressure    the last solve (2 per node, 1 per element)
//!   previous_solution/velocity, pressure
//!   state/yield_scale, topography, velocity_history, steady_last
//!   state/topography_previous      the free surface at the last step's start
//!                                  (its step in meta.toml)
//!   state/pressure_history         the last solves' element pressures, one after
//!                                  another (their times in meta.toml)
//!   solver/factored_matrix         the matrix the solver's factor is of (lower
//!                                  triangle; empty before the first solve)
//!   tracers/x, z, inside
//!   nodes/temperature              (scenes with temperature)
//! ```
//!
//! Every zip entry carries the CRC-32 of its bytes, checked when it is
//! read, so a damaged file is refused; a file is written under a temporary
//! name in the same folder, flushed to disk and renamed, so a killed run
//! leaves either the previous checkpoints or the new one complete.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Model;
use crate::error::{Error, Result};
use crate::model::StepReport;
use crate::output::StepSink;
use crate::probe::Tracer;
use crate::stokes::{FactorState, PressureHistory, StokesSolution};
use crate::swarm::{History, Swarm};

pub mod folder;
pub mod resume;

pub use folder::{Claim, FolderLock};

/// Version of the layout above (a reader refuses another).
pub const FORMAT: u32 = 5;
/// The vepic version that writes (a reader refuses a file of another).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// File-name extension of a checkpoint.
pub const EXTENSION: &str = "npz";

/// The model's state that a step carries to the next (everything else the
/// model holds is the scene's or rebuilt from these:
/// [`crate::Model::checkpoint_state`] lists which is which).
#[derive(Clone, Debug)]
pub struct ModelState {
    /// Node-line coordinates (the walls move).
    pub xs: Vec<f64>,
    pub zs: Vec<f64>,
    pub swarm: Swarm,
    /// Each particle's yield scale of the last nonlinear loop (empty without yield).
    pub yield_scale: Vec<f64>,
    pub solution: StokesSolution,
    /// Empty before the first step of a scene with yield.
    pub previous_solution: StokesSolution,
    pub time: f64,
    pub step_count: u64,
    pub last_max_speed: f64,
    pub stabilization_dt: f64,
    /// Time and nodal velocity of the last solve, for the advection's extrapolation.
    pub velocity_history: Option<(f64, Vec<f64>)>,
    /// The last solves' pressures, for the pressure iteration's start.
    pub pressure_history: PressureHistory,
    pub topography: Vec<f64>,
    /// The last step's length and the topography at its start (the free
    /// surface's BDF2 step).
    pub topography_previous: Option<(f64, Vec<f64>)>,
    pub tracers: Vec<Tracer>,
    /// Nodal temperature (None: no temperature).
    pub temperature: Option<Vec<f64>>,
    pub steady_steps: usize,
    pub steady_last: Vec<f64>,
    /// The output time `steady_last` holds at (None: no reading yet).
    pub steady_last_time: Option<f64>,
    /// The solver's largest element velocity gradient so far (its divergence scale).
    pub rate_reference: f64,
    /// The matrix the solver's factor is of, which preconditions the next
    /// changed matrices (`stokes::FactorReuse`), and the rest of the
    /// solver's reuse state (its back-off after CG failures, its energy scale).
    pub factored_matrix: Vec<f64>,
    pub factor_state: FactorState,
}

/// What a checkpoint says about itself and the run (`meta.toml`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Meta {
    pub format: u32,
    pub version: String,
    /// The scene file of the run (for messages; the text below is what counts).
    pub scene_path: PathBuf,
    /// The scene text as run: the file with the `--set` overrides applied.
    pub scene_text: String,
    /// The `--set` overrides of the run (and of the runs it resumed).
    pub overrides: Vec<String>,
    /// The run's `--until`, which a resumed run keeps unless given another.
    pub until: Option<f64>,
    pub step: u64,
    pub time: f64,
    pub last_max_speed: f64,
    pub stabilization_dt: f64,
    pub rate_reference: f64,
    pub factor_state: FactorState,
    pub steady_steps: u64,
    /// The output time of `state/steady_last` (absent in older files: the
    /// steady-state count then starts again from the next step).
    #[serde(default)]
    pub steady_last_time: Option<f64>,
    pub velocity_history_time: Option<f64>,
    /// Model times of the points of `state/pressure_history`.
    #[serde(default)]
    pub pressure_history_times: Vec<f64>,
    /// The step of `state/topography_previous`.
    #[serde(default)]
    pub topography_previous_dt: Option<f64>,
}

/// A checkpoint: its metadata and the model state.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub meta: Meta,
    pub state: ModelState,
}

/// The file name of the checkpoint after `step`.
pub fn file_name(step: u64) -> String {
    format!("checkpoint_{step:06}.{EXTENSION}")
}

/// An element type of the arrays (little-endian, as NumPy's descr says).
trait Elem: Copy {
    const DESCR: &'static str;
    const SIZE: usize;
    fn put(self, out: &mut Vec<u8>);
    fn get(b: &[u8]) -> Self;
}

macro_rules! elem {
    ($t:ty, $descr:literal) => {
        impl Elem for $t {
            const DESCR: &'static str = $descr;
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("element size"))
            }
        }
    };
}
elem!(f64, "<f8");
elem!(u64, "<u8");
elem!(u32, "<u4");
elem!(u16, "<u2");
elem!(u8, "|u1");

const NPY_MAGIC: &[u8] = b"\x93NUMPY\x01\x00";

/// A one-dimensional `.npy` file (format 1.0, header padded to 64 bytes).
fn npy<T: Elem>(data: &[T]) -> Vec<u8> {
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({},), }}",
        T::DESCR,
        data.len()
    )
    .into_bytes();
    let unpadded = NPY_MAGIC.len() + 2 + header.len() + 1;
    header.resize(header.len() + (64 - unpadded % 64) % 64, b' ');
    header.push(b'\n');
    let mut out = Vec::with_capacity(NPY_MAGIC.len() + 2 + header.len() + data.len() * T::SIZE);
    out.extend_from_slice(NPY_MAGIC);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    for &v in data {
        v.put(&mut out);
    }
    out
}

/// The array of a `.npy` file written by [`npy`] (its element type and one dimension).
fn parse_npy<T: Elem>(bytes: &[u8]) -> std::result::Result<Vec<T>, String> {
    let bad = |why: &str| Err(format!("not a one-dimensional {} array: {why}", T::DESCR));
    if bytes.len() < 10 || &bytes[..8] != NPY_MAGIC {
        return bad("no .npy 1.0 header");
    }
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let Some(header) = bytes.get(10..10 + len).and_then(|h| std::str::from_utf8(h).ok()) else {
        return bad("a damaged header");
    };
    if !header.contains(&format!("'descr': '{}'", T::DESCR)) || !header.contains("'fortran_order': False") {
        return bad("another element type or order");
    }
    let n = header
        .split_once("'shape': (")
        .and_then(|(_, rest)| rest.split_once(",)"))
        .and_then(|(n, _)| n.trim().parse::<usize>().ok());
    let Some(n) = n else {
        return bad("another shape");
    };
    let data = &bytes[10 + len..];
    if data.len() != n * T::SIZE {
        return bad("the data does not match its shape");
    }
    Ok(data.chunks_exact(T::SIZE).map(T::get).collect())
}

/// The zip entries of a checkpoint.
struct Entries(Vec<(String, Vec<u8>)>);

impl Entries {
    fn add<T: Elem>(&mut self, name: &str, data: &[T]) {
        self.0.push((format!("{name}.npy"), npy(data)));
    }
}

/// A writer that fails once: its first error is returned, and every later
/// write or seek does nothing but move a position of its own (so that a
/// [`zip::ZipWriter`] dropped after an error finishes into nothing rather
/// than printing that it could not). It starts at position 0 of an empty
/// file.
struct FirstError<W> {
    inner: W,
    failed: Option<std::io::ErrorKind>,
    /// The position, and the end, of what was written (or would have been).
    pos: u64,
    end: u64,
}

impl<W> FirstError<W> {
    fn new(inner: W) -> Self {
        FirstError {
            inner,
            failed: None,
            pos: 0,
            end: 0,
        }
    }

    /// The writer, or the error it failed with (should one have been lost).
    fn into_inner(self) -> std::io::Result<W> {
        match self.failed {
            None => Ok(self.inner),
            Some(kind) => Err(std::io::Error::from(kind)),
        }
    }

    fn advance(&mut self, n: usize) {
        self.pos += n as u64;
        self.end = self.end.max(self.pos);
    }
}

impl<W: Write> Write for FirstError<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.failed.is_none() {
            match self.inner.write(buf) {
                Ok(n) => {
                    self.advance(n);
                    return Ok(n);
                }
                Err(e) => {
                    self.failed = Some(e.kind());
                    return Err(e);
                }
            }
        }
        self.advance(buf.len());
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.failed.is_none()
            && let Err(e) = self.inner.flush()
        {
            self.failed = Some(e.kind());
            return Err(e);
        }
        Ok(())
    }
}

impl<W: std::io::Seek> std::io::Seek for FirstError<W> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        if self.failed.is_none() {
            match self.inner.seek(to) {
                Ok(p) => {
                    self.pos = p;
                    self.end = self.end.max(p);
                    return Ok(p);
                }
                Err(e) => {
                    self.failed = Some(e.kind());
                    return Err(e);
                }
            }
        }
        let from = |base: u64, d: i64| base.saturating_add_signed(d);
        self.pos = match to {
            std::io::SeekFrom::Start(p) => p,
            std::io::SeekFrom::Current(d) => from(self.pos, d),
            std::io::SeekFrom::End(d) => from(self.end, d),
        };
        self.end = self.end.max(self.pos);
        Ok(self.pos)
    }
}

impl Checkpoint {
    /// Writes the checkpoint to `path` safely: to a temporary file in the
    /// same folder, flushed to disk, then renamed over `path`. Returns the
    /// file's size in bytes.
    pub fn write(&self, path: &Path) -> Result<u64> {
        let io = |source: std::io::Error| Error::Write {
            path: path.to_path_buf(),
            source,
        };
        let zip_err = |e: zip::result::ZipError| io(std::io::Error::other(e));
        let s = &self.state;
        let mut e = Entries(Vec::new());
        let meta = toml::to_string(&self.meta).map_err(|m| io(std::io::Error::other(m)))?;
        e.0.push(("meta.toml".into(), meta.into_bytes()));
        e.add("mesh/xs", &s.xs);
        e.add("mesh/zs", &s.zs);
        let w = &s.swarm;
        for (name, col) in [
            ("x", &w.x),
            ("z", &w.z),
            ("weight", &w.weight),
            ("xi", &w.xi),
            ("eta", &w.eta),
        ] {
            e.add(&format!("particles/{name}"), col);
        }
        e.add("particles/material", &w.material);
        e.add("particles/element", &w.element);
        for (name, col) in history_columns(&w.history) {
            if !col.is_empty() {
                e.add(&format!("particles/{name}"), col);
            }
        }
        let cell_start: Vec<u64> = w.cell_start.iter().map(|&c| c as u64).collect();
        e.add("cells/cell_start", &cell_start);
        e.add("solution/velocity", &s.solution.velocity);
        e.add("solution/pressure", &s.solution.pressure);
        e.add("previous_solution/velocity", &s.previous_solution.velocity);
        e.add("previous_solution/pressure", &s.previous_solution.pressure);
        e.add("state/yield_scale", &s.yield_scale);
        e.add("state/topography", &s.topography);
        if let Some((_, h)) = &s.topography_previous {
            e.add("state/topography_previous", h);
        }
        e.add("state/steady_last", &s.steady_last);
        if let Some((_, v)) = &s.velocity_history {
            e.add("state/velocity_history", v);
        }
        if !s.pressure_history.points.is_empty() {
            let values: Vec<f64> = s
                .pressure_history
                .points
                .iter()
                .flat_map(|(_, p)| p.iter().copied())
                .collect();
            e.add("state/pressure_history", &values);
        }
        let tx: Vec<f64> = s.tracers.iter().map(|t| t.x).collect();
        let tz: Vec<f64> = s.tracers.iter().map(|t| t.z).collect();
        let inside: Vec<u8> = s.tracers.iter().map(|t| u8::from(t.inside)).collect();
        e.add("tracers/x", &tx);
        e.add("tracers/z", &tz);
        e.add("tracers/inside", &inside);
        if let Some(t) = &s.temperature {
            e.add("nodes/temperature", t);
        }
        e.add("solver/factored_matrix", &s.factored_matrix);

        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        let written = (|| -> Result<u64> {
            let file = std::fs::File::create(&tmp).map_err(|source| Error::Create {
                path: tmp.clone(),
                source,
            })?;
            // The writer keeps its first error: after it, the zip is
            // dropped unfinished, and its drop's attempt to finish writes
            // nowhere instead of printing its own message.
            let mut zip = zip::ZipWriter::new(FirstError::new(std::io::BufWriter::with_capacity(1 << 20, file)));
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored)
                .large_file(e.0.iter().any(|(_, b)| b.len() as u64 >= u32::MAX as u64))
                .with_alignment(64);
            for (name, bytes) in &e.0 {
                zip.start_file(name.as_str(), options).map_err(zip_err)?;
                zip.write_all(bytes).map_err(io)?;
            }
            let file = zip
                .finish()
                .map_err(zip_err)?
                .into_inner()
                .map_err(io)?
                .into_inner()
                .map_err(|e| io(e.into_error()))?;
            file.sync_all().map_err(io)?;
            let size = file.metadata().map_err(io)?.len();
            drop(file);
            std::fs::rename(&tmp, path).map_err(io)?;
            // The rename itself reaches the disk with the folder.
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
            Ok(size)
        })();
        if written.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        written
    }

    /// Reads a checkpoint; a file that is not one, is damaged (truncated,
    /// a checksum that does not match) or was written by another vepic
    /// version or format is refused with a message that says so (bad
    /// input, exit status 2).
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let refuse = |message: String| Error::Output {
            path: path.to_path_buf(),
            message,
        };
        // Only a regular file: a FIFO would block the open (and a device
        // or a folder is no checkpoint).
        let kind = std::fs::metadata(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !kind.is_file() {
            return Err(refuse(format!(
                "not a regular file ({}): a checkpoint is a .{EXTENSION} file written by `vepic run --checkpoint-every`",
                file_kind(&kind)
            )));
        }
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut zip = zip::ZipArchive::new(std::io::BufReader::with_capacity(1 << 20, file)).map_err(|e| {
            refuse(format!(
                "not a readable vepic checkpoint (a .{EXTENSION} archive): truncated or another kind of file ({e})"
            ))
        })?;
        // The archive's index keeps one entry per name: a name twice would
        // leave one of them unread.
        if zip.has_duplicate_names() {
            return Err(refuse(
                "not a vepic checkpoint, or a damaged one: an entry's name appears twice in the archive".into(),
            ));
        }
        // Every entry read to its end, so every CRC-32 is checked.
        let mut entries = std::collections::HashMap::new();
        for k in 0..zip.len() {
            let mut f = zip
                .by_index(k)
                .map_err(|e| refuse(format!("damaged checkpoint: entry {k} does not read ({e})")))?;
            let name = f
                .name()
                .map_err(|e| refuse(format!("damaged checkpoint: entry {k} has no readable name ({e})")))?
                .into_owned();
            // meta.toml is read up to its cap (the scene it holds is capped
            // as a scene file is), whatever size the archive claims for it.
            let cap = if name == "meta.toml" { MAX_META_BYTES } else { u64::MAX };
            let mut bytes = Vec::with_capacity(f.size().min(cap) as usize);
            (&mut f)
                .take(cap.saturating_add(1))
                .read_to_end(&mut bytes)
                .map_err(|e| refuse(format!("damaged checkpoint: `{name}` does not read back ({e})")))?;
            if bytes.len() as u64 > cap {
                return Err(refuse(format!(
                    "not a vepic checkpoint, or a damaged one: `{name}` is larger than {} MiB",
                    cap >> 20
                )));
            }
            if entries.insert(name.clone(), bytes).is_some() {
                return Err(refuse(format!(
                    "not a vepic checkpoint, or a damaged one: the entry `{name}` appears twice"
                )));
            }
        }
        let Some(meta_text) = entries.get("meta.toml") else {
            return Err(refuse("not a vepic checkpoint: the archive has no meta.toml".into()));
        };
        let mut unknown: Vec<&String> = entries.keys().filter(|n| !is_entry_name(n)).collect();
        unknown.sort();
        if let Some(name) = unknown.first() {
            return Err(refuse(format!(
                "not a vepic checkpoint, or a damaged one: it has an unknown entry `{name}`"
            )));
        }
        let meta_text =
            std::str::from_utf8(meta_text).map_err(|_| refuse("damaged checkpoint: meta.toml is not text".into()))?;
        // The format and version first: a file of another format says so,
        // rather than failing on a field its format did not have.
        #[derive(Deserialize)]
        struct Header {
            format: u32,
            version: String,
        }
        if let Ok(h) = toml::from_str::<Header>(meta_text)
            && (h.format != FORMAT || h.version != VERSION)
        {
            return Err(refuse(format!(
                "written by vepic {} (checkpoint format {}); this is vepic {VERSION} (format {FORMAT}), which resumes only its own checkpoints",
                h.version, h.format
            )));
        }
        let meta: Meta = toml::from_str(meta_text).map_err(|e| {
            refuse(format!(
                "not a vepic checkpoint, or a damaged one: meta.toml: {}",
                e.message()
            ))
        })?;
        let opt = |name: &str| -> Result<Option<&[u8]>> { Ok(entries.get(&format!("{name}.npy")).map(Vec::as_slice)) };
        let need = |name: &str| -> Result<&[u8]> {
            opt(name)?.ok_or_else(|| refuse(format!("not a vepic checkpoint, or a damaged one: it has no `{name}`")))
        };
        let typed = |name: &str, bytes: &[u8]| -> Result<Vec<f64>> {
            parse_npy::<f64>(bytes).map_err(|why| refuse(format!("damaged checkpoint: `{name}` is {why}")))
        };
        fn parse_as<T: Elem>(path: &Path, name: &str, bytes: &[u8]) -> Result<Vec<T>> {
            parse_npy::<T>(bytes).map_err(|why| Error::Output {
                path: path.to_path_buf(),
                message: format!("damaged checkpoint: `{name}` is {why}"),
            })
        }
        let f64s = |name: &str| -> Result<Vec<f64>> { typed(name, need(name)?) };
        let opt_f64s = |name: &str| -> Result<Option<Vec<f64>>> { opt(name)?.map(|b| typed(name, b)).transpose() };
        let mut history = History::default();
        for (name, col) in history_columns_mut(&mut history) {
            *col = opt_f64s(&format!("particles/{name}"))?.unwrap_or_default();
        }
        let swarm = Swarm {
            x: f64s("particles/x")?,
            z: f64s("particles/z")?,
            material: parse_as::<u16>(path, "particles/material", need("particles/material")?)?,
            weight: f64s("particles/weight")?,
            element: parse_as::<u32>(path, "particles/element", need("particles/element")?)?,
            xi: f64s("particles/xi")?,
            eta: f64s("particles/eta")?,
            history,
            cell_start: parse_as::<u64>(path, "cells/cell_start", need("cells/cell_start")?)?
                .into_iter()
                .map(|c| c as usize)
                .collect(),
            scratch: Default::default(),
        };
        let tx = f64s("tracers/x")?;
        let tz = f64s("tracers/z")?;
        let inside = parse_as::<u8>(path, "tracers/inside", need("tracers/inside")?)?;
        if tz.len() != tx.len() || inside.len() != tx.len() {
            return Err(refuse("damaged checkpoint: the tracer columns differ in length".into()));
        }
        let tracers = (0..tx.len())
            .map(|k| Tracer {
                x: tx[k],
                z: tz[k],
                inside: inside[k] != 0,
            })
            .collect();
        let velocity_history = match (meta.velocity_history_time, opt_f64s("state/velocity_history")?) {
            (Some(t), Some(v)) => Some((t, v)),
            (None, None) => None,
            _ => {
                return Err(refuse(
                    "damaged checkpoint: the velocity history lacks its time or values".into(),
                ));
            }
        };
        let topography_previous = match (meta.topography_previous_dt, opt_f64s("state/topography_previous")?) {
            (Some(dt), Some(h)) => Some((dt, h)),
            (None, None) => None,
            _ => {
                return Err(refuse(
                    "damaged checkpoint: the previous topography lacks its step or values".into(),
                ));
            }
        };
        let pressure_history = {
            let times = &meta.pressure_history_times;
            let values = opt_f64s("state/pressure_history")?.unwrap_or_default();
            if times.is_empty() != values.is_empty() || (!times.is_empty() && values.len() % times.len() != 0) {
                return Err(refuse(
                    "damaged checkpoint: the pressure history's values do not match its times".into(),
                ));
            }
            if times.len() > PressureHistory::POINTS
                || times.iter().any(|t| !t.is_finite())
                || times.windows(2).any(|w| w[1] <= w[0])
            {
                return Err(refuse(format!(
                    "damaged checkpoint: the pressure history's times {times:?} are not at most {} increasing times",
                    PressureHistory::POINTS
                )));
            }
            let per_point = if times.is_empty() {
                0
            } else {
                values.len() / times.len()
            };
            PressureHistory {
                points: times
                    .iter()
                    .zip(values.chunks(per_point.max(1)))
                    .map(|(&t, p)| (t, p.to_vec()))
                    .collect(),
            }
        };
        let state = ModelState {
            xs: f64s("mesh/xs")?,
            zs: f64s("mesh/zs")?,
            swarm,
            yield_scale: f64s("state/yield_scale")?,
            solution: StokesSolution {
                velocity: f64s("solution/velocity")?,
                pressure: f64s("solution/pressure")?,
            },
            previous_solution: StokesSolution {
                velocity: f64s("previous_solution/velocity")?,
                pressure: f64s("previous_solution/pressure")?,
            },
            time: meta.time,
            step_count: meta.step,
            last_max_speed: meta.last_max_speed,
            stabilization_dt: meta.stabilization_dt,
            velocity_history,
            pressure_history,
            topography: f64s("state/topography")?,
            topography_previous,
            tracers,
            temperature: opt_f64s("nodes/temperature")?,
            steady_steps: meta.steady_steps as usize,
            steady_last: f64s("state/steady_last")?,
            steady_last_time: meta.steady_last_time,
            rate_reference: meta.rate_reference,
            factored_matrix: f64s("solver/factored_matrix")?,
            factor_state: meta.factor_state,
        };
        validate(&meta, &state).map_err(|m| refuse(format!("damaged checkpoint: {m}")))?;
        Ok(Checkpoint { meta, state })
    }
}

/// The largest `meta.toml` read: the scene text it holds (at most
/// [`crate::scene::MAX_SCENE_BYTES`], perhaps escaped) and a few scalars.
pub const MAX_META_BYTES: u64 = 2 * crate::scene::MAX_SCENE_BYTES + (1 << 20);

/// The largest step count a checkpoint may hold: 2⁵³, below which every
/// count is exact as a double (a million steps a second would take 285
/// years to reach it).
pub const MAX_STEP: u64 = 1 << 53;

/// Whether `name` is an entry of the layout (module docs).
fn is_entry_name(name: &str) -> bool {
    const NAMES: &[&str] = &[
        "mesh/xs",
        "mesh/zs",
        "particles/x",
        "particles/z",
        "particles/material",
        "particles/weight",
        "particles/element",
        "particles/xi",
        "particles/eta",
        "particles/tau_xx",
        "particles/tau_xz",
        "particles/spin",
        "particles/pressure",
        "particles/plastic_strain",
        "particles/plastic_fraction",
        "cells/cell_start",
        "solution/velocity",
        "solution/pressure",
        "previous_solution/velocity",
        "previous_solution/pressure",
        "state/yield_scale",
        "state/topography",
        "state/steady_last",
        "state/velocity_history",
        "state/pressure_history",
        "state/topography_previous",
        "tracers/x",
        "tracers/z",
        "tracers/inside",
        "nodes/temperature",
        "solver/factored_matrix",
    ];
    name == "meta.toml" || name.strip_suffix(".npy").is_some_and(|n| NAMES.contains(&n))
}

/// What kind of file `m` is, for a message.
fn file_kind(m: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
    }
    if m.is_dir() { "a folder" } else { "not a file" }
}

/// The content checks of a checkpoint that need no scene (those that do are
/// the model's, `Model::restore_state`): every number finite and in its
/// range, the node lines increasing, the particles inside the box. The
/// message names the entry.
fn validate(meta: &Meta, s: &ModelState) -> std::result::Result<(), String> {
    let scalar = |name: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(format!("meta.toml: `{name}` = {v} is not a finite number ≥ 0"))
        }
    };
    scalar("time", meta.time)?;
    scalar("last_max_speed", meta.last_max_speed)?;
    scalar("stabilization_dt", meta.stabilization_dt)?;
    scalar("rate_reference", meta.rate_reference)?;
    scalar("factor_state.energy_reference", meta.factor_state.energy_reference)?;
    if meta.step > MAX_STEP {
        return Err(format!(
            "meta.toml: `step` = {} is beyond any run (at most 2^53)",
            meta.step
        ));
    }
    if let Some(t) = meta.until
        && !(t.is_finite() && t > 0.0)
    {
        return Err(format!("meta.toml: `until` = {t} is not a positive time"));
    }
    if let Some(t) = meta.velocity_history_time
        && !t.is_finite()
    {
        return Err(format!("meta.toml: `velocity_history_time` = {t} is not finite"));
    }
    if let Some(t) = meta.steady_last_time
        && !t.is_finite()
    {
        return Err(format!("meta.toml: `steady_last_time` = {t} is not finite"));
    }
    let finite = |name: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(k) => Err(format!("`{name}` has {} at entry {k}", v[k])),
    };
    let w = &s.swarm;
    let mut arrays: Vec<(String, &[f64])> = vec![
        ("mesh/xs".into(), &s.xs),
        ("mesh/zs".into(), &s.zs),
        ("particles/x".into(), &w.x),
        ("particles/z".into(), &w.z),
        ("particles/weight".into(), &w.weight),
        ("particles/xi".into(), &w.xi),
        ("particles/eta".into(), &w.eta),
        ("solution/velocity".into(), &s.solution.velocity),
        ("solution/pressure".into(), &s.solution.pressure),
        ("previous_solution/velocity".into(), &s.previous_solution.velocity),
        ("previous_solution/pressure".into(), &s.previous_solution.pressure),
        ("state/yield_scale".into(), &s.yield_scale),
        ("state/topography".into(), &s.topography),
        ("state/steady_last".into(), &s.steady_last),
        ("solver/factored_matrix".into(), &s.factored_matrix),
    ];
    for (name, col) in history_columns(&w.history) {
        arrays.push((format!("particles/{name}"), col));
    }
    if let Some((_, v)) = &s.velocity_history {
        arrays.push(("state/velocity_history".into(), v));
    }
    if let Some((dt, h)) = &s.topography_previous {
        if !(dt.is_finite() && *dt > 0.0) {
            return Err(format!(
                "meta.toml: `topography_previous_dt` = {dt} is not a positive step"
            ));
        }
        arrays.push(("state/topography_previous".into(), h));
    }
    for (_, p) in &s.pressure_history.points {
        arrays.push(("state/pressure_history".into(), p));
    }
    if let Some(t) = &s.temperature {
        arrays.push(("nodes/temperature".into(), t));
    }
    for (name, v) in &arrays {
        finite(name, v)?;
    }
    if let Some(k) = s.tracers.iter().position(|t| !(t.x.is_finite() && t.z.is_finite())) {
        return Err(format!("`tracers/x`, `tracers/z`: tracer {k} is not at a finite point"));
    }
    for (name, lines) in [("mesh/xs", &s.xs), ("mesh/zs", &s.zs)] {
        if lines.len() < 2 || lines.windows(2).any(|p| p[1] <= p[0]) {
            return Err(format!("`{name}` is not an increasing sequence of node lines"));
        }
    }
    // The particles of a step's end lie in the box (those that leave it
    // are removed); a millionth of its size allows for rounding on a wall.
    for (name, col, lines) in [("particles/x", &w.x, &s.xs), ("particles/z", &w.z, &s.zs)] {
        let (lo, hi) = (lines[0], lines[lines.len() - 1]);
        let slack = 1e-6 * (hi - lo);
        if let Some(k) = col.iter().position(|&v| v < lo - slack || v > hi + slack) {
            return Err(format!(
                "`{name}`: particle {k} at {} lies outside the box [{lo}, {hi}]",
                col[k]
            ));
        }
    }
    // Local coordinates lie in the reference square [−1, 1]² (with the
    // same rounding slack); an integration weight is a part of its
    // element's area, so never negative and never more than the box's.
    for (name, col) in [("particles/xi", &w.xi), ("particles/eta", &w.eta)] {
        if let Some(k) = col.iter().position(|v| v.abs() > 1.0 + 1e-6) {
            return Err(format!(
                "`{name}`: particle {k} at local coordinate {} lies outside its element's [−1, 1]",
                col[k]
            ));
        }
    }
    let area = (s.xs[s.xs.len() - 1] - s.xs[0]) * (s.zs[s.zs.len() - 1] - s.zs[0]);
    if let Some(k) = w.weight.iter().position(|&v| !(0.0..=area * (1.0 + 1e-6)).contains(&v)) {
        return Err(format!(
            "`particles/weight`: particle {k} has weight {}, outside [0, {area}] (the box's area)",
            w.weight[k]
        ));
    }
    Ok(())
}

fn history_columns(h: &History) -> [(&'static str, &Vec<f64>); 6] {
    [
        ("tau_xx", &h.tau_xx),
        ("tau_xz", &h.tau_xz),
        ("spin", &h.spin),
        ("pressure", &h.pressure),
        ("plastic_strain", &h.plastic_strain),
        ("plastic_fraction", &h.plastic_fraction),
    ]
}

fn history_columns_mut(h: &mut History) -> [(&'static str, &mut Vec<f64>); 6] {
    [
        ("tau_xx", &mut h.tau_xx),
        ("tau_xz", &mut h.tau_xz),
        ("spin", &mut h.spin),
        ("pressure", &mut h.pressure),
        ("plastic_strain", &mut h.plastic_strain),
        ("plastic_fraction", &mut h.plastic_fraction),
    ]
}

/// Checks the `--checkpoint-dir` folder before the first step (made where
/// missing; a file there, or a folder that cannot be written, is bad input).
pub fn check_dir(dir: &Path) -> Result<()> {
    if let Ok(m) = std::fs::metadata(dir)
        && !m.is_dir()
    {
        return Err(Error::Output {
            path: dir.to_path_buf(),
            message: "--checkpoint-dir names an existing file; it must be a folder".into(),
        });
    }
    let create = |source| Error::Create {
        path: dir.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(create)?;
    let probe = dir.join(format!(".vepic-checkpoint-check.{}.tmp", std::process::id()));
    std::fs::File::create(&probe).map_err(create)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// What a run stores besides the model state (the [`Meta`] fields that are
/// not the model's).
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub scene_path: PathBuf,
    pub scene_text: String,
    pub overrides: Vec<String>,
    pub until: Option<f64>,
}

impl Checkpoint {
    /// The checkpoint of a model at a step's end.
    pub fn of(model: &Model, run: &RunInfo) -> Checkpoint {
        let state = model.checkpoint_state();
        let meta = Meta {
            format: FORMAT,
            version: VERSION.to_string(),
            scene_path: run.scene_path.clone(),
            scene_text: run.scene_text.clone(),
            overrides: run.overrides.clone(),
            until: run.until,
            step: state.step_count,
            time: state.time,
            last_max_speed: state.last_max_speed,
            stabilization_dt: state.stabilization_dt,
            rate_reference: state.rate_reference,
            factor_state: state.factor_state,
            steady_steps: state.steady_steps as u64,
            steady_last_time: state.steady_last_time,
            velocity_history_time: state.velocity_history.as_ref().map(|(t, _)| *t),
            pressure_history_times: state.pressure_history.points.iter().map(|(t, _)| *t).collect(),
            topography_previous_dt: state.topography_previous.as_ref().map(|(dt, _)| *dt),
        };
        Checkpoint { meta, state }
    }
}

/// The `run --checkpoint-every N` sink: a checkpoint after every N-th step
/// and after the run's last, `DIR/checkpoint_<step>.npz`.
pub struct CheckpointWriter {
    dir: PathBuf,
    every: u64,
    run: RunInfo,
    quiet: bool,
    written: usize,
    last_bytes: u64,
    seconds: f64,
    /// The step of the last checkpoint written.
    last_step: Option<u64>,
    /// Held until the writer is dropped (the run's end).
    _lock: FolderLock,
}

impl CheckpointWriter {
    /// Checks the folder ([`check_dir`]) and claims it for the run
    /// ([`folder::claim`]: locked, no other run's files where this one
    /// writes) before the first step.
    pub fn create(dir: &Path, every: u64, run: RunInfo, claim: Claim) -> Result<CheckpointWriter> {
        check_dir(dir)?;
        let lock = folder::claim(dir, &run, claim)?;
        let quiet = claim.quiet;
        Ok(CheckpointWriter {
            dir: dir.to_path_buf(),
            every: every.max(1),
            run,
            quiet,
            written: 0,
            last_bytes: 0,
            seconds: 0.0,
            last_step: None,
            _lock: lock,
        })
    }
}

impl CheckpointWriter {
    fn write_now(&mut self, model: &Model) -> Result<()> {
        let step = model.step_count();
        let start = std::time::Instant::now();
        let path = self.dir.join(file_name(step));
        self.last_bytes = Checkpoint::of(model, &self.run).write(&path)?;
        self.seconds += start.elapsed().as_secs_f64();
        self.written += 1;
        self.last_step = Some(step);
        Ok(())
    }
}

impl StepSink for CheckpointWriter {
    fn write(&mut self, model: &Model, _report: &StepReport) -> Result<()> {
        if model.step_count().is_multiple_of(self.every) {
            self.write_now(model)?;
        }
        Ok(())
    }

    /// The run's last step too (its end, or a stop by a signal), so that
    /// it can be continued from there.
    fn last_step(&mut self, model: &Model, _report: &StepReport) -> Result<()> {
        if self.last_step != Some(model.step_count()) {
            self.write_now(model)?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        if !self.quiet && self.written > 0 {
            // A closed or full standard error loses the line, not the run.
            let _ = writeln!(
                std::io::stderr(),
                "checkpoints: {} written to {} ({:.2} MiB each, {:.1} ms per write)",
                self.written,
                self.dir.display(),
                self.last_bytes as f64 / (1 << 20) as f64,
                1e3 * self.seconds / self.written as f64
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trips_and_refuses_other_types() {
        let v = [1.5, -0.0, f64::MIN_POSITIVE, 1e300];
        let bytes = npy(&v);
        assert_eq!(&bytes[..8], NPY_MAGIC);
        // The data start is 64-byte aligned within the .npy (NumPy's rule).
        assert_eq!((bytes.len() - v.len() * 8) % 64, 0);
        let back = parse_npy::<f64>(&bytes).unwrap();
        assert!(back.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(parse_npy::<u32>(&bytes).is_err());
        assert!(parse_npy::<f64>(&bytes[..bytes.len() - 1]).is_err());
        assert_eq!(parse_npy::<u16>(&npy::<u16>(&[])).unwrap(), Vec::<u16>::new());
    }

    /// A zip that is not a checkpoint (a NumPy archive of something else).
    #[test]
    fn a_zip_without_meta_is_refused() {
        let path = std::env::temp_dir().join(format!("vepic-foreign-{}.npz", std::process::id()));
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        zip.start_file("x.npy", zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(&npy(&[1.0f64, 2.0])).unwrap();
        zip.finish().unwrap();
        let err = Checkpoint::read(&path).unwrap_err().to_string();
        let _ = std::fs::remove_file(&path);
        assert!(err.contains("no meta.toml"), "{err}");
    }
}
