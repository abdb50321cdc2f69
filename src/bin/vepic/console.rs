//! The console of a run: its progress bar, the warnings of each step, and
//! the summary of each probe's error against its analytic value.

use vepic::model::StepWarning;
use vepic::output::StepSink;
use vepic::probe::AnalyticError;
use vepic::scene::Scene;
use vepic::{Model, StepReport, note};

/// One probe's comparison with its analytic value over a run.
#[derive(Clone, Default)]
struct ProbeError {
    /// Over the steps where the probe could be read.
    run: AnalyticError,
    /// The same before the first yielding step (analytic solutions have no yield).
    before_yield: AnalyticError,
    /// The first step at which the probe read NaN, and why.
    nan_from: Option<(u64, String)>,
}

/// The command line's own sink: the progress bar, the warnings of each
/// step, and each probe's error against its analytic value for the summary.
pub(crate) struct Progress {
    bar: indicatif::ProgressBar,
    time_unit: String,
    /// None of the analytic solutions has yield (the scene warns): with a
    /// yield law their errors are split at the first yielding step.
    scene_yields: bool,
    first_yield: Option<u64>,
    /// The first step beyond the Jaumann bound (step, time), the most
    /// particles beyond it in a step.
    jaumann_from: Option<(u64, f64)>,
    jaumann_most: usize,
    probes: Vec<ProbeError>,
}

impl Progress {
    /// Prints a step's warnings ([`vepic::model::Stepper::step`]), even with
    /// `-q`: an accepted step that did not converge, a step beyond the
    /// Courant limit, and once each time the stress crosses it, the Jaumann
    /// bound (as the window shows them).
    pub fn warn(&self, r: &StepReport, warnings: &[StepWarning]) {
        for w in warnings {
            self.bar
                .suspend(|| note!("warning: step {} (t = {:.6e}): {w}", r.step, r.time));
        }
    }

    pub(crate) fn new(model: &Model, scene: &Scene, steps: Option<u64>, quiet: bool) -> Progress {
        let bar = if quiet {
            indicatif::ProgressBar::hidden()
        } else {
            let len = steps.unwrap_or(0);
            let b = indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::stderr());
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} step {pos} {msg} [{elapsed_precise}]")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            );
            b
        };
        Progress {
            bar,
            time_unit: scene.time_unit.clone(),
            scene_yields: model.terms().plastic,
            first_yield: None,
            jaumann_from: None,
            jaumann_most: 0,
            probes: vec![ProbeError::default(); model.probes().len()],
        }
    }

    /// The summary lines of the probes, after the last step `r`.
    pub(crate) fn summary(&self, model: &Model, r: &StepReport) -> Vec<String> {
        let mut lines = Vec::new();
        for (k, p) in model.probes().iter().enumerate() {
            let e = &self.probes[k];
            let mut line = match r.analytic[k] {
                // A published steady state: the error that counts is the last step's.
                Some(a) if p.analytic.is_none() => format!(
                    "  {} = {:.6e} (reference {a:.6e}); relative error {:+.4} %{}",
                    p.name,
                    r.probes[k],
                    100.0 * (r.probes[k] / a - 1.0),
                    if model.steady() {
                        " at steady state"
                    } else {
                        " (not steady yet)"
                    }
                ),
                Some(a) => {
                    let over = if e.nan_from.is_some() {
                        "the steps it could be read"
                    } else {
                        "the run"
                    };
                    format!(
                        "  {} = {:.6e} (analytic {a:.6e}); max relative error over {over} {:.3} %",
                        p.name,
                        r.probes[k],
                        100.0 * e.run.max_relative()
                    )
                }
                None => format!("  {} = {:.6e}", p.name, r.probes[k]),
            };
            let zeros = e.run.undefined_relative();
            if zeros > 0 {
                line.push_str(&format!(
                    " (without the {zeros} steps whose analytic value is 0, where it is undefined)"
                ));
            }
            if r.analytic[k].is_some() && self.scene_yields {
                line.push_str(&match self.first_yield {
                    Some(s) => format!(
                        "; the analytic solution has no yield: {:.3} % before the first yield at step {s}",
                        100.0 * e.before_yield.max_relative()
                    ),
                    None => "; the analytic solution has no yield (nothing yielded)".to_string(),
                });
            }
            if let Some((s, why)) = &e.nan_from {
                line.push_str(&format!("; NaN from step {s} on: {why}"));
            }
            lines.push(line);
        }
        if let Some((step, time)) = self.jaumann_from {
            lines.push(format!(
                "  beyond the Jaumann bound (√J₂ > μ) from step {step} (t = {time:.6e} {}) on, in up to {} particles: \
                 the Jaumann-rate model is unstable there",
                self.time_unit, self.jaumann_most
            ));
        }
        lines
    }
}

impl StepSink for Progress {
    /// Prints the step's warnings (even with `-q`), accumulates the probe
    /// errors, advances the bar; never fails.
    fn write(&mut self, model: &Model, r: &StepReport) -> vepic::Result<()> {
        let bar = &self.bar;
        if r.over_jaumann_bound > 0 && self.jaumann_from.is_none() {
            self.jaumann_from = Some((r.step, r.time));
        }
        self.jaumann_most = self.jaumann_most.max(r.over_jaumann_bound);
        if self.scene_yields && self.first_yield.is_none() && r.nonlinear.yielding > 0 {
            self.first_yield = Some(r.step);
        }
        for (k, e) in self.probes.iter_mut().enumerate() {
            let v = r.probes[k];
            if v.is_nan() && e.nan_from.is_none() {
                // Once, when it starts: the CSV column reads NaN from here.
                let why = vepic::probe::unreadable(model, &model.probes()[k]).unwrap_or_else(|| "it reads NaN".into());
                bar.suspend(|| {
                    note!(
                        "warning: step {} (t = {:.6e}): probe `{}` cannot be read from this step on: {why}",
                        r.step,
                        r.time,
                        model.probes()[k].name
                    )
                });
                e.nan_from = Some((r.step, why));
            }
            if let Some(a) = r.analytic[k] {
                // An unreadable probe is kept out of the maximum and reported on its own.
                e.run.add(v, a);
                if self.first_yield.is_none() {
                    e.before_yield.add(v, a);
                }
            }
        }
        bar.set_position(r.step);
        bar.set_message(format!("t = {:.4e} {} dt = {:.3e}", model.time(), self.time_unit, r.dt));
        Ok(())
    }

    fn finish(&mut self) -> vepic::Result<()> {
        self.bar.finish_and_clear();
        Ok(())
    }
}
