//! Reading: a checkpoint file back into a model state, refusing one that is
//! not a checkpoint, is damaged, or is of another vepic version or format.

use std::io::Read;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::probe::Tracer;
use crate::stokes::{PressureHistory, StokesSolution};
use crate::swarm::{History, Swarm};

use super::npy::{Elem, parse_npy};
use super::validate::validate;
use super::{Checkpoint, EXTENSION, FORMAT, MAX_META_BYTES, Meta, ModelState, VERSION, history_columns_mut};

impl Checkpoint {
    /// Reads a checkpoint; a file that is not one, is damaged (truncated,
    /// a checksum that does not match) or was written by another vepic
    /// version or format is refused with a message that says so (bad
    /// input, exit status 2).
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let refuse = |message: String| Error::Output {
            path: path.to_path_buf(),
            message,
        };
        // Only a regular file: a FIFO would block the open (and a device
        // or a folder is no checkpoint).
        let kind = std::fs::metadata(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !kind.is_file() {
            return Err(refuse(format!(
                "not a regular file ({}): a checkpoint is a .{EXTENSION} file written by `vepic run --checkpoint-every`",
                file_kind(&kind)
            )));
        }
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut zip = zip::ZipArchive::new(std::io::BufReader::with_capacity(1 << 20, file)).map_err(|e| {
            refuse(format!(
                "not a readable vepic checkpoint (a .{EXTENSION} archive): truncated or another kind of file ({e})"
            ))
        })?;
        // The archive's index keeps one entry per name: a name twice would
        // leave one of them unread.
        if zip.has_duplicate_names() {
            return Err(refuse(
                "not a vepic checkpoint, or a damaged one: an entry's name appears twice in the archive".into(),
            ));
        }
        // Every entry read to its end, so every CRC-32 is checked.
        let mut entries = std::collections::HashMap::new();
        for k in 0..zip.len() {
            let mut f = zip
                .by_index(k)
                .map_err(|e| refuse(format!("damaged checkpoint: entry {k} does not read ({e})")))?;
            let name = f
                .name()
                .map_err(|e| refuse(format!("damaged checkpoint: entry {k} has no readable name ({e})")))?
                .into_owned();
            // meta.toml is read up to its cap (the scene it holds is capped
            // as a scene file is), whatever size the archive claims for it.
            let cap = if name == "meta.toml" { MAX_META_BYTES } else { u64::MAX };
            let mut bytes = Vec::with_capacity(f.size().min(cap) as usize);
            (&mut f)
                .take(cap.saturating_add(1))
                .read_to_end(&mut bytes)
                .map_err(|e| refuse(format!("damaged checkpoint: `{name}` does not read back ({e})")))?;
            if bytes.len() as u64 > cap {
                return Err(refuse(format!(
                    "not a vepic checkpoint, or a damaged one: `{name}` is larger than {} MiB",
                    cap >> 20
                )));
            }
            if entries.insert(name.clone(), bytes).is_some() {
                return Err(refuse(format!(
                    "not a vepic checkpoint, or a damaged one: the entry `{name}` appears twice"
                )));
            }
        }
        let Some(meta_text) = entries.get("meta.toml") else {
            return Err(refuse("not a vepic checkpoint: the archive has no meta.toml".into()));
        };
        let mut unknown: Vec<&String> = entries.keys().filter(|n| !is_entry_name(n)).collect();
        unknown.sort();
        if let Some(name) = unknown.first() {
            return Err(refuse(format!(
                "not a vepic checkpoint, or a damaged one: it has an unknown entry `{name}`"
            )));
        }
        let meta_text =
            std::str::from_utf8(meta_text).map_err(|_| refuse("damaged checkpoint: meta.toml is not text".into()))?;
        // The format and version first: a file of another format says so,
        // rather than failing on a field its format did not have.
        #[derive(Deserialize)]
        struct Header {
            format: u32,
            version: String,
        }
        if let Ok(h) = toml::from_str::<Header>(meta_text)
            && (h.format != FORMAT || h.version != VERSION)
        {
            return Err(refuse(format!(
                "written by vepic {} (checkpoint format {}); this is vepic {VERSION} (format {FORMAT}), which resumes only its own checkpoints",
                h.version, h.format
            )));
        }
        let meta: Meta = toml::from_str(meta_text).map_err(|e| {
            refuse(format!(
                "not a vepic checkpoint, or a damaged one: meta.toml: {}",
                e.message()
            ))
        })?;
        let opt = |name: &str| -> Result<Option<&[u8]>> { Ok(entries.get(&format!("{name}.npy")).map(Vec::as_slice)) };
        let need = |name: &str| -> Result<&[u8]> {
            opt(name)?.ok_or_else(|| refuse(format!("not a vepic checkpoint, or a damaged one: it has no `{name}`")))
        };
        let typed = |name: &str, bytes: &[u8]| -> Result<Vec<f64>> {
            parse_npy::<f64>(bytes).map_err(|why| refuse(format!("damaged checkpoint: `{name}` is {why}")))
        };
        fn parse_as<T: Elem>(path: &Path, name: &str, bytes: &[u8]) -> Result<Vec<T>> {
            parse_npy::<T>(bytes).map_err(|why| Error::Output {
                path: path.to_path_buf(),
                message: format!("damaged checkpoint: `{name}` is {why}"),
            })
        }
        let f64s = |name: &str| -> Result<Vec<f64>> { typed(name, need(name)?) };
        let opt_f64s = |name: &str| -> Result<Option<Vec<f64>>> { opt(name)?.map(|b| typed(name, b)).transpose() };
        let mut history = History::default();
        for (name, col) in history_columns_mut(&mut history) {
            *col = opt_f64s(&format!("particles/{name}"))?.unwrap_or_default();
        }
        let swarm = Swarm {
            x: f64s("particles/x")?,
            z: f64s("particles/z")?,
            material: parse_as::<u16>(path, "particles/material", need("particles/material")?)?,
            weight: f64s("particles/weight")?,
            element: parse_as::<u32>(path, "particles/element", need("particles/element")?)?,
            xi: f64s("particles/xi")?,
            eta: f64s("particles/eta")?,
            history,
            cell_start: parse_as::<u64>(path, "cells/cell_start", need("cells/cell_start")?)?
                .into_iter()
                .map(|c| c as usize)
                .collect(),
            scratch: Default::default(),
        };
        let tx = f64s("tracers/x")?;
        let tz = f64s("tracers/z")?;
        let inside = parse_as::<u8>(path, "tracers/inside", need("tracers/inside")?)?;
        if tz.len() != tx.len() || inside.len() != tx.len() {
            return Err(refuse("damaged checkpoint: the tracer columns differ in length".into()));
        }
        let tracers = (0..tx.len())
            .map(|k| Tracer {
                x: tx[k],
                z: tz[k],
                inside: inside[k] != 0,
            })
            .collect();
        let velocity_history = match (meta.velocity_history_time, opt_f64s("state/velocity_history")?) {
            (Some(t), Some(v)) => Some((t, v)),
            (None, None) => None,
            _ => {
                return Err(refuse(
                    "damaged checkpoint: the velocity history lacks its time or values".into(),
                ));
            }
        };
        let topography_previous = match (meta.topography_previous_dt, opt_f64s("state/topography_previous")?) {
            (Some(dt), Some(h)) => Some((dt, h)),
            (None, None) => None,
            _ => {
                return Err(refuse(
                    "damaged checkpoint: the previous topography lacks its step or values".into(),
                ));
            }
        };
        let pressure_history = {
            let times = &meta.pressure_history_times;
            let values = opt_f64s("state/pressure_history")?.unwrap_or_default();
            if times.is_empty() != values.is_empty() || (!times.is_empty() && values.len() % times.len() != 0) {
                return Err(refuse(
                    "damaged checkpoint: the pressure history's values do not match its times".into(),
                ));
            }
            if times.len() > PressureHistory::POINTS
                || times.iter().any(|t| !t.is_finite())
                || times.windows(2).any(|w| w[1] <= w[0])
            {
                return Err(refuse(format!(
                    "damaged checkpoint: the pressure history's times {times:?} are not at most {} increasing times",
                    PressureHistory::POINTS
                )));
            }
            let per_point = if times.is_empty() {
                0
            } else {
                values.len() / times.len()
            };
            PressureHistory {
                points: times
                    .iter()
                    .zip(values.chunks(per_point.max(1)))
                    .map(|(&t, p)| (t, p.to_vec()))
                    .collect(),
            }
        };
        let state = ModelState {
            xs: f64s("mesh/xs")?,
            zs: f64s("mesh/zs")?,
            swarm,
            yield_scale: f64s("state/yield_scale")?,
            solution: StokesSolution {
                velocity: f64s("solution/velocity")?,
                pressure: f64s("solution/pressure")?,
            },
            previous_solution: StokesSolution {
                velocity: f64s("previous_solution/velocity")?,
                pressure: f64s("previous_solution/pressure")?,
            },
            time: meta.time,
            step_count: meta.step,
            last_max_speed: meta.last_max_speed,
            stabilization_dt: meta.stabilization_dt,
            velocity_history,
            pressure_history,
            topography: f64s("state/topography")?,
            topography_previous,
            tracers,
            temperature: opt_f64s("nodes/temperature")?,
            steady_steps: meta.steady_steps as usize,
            steady_last: f64s("state/steady_last")?,
            steady_last_time: meta.steady_last_time,
            rate_reference: meta.rate_reference,
            factored_matrix: f64s("solver/factored_matrix")?,
            factor_state: meta.factor_state,
        };
        validate(&meta, &state).map_err(|m| refuse(format!("damaged checkpoint: {m}")))?;
        Ok(Checkpoint { meta, state })
    }
}

