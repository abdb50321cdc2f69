//! The speed-against-error sweep: each benchmark scene is run to a fixed model
//! time over one-at-a-time sweeps of resolution, particles per cell and the
//! time steps, and each run records its error against the analytic solution,
//! its wall time and its memory.
//!
//! A benchmark scene is one [`BenchScene`] entry in [`scenes`]; adding a scene
//! (plate flexure) is one more entry there.
//!
//! Memory: every run is measured two ways. The model's own arrays (swarm
//! fields including the history columns; the velocity matrix and its Cholesky
//! factor, values and row indices) are counted exactly from their lengths, in
//! any mode. Peak resident memory is measured when each case runs in a child
//! process (`vepic bench-case`, the default of `vepic bench`): the child's
//! `VmHWM` then belongs to that case alone, whereas the parent's is monotone
//! over the whole sweep and would only report the largest case so far.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::Context;

use crate::model::{Advance, Model, Stepper, Stop};
use crate::probe::AnalyticError;
use crate::scene::{Scene, estimated_memory};
use crate::swarm::Swarm;
use crate::timing::{Stage, StageTimes};

mod table;

pub use table::{BenchScene, CaseSpec, Norm, Sweep, scenes};

/// What one run measured.
#[derive(Clone, Debug, Default)]
pub struct CaseResult {
    pub nx: usize,
    pub nz: usize,
    pub per_cell: usize,
    /// Median step length.
    pub dt: f64,
    /// The elastic step (0 for a viscous scene).
    pub dt_e: f64,
    /// "ok", or "failed" with `message`.
    pub status: String,
    pub message: String,
    pub steps: u64,
    pub model_time: f64,
    /// Error of the scene's probe, normalised as its [`Norm`] says.
    pub error: f64,
    /// Medians over the steps after the first (which also does the symbolic
    /// factorisation's first use).
    pub times: StageTimes,
    /// Wall time of `Model::new`.
    pub setup_s: f64,
    /// Wall time from the start of `Model::new` to the end time.
    pub time_to_solution_s: f64,
    pub particles: usize,
    pub equations: usize,
    pub matrix_nnz: usize,
    pub factor_nnz: usize,
    pub factor_flops: f64,
    /// Bytes of the swarm's arrays at the end of the run.
    pub swarm_bytes: usize,
    /// Bytes of the velocity matrix and its Cholesky factor (values and row indices).
    pub system_bytes: usize,
    /// `scene::estimated_memory` for this mesh and particle count.
    pub estimated_bytes: u64,
    /// The child process's peak resident memory (VmHWM), when run in one.
    pub peak_rss_bytes: Option<u64>,
    /// The child's resident memory before the scene was read (binary, thread
    /// pool): the part of the peak that is not the model's.
    pub baseline_rss_bytes: Option<u64>,
}

/// Bytes held by the swarm's arrays, from their lengths.
pub fn swarm_bytes(s: &Swarm) -> usize {
    let h = &s.history;
    let f = 8 * (s.x.len() + s.z.len() + s.weight.len() + s.xi.len() + s.eta.len());
    let history = 8
        * (h.tau_xx.len()
            + h.tau_xz.len()
            + h.spin.len()
            + h.pressure.len()
            + h.plastic_strain.len()
            + h.plastic_fraction.len());
    f + history + 2 * s.material.len() + 4 * s.element.len() + 8 * s.cell_start.len()
}

/// The median (the upper one of an even count; NaN for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Medians of each stage.
pub fn median_times(samples: &[StageTimes]) -> StageTimes {
    StageTimes::combine(samples, |v| median(std::mem::take(v)))
}

/// Bound on the steps of one run (the shortest sweep step over the longest
/// run is a few thousand steps); beyond it the run is reported as failed.
const MAX_STEPS: u64 = 200_000;

/// Runs one case in this process. A scene or run error is returned as a
/// failed result, so one bad case does not stop the sweep.
pub fn run_case(scene: &BenchScene, overrides: &[String]) -> CaseResult {
    match try_run_case(scene, overrides) {
        Ok(r) => r,
        Err(e) => CaseResult {
            status: "failed".into(),
            message: format!("{e:#}"),
            error: f64::NAN,
            ..Default::default()
        },
    }
}

