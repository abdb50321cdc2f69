//! The status bar: model time, step, dt, nonlinear iterations, the particles
//! beyond the Jaumann bound, and where the time of a step and of a UI frame goes.

use std::time::Instant;

use eframe::egui;

use super::{PublishedFrame, fmt};

/// Owns the UI's own timings (smoothed) and whether wall-clock timings are shown.
#[derive(Default)]
pub struct StatusBar {
    /// Hide wall-clock timings (deterministic snapshot images).
    pub hide_timings: bool,
    /// Smoothed CPU time of a UI frame and interval between frames, in ms.
    ui_ms: f64,
    frame_interval_ms: f64,
    last_frame: Option<Instant>,
}

impl StatusBar {
    /// A UI frame starts: returns its start, for [`StatusBar::frame_ends`].
    pub fn frame_begins(&mut self) -> Instant {
        let t0 = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = last.elapsed().as_secs_f64() * 1e3;
            self.frame_interval_ms = 0.9 * self.frame_interval_ms + 0.1 * dt;
        }
        self.last_frame = Some(t0);
        t0
    }

    pub fn frame_ends(&mut self, t0: Instant) {
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        self.ui_ms = 0.9 * self.ui_ms + 0.1 * ms;
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, f: &PublishedFrame) {
        let tu = &f.scene.time_unit;
        let mut parts = vec![
            format!("t = {} {tu}", fmt(f.time)),
            format!("step {}", f.step),
            format!("{} particles", f.instances.len()),
        ];
        if let Some(r) = &f.report {
            parts.push(format!("dt = {} {tu}", fmt(r.dt)));
            parts.push(format!(
                "nonlinear: {} it{}",
                r.nonlinear.iterations,
                if r.nonlinear.converged || r.nonlinear.iterations <= 1 {
                    ""
                } else {
                    " (not converged)"
                }
            ));
            if r.over_jaumann_bound > 0 {
                // Persistent where the warning was dismissed: the stress is still beyond it.
                parts.push(format!("{} beyond the Jaumann bound √J₂ > μ", r.over_jaumann_bound));
            }
            if !self.hide_timings {
                let t = &r.times;
                let ms = |s: f64| format!("{:.0}", s * 1e3);
                let stages: Vec<String> = t.iter().map(|(s, v)| format!("{} {}", s.label(), ms(v))).collect();
                parts.push(format!("{} ms/step = {}", ms(t.total), stages.join(" + ")));
            }
        }
        if !self.hide_timings {
            parts.push(format!("colour+pack {:.1} ms", f.colour_seconds * 1e3));
            parts.push(format!(
                "UI {:.1} ms/frame ({:.0} ms between frames)",
                self.ui_ms, self.frame_interval_ms
            ));
        }
        ui.label(parts.join("   "));
    }
}
