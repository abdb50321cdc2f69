//! `vepic stability --lid-regimes` as a sweep: the map's scene and grid
//! written into `OUT/sweep/` as a scene file and a sweep file, run by the
//! local executor (every core, resumable), and the merged results
//! written in the map's own format (`lid-regimes.csv`, `lid-regimes.md`).

use std::path::Path;

use anyhow::Context;

use super::SweepArgs;
use crate::stability::{LID_SCENE, LidCell, lid_csv, lid_grid, lid_markdown};

/// The sweep file of the lid map: [`lid_grid`] over the scene beside it.
pub fn lid_sweep_text(quick: bool, steps: u64) -> String {
    let (cohesions, moduli) = lid_grid(quick);
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ");
    format!(
        "# The lid-regime map of `vepic stability --lid-regimes`.\n\
         scene = \"lid-regimes.toml\"\nsteps = {steps}\n\n\
         [[parameters]]\nkey = \"materials.mantle.yield.cohesion\"\nvalues = [{}]\n\n\
         [[parameters]]\nkey = \"materials.mantle.shear_modulus\"\nvalues = [{}]\n\n\
         [map]\nclassify = \"lid-regimes\"\n",
        list(&cohesions),
        list(&moduli)
    )
}

/// A status or regime of the merged table as the map's own words.
fn word(s: &str, words: &[&'static str]) -> &'static str {
    words.iter().copied().find(|w| *w == s).unwrap_or("")
}

/// Runs the lid map as a sweep (the cells by this process's binary, the
/// command line's) and writes `lid-regimes.csv` and `lid-regimes.md` into
/// `out`; the sweep's own files are in `out/sweep/`.
pub fn run_lid_regimes(quick: bool, steps: u64, out: &Path) -> anyhow::Result<()> {
    let dir = out.join("sweep");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(dir.join("lid-regimes.toml"), LID_SCENE).with_context(|| format!("writing {}", dir.display()))?;
    let spec = dir.join("lid-regimes.sweep.toml");
    std::fs::write(&spec, lid_sweep_text(quick, steps)).with_context(|| format!("writing {}", spec.display()))?;
    let start = std::time::Instant::now();
    let args = SweepArgs {
        spec,
        out: dir.clone(),
        jobs: None,
        steps: None,
        slurm: false,
        partition: None,
        time: None,
        cpus_per_task: 1,
        sbatch_args: Vec::new(),
        cell: None,
    };
    let (plan, merged) = super::execute(&args)?.context("the lid map's sweep ran no cells")?;
    let total = start.elapsed().as_secs_f64();
    let num = |r: usize, name: &str| merged.field(r, name).parse::<f64>().unwrap_or(f64::NAN);
    let mut cells = Vec::new();
    for (r, cell) in plan.cells.iter().enumerate() {
        let record = super::local::finished(&plan, cell).context("a cell of the lid map has no result")?;
        let mobility = [num(r, "mobility_mean"), num(r, "mobility_min"), num(r, "mobility_max")];
        cells.push(LidCell {
            cohesion: num(r, "materials.mantle.yield.cohesion"),
            shear_modulus: num(r, "materials.mantle.shear_modulus"),
            status: word(merged.field(r, "status"), &["stable", "unstable", "error"]),
            steps: merged.field(r, "step").parse().unwrap_or(0),
            time: num(r, "time"),
            speed_ratio: num(r, "max_speed_over_reference"),
            mobility: mobility
                .iter()
                .all(|m| m.is_finite())
                .then_some((mobility[0], mobility[1], mobility[2])),
            regime: word(
                merged.field(r, "regime"),
                &["stagnant", "mobile", "episodic", "transitional"],
            ),
            message: merged.field(r, "message").trim_matches('"').to_string(),
            wall_s: record.wall_s,
        });
    }
    let csv = lid_csv(&cells);
    let mut md = lid_markdown(&cells, quick, steps);
    md.push_str(&format!("\n{} cells in {total:.0} s.\n", cells.len()));
    std::fs::write(out.join("lid-regimes.csv"), &csv).with_context(|| format!("writing {}", out.display()))?;
    std::fs::write(out.join("lid-regimes.md"), &md).with_context(|| format!("writing {}", out.display()))?;
    use std::io::Write;
    std::io::stdout().write_all(md.as_bytes()).context("writing the map")?;
    Ok(())
}