fn try_run_case(scene: &BenchScene, overrides: &[String]) -> anyhow::Result<CaseResult> {
    let path = PathBuf::from(format!("scenes/{}.toml", scene.name));
    let s = Scene::from_text(&path, scene.text, overrides)?;
    let probe = s
        .spec
        .probes
        .iter()
        .position(|p| p.name == scene.probe)
        .with_context(|| format!("{} has no probe `{}`", scene.name, scene.probe))?;
    let (nx, nz) = (s.spec.mesh.nx, s.spec.mesh.nz);
    let per_cell = s.spec.particles.population.target;
    let dt_e = s.spec.elastic.map_or(0.0, |e| e.dt_e);
    anyhow::ensure!(s.spec.time.end.is_some(), "{} has no end time", scene.name);
    let t0 = Instant::now();
    let mut model = Model::new(s.spec).with_context(|| format!("setting up {}", scene.name))?;
    let setup_s = t0.elapsed().as_secs_f64();
    let mut samples = Vec::new();
    let mut dts = Vec::new();
    let mut errors = AnalyticError::new();
    let end = Stepper::new(Some(MAX_STEPS))
        .run(&mut model, |_, r, _| {
            if let Some(a) = r.analytic[probe] {
                errors.add(r.probes[probe], a);
            }
            samples.push(r.times);
            dts.push(r.dt);
            ControlFlow::<()>::Continue(())
        })
        .with_context(|| format!("running {}", scene.name))?;
    anyhow::ensure!(end != Advance::Stopped(Stop::StepCap), "more than {MAX_STEPS} steps");
    let time_to_solution_s = t0.elapsed().as_secs_f64();
    // An unreadable step makes the whole run's error NaN (a maximum would drop it).
    let error = if errors.nan_samples() > 0 {
        f64::NAN
    } else {
        match scene.norm {
            Norm::Pointwise => errors.max_relative(),
            Norm::Peak => errors.peak_relative().unwrap_or(f64::NAN),
            Norm::Final => errors.last_relative(),
        }
    };
    let timed = if samples.len() > 2 { &samples[1..] } else { &samples[..] };
    let (equations, matrix_nnz, factor_nnz) = model.system_size();
    Ok(CaseResult {
        nx,
        nz,
        per_cell,
        dt: median(dts),
        dt_e,
        status: "ok".into(),
        message: String::new(),
        steps: model.step_count(),
        model_time: model.time(),
        error,
        times: median_times(timed),
        setup_s,
        time_to_solution_s,
        particles: model.swarm().len(),
        equations,
        matrix_nnz,
        factor_nnz,
        factor_flops: model.factor_flops(),
        swarm_bytes: swarm_bytes(model.swarm()),
        // f64 values and usize row indices (faer's layout; a supernodal
        // factor stores fewer indices, so this is an upper bound for L).
        system_bytes: (matrix_nnz + factor_nnz) * 16,
        estimated_bytes: estimated_memory(nx as u64, nz as u64, per_cell as u64),
        peak_rss_bytes: None,
        baseline_rss_bytes: None,
    })
}

/// A field of `/proc/self/status` in bytes (`VmHWM`, `VmRSS`).
pub fn proc_status_bytes(field: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(field))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The marker of the child's result line on its standard output.
const WIRE: &str = "vepic-bench-case";

