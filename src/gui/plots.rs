//! Probe plots: each probe against model time, its analytic curve where the
//! scene gives one, and the running error.
//!
//! Probes of one scene can differ by orders of magnitude (plate depths near
//! 0.9 beside a yielding fraction near 0.01): on one axis all but the
//! largest look flat. With own scales (the default where a scene has more
//! than one probe) each probe is drawn over its own range, 0 at its
//! smallest value so far and 1 at its largest (its analytic curve on the
//! same scale), the legend gives its current value and range, and hovering
//! a curve shows the probe's own value.

use eframe::egui;
use egui_plot::{HoverPosition, Legend, Line, LineStyle, Plot, PlotPoints, Points};

use super::panels::Commands;
use super::worker::{Command, ProbeSeries, PublishedFrame};

/// The probe plot's panel: whether each probe is drawn over its own range,
/// and the names of the curves it drew last (tests read them).
#[derive(Clone, Debug)]
pub struct ProbePlot {
    pub own_scales: bool,
    pub drawn: Vec<String>,
}

impl Default for ProbePlot {
    fn default() -> Self {
        ProbePlot {
            own_scales: true,
            drawn: Vec::new(),
        }
    }
}

/// The earlier runs' colours, oldest first (muted, under the running run's).
const EARLIER_COLOURS: [egui::Color32; 5] = [
    egui::Color32::from_rgb(120, 160, 220),
    egui::Color32::from_rgb(220, 150, 90),
    egui::Color32::from_rgb(130, 190, 120),
    egui::Color32::from_rgb(200, 120, 180),
    egui::Color32::from_rgb(170, 170, 170),
];

/// One probe's curves in the plot: the probe, its legend names (value and
/// range with own scales) and the range that maps its curve back.
#[derive(Clone)]
struct Series {
    probe: String,
    name: String,
    analytic: String,
    range: Option<(f64, f64)>,
}

/// A probe's range over its values and analytic values so far (finite ones).
fn series_range(p: &ProbeSeries) -> Option<(f64, f64)> {
    let (lo, hi) = p
        .values
        .iter()
        .copied()
        .chain(p.analytic.iter().flatten().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    (lo <= hi).then_some((lo, hi))
}

/// `v` on a probe's own scale: 0 at `lo`, 1 at `hi` (0.5 for a constant probe).
fn to_own_scale(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }
}

impl ProbePlot {
    /// Probe values (left) and relative errors against the analytic curves (right).
    /// The earlier runs (resets, rewinds) are drawn faded, named by what
    /// differs in them from the running model; "clear runs" forgets them.
    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let mut out = Vec::new();
        ui.horizontal(|ui| {
            if frame.probes.len() > 1 {
                ui.checkbox(&mut self.own_scales, "own scale per probe")
                    .on_hover_text("each probe from its smallest (0) to its largest (1) value so far");
            }
            if !frame.earlier_runs.is_empty() {
                ui.label(format!("{} earlier runs, faded", frame.earlier_runs.len()));
                if ui
                    .button("clear runs")
                    .on_hover_text("forget the curves of the runs left by resets and rewinds")
                    .clicked()
                {
                    out.push(Command::ClearRuns);
                }
            }
        });
        self.drawn = show(ui, frame, self.own_scales && frame.probes.len() > 1);
        out
    }
}

