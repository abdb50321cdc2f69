//! The scene panel: the title, the scene picker, "open file…" and the
//! `--set` overrides for the next load.

use std::path::{Path, PathBuf};

use eframe::egui::{self, RichText};

use super::{Command, Commands, PublishedFrame};

/// Every `.toml` file in the scenes folder: `./scenes` when run from a
/// checkout, else the source tree's.
pub fn scene_files() -> Vec<PathBuf> {
    let dirs = [
        PathBuf::from("scenes"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"),
    ];
    for d in dirs {
        if let Ok(rd) = std::fs::read_dir(&d) {
            let mut v: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect();
            v.sort();
            if !v.is_empty() {
                return v;
            }
        }
    }
    Vec::new()
}

/// Owns the list of scene files, the typed path and the typed overrides.
pub struct ScenePanel {
    files: Vec<PathBuf>,
    /// The "open file…" field.
    pub open_path: String,
    /// `--set`-style overrides for the next load, space separated.
    pub overrides: String,
}

impl Default for ScenePanel {
    fn default() -> Self {
        ScenePanel {
            files: scene_files(),
            open_path: String::new(),
            overrides: String::new(),
        }
    }
}

impl ScenePanel {
    /// The command that loads `path` with the overrides typed here.
    pub fn load(&self, path: PathBuf) -> Command {
        let overrides = self.overrides.split_whitespace().map(String::from).collect();
        Command::Load { path, overrides }
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let scene = &frame.scene;
        ui.heading("vepic");
        ui.label(RichText::new(&scene.title).strong());
        ui.label(format!("units: {}", scene.units));

        ui.separator();
        ui.label(RichText::new("Scene").strong());
        let current = scene.path.file_name().map(|n| n.to_string_lossy().into_owned());
        let mut choice: Option<PathBuf> = None;
        egui::ComboBox::from_label("scene")
            .selected_text(current.clone().unwrap_or_default())
            .show_ui(ui, |ui| {
                for p in &self.files {
                    let name = p
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    if ui.selectable_label(Some(&name) == current.as_ref(), &name).clicked() {
                        choice = Some(p.clone());
                    }
                }
            });
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.open_path)
                    .hint_text("open file…")
                    .desired_width(190.0),
            )
            .on_hover_text("path of a scene file");
            if ui.button("Open").clicked() && !self.open_path.trim().is_empty() {
                choice = Some(PathBuf::from(self.open_path.trim()));
            }
        });
        ui.horizontal(|ui| {
            ui.label("--set");
            ui.add(
                egui::TextEdit::singleline(&mut self.overrides)
                    .hint_text("mesh.nx=32 particles.per_cell=9")
                    .desired_width(200.0),
            )
            .on_hover_text("overrides applied to the next scene loaded, as `vepic run --set`");
        });
        choice.map(|p| self.load(p)).into_iter().collect()
    }
}
