//! Probe plots: each probe against model time, its analytic curve where the
//! scene gives one, and the running error.

use eframe::egui;
use egui_plot::{Legend, Line, LineStyle, Plot, PlotPoints};

use super::worker::PublishedFrame;

/// Probe values (left) and relative errors against the analytic curves (right).
pub fn show(ui: &mut egui::Ui, frame: &PublishedFrame) {
    if frame.probes.is_empty() {
        ui.label("This scene has no probes.");
        return;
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
        Plot::new("probes")
            .legend(Legend::default())
            .x_axis_label(time_label.clone())
            .width(w)
            .height(height)
            .show(ui, |plot| {
                for p in &frame.probes {
                    let pts: Vec<[f64; 2]> = p.times.iter().zip(&p.values).map(|(&t, &v)| [t, v]).collect();
                    plot.line(Line::new(p.name.clone(), PlotPoints::from(pts)));
                    let an: Vec<[f64; 2]> = p
                        .times
                        .iter()
                        .zip(&p.analytic)
                        .filter_map(|(&t, a)| a.map(|a| [t, a]))
                        .collect();
                    if !an.is_empty() {
                        plot.line(
                            Line::new(format!("{} (analytic)", p.name), PlotPoints::from(an))
                                .style(LineStyle::dashed_dense()),
                        );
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
}
