//! `vepic bench`: speed against error over the benchmark scenes ([`sweep`],
//! [`report`], [`plot`]), and the per-resolution timing of one scene, split
//! into phases, next to the cost-model floor of docs/design.md §4 (`--scene`,
//! `--resolutions`, `--timing`).
//!
//! The floor of a step is the particle passes' bytes over the measured memory
//! bandwidth plus the factorisation's flops (`Σ_j c_j²` over the factor's
//! column counts) over the measured dense-factorisation flop rate. Measured
//! time is reported as a multiple of that floor.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;

use crate::model::Model;
use crate::scene::Scene;
use crate::timing::{Stage, StageTimes};

pub mod plot;
pub mod report;
pub mod sweep;

/// The shipped compression scene, the default bench subject.
const COMPRESSION: &str = include_str!("../../scenes/compression-viscous.toml");

/// Bytes each particle moves per step in the particle passes: the moment pass
/// reads weight, local coordinates and material (26 B), advection reads and
/// writes the position (32 B), relocation reads the position and writes
/// element and local coordinates (36 B), the weights read the local
/// coordinates and write the weight (24 B).
pub const PARTICLE_BYTES_PER_STEP: f64 = 26.0 + 32.0 + 36.0 + 24.0;

/// Bytes one pass over the factor (a forward or a back substitution) reads
/// per factor entry: the value (8 B). The supernodal factor keeps one
/// row index per supernode row, shared by all its columns, so the indices
/// add a few per cent at most and are left out of the floor.
pub const FACTOR_PASS_BYTES_PER_ENTRY: f64 = 8.0;

/// Fewest timed steps of one kind (one or two pressure iterations, no
/// factorisation) whose median [`BenchRow::total_at_iterations`] reports.
pub const MIN_CLASS_STEPS: usize = 3;

/// One row of the bench table.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub resolution: usize,
    pub particles: usize,
    pub equations: usize,
    pub factor_nnz: usize,
    pub factor_flops: f64,
    /// Medians over the timed steps.
    pub times: StageTimes,
    /// Mean factorisations and passes over the factor (forward or back
    /// substitutions) per timed step.
    pub factorisations: f64,
    pub factor_passes: f64,
    /// Mean pressure (augmented-Lagrangian) iterations per timed step.
    pub pressure_iterations: f64,
    /// The step's work held equal: median total of the timed steps with
    /// exactly one (`[0]`) and exactly two (`[1]`) pressure iterations and
    /// no factorisation, where at least [`MIN_CLASS_STEPS`] such steps ran.
    pub total_at_iterations: [Option<f64>; 2],
    /// The solve's floor (assembly + factorisation + solve): the step's
    /// factorisations at the dense flop rate plus its passes over the
    /// factor at the copy bandwidth.
    pub solve_floor_s: f64,
    /// The step's floor: the particle passes' bytes plus the solve's floor.
    pub floor_s: f64,
    /// Peak resident memory of the process while this resolution ran (bytes).
    pub peak_memory: Option<u64>,
    /// Max relative error of the first analytic probe over the timed steps.
    pub error: Option<f64>,
}

/// Measured machine rates: bytes/s of a parallel copy, flop/s of a dense Cholesky.
/// Each is the best of several tries: on a shared machine one try can
/// land in another tenant's burst (three tries once read 13 GB/s of the
/// copy's 22–25).
pub fn machine_rates() -> (f64, f64) {
    let n = 32 << 20; // 256 MiB of f64
    let src = vec![1.0f64; n];
    let mut dst = vec![0.0f64; n];
    let mut best = f64::INFINITY;
    for _ in 0..8 {
        let t = Instant::now();
        use rayon::prelude::*;
        dst.par_chunks_mut(1 << 16)
            .zip(src.par_chunks(1 << 16))
            .for_each(|(d, s)| d.copy_from_slice(s));
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(&dst);
    let bandwidth = 2.0 * 8.0 * n as f64 / best;
    let m = 1500;
    let a = faer::Mat::<f64>::from_fn(
        m,
        m,
        |i, j| if i == j { m as f64 } else { 1.0 / (1.0 + (i + j) as f64) },
    );
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let llt = a.llt(faer::Side::Lower);
        std::hint::black_box(&llt);
        best = best.min(t.elapsed().as_secs_f64());
    }
    let flops = (m as f64).powi(3) / 3.0 / best;
    (bandwidth, flops)
}

