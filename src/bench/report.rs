//! The sweep's report: `bench.csv` (one row per run), `bench.md` (tables per
//! scene, the phase split, memory). The side-by-side with Underworld2 is
//! measured on one machine and lives in docs/performance.md with the
//! commands that repeat it.

use std::fmt::Write as _;

use super::PARTICLE_BYTES_PER_STEP;
use super::sweep::{BenchScene, Norm, Run};
use crate::scene::estimated_memory;
use crate::timing::Stage;

/// Memory a run may use on the project's machines.
pub const MEMORY_LIMIT: u64 = 24 << 30;

/// Machine description and rates, for the report header.
pub struct Machine {
    pub cpu: String,
    pub threads: usize,
    pub bandwidth: f64,
    pub flops: f64,
}

impl Machine {
    /// The CPU model as `lscpu` prints it (from /proc/cpuinfo).
    pub fn cpu_model() -> String {
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into())
    }
    /// The cost-model floor of one step of `run` (docs/design.md §4).
    pub fn floor_s(&self, run: &Run) -> f64 {
        let r = &run.result;
        r.particles as f64 * PARTICLE_BYTES_PER_STEP / self.bandwidth + r.factor_flops / self.flops
    }
}

/// A CSV field, quoted (quotes doubled) when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_string()
    }
}

fn opt(v: Option<u64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// The CSV header; one column per field of [`csv`]'s rows (the stage
/// columns after `setup_s` are [`Stage::header`]'s).
pub fn csv_header() -> String {
    format!(
        "scene,sweep,value,nx,nz,per_cell,dt,dt_e,status,steps,model_time,error,wall_per_step_ms,time_to_solution_s,setup_s{},{CSV_HEADER_TAIL}",
        Stage::header(",", "_ms")
    )
}

const CSV_HEADER_TAIL: &str = "particles,equations,matrix_nnz,factor_nnz,factor_mflop,floor_ms,ratio_to_floor,\
swarm_bytes,system_bytes,bytes_per_particle,bytes_per_dof,estimated_bytes,peak_rss_bytes,baseline_rss_bytes,pareto,\
overrides,message";

/// `bench.csv`.
pub fn csv(runs: &[Run], machine: &Machine) -> String {
    let mut s = csv_header();
    s.push('\n');
    for run in runs {
        let r = &run.result;
        let t = &r.times;
        let floor = machine.floor_s(run);
        let per = |a: usize, b: usize| {
            if b > 0 {
                format!("{:.1}", a as f64 / b as f64)
            } else {
                String::new()
            }
        };
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{:e},{:e},{},{},{:e},{:e},{:.4},{:.4},{:.4}{},{},{},{},{},{:.3},{:.4},{:.2},{},{},{},{},{},{},{},{},{},{}",
            run.scene,
            csv_field(run.sweep),
            run.value,
            r.nx,
            r.nz,
            r.per_cell,
            r.dt,
            r.dt_e,
            r.status,
            r.steps,
            r.model_time,
            r.error,
            1e3 * t.total,
            r.time_to_solution_s,
            r.setup_s,
            t.cells_ms(",", 4),
            r.particles,
            r.equations,
            r.matrix_nnz,
            r.factor_nnz,
            r.factor_flops / 1e6,
            1e3 * floor,
            t.total / floor,
            r.swarm_bytes,
            r.system_bytes,
            per(r.swarm_bytes, r.particles),
            per(r.system_bytes, r.equations),
            r.estimated_bytes,
            opt(r.peak_rss_bytes),
            opt(r.baseline_rss_bytes),
            run.pareto,
            csv_field(&run.overrides.join(" ")),
            csv_field(&r.message)
        );
    }
    s
}

fn mib(b: f64) -> String {
    format!("{:.1}", b / (1u64 << 20) as f64)
}

fn sci(v: f64) -> String {
    if v == 0.0 { "0".into() } else { format!("{v:.2e}") }
}

