//! Edits of the running model from the window's paint tool: each is an
//! event of the run's timeline, logged by a recording, and kept for "Save
//! as scene…".
//!
//! Before an edit the worker keeps a snapshot of the model at that step
//! (unless the timeline has one there already: it holds the model after
//! the step, before any edit at it), so going back to that step undoes the
//! edit bit for bit, and any later snapshot is a state to branch from with
//! the edit in it. A rewind to step `n` keeps the edits made before step
//! `n` and drops the rest (those at `n` came after its snapshot).

use std::path::Path;

use super::State;
use crate::checkpoint::{Checkpoint, RunInfo};
use crate::model::{PaintReport, Stroke};

/// One edit: the stroke, the material it painted and when.
#[derive(Clone, Debug, PartialEq)]
pub struct Edit {
    /// The steps taken when it was made (it acts from the next).
    pub step: u64,
    pub time: f64,
    pub stroke: Stroke,
    /// Index into the scene's materials.
    pub material: usize,
    pub report: PaintReport,
}

impl State {
    /// Paints `stroke` with `material` between steps ([`crate::Model::paint`]);
    /// a refused edit changes nothing and says why.
    pub(super) fn paint(&mut self, stroke: Stroke, material: usize) {
        if self.broken {
            self.message = Some("the model is broken by a failed step: reset it (R)".into());
            return;
        }
        let step = self.model.step_count();
        if self.timeline.get(step).is_none() {
            self.snapshot();
        }
        match self.model.paint(&stroke, material) {
            Ok(report) => {
                let name = self.model.materials()[material].name.clone();
                let what = format!(
                    "painted `{name}` at step {step} (t = {:.6e}): {}; {} of {} particles inside changed",
                    self.model.time(),
                    stroke.describe(),
                    report.changed,
                    report.inside
                );
                if let Some((path, rec)) = self.recorder.as_mut()
                    && let Err(e) = rec.edit(&self.model, &what)
                {
                    self.message = Some(format!("recording to {} stopped: {e:#}", path.display()));
                    self.stop_recording();
                }
                self.edit_note = Some(what);
                self.edits.push(Edit {
                    step,
                    time: self.model.time(),
                    stroke,
                    material,
                    report,
                });
            }
            Err(e) => self.message = Some(format!("the edit was not applied: {e}")),
        }
    }

    /// The edits still in the run after going back to the snapshot of `step`.
    pub(super) fn drop_edits_from(&mut self, step: u64) {
        self.edits.retain(|e| e.step < step);
    }

    /// "Save as scene…": before the first step, the scene's text with the
    /// strokes as `[[geometry]]` entries ([`crate::scene::save`]), which
    /// `vepic run` reproduces; later, the scene's text as run and, beside
    /// it (`.npz`), a checkpoint of the edited state, which `vepic run
    /// --resume` continues.
    pub(super) fn save_scene(&mut self, path: &Path) {
        let result = if self.model.step_count() == 0 {
            let strokes: Vec<(Stroke, usize)> = self.edits.iter().map(|e| (e.stroke.clone(), e.material)).collect();
            crate::scene::save::with_strokes(&self.scene, &strokes)
                .map_err(anyhow::Error::from)
                .and_then(|text| Ok(std::fs::write(path, text)?))
                .map(|()| {
                    format!(
                        "saved the scene with {} edits as [[geometry]] to {} (vepic run reproduces it)",
                        strokes.len(),
                        path.display()
                    )
                })
        } else {
            let checkpoint = path.with_extension("npz");
            let run = RunInfo {
                scene_path: path.to_path_buf(),
                scene_text: self.scene.text.clone(),
                overrides: Vec::new(),
                until: None,
            };
            std::fs::write(path, &self.scene.text)
                .map_err(anyhow::Error::from)
                .and_then(|()| Ok(Checkpoint::of(&self.model, &run).write(&checkpoint)?))
                .map(|_| {
                    format!(
                        "saved step {}: the scene to {} and the edited state to {} (vepic run --resume {})",
                        self.model.step_count(),
                        path.display(),
                        checkpoint.display(),
                        checkpoint.display()
                    )
                })
        };
        match result {
            Ok(note) => self.checkpoint_note = Some(note),
            Err(e) => self.message = Some(format!("could not save the scene to {}: {e:#}", path.display())),
        }
    }
}