/// The profiles of the last step, each in its own plot side by side: the
/// value against x (along the top) or against the distance s along its
/// line, its analytic curve dashed where the scene gives one. Returns the
/// names of the curves drawn.
pub fn profiles_ui(ui: &mut egui::Ui, frame: &PublishedFrame) -> Vec<String> {
    let mut drawn = Vec::new();
    let Some(report) = frame.report.as_ref().filter(|r| !r.profiles.is_empty()) else {
        ui.label("profiles: none yet (step the model)");
        return drawn;
    };
    let n = frame.profiles.len().max(1);
    let width = ui.available_width() / n as f32 - 8.0;
    let height = ui.available_height().max(80.0);
    ui.horizontal(|ui| {
        for (info, p) in frame.profiles.iter().zip(&report.profiles) {
            let abscissa = if info.surface { &p.x } else { &p.s };
            let name = format!("{} ({})", info.name, info.quantity);
            let pts: Vec<[f64; 2]> = abscissa.iter().zip(&p.values).map(|(&a, &v)| [a, v]).collect();
            let an: Vec<[f64; 2]> = abscissa
                .iter()
                .zip(&p.analytic)
                .filter_map(|(&a, v)| v.map(|v| [a, v]))
                .collect();
            // A topography profile's forebulge: its highest point, and the
            // analytic curve's, marked (plate flexure: at πα, +4.32e-4).
            let highest = |c: &[[f64; 2]]| {
                c.iter()
                    .copied()
                    .max_by(|a, b| a[1].total_cmp(&b[1]))
                    .filter(|t| t[1] > 0.0)
            };
            let forebulges: Vec<(&str, [f64; 2])> = if info.quantity == "topography" {
                [("forebulge", highest(&pts)), ("forebulge (analytic)", highest(&an))]
                    .into_iter()
                    .filter_map(|(l, t)| t.map(|t| (l, t)))
                    .collect()
            } else {
                Vec::new()
            };
            Plot::new(format!("profile {}", info.name))
                .legend(Legend::default())
                .x_axis_label(if info.surface { "x" } else { "s along the line" })
                .width(width)
                .height(height)
                .show(ui, |plot| {
                    drawn.push(name.clone());
                    plot.line(Line::new(name.clone(), PlotPoints::from(pts)));
                    for (label, top) in &forebulges {
                        drawn.push(format!("{} {label}", info.name));
                        let name = format!("{} {label} at x = {:.3}", info.name, top[0]);
                        plot.points(Points::new(name, PlotPoints::from(vec![*top])).radius(4.0));
                    }
                    if !an.is_empty() {
                        let a = format!("{} analytic", info.name);
                        drawn.push(a.clone());
                        plot.line(Line::new(a, PlotPoints::from(an)).style(LineStyle::dashed_dense()));
                    }
                });
        }
    });
    drawn
}