/// Whether `name` is an entry of the layout (module docs).
fn is_entry_name(name: &str) -> bool {
    const NAMES: &[&str] = &[
        "mesh/xs",
        "mesh/zs",
        "particles/x",
        "particles/z",
        "particles/material",
        "particles/weight",
        "particles/element",
        "particles/xi",
        "particles/eta",
        "particles/tau_xx",
        "particles/tau_xz",
        "particles/spin",
        "particles/pressure",
        "particles/plastic_strain",
        "particles/plastic_fraction",
        "cells/cell_start",
        "solution/velocity",
        "solution/pressure",
        "previous_solution/velocity",
        "previous_solution/pressure",
        "state/yield_scale",
        "state/topography",
        "state/steady_last",
        "state/velocity_history",
        "state/pressure_history",
        "state/topography_previous",
        "tracers/x",
        "tracers/z",
        "tracers/inside",
        "nodes/temperature",
        "solver/factored_matrix",
    ];
    name == "meta.toml" || name.strip_suffix(".npy").is_some_and(|n| NAMES.contains(&n))
}

/// What kind of file `m` is, for a message.
fn file_kind(m: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
    }
    if m.is_dir() { "a folder" } else { "not a file" }
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;
    use crate::checkpoint::npy::npy;

    /// A zip that is not a checkpoint (a NumPy archive of something else).
    #[test]
    fn a_zip_without_meta_is_refused() {
        let path = std::env::temp_dir().join(format!("vepic-foreign-{}.npz", std::process::id()));
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        zip.start_file("x.npy", zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(&npy(&[1.0f64, 2.0])).unwrap();
        zip.finish().unwrap();
        let err = Checkpoint::read(&path).unwrap_err().to_string();
        let _ = std::fs::remove_file(&path);
        assert!(err.contains("no meta.toml"), "{err}");
    }
}
