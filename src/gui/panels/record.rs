//! The recording panel: the `.rrd` file and the record/stop button.

use std::path::PathBuf;

use eframe::egui::{self, RichText};

use super::super::settings::Settings;
use super::{Command, Commands, PublishedFrame};

/// Owns the file name typed for the next recording and whether this build
/// can record at all.
pub struct RecordPanel {
    path: String,
    available: bool,
}

impl RecordPanel {
    /// `available`: the build has a recorder (else the button is disabled and says why).
    pub fn new(s: &Settings, available: bool) -> Self {
        RecordPanel {
            path: s.record_path.clone(),
            available,
        }
    }

    pub fn store(&self, s: &mut Settings) {
        s.record_path.clone_from(&self.path);
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        ui.label(RichText::new("Rerun recording").strong());
        ui.horizontal(|ui| {
            let l = ui.label("file");
            ui.add_enabled(
                self.available && frame.recording.is_none(),
                egui::TextEdit::singleline(&mut self.path).desired_width(200.0),
            )
            .labelled_by(l.id);
        });
        if let Some(path) = &frame.recording {
            ui.label(format!("recording {} ({} steps)", path.display(), frame.recorded_steps));
            if ui.button("Stop recording").clicked() {
                return vec![Command::StopRecording];
            }
        } else if ui
            .add_enabled(self.available, egui::Button::new("Record"))
            .on_hover_text("record every step to a Rerun .rrd file")
            .on_disabled_hover_text("this build lacks the `rerun` feature")
            .clicked()
        {
            return vec![Command::StartRecording(PathBuf::from(self.path.trim()))];
        }
        Vec::new()
    }
}