/// Probe values (left) and relative errors against the analytic curves
/// (right); returns the names of the value curves drawn.
fn show(ui: &mut egui::Ui, frame: &PublishedFrame, own_scales: bool) -> Vec<String> {
    let mut drawn = Vec::new();
    if frame.probes.is_empty() {
        ui.label("This scene has no probes.");
        return drawn;
    }
    let time_label = match frame.scene.time_unit.as_str() {
        "" => "time".to_string(),
        u => format!("time [{u}]"),
    };
    let has_analytic = frame.probes.iter().any(|p| p.analytic.iter().any(Option::is_some));
    let summary: Vec<String> = frame
        .probes
        .iter()
        .filter_map(|p| {
            p.errors()
                .map(|(max, last)| format!("{}: error {last:.2e} now, {max:.2e} max", p.name))
        })
        .collect();
    if !summary.is_empty() {
        ui.label(format!(
            "relative to the analytic curve's largest magnitude — {}",
            summary.join("; ")
        ));
    }
    let height = ui.available_height().max(80.0);
    let width = ui.available_width();
    ui.horizontal(|ui| {
        let w = if has_analytic { 0.5 * width - 8.0 } else { width };
        let series: Vec<Series> = frame
            .probes
            .iter()
            .map(|p| {
                let range = if own_scales { series_range(p) } else { None };
                let name = match (range, p.values.last()) {
                    (Some((lo, hi)), Some(v)) => format!("{} = {v:.4e} ({lo:.3e} … {hi:.3e})", p.name),
                    _ => p.name.clone(),
                };
                // The analytic curve's own current value (a benchmark's
                // reference beside the probe's), not the probe's again.
                let analytic = match (range, p.analytic.iter().rev().flatten().next()) {
                    (Some(_), Some(a)) => format!("{} (analytic) = {a:.4e}", p.name),
                    _ => format!("{name} (analytic)"),
                };
                Series {
                    probe: p.name.clone(),
                    analytic,
                    name,
                    range,
                }
            })
            .collect();
        let lookup = series.clone();
        let mut plot = Plot::new("probes")
            .legend(Legend::default())
            .x_axis_label(time_label.clone())
            .width(w)
            .height(height);
        if own_scales {
            plot = plot.y_axis_label("own scale").label_formatter(move |pos| match pos {
                HoverPosition::NearDataPoint {
                    plot_name, position, ..
                } => {
                    let s = lookup
                        .iter()
                        .find(|s| s.name.as_str() == *plot_name || s.analytic.as_str() == *plot_name)?;
                    let (lo, hi) = s.range?;
                    let value = lo + position.y * (hi - lo);
                    Some(format!("{}\nt = {:.4e}\nvalue {value:.6e}", s.probe, position.x))
                }
                HoverPosition::Elsewhere { .. } => None,
            });
        }
        plot.show(ui, |plot| {
            // The earlier runs first (under the running one), faded, each
            // in its own colour, on the running probes' scales, with their
            // own analytic curves dashed (an experiment's runs each have
            // theirs).
            for (k, run) in frame.earlier_runs.iter().enumerate() {
                let colour = EARLIER_COLOURS[k % EARLIER_COLOURS.len()].gamma_multiply(0.7);
                for (p, s) in run.probes.iter().zip(&series) {
                    let y = |v: f64| s.range.map_or(v, |r| to_own_scale(v, r));
                    let pts: Vec<[f64; 2]> = p.times.iter().zip(&p.values).map(|(&t, &v)| [t, y(v)]).collect();
                    let name = format!("{} ({})", p.name, run.label);
                    drawn.push(name.clone());
                    plot.line(Line::new(name, PlotPoints::from(pts)).color(colour).width(1.0));
                    let an: Vec<[f64; 2]> = p
                        .times
                        .iter()
                        .zip(&p.analytic)
                        .filter_map(|(&t, a)| a.map(|a| [t, y(a)]))
                        .collect();
                    if !an.is_empty() {
                        let name = format!("{} analytic ({})", p.name, run.label);
                        drawn.push(name.clone());
                        plot.line(
                            Line::new(name, PlotPoints::from(an))
                                .color(colour)
                                .width(1.0)
                                .style(LineStyle::dashed_loose()),
                        );
                    }
                }
            }
            for (p, s) in frame.probes.iter().zip(&series) {
                drawn.push(s.name.clone());
                let y = |v: f64| s.range.map_or(v, |r| to_own_scale(v, r));
                let pts: Vec<[f64; 2]> = p.times.iter().zip(&p.values).map(|(&t, &v)| [t, y(v)]).collect();
                plot.line(Line::new(s.name.clone(), PlotPoints::from(pts)));
                let an: Vec<[f64; 2]> = p
                    .times
                    .iter()
                    .zip(&p.analytic)
                    .filter_map(|(&t, a)| a.map(|a| [t, y(a)]))
                    .collect();
                if !an.is_empty() {
                    plot.line(Line::new(s.analytic.clone(), PlotPoints::from(an)).style(LineStyle::dashed_dense()));
                }
            }
        });
        if has_analytic {
            Plot::new("probe errors")
                .legend(Legend::default())
                .x_axis_label(time_label)
                .width(w)
                .height(height)
                .show(ui, |plot| {
                    for p in &frame.probes {
                        let scale = p
                            .analytic
                            .iter()
                            .flatten()
                            .fold(0.0_f64, |m, a| m.max(a.abs()))
                            .max(f64::MIN_POSITIVE);
                        let err: Vec<[f64; 2]> = p
                            .times
                            .iter()
                            .zip(p.values.iter().zip(&p.analytic))
                            .filter_map(|(&t, (v, a))| a.map(|a| [t, (v - a).abs() / scale]))
                            .collect();
                        if !err.is_empty() {
                            plot.line(Line::new(format!("{} rel. error", p.name), PlotPoints::from(err)));
                        }
                    }
                });
        }
    });
    drawn
}
