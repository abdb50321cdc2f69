//! The Lesson panel, beside the model: the scene's title and description,
//! and its lesson (`[lesson]`: what it shows, the "try this" steps with
//! what to look at and the number to read, and the live value of the probe
//! a step reads); on a Maxwell-shear scene, the Deborah experiment's button.

use eframe::egui::{self, RichText};

use super::{Command, Commands, PublishedFrame};
use crate::gui::worker::{DEBORAH_NUMBERS, deborah_runs};

/// Whether the panel is open.
pub struct LessonPanel {
    pub open: bool,
}

impl Default for LessonPanel {
    fn default() -> Self {
        LessonPanel { open: true }
    }
}

impl LessonPanel {
    /// Whether the scene has anything for the panel to show.
    pub fn has_content(frame: &PublishedFrame) -> bool {
        frame.scene.lesson.is_some() || !frame.scene.description.trim().is_empty()
    }

    /// The panel (a strip with a button to open it, when closed).
    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        if !self.open {
            if ui.button("« lesson").on_hover_text("show the scene's lesson").clicked() {
                self.open = true;
            }
            return Vec::new();
        }
        let mut out = Vec::new();
        ui.horizontal(|ui| {
            ui.label(RichText::new("Lesson").strong());
            if ui.small_button("hide »").clicked() {
                self.open = false;
            }
        });
        egui::ScrollArea::vertical().show(ui, |ui| {
            let scene = &frame.scene;
            let ctx = ui.ctx().clone();
            let text = |s: &str| drawable(&ctx, s);
            ui.label(RichText::new(text(&scene.title)).heading());
            if !scene.description.trim().is_empty() {
                egui::CollapsingHeader::new("About this scene")
                    .default_open(false)
                    .show(ui, |ui| ui.label(text(&crate::scene::reflow(&scene.description))));
            }
            if let Some(lesson) = &scene.lesson {
                ui.separator();
                ui.label(RichText::new("What it shows").strong());
                ui.label(text(&lesson.shows));
                ui.separator();
                ui.label(RichText::new("Try this").strong());
                for (k, step) in lesson.steps.iter().enumerate() {
                    ui.add_space(4.0);
                    ui.label(RichText::new(format!("{}. {}", k + 1, text(&step.action))).strong());
                    ui.label(format!("look at: {}", text(&step.look)));
                    ui.label(format!("read: {}", text(&step.read)));
                    if let Some((name, i)) = &step.probe {
                        ui.label(RichText::new(probe_now(frame, name, *i)).monospace());
                    }
                }
            }
            out.extend(deborah(ui, frame));
        });
        out
    }
}

/// `s` with each character the window's fonts cannot draw replaced by a
/// plain one (`⟨T⟩` as `<T>`, `≪` as `<<`, the dot of `ε̇` as a prime),
/// or by `?`: a scene's text is the user's, and would otherwise show as
/// boxes.
pub fn drawable(ctx: &egui::Context, s: &str) -> String {
    let font = egui::FontId::proportional(14.0);
    ctx.fonts_mut(|f| {
        let mut out = String::with_capacity(s.len());
        for c in s.chars() {
            if c.is_control() || f.has_glyph(&font, c) {
                out.push(c);
                continue;
            }
            out.push_str(match c {
                '⟨' => "<",
                '⟩' => ">",
                '≪' => "<<",
                '≫' => ">>",
                '→' => "->",
                '←' => "<-",
                '\u{307}' => "'",
                _ => "?",
            });
        }
        out
    })
}

/// The probe's value now, and its analytic value where it has one.
fn probe_now(frame: &PublishedFrame, name: &str, i: usize) -> String {
    let Some(p) = frame.probes.get(i) else {
        return format!("{name} now —");
    };
    match (p.values.last(), p.analytic.last().copied().flatten()) {
        (Some(v), Some(a)) => format!("{name} now {v:.4e}, analytic {a:.4e}"),
        (Some(v), None) => format!("{name} now {v:.4e}"),
        (None, _) => format!("{name} now — (step the model)"),
    }
}

/// The Deborah experiment's button, on a Maxwell-shear scene.
fn deborah(ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
    let Some(runs) = deborah_runs(&frame.scene) else {
        return Vec::new();
    };
    ui.separator();
    ui.label(RichText::new("The Deborah experiment").strong());
    let numbers: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    ui.label(format!(
        "runs {} from step 0, one after the other, and overlays their stress curves with their analytic \
         solutions on the probe plot (μ = η/(De T) for each)",
        numbers.join(", ")
    ));
    if let Some(running) = &frame.experiment {
        ui.label(format!("running {running} (of {})…", DEBORAH_NUMBERS.len()));
        return Vec::new();
    }
    if ui
        .button("run De = 0.1, 1, 10")
        .on_hover_text("each run is a branch from step 0; the runs already on the plot stay")
        .clicked()
    {
        return vec![Command::RunExperiment(runs)];
    }
    Vec::new()
}
