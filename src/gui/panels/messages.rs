//! The message area above the model view: the last failure (red) and the
//! last step warning (amber), each with its Dismiss button.

use eframe::egui::{self, Color32, RichText};

use super::{Command, Commands, PublishedFrame};

/// Stateless: everything it shows is in the published frame.
#[derive(Default)]
pub struct MessageBar;

impl MessageBar {
    /// `alive`: whether the worker thread still runs (else that is the message).
    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame, alive: bool) -> Commands {
        let mut out = Vec::new();
        let dead = (!alive).then(|| "the stepper thread has stopped; reopen the window".to_string());
        if let Some(msg) = dead.or_else(|| frame.message.clone()) {
            let bar = Bar {
                fill: Color32::from_rgb(90, 20, 20),
                text: Color32::WHITE,
            };
            if bar.show(ui, msg) {
                out.push(Command::ClearMessage);
            }
        }
        if let Some(w) = &frame.warning {
            let bar = Bar {
                fill: Color32::from_rgb(80, 58, 12),
                text: Color32::from_rgb(255, 214, 150),
            };
            if bar.show(ui, format!("warning: {w}")) {
                out.push(Command::ClearWarning);
            }
        }
        out
    }
}

struct Bar {
    fill: Color32,
    text: Color32,
}

impl Bar {
    /// `msg` with a Dismiss button after it; true when it was clicked. The
    /// text wraps, so that a long message never pushes the button out of
    /// the window.
    fn show(&self, ui: &mut egui::Ui, msg: String) -> bool {
        let mut dismissed = false;
        egui::Frame::new().fill(self.fill).inner_margin(6.0).show(ui, |ui| {
            ui.horizontal_wrapped(|ui| {
                ui.label(RichText::new(msg).color(self.text));
                dismissed = ui.button("Dismiss").clicked();
            });
        });
        dismissed
    }
}
