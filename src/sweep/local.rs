//! Running cells: one cell as a `vepic run` child process
//! ([`run_cell`], also what each Slurm task does), and the local executor
//! that keeps `--jobs` of them going ([`run_all`]).

use std::path::Path;
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::{Cell, Plan};

/// The record of a finished cell (`cells/NNNN/cell.toml`): what was run,
/// how it ended. Its presence, for the same run, is what makes the cell
/// finished.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CellRecord {
    pub scene: String,
    /// FNV-1a digest of the scene file's text: an edited scene runs again.
    pub scene_digest: String,
    pub overrides: Vec<String>,
    pub steps: Option<u64>,
    pub until: Option<f64>,
    /// The run's exit status: 0 finished, 1 failed (`message` says why).
    pub exit_code: i32,
    /// The run's last `error:` line (empty for a run that finished).
    pub message: String,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
}

/// The record file of cell `k`.
pub fn record_path(plan: &Plan, k: usize) -> std::path::PathBuf {
    plan.cell_dir(k).join("cell.toml")
}

/// The per-step CSV of cell `k`.
pub fn steps_path(plan: &Plan, k: usize) -> std::path::PathBuf {
    plan.cell_dir(k).join("steps.csv")
}

/// The cell's record, where it holds for the cell's present run (same
/// scene and scene text, overrides, steps and time): the cell is finished.
pub fn finished(plan: &Plan, cell: &Cell) -> Option<CellRecord> {
    let text = std::fs::read_to_string(record_path(plan, cell.index)).ok()?;
    let record: CellRecord = toml::from_str(&text).ok()?;
    let same = record.scene == plan.spec.scene.display().to_string()
        && record.scene_digest == plan.scene_digest
        && record.overrides == plan.spec.overrides(cell)
        && record.steps == plan.spec.steps
        && record.until == plan.spec.until;
    // A run that finished has its CSV; one that failed before its first step may not.
    (same && (record.exit_code != 0 || steps_path(plan, cell.index).is_file())).then_some(record)
}

/// Writes `bytes` to `path` whole or not at all: into a temporary file
/// beside it, then renamed over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// The last `error: …` line of a run's standard error, without the prefix.
fn last_error(stderr: &str) -> String {
    stderr
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("error: "))
        .unwrap_or_else(|| stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or(""))
        .trim()
        .to_string()
}

/// Runs one cell: `vepic run SCENE --set … [--steps N] [--until T] --csv
/// steps.csv.part -q`, with `RAYON_NUM_THREADS = threads` where given
/// (else the environment's), then renames the CSV into place and writes
/// the record. A run stopped by a signal (exit status 130, or none) leaves
/// no record, so the cell runs again next time; a run that fails (exit
/// status 1: a non-finite value, a solver failure) is a result, recorded.
pub fn run_cell(plan: &Plan, cell: &Cell, threads: Option<usize>) -> anyhow::Result<CellRecord> {
    let dir = plan.cell_dir(cell.index);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let part = dir.join("steps.csv.part");
    let overrides = plan.spec.overrides(cell);
    let mut cmd = Command::new(&plan.exe);
    cmd.arg("run").arg(&plan.spec.scene);
    for o in &overrides {
        cmd.arg("--set").arg(o);
    }
    if let Some(n) = plan.spec.steps {
        cmd.arg("--steps").arg(n.to_string());
    }
    if let Some(t) = plan.spec.until {
        cmd.arg("--until").arg(format!("{t:e}"));
    }
    cmd.arg("--csv").arg(&part).arg("-q");
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n.to_string());
    }
    let start = std::time::Instant::now();
    let output = cmd
        .output()
        .with_context(|| format!("starting {} for cell {}", plan.exe.display(), cell.index))?;
    let wall_s = start.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&output.stderr);
    std::fs::write(dir.join("stderr.txt"), stderr.as_bytes()).with_context(|| format!("writing {}", dir.display()))?;
    let code = match output.status.code() {
        Some(c @ (0 | 1)) => c,
        Some(2) => anyhow::bail!(
            "cell {} ({}): the run refused its input: {}",
            cell.index,
            plan.spec.label(cell),
            last_error(&stderr)
        ),
        other => anyhow::bail!(
            "cell {} ({}): the run was stopped ({}) and is left unfinished",
            cell.index,
            plan.spec.label(cell),
            other.map_or("by a signal".to_string(), |c| format!("exit status {c}"))
        ),
    };
    if part.is_file() {
        let steps = steps_path(plan, cell.index);
        std::fs::rename(&part, &steps)
            .with_context(|| format!("renaming {} to {}", part.display(), steps.display()))?;
    }
    let record = CellRecord {
        scene: plan.spec.scene.display().to_string(),
        scene_digest: plan.scene_digest.clone(),
        overrides,
        steps: plan.spec.steps,
        until: plan.spec.until,
        exit_code: code,
        message: if code == 0 { String::new() } else { last_error(&stderr) },
        wall_s,
    };
    let text = toml::to_string(&record).context("writing a cell's record")?;
    write_atomic(&record_path(plan, cell.index), text.as_bytes())?;
    Ok(record)
}

/// Runs the `pending` cells, `jobs` at a time, each with `cores / jobs`
/// threads (at least one); reports each as it ends. Every cell is tried;
/// the first failure to run one is returned after the others are done.
pub fn run_all(plan: &Plan, pending: &[usize], jobs: usize, cores: usize) -> anyhow::Result<()> {
    let jobs = jobs.clamp(1, pending.len().max(1));
    let threads = (cores / jobs).max(1);
    crate::note!(
        "running {} cells, {jobs} at a time with {threads} thread{} each",
        pending.len(),
        if threads == 1 { "" } else { "s" }
    );
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&k) = pending.get(i) else { break };
                    let cell = &plan.cells[k];
                    let result = run_cell(plan, cell, Some(threads));
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    match result {
                        Ok(r) => crate::note!(
                            "[{n}/{}] cell {k} ({}): {} in {:.1} s",
                            pending.len(),
                            plan.spec.label(cell),
                            if r.exit_code == 0 {
                                "finished".to_string()
                            } else {
                                format!("failed: {}", r.message)
                            },
                            r.wall_s
                        ),
                        Err(e) => {
                            crate::note!("[{n}/{}] {e:#}", pending.len());
                            let mut first = first_error.lock().unwrap_or_else(|p| p.into_inner());
                            first.get_or_insert(e);
                        }
                    }
                }
            });
        }
    });
    match first_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
