//! The run panel: play, pause, step, reset (buttons and hotkeys) and the pacing.

use eframe::egui::{self, Key};

use super::super::settings::Settings;
use super::{Command, Commands, PublishedFrame};

/// Owns the pacing: steps per published frame and the cap on steps per second.
pub struct RunPanel {
    steps_per_frame: u32,
    /// Steps per second at most (0: as fast as the solver goes).
    max_rate: f64,
}

impl RunPanel {
    pub fn new(s: &Settings) -> Self {
        RunPanel {
            steps_per_frame: s.steps_per_frame,
            max_rate: s.max_rate,
        }
    }

    pub fn store(&self, s: &mut Settings) {
        s.steps_per_frame = self.steps_per_frame;
        s.max_rate = self.max_rate;
    }

    /// The pacing as a command (the worker starts without it).
    pub fn pacing(&self) -> Command {
        Command::SetPacing {
            steps_per_frame: self.steps_per_frame,
            max_rate: self.max_rate,
        }
    }

    /// Space plays or pauses, S or → steps, R resets (unless a text field has the keyboard).
    pub fn hotkeys(&self, ctx: &egui::Context, frame: &PublishedFrame) -> Commands {
        if ctx.egui_wants_keyboard_input() {
            return Vec::new();
        }
        let (space, step, reset) = ctx.input(|i| {
            (
                i.key_pressed(Key::Space),
                i.key_pressed(Key::S) || i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::R),
            )
        });
        let mut out = Vec::new();
        if space {
            out.push(Command::Play(!frame.playing));
        }
        if step {
            out.push(Command::Step);
        }
        if reset {
            out.push(Command::Reset);
        }
        out
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let mut out = Vec::new();
        ui.horizontal(|ui| {
            let play = if frame.playing { "Pause" } else { "Play" };
            if ui.button(play).on_hover_text("Space").clicked() {
                out.push(Command::Play(!frame.playing));
            }
            if ui.button("Step").on_hover_text("S or the right arrow key").clicked() {
                out.push(Command::Step);
            }
            if ui
                .button("Reset")
                .on_hover_text("R — rebuild from the scene (slider edits are lost)")
                .clicked()
            {
                out.push(Command::Reset);
            }
        });
        if frame.finished {
            ui.label("reached the scene's end time");
        }
        let mut pacing = false;
        ui.horizontal(|ui| {
            pacing |= ui
                .add(egui::DragValue::new(&mut self.steps_per_frame).range(1..=200))
                .on_hover_text("steps between pictures (more: faster on small meshes)")
                .changed();
            ui.label("steps/frame");
            pacing |= ui
                .add(egui::DragValue::new(&mut self.max_rate).range(0.0..=1000.0).speed(0.5))
                .on_hover_text("real-time budget: steps per second at most (0: unlimited)")
                .changed();
            ui.label("max steps/s");
        });
        if pacing {
            out.push(self.pacing());
        }
        out
    }
}