/// Largest `n` with `n × n` elements at `per_cell` particles whose estimate,
/// scaled by `factor`, fits in `limit` bytes.
pub fn largest_fitting(per_cell: u64, factor: f64, limit: u64) -> u64 {
    let fits = |n: u64| estimated_memory(n, n, per_cell) as f64 * factor <= limit as f64;
    let (mut lo, mut hi) = (1u64, 1u64 << 20);
    if !fits(lo) {
        return 0;
    }
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if fits(mid) { lo = mid } else { hi = mid }
    }
    lo
}

/// `bench.md`.
pub fn markdown(runs: &[Run], scenes: &[BenchScene], machine: &Machine, quick: bool, in_child: bool) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Machine: {}, {} threads; copy bandwidth {:.2} GB/s, dense Cholesky {:.2} GFLOP/s. \
         {} sweep; {}.\n",
        machine.cpu,
        machine.threads,
        machine.bandwidth / 1e9,
        machine.flops / 1e9,
        if quick { "Quick" } else { "Full" },
        if in_child {
            "each run in its own process (peak RSS is that run's VmHWM)"
        } else {
            "all runs in one process (no per-run peak RSS)"
        }
    );
    md.push_str(
        "Each run goes to the scene's end time; **time to solution** is the wall time from model set-up to that \
         time, **ms/step** the median step after the first. Error: *pointwise* is `max_t |v − a|/|a|`, *peak* is \
         `max_t |v − a| / max_t |a|` (for analytic values that start at zero). Pareto: not dominated in \
         (time to solution, error) among the scene's runs.\n",
    );
    for s in scenes {
        let rs: Vec<&Run> = runs.iter().filter(|r| r.scene == s.name).collect();
        let Some(first) = rs.first() else { continue };
        let _ = writeln!(
            md,
            "\n### {}\n\nProbe `{}`, {} error, to t = {} (base: {}).\n",
            s.name,
            s.probe,
            match s.norm {
                Norm::Pointwise => "pointwise",
                Norm::Peak => "peak",
                Norm::Final => "final",
            },
            first.result.model_time,
            {
                let b = (s.base)(quick);
                if b.is_empty() {
                    "the scene as shipped".to_string()
                } else {
                    format!("`{}`", b.join(" "))
                }
            }
        );
        md.push_str(
            "| sweep | value | mesh | ppc | dt | dt_e | steps | error | ms/step | × floor | time to solution s | arrays MiB | peak RSS MiB | Pareto |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for run in &rs {
            let r = &run.result;
            if r.status != "ok" {
                let _ = writeln!(
                    md,
                    "| {} | {} | {}: {} | | | | | | | | | | | |",
                    run.sweep, run.value, r.status, r.message
                );
                continue;
            }
            let _ = writeln!(
                md,
                "| {} | {} | {}×{} | {} | {} | {} | {} | {} | {:.2} | {:.1} | {:.3} | {} | {} | {} |",
                run.sweep,
                run.value,
                r.nx,
                r.nz,
                r.per_cell,
                sci(r.dt),
                sci(r.dt_e),
                r.steps,
                sci(r.error),
                1e3 * r.times.total,
                r.times.total / machine.floor_s(run),
                r.time_to_solution_s,
                mib((r.swarm_bytes + r.system_bytes) as f64),
                r.peak_rss_bytes.map_or(String::new(), |b| mib(b as f64)),
                if run.pareto { "●" } else { "" }
            );
        }
        let mut front: Vec<&&Run> = rs.iter().filter(|r| r.pareto).collect();
        front.sort_by(|a, b| a.result.time_to_solution_s.total_cmp(&b.result.time_to_solution_s));
        md.push_str("\nPareto front (fastest first): ");
        let items: Vec<String> = front
            .iter()
            .map(|r| {
                format!(
                    "{} = {} ({:.3} s, {})",
                    r.sweep,
                    r.value,
                    r.result.time_to_solution_s,
                    sci(r.result.error)
                )
            })
            .collect();
        md.push_str(&items.join("; "));
        md.push('\n');
    }

    // The phase split of the resolution sweeps, against the cost-model floor.
    let resolution: Vec<&Run> = runs
        .iter()
        .filter(|r| r.sweep == "resolution" && r.result.status == "ok")
        .collect();
    if !resolution.is_empty() {
        phase_section(&mut md, &resolution, machine);
    }
    // Memory over the resolution sweeps (where it varies), else every run.
    let memory: Vec<&Run> = if resolution.is_empty() {
        runs.iter().filter(|r| r.result.status == "ok").collect()
    } else {
        resolution
    };
    memory_section(&mut md, &memory);
    md
}

