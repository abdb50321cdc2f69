//! A `--checkpoint-dir` folder holds one run's checkpoints: the run that
//! writes to it locks it, and refuses, before its first step, files there
//! that it would write over but that are not its own.
//!
//! A run's own checkpoint of step N is one written from the same scene
//! text (file and `--set` overrides, as run) with the same `--until`: the
//! steps are exact (a resumed run takes the steps the whole run would have
//! taken), so such a file holds the state this run reaches at step N, and
//! writing it again changes nothing. Any other file under the name of a
//! step after the run's start (another scene's checkpoint, one of a resume
//! with other `--set` values, a CSV named like a checkpoint) is refused
//! unless the run is told to `--overwrite`, which deletes those files
//! first. Files of the steps up to the start are never written by the run
//! and are left as they are.

use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;

use serde::Deserialize;

use super::{EXTENSION, MAX_META_BYTES, RunInfo};
use crate::error::{Error, Result};

/// The lock file in the folder: held (`flock`) by the run that writes
/// there, and released by the system when that process ends, however it
/// ends, so a killed run leaves no stale lock, only this empty-ish file.
pub const LOCK_NAME: &str = ".vepic-checkpoints.lock";

/// How a run claims its checkpoint folder.
#[derive(Clone, Copy, Debug, Default)]
pub struct Claim<'a> {
    /// The step the run starts from (0, or the resumed checkpoint's): it
    /// writes only later steps.
    pub start_step: u64,
    /// Delete the folder's files under the names of later steps that are
    /// not this run's checkpoints, instead of refusing them.
    pub overwrite: bool,
    /// The run's other output files (`--csv`, …, each with its flag), none
    /// of which may be named like a checkpoint in the folder.
    pub outputs: &'a [(&'a str, &'a Path)],
    /// No summary of the checkpoints written (the note of files deleted by
    /// `overwrite` is printed all the same).
    pub quiet: bool,
}

/// The folder's lock, held while the run writes there.
#[derive(Debug)]
pub struct FolderLock {
    _file: Option<File>,
}

/// The step of a checkpoint file name (`checkpoint_000120.npz` → 120).
pub fn step_of_name(name: &str) -> Option<u64> {
    let digits = name
        .strip_prefix("checkpoint_")?
        .strip_suffix(&format!(".{EXTENSION}"))?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Locks `dir` (made and checked already) for this run and checks its
/// files against the run ([`Claim`]); see the module docs.
pub fn claim(dir: &Path, run: &RunInfo, c: Claim) -> Result<FolderLock> {
    check_outputs(dir, c.outputs)?;
    let lock = lock(dir)?;
    let mut foreign = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(step) = step_of_name(&name) else {
            continue;
        };
        if step <= c.start_step {
            continue;
        }
        let path = entry.path();
        if let Err(why) = same_run(&path, step, run) {
            foreign.push((path, why));
        }
    }
    foreign.sort();
    if foreign.is_empty() {
        return Ok(lock);
    }
    if !c.overwrite {
        let (path, why) = &foreign[0];
        let more = match foreign.len() {
            1 => String::new(),
            n => format!(" (and {} more such files)", n - 1),
        };
        return Err(Error::Output {
            path: path.clone(),
            message: format!(
                "--checkpoint-dir holds a file the run would write over that is not one of its own checkpoints: \
                 {why}{more}; give another --checkpoint-dir, or --overwrite to delete them"
            ),
        });
    }
    for (path, _) in &foreign {
        std::fs::remove_file(path).map_err(|source| Error::Create {
            path: path.clone(),
            source,
        })?;
    }
    crate::note!(
        "vepic: --overwrite: deleted {} file{} of another run from {}",
        foreign.len(),
        if foreign.len() == 1 { "" } else { "s" },
        dir.display()
    );
    Ok(lock)
}

/// Refuses an output file named like a checkpoint (or a checkpoint's
/// temporary file) in the folder: a checkpoint's rename would replace it.
fn check_outputs(dir: &Path, outputs: &[(&str, &Path)]) -> Result<()> {
    let Ok(dir_c) = std::fs::canonicalize(dir) else {
        return Ok(());
    };
    for (flag, path) in outputs {
        let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            continue;
        };
        let parent = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let inside = std::fs::canonicalize(parent).is_ok_and(|p| p == dir_c);
        let temporary = name.starts_with(".checkpoint_") && name.ends_with(".tmp");
        if inside && (step_of_name(&name).is_some() || temporary || name == LOCK_NAME) {
            return Err(Error::Output {
                path: path.to_path_buf(),
                message: format!(
                    "{flag} names a file in --checkpoint-dir under a checkpoint's name; a checkpoint would replace it"
                ),
            });
        }
    }
    Ok(())
}

/// Takes the folder's lock, or refuses: another run holds it.
fn lock(dir: &Path) -> Result<FolderLock> {
    let path = dir.join(LOCK_NAME);
    let create = |source| Error::Create {
        path: path.clone(),
        source,
    };
    let mut file = File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(create)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            let who = if holder.is_empty() {
                "another vepic run".to_string()
            } else {
                format!("another vepic run (process {holder})")
            };
            return Err(Error::Output {
                path: dir.to_path_buf(),
                message: format!(
                    "{who} is writing checkpoints to this --checkpoint-dir; give another folder, or wait until that run ends"
                ),
            });
        }
        Err(std::fs::TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
            // A file system without locks: the run goes on unguarded.
            crate::note!(
                "warning: {}: this file system cannot lock the folder, so another run could write there too",
                dir.display()
            );
            return Ok(FolderLock { _file: None });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(create(e)),
    }
    // Which process holds it, for the message of a run refused meanwhile.
    let _ = file.set_len(0).and_then(|()| writeln!(file, "{}", std::process::id()));
    Ok(FolderLock { _file: Some(file) })
}

/// What of a checkpoint's `meta.toml` says which run wrote it.
#[derive(Deserialize)]
struct RunOfFile {
    scene_text: String,
    until: Option<f64>,
    step: u64,
}

/// Whether `path`, named as the checkpoint of `step`, is one of this run's
/// (read without opening anything but a regular file); else why not.
fn same_run(path: &Path, step: u64, run: &RunInfo) -> std::result::Result<(), String> {
    let kind = std::fs::symlink_metadata(path).map_err(|e| format!("it cannot be read ({e})"))?;
    if !kind.is_file() {
        return Err("it is not a regular file".into());
    }
    let file = File::open(path).map_err(|e| format!("it cannot be read ({e})"))?;
    let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file))
        .map_err(|_| "it is not a checkpoint (not a .npz archive)".to_string())?;
    let mut meta = zip
        .by_name("meta.toml")
        .map_err(|_| "it is not a checkpoint (no meta.toml)".to_string())?;
    let mut text = String::new();
    (&mut meta)
        .take(MAX_META_BYTES)
        .read_to_string(&mut text)
        .map_err(|_| "it is not a readable checkpoint".to_string())?;
    let other: RunOfFile = toml::from_str(&text).map_err(|_| "it is not a readable checkpoint".to_string())?;
    if other.step != step {
        return Err(format!("it holds step {} under the name of step {step}", other.step));
    }
    if other.scene_text != run.scene_text {
        return Err("it is a checkpoint of another scene or other --set values".into());
    }
    if other.until.map(f64::to_bits) != run.until.map(f64::to_bits) {
        return Err("it is a checkpoint of a run with another --until".into());
    }
    Ok(())
}