impl CaseResult {
    /// One line of `key=value` fields separated by tabs (floats in Rust's
    /// shortest round-trip form), for the child to hand its result back.
    pub fn to_wire(&self) -> String {
        let t = &self.times;
        let mut f: Vec<(&str, String)> = vec![
            ("nx", self.nx.to_string()),
            ("nz", self.nz.to_string()),
            ("per_cell", self.per_cell.to_string()),
            ("dt", format!("{:?}", self.dt)),
            ("dt_e", format!("{:?}", self.dt_e)),
            ("status", self.status.clone()),
            ("steps", self.steps.to_string()),
            ("model_time", format!("{:?}", self.model_time)),
            ("error", format!("{:?}", self.error)),
            ("total", format!("{:?}", t.total)),
            ("setup_s", format!("{:?}", self.setup_s)),
            ("time_to_solution_s", format!("{:?}", self.time_to_solution_s)),
            ("particles", self.particles.to_string()),
            ("equations", self.equations.to_string()),
            ("matrix_nnz", self.matrix_nnz.to_string()),
            ("factor_nnz", self.factor_nnz.to_string()),
            ("factor_flops", format!("{:?}", self.factor_flops)),
            ("swarm_bytes", self.swarm_bytes.to_string()),
            ("system_bytes", self.system_bytes.to_string()),
            ("estimated_bytes", self.estimated_bytes.to_string()),
        ];
        for (stage, seconds) in t.iter() {
            f.push((stage.name(), format!("{seconds:?}")));
        }
        if let Some(p) = self.peak_rss_bytes {
            f.push(("peak_rss_bytes", p.to_string()));
        }
        if let Some(p) = self.baseline_rss_bytes {
            f.push(("baseline_rss_bytes", p.to_string()));
        }
        f.push(("message", self.message.replace(['\t', '\n'], " ")));
        let mut s = String::from(WIRE);
        for (k, v) in f {
            s.push('\t');
            s.push_str(k);
            s.push('=');
            s.push_str(&v);
        }
        s
    }

    /// Parses [`CaseResult::to_wire`]'s line.
    pub fn from_wire(line: &str) -> anyhow::Result<CaseResult> {
        let mut it = line.split('\t');
        anyhow::ensure!(it.next() == Some(WIRE), "not a bench-case line: {line}");
        let map: std::collections::HashMap<&str, &str> = it.filter_map(|kv| kv.split_once('=')).collect();
        let get = |k: &str| {
            map.get(k)
                .copied()
                .with_context(|| format!("bench-case line lacks `{k}`"))
        };
        let num = |k: &str| -> anyhow::Result<f64> { get(k)?.parse().with_context(|| format!("field `{k}`")) };
        let int = |k: &str| -> anyhow::Result<usize> { get(k)?.parse().with_context(|| format!("field `{k}`")) };
        Ok(CaseResult {
            nx: int("nx")?,
            nz: int("nz")?,
            per_cell: int("per_cell")?,
            dt: num("dt")?,
            dt_e: num("dt_e")?,
            status: get("status")?.to_string(),
            message: get("message")?.to_string(),
            steps: int("steps")? as u64,
            model_time: num("model_time")?,
            error: num("error")?,
            times: {
                let mut t = StageTimes::default();
                t.total = num("total")?;
                for stage in Stage::ALL {
                    t.set(stage, num(stage.name())?);
                }
                t
            },
            setup_s: num("setup_s")?,
            time_to_solution_s: num("time_to_solution_s")?,
            particles: int("particles")?,
            equations: int("equations")?,
            matrix_nnz: int("matrix_nnz")?,
            factor_nnz: int("factor_nnz")?,
            factor_flops: num("factor_flops")?,
            swarm_bytes: int("swarm_bytes")?,
            system_bytes: int("system_bytes")?,
            estimated_bytes: int("estimated_bytes")? as u64,
            peak_rss_bytes: map.get("peak_rss_bytes").and_then(|v| v.parse().ok()),
            baseline_rss_bytes: map.get("baseline_rss_bytes").and_then(|v| v.parse().ok()),
        })
    }
}

/// `vepic bench-case SCENE --set …` (hidden): the child side of a sweep run.
/// Runs one case and prints its result line with this process's peak RSS.
pub fn run_child(scene: &str, overrides: &[String]) -> anyhow::Result<()> {
    let all = scenes();
    let s = all
        .iter()
        .find(|s| s.name == scene)
        .with_context(|| format!("no benchmark scene `{scene}`"))?;
    // Start the thread pool first, so the baseline includes its stacks.
    rayon::current_num_threads();
    let baseline = proc_status_bytes("VmRSS:");
    let mut r = run_case(s, overrides);
    r.peak_rss_bytes = proc_status_bytes("VmHWM:");
    r.baseline_rss_bytes = baseline;
    crate::say!("{}", r.to_wire());
    Ok(())
}

