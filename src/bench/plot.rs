//! Error against time to solution, log–log, one curve per scene and swept
//! parameter, the Pareto front ringed and joined.

use std::path::Path;

use anyhow::anyhow;
use plotters::prelude::*;

use super::sweep::Run;

/// Errors at round-off (the exponential scheme on the build-up) are drawn at
/// this floor so a log axis can show them.
pub const ERROR_FLOOR: f64 = 1e-16;

/// The font is embedded (Hack, via `epaint_default_fonts`), so the plots need
/// no system font library.
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A second registration or a bad font only loses the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::HACK_REGULAR);
    });
}

fn colour(k: usize) -> RGBColor {
    // Okabe–Ito, distinguishable in colour-blind vision.
    const C: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(120, 120, 120),
        RGBColor(240, 228, 66),
    ];
    C[k % C.len()]
}

/// Draws `runs` (successful ones) to a PNG at `path`: colour per scene (per
/// sweep when there is one scene), marker per sweep, Pareto front of each
/// scene in black.
pub fn plot(path: &Path, title: &str, runs: &[Run]) -> anyhow::Result<()> {
    register_font();
    let ok: Vec<&Run> = runs
        .iter()
        .filter(|r| r.result.status == "ok" && r.result.error.is_finite() && r.result.time_to_solution_s > 0.0)
        .collect();
    anyhow::ensure!(!ok.is_empty(), "no successful run to plot for {}", path.display());
    let err = |r: &Run| r.result.error.max(ERROR_FLOOR);
    let (mut t0, mut t1, mut e0, mut e1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for r in &ok {
        t0 = t0.min(r.result.time_to_solution_s);
        t1 = t1.max(r.result.time_to_solution_s);
        e0 = e0.min(err(r));
        e1 = e1.max(err(r));
    }
    let (t0, t1, e0, e1) = (t0 / 1.5, t1 * 1.5, e0 / 3.0, e1 * 3.0);

    let root = BitMapBackend::new(path, (1100, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d((t0..t1).log_scale(), (e0..e1).log_scale())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("time to solution (s, wall)")
        .y_desc("error against the analytic solution")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;

    let mut scenes: Vec<&str> = ok.iter().map(|r| r.scene).collect();
    scenes.dedup();
    for (si, scene) in scenes.iter().enumerate() {
        let one_scene = scenes.len() == 1;
        let mut sweeps: Vec<&str> = ok.iter().filter(|r| r.scene == *scene).map(|r| r.sweep).collect();
        sweeps.dedup();
        for (wi, sweep) in sweeps.iter().enumerate() {
            // Colour per scene; on a one-scene plot, per sweep.
            let c = colour(if one_scene { wi } else { si });
            // In the sweep's order of its parameter, so timing noise does
            // not fold the curve back on itself.
            let pts: Vec<(f64, f64)> = ok
                .iter()
                .filter(|r| r.scene == *scene && r.sweep == *sweep)
                .map(|r| (r.result.time_to_solution_s, err(r)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?;
            // Marker shape tells the sweeps of one scene apart; the legend
            // shows line and marker.
            let label = format!("{scene}: {sweep}");
            // Legend glyphs in coordinates relative to the legend entry.
            let line = move |x: i32, y: i32| {
                EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (20, 0)], c.stroke_width(2))
            };
            let style = c.filled();
            match wi % 3 {
                0 => chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, style)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(label)
                    .legend(move |(x, y)| line(x, y) + Circle::new((10, 0), 4, style)),
                1 => chart
                    .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, style)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(label)
                    .legend(move |(x, y)| line(x, y) + TriangleMarker::new((10, 0), 5, style)),
                _ => chart
                    .draw_series(pts.iter().map(|&p| Cross::new(p, 5, c.stroke_width(2))))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(label)
                    .legend(move |(x, y)| line(x, y) + Cross::new((10, 0), 5, c.stroke_width(2))),
            };
        }
        let mut front: Vec<(f64, f64)> = ok
            .iter()
            .filter(|r| r.scene == *scene && r.pareto)
            .map(|r| (r.result.time_to_solution_s, err(r)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(DashedLineSeries::new(front.clone(), 6, 4, BLACK.stroke_width(1)))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .draw_series(front.iter().map(|&p| Circle::new(p, 8, BLACK.stroke_width(2))))
            .map_err(|e| anyhow!("{e}"))?;
    }
    // The legend's entry for the fronts, last in the list.
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .map_err(|e| anyhow!("{e}"))?
        .label("Pareto front (per scene)")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    // Lower right: slow and accurate runs are rare, so it hides the least.
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}
