//! `vepic sweep SPEC.toml --out DIR`: many independent runs of one scene
//! over a grid (or list) of `--set` values ([`spec`]), each cell one
//! `vepic run` in a process of its own, merged into one CSV and the map the
//! stability modes draw ([`merge`]).
//!
//! Executors: on this machine, `--jobs N` cells at a time, one per core by
//! default, each with `cores / N` threads ([`local`]); on a cluster, one
//! `sbatch --array` job over the cells, waited for and then collected
//! ([`slurm`]). Both run a cell the same way ([`local::run_cell`]) into
//! `DIR/cells/NNNN/`: the run's per-step CSV (`steps.csv`) and its record
//! (`cell.toml`), each written under a temporary name and renamed into
//! place, the record last. A cell with a record for the same scene,
//! overrides, steps and time is finished and is not run again, so a sweep
//! stopped part-way (or a cluster job cut short) is continued by running
//! the same command again.

pub mod local;
pub mod merge;
pub mod slurm;
pub mod spec;
pub mod stability;

use std::path::{Path, PathBuf};

use anyhow::Context;

pub use spec::{Cell, Classify, Mode, SweepSpec};

/// The command line of `vepic sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The sweep file (the scene, the `--set` keys and their values, the map).
    pub spec: PathBuf,
    /// Folder of the cells' runs, results.csv and map.md (made where missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Cells run at a time on this machine (default: one per core).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "slurm")]
    pub jobs: Option<u64>,
    /// Steps per cell, instead of the sweep file's `steps`.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: Option<u64>,
    /// Submit the unfinished cells as one Slurm job array (`sbatch --array`),
    /// wait for it, and collect the results.
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition (`sbatch --partition`).
    #[arg(long, value_name = "NAME", requires = "slurm")]
    pub partition: Option<String>,
    /// Time limit of each cell's task (`sbatch --time`, e.g. 01:00:00).
    #[arg(long, value_name = "LIMIT", requires = "slurm")]
    pub time: Option<String>,
    /// Cores of each cell's task (`sbatch --cpus-per-task`; the run's threads).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "slurm",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub cpus_per_task: u64,
    /// Any other sbatch option, passed through (repeatable), e.g. `--sbatch-arg=--account=geo`.
    #[arg(
        long = "sbatch-arg",
        value_name = "ARG",
        requires = "slurm",
        allow_hyphen_values = true
    )]
    pub sbatch_args: Vec<String>,
    /// Run this one cell and record it (what each task of the Slurm job does).
    #[arg(long, value_name = "K", hide = true, conflicts_with = "slurm")]
    pub cell: Option<usize>,
}

/// A sweep ready to run: the checked spec, where its cells go, and the
/// binary that runs them.
pub struct Plan {
    pub spec: SweepSpec,
    pub cells: Vec<Cell>,
    /// The output folder, absolute.
    pub out: PathBuf,
    /// The `vepic` binary each cell runs.
    pub exe: PathBuf,
    /// FNV-1a digest of the scene's text (hex).
    pub scene_digest: String,
}

/// The 64-bit FNV-1a digest of `bytes`, in hex.
fn fnv1a(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{h:016x}")
}

impl Plan {
    /// Checks the spec (`steps` replaced where given) and makes the output folder.
    pub fn new(spec_path: &Path, out: &Path, steps: Option<u64>, exe: PathBuf) -> anyhow::Result<Plan> {
        let mut spec = SweepSpec::load(spec_path)?;
        if steps.is_some() {
            spec.steps = steps;
        }
        std::fs::create_dir_all(out.join("cells")).with_context(|| format!("creating {}", out.display()))?;
        let out = std::fs::canonicalize(out).with_context(|| format!("resolving {}", out.display()))?;
        let cells = spec.cells();
        let text = std::fs::read(&spec.scene).with_context(|| format!("reading {}", spec.scene.display()))?;
        let scene_digest = fnv1a(&text);
        Ok(Plan {
            spec,
            cells,
            out,
            exe,
            scene_digest,
        })
    }

    /// The folder of cell `k`.
    pub fn cell_dir(&self, k: usize) -> PathBuf {
        self.out.join("cells").join(format!("{k:04}"))
    }

    /// The cells without a record of their present run.
    pub fn unfinished(&self) -> Vec<usize> {
        self.cells
            .iter()
            .filter(|c| local::finished(self, c).is_none())
            .map(|c| c.index)
            .collect()
    }
}

/// `vepic sweep`: [`execute`], then the map to the standard output.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    if let Some((plan, merged)) = execute(args)? {
        use std::io::Write;
        let map = merge::map_markdown(&plan, &merged);
        std::io::stdout().write_all(map.as_bytes()).context("writing the map")?;
    }
    Ok(())
}

/// Runs the unfinished cells (or with `--cell`, that one, returning None)
/// and writes `results.csv` and `map.md`.
pub fn execute(args: &SweepArgs) -> anyhow::Result<Option<(Plan, merge::Merged)>> {
    let exe = std::env::current_exe().context("locating the vepic binary that runs the cells")?;
    let plan = Plan::new(&args.spec, &args.out, args.steps, exe)?;
    if let Some(k) = args.cell {
        let cell = plan
            .cells
            .get(k)
            .ok_or_else(|| crate::Error::Parameter(format!("--cell {k}: the sweep has {} cells", plan.cells.len())))?;
        if local::finished(&plan, cell).is_none() {
            local::run_cell(&plan, cell, None)?;
        }
        return Ok(None);
    }
    let start = std::time::Instant::now();
    let pending = plan.unfinished();
    let done = plan.cells.len() - pending.len();
    if done > 0 {
        crate::note!(
            "{} of {} cells finished already in {}; running the other {}",
            done,
            plan.cells.len(),
            plan.out.display(),
            pending.len()
        );
    }
    if !pending.is_empty() {
        if args.slurm {
            let options = slurm::Options {
                partition: args.partition.clone(),
                time: args.time.clone(),
                cpus_per_task: args.cpus_per_task,
                extra: args.sbatch_args.clone(),
            };
            slurm::run(&plan, &pending, &options)?;
        } else {
            let cores = std::thread::available_parallelism().map_or(1, usize::from);
            let jobs = args.jobs.map_or(cores, |j| j as usize);
            local::run_all(&plan, &pending, jobs, cores)?;
        }
    }
    let missing = plan.unfinished();
    anyhow::ensure!(
        missing.is_empty(),
        "{} cells have no result: {} (their folders under {}; run the command again to retry them)",
        missing.len(),
        missing.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(", "),
        plan.out.join("cells").display()
    );
    let merged = merge::merge(&plan)?;
    merge::write(&plan, &merged)?;
    let map = merge::map_markdown(&plan, &merged);
    std::fs::write(plan.out.join("map.md"), &map)
        .with_context(|| format!("writing {}", plan.out.join("map.md").display()))?;
    crate::note!(
        "{} cells ({} run now) in {:.1} s: {} and {}",
        plan.cells.len(),
        pending.len(),
        start.elapsed().as_secs_f64(),
        plan.out.join("results.csv").display(),
        plan.out.join("map.md").display()
    );
    Ok(Some((plan, merged)))
}
