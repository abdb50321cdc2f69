//! The Slurm executor: one job array over the unfinished cells, each task
//! `vepic sweep SPEC --out DIR --cell $SLURM_ARRAY_TASK_ID` (which runs
//! and records that one cell as the local executor does), submitted with
//! `sbatch --parsable --wait` so the command returns when every task has
//! ended; the results are then collected from the cells' folders (the
//! folder must be on a file system the nodes share, as a cluster's home
//! or scratch is).
//!
//! The sbatch program is `$VEPIC_SBATCH` where set (a wrapper that adds a
//! site's options), else `sbatch`.

use std::path::Path;
use std::process::Command;

use anyhow::Context;

use super::Plan;

/// The sbatch options of the job.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub partition: Option<String>,
    pub time: Option<String>,
    pub cpus_per_task: u64,
    /// Passed through, each a `#SBATCH` line.
    pub extra: Vec<String>,
}

/// A word for a POSIX shell, single-quoted.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Sorted indices as Slurm's array list: `0-3,7,9-10`.
pub fn array_list(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// The job script: one array task per pending cell, its output in
/// `cells/slurm-<task>.out`, its threads the task's cores.
pub fn script(plan: &Plan, pending: &[usize], options: &Options) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let spec = std::fs::canonicalize(&plan.spec.path).unwrap_or_else(|_| plan.spec.path.clone());
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={}\n", job_name(&spec)));
    s.push_str(&format!("#SBATCH --array={}\n", array_list(pending)));
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        plan.out.join("cells").join("slurm-%a.out").display()
    ));
    s.push_str("#SBATCH --ntasks=1\n");
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", options.cpus_per_task));
    if let Some(p) = &options.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &options.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    for a in &options.extra {
        s.push_str(&format!("#SBATCH {a}\n"));
    }
    s.push_str("# Each task runs one cell of the sweep and records it in its folder.\n");
    s.push_str("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n");
    s.push_str(&format!(
        "exec {} sweep {} --out {}{} --cell \"$SLURM_ARRAY_TASK_ID\"\n",
        q(&plan.exe),
        q(&spec),
        q(&plan.out),
        plan.spec.steps.map_or(String::new(), |n| format!(" --steps {n}"))
    ));
    s
}

/// `vepic-` and the sweep file's stem, in the characters job names keep.
fn job_name(spec: &Path) -> String {
    let stem = spec
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("vepic-{clean}")
}

/// Writes `DIR/sweep.sbatch`, submits it, and waits for every task to end.
/// A task that failed is not an error here: its cell is left without a
/// record, which the caller reports (with its `slurm-<task>.out`).
pub fn run(plan: &Plan, pending: &[usize], options: &Options) -> anyhow::Result<()> {
    let path = plan.out.join("sweep.sbatch");
    super::local::write_atomic(&path, script(plan, pending, options).as_bytes())?;
    let sbatch = std::env::var_os("VEPIC_SBATCH").unwrap_or_else(|| "sbatch".into());
    crate::note!(
        "submitting {} cells as a Slurm job array ({}); waiting for it to end",
        pending.len(),
        path.display()
    );
    let start = std::time::Instant::now();
    let output = Command::new(&sbatch)
        .args(["--parsable", "--wait"])
        .arg(&path)
        .output()
        .with_context(|| format!("running {} (is Slurm installed here?)", sbatch.to_string_lossy()))?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let job = stdout.lines().next().unwrap_or("").trim().to_string();
    anyhow::ensure!(
        !job.is_empty() || output.status.success(),
        "{} {}: {}",
        sbatch.to_string_lossy(),
        path.display(),
        String::from_utf8_lossy(&output.stderr).trim()
    );
    if !output.status.success() {
        crate::note!(
            "job {job}: some tasks failed ({}); their output is in {}",
            String::from_utf8_lossy(&output.stderr).trim(),
            plan.out.join("cells").join("slurm-<task>.out").display()
        );
    }
    crate::note!("job {job} ended after {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_lists_compress_runs() {
        assert_eq!(array_list(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_list(&[0, 2, 3, 7, 9, 10]), "0,2-3,7,9-10");
        assert_eq!(array_list(&[5]), "5");
    }

    #[test]
    fn quoting_survives_quotes() {
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
    }
}