/// Times `steps` steps (after `warmup`) of `scene` at `n × n` elements.
pub fn time_resolution(
    scene: &Scene,
    n: usize,
    per_cell: usize,
    warmup: usize,
    steps: usize,
    rates: (f64, f64),
) -> anyhow::Result<BenchRow> {
    let over = [
        format!("mesh.nx={n}"),
        format!("mesh.nz={n}"),
        format!("particles.per_cell={per_cell}"),
    ];
    let s = Scene::from_text(&scene.path, &scene.text, &over)?;
    reset_peak_memory();
    let mut model = Model::new(s.spec)?;
    let mut samples: Vec<StageTimes> = Vec::new();
    let mut error: Option<f64> = None;
    let (mut factorisations, mut factor_passes, mut pressure_iterations) = (0u64, 0u64, 0usize);
    let mut at_iterations: [Vec<f64>; 2] = Default::default();
    for k in 0..warmup + steps {
        let r = model.step().with_context(|| format!("bench at {n}²"))?;
        if k >= warmup {
            factorisations += r.linear.factorisations;
            factor_passes += r.linear.factor_passes;
            pressure_iterations += r.stokes.pressure_iterations;
            if r.linear.factorisations == 0
                && let Some(class) = at_iterations.get_mut(r.stokes.pressure_iterations.wrapping_sub(1))
            {
                class.push(r.times.total);
            }
            samples.push(r.times);
            if let (Some(a), Some(v)) = (
                r.analytic.iter().flatten().next(),
                r.analytic.iter().position(Option::is_some),
            ) {
                let e = (r.probes[v] - a).abs() / a.abs().max(f64::MIN_POSITIVE);
                error = Some(error.map_or(e, |x: f64| x.max(e)));
            }
        }
    }
    let times = sweep::median_times(&samples);
    let (equations, _, factor_nnz) = model.system_size();
    let factor_flops = model.factor_flops();
    let per_step = |count: u64| count as f64 / steps.max(1) as f64;
    let (factorisations, factor_passes) = (per_step(factorisations), per_step(factor_passes));
    let pressure_iterations = per_step(pressure_iterations as u64);
    let total_at_iterations = at_iterations.map(|class| (class.len() >= MIN_CLASS_STEPS).then(|| sweep::median(class)));
    let solve_floor_s = factorisations * factor_flops / rates.1
        + factor_passes * factor_nnz as f64 * FACTOR_PASS_BYTES_PER_ENTRY / rates.0;
    let floor_s = model.swarm().len() as f64 * PARTICLE_BYTES_PER_STEP / rates.0 + solve_floor_s;
    Ok(BenchRow {
        resolution: n,
        particles: model.swarm().len(),
        equations,
        factor_nnz,
        factor_flops,
        times,
        factorisations,
        factor_passes,
        pressure_iterations,
        total_at_iterations,
        solve_floor_s,
        floor_s,
        peak_memory: sweep::proc_status_bytes("VmHWM:"),
        error,
    })
}

/// Resets the process's peak resident memory to its present one (Linux:
/// `5` into `/proc/self/clear_refs`), so that each resolution's peak is its
/// own and not the bandwidth test's 512 MiB or a smaller mesh's; where that
/// is not possible the peak stays the process's.
fn reset_peak_memory() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Warm-up steps and timed steps at `n²` elements: fewer where one step
/// takes seconds (512² and up), so the full table stays within minutes.
/// Forty timed steps below that, so that the steps of each kind (one or
/// two pressure iterations) are enough for their own medians.
fn step_counts(quick: bool, n: usize) -> (usize, usize) {
    match (quick, n) {
        (true, _) => (2, 5),
        (false, n) if n >= 512 => (2, 4),
        _ => (3, 40),
    }
}

