//! What a resumed run may change with `--set`: the fields that say how
//! the stored state is stepped on (time control, the solver), what is
//! printed or shown (texts, the view) and what is read off it (profiles).
//! Everything else describes the model the state is of (its mesh,
//! particles, materials, geometry, boundary, gravity, elasticity,
//! temperature, probes and their tracers, the analytic solution, the
//! steady-state stop's watched probes): a change there would run on from
//! a state of another model, or fail later on a state that no longer fits
//! (a boundary condition changes the matrix the stored factor is of).
//! `docs/outputs.md` lists the same table.

use std::path::Path;

use crate::error::{Error, Result, SceneLocation};

/// The fields, and the tables whose fields, a resume may set.
pub const RESUMABLE: &[&str] = &[
    "title",
    "description",
    "units",
    "time_unit",
    "view",
    "profiles",
    "solver",
    "time.courant",
    "time.dt_max",
    "time.end",
    "time.stabilization",
];

/// Whether a resume may set the dotted `field` ([`RESUMABLE`]).
pub fn may_change(field: &str) -> bool {
    RESUMABLE
        .iter()
        .any(|r| field == *r || field.strip_prefix(r).is_some_and(|rest| rest.starts_with('.')))
}

/// Refuses (bad input, exit status 2) the first `--set KEY=VALUE` of a
/// resume of `file` whose key is not one a resume may change, naming it.
pub fn check_overrides(file: &Path, set: &[String]) -> Result<()> {
    for o in set {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        if !may_change(key) {
            return Err(Error::Scene {
                location: SceneLocation {
                    file: file.to_path_buf(),
                    line: None,
                    column: None,
                    field: Some(key.to_string()),
                },
                message: format!(
                    "--set {key} with --resume: the checkpoint's state is of its scene's model, so a resume may change \
                     only {} (docs/outputs.md, Checkpoints)",
                    RESUMABLE.join(", ")
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resumable_fields_are_matched_by_whole_segments() {
        for ok in [
            "time.dt_max",
            "solver.penalty",
            "view.colour",
            "title",
            "profiles.0.name",
        ] {
            assert!(may_change(ok), "{ok}");
        }
        for refused in [
            "time",
            "time.steady.rate",
            "time.dt_maximum",
            "solvers.x",
            "temperature.rayleigh",
            "boundary.top",
            "mesh.nx",
        ] {
            assert!(!may_change(refused), "{refused}");
        }
    }
}
