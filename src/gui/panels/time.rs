//! The time-step panel: the cap on dt and the elastic step dt_e.

use eframe::egui::{self, RichText};

use super::{Command, Commands, PublishedFrame, log_slider};

/// Owns the edited dt cap and dt_e, and the centres of their slider ranges.
#[derive(Default)]
pub struct TimePanel {
    dt_max: Option<f64>,
    /// Centre of the dt slider's range.
    dt_base: f64,
    dt_e: Option<f64>,
    /// Centre of the dt_e slider's range (the scene's dt_e).
    dt_e0: f64,
}

impl TimePanel {
    /// A new model: the sliders start from its time control.
    pub fn sync(&mut self, frame: &PublishedFrame) {
        self.dt_max = frame.dt_max;
        self.dt_base = frame.dt_max.unwrap_or_else(|| {
            frame
                .scene
                .spec
                .time
                .end
                .map_or(1.0, |e| e / 100.0)
                .max(f64::MIN_POSITIVE)
        });
        self.dt_e = frame.elastic.map(|e| e.dt_e);
        self.dt_e0 = frame.elastic.map_or(1.0, |e| e.dt_e);
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let tu = &frame.scene.time_unit;
        let mut out = Vec::new();
        ui.label(RichText::new("Time step").strong());
        let mut cap = self.dt_max.is_some();
        let mut changed = ui
            .checkbox(&mut cap, "cap dt")
            .on_hover_text("off: Courant (and elastic) limits only")
            .changed();
        if cap {
            let mut dt = self.dt_max.unwrap_or(self.dt_base);
            changed |= log_slider(ui, &mut dt, self.dt_base, "dt max", tu);
            self.dt_max = Some(dt);
        } else {
            self.dt_max = None;
        }
        if changed {
            out.push(Command::SetDtMax(self.dt_max));
        }
        if let Some(dt_e) = self.dt_e.as_mut()
            && log_slider(ui, dt_e, self.dt_e0, "dt_e elastic step", tu)
        {
            out.push(Command::SetDtE(*dt_e));
        }
        out
    }
}
