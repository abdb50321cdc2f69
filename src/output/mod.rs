//! Outputs of a run: everything that consumes a step as it ends is a
//! [`StepSink`].
//!
//! The sinks:
//!
//! - [`CsvWriter`] ([`csv`]): `vepic run --csv`, one row per step;
//! - [`ProfileWriter`] ([`profiles`]): `vepic run --profiles`, the scene's
//!   profiles in long form, one row per sample point and step;
//! - [`VtkWriter`] ([`vtk`]): `vepic run --vtk`, ParaView files of the mesh
//!   and the particles every N-th step and at the last;
//! - `record::Recorder` (feature `rerun`): `vepic run --record` and the
//!   window's record button, a Rerun `.rrd` file;
//! - the CLI's progress bar and probe summary (`src/bin/vepic/console.rs`), and any
//!   recorder the window is given (`gui::RecorderFactory`).
//!
//! Each is handed the model and the report right after [`Model::step`]
//! returned, with `model.step_count() == report.step`: the row of a step
//! holds the solution and the probes at the step's output time
//! [`StepReport::time`] (`crate::model`, "Output time": the end of the step,
//! `model.time()`, in a visco-elastic scene; its start in a viscous one,
//! whose flow is the configuration's instantaneous one), the particles and
//! the mesh at `model.time()`. In a viscous scene the outputs at the end
//! time come after the last step from [`Model::end_state`], handed to
//! [`StepSink::end_state`]. A sink writes its step through to disk before
//! [`StepSink::write`] returns, so a run that fails or is stopped later keeps
//! everything written before. [`check_outputs`] runs before any sink is
//! created.

pub mod check;
pub mod console;
pub mod csv;
pub mod profiles;
pub mod rows;
pub mod vtk;

pub use check::{check_outputs, check_vtk_dir};
pub use csv::CsvWriter;
pub use profiles::ProfileWriter;
pub use vtk::VtkWriter;

use crate::error::Result;
use crate::model::{Model, StepReport};

/// Something that consumes each step of a run. `Send`: the window's
/// recorder runs on the stepper's thread.
pub trait StepSink: Send {
    /// Writes one step, flushed to disk before it returns.
    fn write(&mut self, model: &Model, report: &StepReport) -> Result<()>;

    /// Called once after the run's last step (not after a failed step,
    /// whose model state is not a step's end) with the model and report of
    /// that step, which [`StepSink::write`] has already seen: for a sink
    /// that writes only some steps to add the last one.
    fn last_step(&mut self, _model: &Model, _report: &StepReport) -> Result<()> {
        Ok(())
    }

    /// Called once after the run's last step of a viscous scene, before
    /// [`StepSink::last_step`], with the outputs at the end time
    /// ([`Model::end_state`]: the flow of the final configuration; `step`
    /// the last step's, `dt` 0), which no step's report holds: for a sink
    /// that writes the probes to add that row.
    fn end_state(&mut self, _model: &Model, _report: &StepReport) -> Result<()> {
        Ok(())
    }

    /// Called when the window edits the model between steps
    /// ([`crate::model::Model::paint`]), with the model after the edit and
    /// a sentence saying what, where and when: for a sink that logs events.
    fn edit(&mut self, _model: &Model, _what: &str) -> Result<()> {
        Ok(())
    }

    /// Closes the output after the last step (also after a failed step, so
    /// what was written is complete); the sink is dropped afterwards.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}