/// `vepic bench --timing` (or with `--scene`/`--resolutions`): per-resolution timing of one scene.
pub fn run_bench(
    quick: bool,
    out: &Path,
    scene_path: Option<&Path>,
    resolutions: Option<&[usize]>,
    per_cell: usize,
) -> anyhow::Result<()> {
    let scene = match scene_path {
        Some(p) => Scene::load(p, &[])?,
        None => Scene::from_text(Path::new("scenes/compression-viscous.toml"), COMPRESSION, &[])?,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::note!("measuring memory bandwidth and dense flop rate …");
    let rates = machine_rates();
    crate::note!(
        "  copy bandwidth {:.2} GB/s, dense Cholesky {:.2} GFLOP/s",
        rates.0 / 1e9,
        rates.1 / 1e9
    );
    let resolutions: &[usize] = resolutions.unwrap_or(if quick {
        &[32, 64, 128]
    } else {
        &[32, 64, 128, 256, 512, 1024]
    });
    let mut rows = Vec::new();
    for &n in resolutions {
        let (warmup, steps) = step_counts(quick, n);
        crate::note!("timing {n} × {n} ({warmup} warm-up and {steps} timed steps) …");
        rows.push(time_resolution(&scene, n, per_cell, warmup, steps, rates)?);
    }
    let mut csv = format!(
        "resolution,particles,equations,factor_nnz,factor_mflop,factorisations_per_step,factor_passes_per_step,pressure_iterations_per_step{},total_ms,one_iteration_total_ms,two_iteration_total_ms,assembly_factorisation_solve_ms,solve_floor_ms,floor_ms,ratio_to_floor,peak_memory_mib,max_rel_error\n",
        Stage::header(",", "_ms")
    );
    let stage_columns: String = Stage::ALL.iter().map(|s| format!(" | {} ms", s.label())).collect();
    let mut md = format!(
        "Scene: {title} — {per_cell} particles per cell; median of the timed steps after the warm-up ones \
         ({counts}).\n\
         Machine: {threads} threads, copy bandwidth {bandwidth:.2} GB/s, dense Cholesky {flops:.2} GFLOP/s.\n\
         A+F+S = assembly + factorisation + solve; its floor is the step's factorisations at the dense rate \
         plus its passes over the factor (forward or back substitutions) at the copy bandwidth. Peak: resident memory while the resolution ran. \
         1 it. / 2 it.: the median total of the steps with one / two pressure iterations and no factorisation \
         (the work of a step held equal; blank where fewer than {MIN_CLASS_STEPS} such steps ran).\n\n\
         | elements | particles | equations | nnz(L) | MFLOP | factorisations | factor passes | pressure iterations{stage_columns} | **total ms** | 1 it. ms | 2 it. ms | A+F+S ms | A+F+S floor ms | × A+F+S floor | floor ms | × floor | peak MiB | max rel. error |\n\
         |---|---|---|---|---|---|---|---|{dashes}---|---|---|---|---|---|---|---|---|---|\n",
        title = scene.title,
        counts = {
            let ((w, s), (wl, sl)) = (step_counts(quick, 0), step_counts(quick, 512));
            if (w, s) == (wl, sl) {
                format!("{s} after {w}")
            } else {
                format!("{s} after {w}; {sl} after {wl} from 512² up")
            }
        },
        threads = rayon::current_num_threads(),
        bandwidth = rates.0 / 1e9,
        flops = rates.1 / 1e9,
        dashes = "---|".repeat(Stage::ALL.len()),
    );
    let mib = |r: &BenchRow| {
        r.peak_memory
            .map_or(String::new(), |b| format!("{:.0}", b as f64 / (1 << 20) as f64))
    };
    for r in &rows {
        let t = &r.times;
        let err = r.error.map_or(String::new(), |e| format!("{:.3e}", e));
        let solve_s = t.get(Stage::Assembly) + t.get(Stage::Factorisation) + t.get(Stage::Solve);
        let class_ms = |k: usize, digits: usize| {
            r.total_at_iterations[k].map_or(String::new(), |v| format!("{:.*}", digits, 1e3 * v))
        };
        csv.push_str(&format!(
            "{},{},{},{},{:.2},{:.2},{:.2},{:.2}{},{:.3},{},{},{:.3},{:.3},{:.3},{:.2},{},{}\n",
            r.resolution * r.resolution,
            r.particles,
            r.equations,
            r.factor_nnz,
            r.factor_flops / 1e6,
            r.factorisations,
            r.factor_passes,
            r.pressure_iterations,
            t.cells_ms(",", 3),
            1e3 * t.total,
            class_ms(0, 3),
            class_ms(1, 3),
            1e3 * solve_s,
            1e3 * r.solve_floor_s,
            1e3 * r.floor_s,
            t.total / r.floor_s,
            mib(r),
            err
        ));
        md.push_str(&format!(
            "| {n}² | {} | {} | {} | {:.1} | {:.2} | {:.2} | {:.2}{} | **{:.2}** | {} | {} | {:.2} | {:.2} | {:.1} | {:.2} | {:.1} | {} | {} |\n",
            r.particles,
            r.equations,
            r.factor_nnz,
            r.factor_flops / 1e6,
            r.factorisations,
            r.factor_passes,
            r.pressure_iterations,
            t.cells_ms(" | ", 2),
            1e3 * t.total,
            class_ms(0, 2),
            class_ms(1, 2),
            1e3 * solve_s,
            1e3 * r.solve_floor_s,
            solve_s / r.solve_floor_s,
            1e3 * r.floor_s,
            t.total / r.floor_s,
            mib(r),
            err,
            n = r.resolution
        ));
    }
    md.push_str(&growth_lines(&rows));
    std::fs::write(out.join("bench.csv"), &csv)
        .with_context(|| format!("writing {}", out.join("bench.csv").display()))?;
    std::fs::write(out.join("bench.md"), &md).with_context(|| format!("writing {}", out.join("bench.md").display()))?;
    crate::output::console::say_text(&md)?;
    Ok(())
}

/// The exponent `g` of `cost ∝ N^g` between two resolutions (`N` elements).
fn growth_exponent(a: (usize, f64), b: (usize, f64)) -> f64 {
    (b.1 / a.1).ln() / ((b.0 as f64 / a.0 as f64).powi(2)).ln()
}

/// The cost growth under the timing table: of the median step from the
/// first resolution to the last, and of the median step of each kind (one
/// or two pressure iterations, no factorisation) between the first and
/// last resolutions that ran enough steps of it.
///
/// The kinds are there because at a fixed step a finer mesh is not the
/// same work per step: a material front crosses more elements per step,
/// and each element it enters starts with a pressure the extrapolation in
/// time cannot follow (`stokes::PressureHistory`), so more of the steps
/// take a second pressure iteration (in the viscous compression, 15 % at
/// 32² against 91 % at 256²). The median step then changes kind between
/// the ends of the table, and its growth mixes the solver's cost with the
/// count of its iterations.
fn growth_lines(rows: &[BenchRow]) -> String {
    let mut out = String::new();
    let (Some(a), Some(b)) = (rows.first(), rows.last()) else {
        return out;
    };
    if rows.len() < 2 {
        return out;
    }
    out.push_str(&format!(
        "\nCost grows as N^{:.2} in the number of elements N from {}² to {}².\n",
        growth_exponent((a.resolution, a.times.total), (b.resolution, b.times.total)),
        a.resolution,
        b.resolution
    ));
    for (k, kind) in ["one pressure iteration", "two pressure iterations"].iter().enumerate() {
        let ran: Vec<(usize, f64)> = rows
            .iter()
            .filter_map(|r| r.total_at_iterations[k].map(|t| (r.resolution, t)))
            .collect();
        if let (Some(&first), Some(&last)) = (ran.first(), ran.last())
            && last.0 > first.0
        {
            out.push_str(&format!(
                "A step of {kind} (no factorisation) grows as N^{:.2} from {}² to {}².\n",
                growth_exponent(first, last),
                first.0,
                last.0
            ));
        }
    }
    out
}

/// `vepic bench`: the speed-against-error sweep over the benchmark scenes
/// (all, or those named in `only`), each case in a child process of `exe`
/// when given. Writes `bench.csv`, `bench.md`, `bench-error-vs-time.png` and
/// one `bench-<scene>.png` per scene to `out`.
pub fn run_sweep(quick: bool, out: &Path, only: Option<&[String]>, exe: Option<&Path>) -> anyhow::Result<()> {
    let mut scenes = sweep::scenes();
    if let Some(only) = only {
        for name in only {
            anyhow::ensure!(
                scenes.iter().any(|s| s.name == name),
                "no benchmark scene `{name}` (there are: {})",
                scenes.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
            );
        }
        scenes.retain(|s| only.iter().any(|n| n == s.name));
    }
    crate::note!("measuring memory bandwidth and dense flop rate …");
    let rates = machine_rates();
    let t = Instant::now();
    sweep_and_report(&scenes, quick, out, exe, rates)?;
    crate::note!("sweep done in {:.1} s", t.elapsed().as_secs_f64());
    Ok(())
}

/// Runs `scenes`' sweeps and writes the report to `out`; `rates` as [`machine_rates`].
pub fn sweep_and_report(
    scenes: &[sweep::BenchScene],
    quick: bool,
    out: &Path,
    exe: Option<&Path>,
    rates: (f64, f64),
) -> anyhow::Result<Vec<sweep::Run>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let machine = report::Machine {
        cpu: report::Machine::cpu_model(),
        threads: rayon::current_num_threads(),
        bandwidth: rates.0,
        flops: rates.1,
    };
    let runs = sweep::sweep(scenes, quick, exe)?;
    let write = |name: &str, text: &str| {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    write("bench.csv", &report::csv(&runs, &machine))?;
    let md = report::markdown(&runs, scenes, &machine, quick, exe.is_some());
    write("bench.md", &md)?;
    plot::plot(
        &out.join("bench-error-vs-time.png"),
        "vepic: error against time to solution",
        &runs,
    )
    .context("plotting all scenes")?;
    for s in scenes {
        let rs: Vec<sweep::Run> = runs.iter().filter(|r| r.scene == s.name).cloned().collect();
        if rs.iter().any(|r| r.result.status == "ok") {
            plot::plot(&out.join(format!("bench-{}.png", s.name)), s.name, &rs)
                .with_context(|| format!("plotting {}", s.name))?;
        }
    }
    crate::output::console::say_text(&md)?;
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(resolution: usize, total: f64, at: [Option<f64>; 2]) -> BenchRow {
        BenchRow {
            resolution,
            particles: 0,
            equations: 0,
            factor_nnz: 0,
            factor_flops: 0.0,
            times: {
                let mut t = StageTimes::default();
                t.total = total;
                t
            },
            factorisations: 0.0,
            factor_passes: 0.0,
            pressure_iterations: 1.0,
            total_at_iterations: at,
            solve_floor_s: 0.0,
            floor_s: 0.0,
            peak_memory: None,
            error: None,
        }
    }

    /// The growth lines: 64× the elements at 64× and 128× the cost is N^1
    /// and N^(1 + 1/6); a kind of step is compared between the first and
    /// last resolutions that ran it, and left out where fewer than two did.
    #[test]
    fn growth_lines_compare_each_kind_of_step_where_it_ran() {
        let rows = [
            row(32, 1e-3, [Some(1e-3), None]),
            row(64, 5e-3, [Some(4e-3), Some(8e-3)]),
            row(256, 128e-3, [Some(64e-3), Some(256e-3)]),
        ];
        let text = growth_lines(&rows);
        let lines: Vec<&str> = text.lines().filter(|l| !l.is_empty()).collect();
        assert_eq!(
            lines,
            [
                "Cost grows as N^1.17 in the number of elements N from 32² to 256².",
                "A step of one pressure iteration (no factorisation) grows as N^1.00 from 32² to 256².",
                // 8 → 256 ms for 16× the elements: N^1.25.
                "A step of two pressure iterations (no factorisation) grows as N^1.25 from 64² to 256².",
            ]
        );
        let only_one = [row(32, 1e-3, [Some(1e-3), None]), row(64, 4e-3, [None, Some(5e-3)])];
        assert_eq!(
            growth_lines(&only_one)
                .lines()
                .filter(|l| l.starts_with("A step"))
                .count(),
            0
        );
        assert_eq!(growth_lines(&rows[..1]), "");
    }
}
