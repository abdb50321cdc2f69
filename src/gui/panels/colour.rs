//! The colouring panel: field, colour map, log scale and fixed limits.

use eframe::egui::{self, RichText};

use super::super::settings::Settings;
use super::{Command, Commands, PublishedFrame};
use crate::colour::{ColourField, ColourMap, Colouring};

/// Owns the colouring the user chose (the worker applies it).
pub struct ColourPanel {
    colouring: Colouring,
}

impl ColourPanel {
    pub fn new(s: &Settings) -> Self {
        ColourPanel {
            colouring: s.colouring(),
        }
    }

    pub fn store(&self, s: &mut Settings) {
        s.set_colouring(&self.colouring);
    }

    pub fn colouring(&self) -> Colouring {
        self.colouring
    }

    /// A new model: the worker may have fallen back to another field.
    pub fn sync(&mut self, frame: &PublishedFrame) {
        self.colouring = frame.colouring;
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        ui.label(RichText::new("Colour by").strong());
        let mut c = self.colouring;
        for f in ColourField::ALL {
            let enabled = frame.available.contains(&f);
            let r = ui
                .add_enabled(enabled, egui::Button::selectable(c.field == f, f.label()))
                .on_disabled_hover_text("this scene has no yield law");
            if r.clicked() && c.field != f {
                c = Colouring::new(f);
            }
        }
        egui::ComboBox::from_label("colour map")
            .selected_text(c.map.name())
            .show_ui(ui, |ui| {
                for m in ColourMap::ALL {
                    ui.selectable_value(&mut c.map, m, m.name());
                }
            });
        ui.horizontal(|ui| {
            ui.checkbox(&mut c.log, "log");
            let mut fixed = c.fixed.is_some();
            if ui
                .checkbox(&mut fixed, "fixed limits")
                .on_hover_text("off: limits from the data every frame")
                .changed()
            {
                c.fixed = fixed.then_some((frame.range.min, frame.range.max));
            }
        });
        if let Some((lo, hi)) = c.fixed.as_mut() {
            let speed = (*hi - *lo).abs() * 1e-3;
            ui.horizontal(|ui| {
                ui.add(egui::DragValue::new(lo).speed(speed).prefix("min "));
                ui.add(egui::DragValue::new(hi).speed(speed).prefix("max "));
            });
        }
        if c == self.colouring {
            return Vec::new();
        }
        self.colouring = c;
        vec![Command::SetColouring(c)]
    }
}