/// Runs one case in a child process `exe bench-case`, so its peak RSS is its own.
pub fn run_case_in_child(exe: &Path, case: &CaseSpec) -> anyhow::Result<CaseResult> {
    let mut cmd = Command::new(exe);
    cmd.arg("bench-case").arg(case.scene);
    for o in &case.overrides {
        cmd.arg("--set").arg(o);
    }
    let out = cmd
        .output()
        .with_context(|| format!("starting {} bench-case", exe.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    match stdout.lines().find(|l| l.starts_with(WIRE)) {
        Some(line) => CaseResult::from_wire(line),
        None => {
            // The child died (killed for memory, a panic): a failed case.
            let stderr = String::from_utf8_lossy(&out.stderr);
            let tail: String = stderr.lines().rev().take(3).collect::<Vec<_>>().join(" | ");
            Ok(CaseResult {
                status: "failed".into(),
                message: format!("child exited with {}: {tail}", out.status),
                error: f64::NAN,
                ..Default::default()
            })
        }
    }
}

/// A finished run with what identifies it.
#[derive(Clone, Debug)]
pub struct Run {
    pub scene: &'static str,
    pub sweep: &'static str,
    pub value: f64,
    pub overrides: Vec<String>,
    pub result: CaseResult,
    /// Non-dominated in (time to solution, error) among its scene's runs.
    pub pareto: bool,
}

/// Errors within this relative distance count as equal in the Pareto test:
/// the same case reached through two sweeps (dt = 0.1/3 written to 15 or 16
/// digits) differs at 1e-9, and should not make the slower copy "better".
pub const ERROR_TIE: f64 = 1e-6;

/// Which points are not dominated in (time, error): no other point is at
/// most as slow and at most as wrong (errors within [`ERROR_TIE`] are
/// equal), and better in one. Non-finite points are never on the front and
/// dominate nothing.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let dominates = |q: &(f64, f64), p: &(f64, f64)| {
        let no_worse = q.1 <= p.1 * (1.0 + ERROR_TIE);
        let better = q.1 < p.1 * (1.0 - ERROR_TIE);
        q.0 <= p.0 && no_worse && (q.0 < p.0 || better)
    };
    points
        .iter()
        .map(|p| finite(p) && !points.iter().any(|q| finite(q) && dominates(q, p)))
        .collect()
}

/// Marks each scene's Pareto front.
pub fn mark_pareto(runs: &mut [Run]) {
    let names: Vec<&str> = {
        let mut n: Vec<&str> = runs.iter().map(|r| r.scene).collect();
        n.dedup();
        n
    };
    for name in names {
        let idx: Vec<usize> = (0..runs.len()).filter(|&i| runs[i].scene == name).collect();
        let pts: Vec<(f64, f64)> = idx
            .iter()
            .map(|&i| {
                let r = &runs[i].result;
                if r.status == "ok" {
                    (r.time_to_solution_s, r.error)
                } else {
                    (f64::NAN, f64::NAN)
                }
            })
            .collect();
        for (k, on) in pareto_front(&pts).into_iter().enumerate() {
            runs[idx[k]].pareto = on;
        }
    }
}

/// Runs every case of `scenes`, in child processes of `exe` when given
/// (measuring each one's peak RSS), else in this process.
pub fn sweep(scenes: &[BenchScene], quick: bool, exe: Option<&Path>) -> anyhow::Result<Vec<Run>> {
    let mut runs = Vec::new();
    for s in scenes {
        let cases = s.cases(quick);
        for (k, c) in cases.iter().enumerate() {
            let label = s.sweeps[c.sweep].label;
            crate::output::console::note_text(format_args!(
                "{} [{}/{}] {label} = {} … ",
                s.name,
                k + 1,
                cases.len(),
                c.value
            ));
            let result = match exe {
                Some(exe) => run_case_in_child(exe, c)?,
                None => run_case(s, &c.overrides),
            };
            if result.status == "ok" {
                crate::note!(
                    "error {:.3e}, {:.2} ms/step, {:.2} s",
                    result.error,
                    1e3 * result.times.total,
                    result.time_to_solution_s
                );
            } else {
                crate::note!("{}: {}", result.status, result.message);
            }
            runs.push(Run {
                scene: s.name,
                sweep: label,
                value: c.value,
                overrides: c.overrides.clone(),
                result,
                pareto: false,
            });
        }
    }
    mark_pareto(&mut runs);
    Ok(runs)
}
