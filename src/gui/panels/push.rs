//! The boundary panel: the push of the moving walls and prescribed
//! velocities on a log slider, acting from the next step
//! ([`crate::Model::set_push_speed`]).

use eframe::egui::{self, RichText};

use super::{Command, Commands, PublishedFrame, fmt, log_slider};

/// Owns the edited push and the model's push at load (the centre of the
/// slider's range).
#[derive(Default)]
pub struct PushPanel {
    push: Option<f64>,
    scene_push: Option<f64>,
}

impl PushPanel {
    /// A new model: the slider starts from its push, centred on it.
    pub fn sync(&mut self, frame: &PublishedFrame) {
        self.push = frame.push;
        self.scene_push = frame.push;
    }

    /// The same model gone back to a snapshot: its push, the same range.
    pub fn resync(&mut self, frame: &PublishedFrame) {
        self.push = frame.push;
    }

    /// Whether the model has a push to show (some side prescribes a velocity).
    pub fn has_push(&self) -> bool {
        self.push.is_some() && self.scene_push.is_some()
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let (Some(push), Some(centre)) = (self.push.as_mut(), self.scene_push) else {
            return Vec::new();
        };
        ui.label(RichText::new("Boundary").strong());
        let changed = log_slider(ui, push, centre, "boundary push", "")
            .then_some(*push)
            .map(|v| vec![Command::SetPush(v)])
            .unwrap_or_default();
        ui.label(format!(
            "largest prescribed wall speed; ×{} the scene's, every side scaled with it",
            fmt(frame.push.unwrap_or(*push) / centre)
        ))
        .on_hover_text(
            "acts from the next step; which sides move, and when they stop, are the scene's (a side at rest \
             cannot be set moving); the analytic curves stay those of the scene's speeds",
        );
        changed
    }
}
