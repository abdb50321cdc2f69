//! Writing: a checkpoint to a file (safely, under a temporary name), and the
//! sink that writes one every N steps of a run.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::Model;
use crate::error::{Error, Result};
use crate::model::StepReport;
use crate::output::StepSink;

use super::npy::{Elem, npy};
use super::{Checkpoint, Claim, FolderLock, RunInfo, check_dir, file_name, folder, history_columns};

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