fn phase_section(md: &mut String, runs: &[&Run], machine: &Machine) {
    let _ = write!(
        md,
        "\n### Phase split of the resolution sweeps (median ms per step)\n\n\
         | scene | elements | particles | equations | nnz(L) | MFLOP{} | **total** | floor | × floor |\n\
         |---|---|---|---|---|---|{}---|---|---|\n",
        Stage::ALL
            .iter()
            .map(|s| format!(" | {}", s.label()))
            .collect::<String>(),
        "---|".repeat(Stage::ALL.len())
    );
    for run in runs {
        let r = &run.result;
        let t = &r.times;
        let floor = machine.floor_s(run);
        let _ = writeln!(
            md,
            "| {} | {}×{} | {} | {} | {} | {:.1}{} | **{:.2}** | {:.2} | {:.1} |",
            run.scene,
            r.nx,
            r.nz,
            r.particles,
            r.equations,
            r.factor_nnz,
            r.factor_flops / 1e6,
            t.cells_ms(" | ", 2),
            1e3 * t.total,
            1e3 * floor,
            t.total / floor
        );
    }
}

fn memory_section(md: &mut String, runs: &[&Run]) {
    md.push_str(
        "\n### Memory\n\nFrom the model's arrays at the end of each run: swarm fields (position, weight, local \
         coordinates, material, element, and the history columns the scene models) per particle; velocity matrix and \
         Cholesky factor (f64 value + usize row index per non-zero) per equation. Peak RSS is the run's own process \
         (VmHWM; baseline: its VmRSS before reading the scene); the estimate is `scene::estimated_memory`.\n\n\
         | scene | mesh | particles | B/particle | equations | B/equation | arrays MiB | estimate MiB | peak RSS MiB | baseline MiB | RSS / estimate |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut worst_ratio: Option<f64> = None;
    for run in runs {
        let r = &run.result;
        let ratio = r.peak_rss_bytes.map(|p| p as f64 / r.estimated_bytes as f64);
        // Small runs are dominated by the process's fixed footprint (binary,
        // thread stacks, ~6 MiB); the estimate is checked on runs above 16 MiB.
        if let Some(q) = ratio
            && r.peak_rss_bytes.unwrap_or(0) > 16 << 20
        {
            worst_ratio = Some(worst_ratio.map_or(q, |w: f64| w.max(q)));
        }
        let _ = writeln!(
            md,
            "| {} | {}×{} | {} | {:.1} | {} | {:.1} | {} | {} | {} | {} | {} |",
            run.scene,
            r.nx,
            r.nz,
            r.particles,
            r.swarm_bytes as f64 / r.particles.max(1) as f64,
            r.equations,
            r.system_bytes as f64 / r.equations.max(1) as f64,
            mib((r.swarm_bytes + r.system_bytes) as f64),
            mib(r.estimated_bytes as f64),
            r.peak_rss_bytes.map_or(String::new(), |b| mib(b as f64)),
            r.baseline_rss_bytes.map_or(String::new(), |b| mib(b as f64)),
            ratio.map_or(String::new(), |q| format!("{q:.2}"))
        );
    }
    let n = largest_fitting(16, 1.0, MEMORY_LIMIT);
    let _ = write!(
        md,
        "\nLargest square mesh at 16 particles per cell whose estimate fits in 24 GiB: **{n}²**"
    );
    match worst_ratio {
        Some(q) if q > 1.0 => {
            let m = largest_fitting(16, q, MEMORY_LIMIT);
            let _ = writeln!(
                md,
                "; measured peak RSS exceeds the estimate by up to {q:.2}×, which brings it to **{m}²**."
            );
        }
        Some(q) => {
            let _ = writeln!(
                md,
                "; measured peak RSS is at most {q:.2}× the estimate on runs above 16 MiB, so the estimate is on the safe side."
            );
        }
        None => md.push_str(" (no run above 16 MiB RSS to check it against).\n"),
    }
}
