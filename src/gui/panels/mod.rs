//! The window's panels (the pattern of egui's demo app: each panel is a
//! struct that owns its state and draws itself in `ui`).
//!
//! A panel reads the worker's [`PublishedFrame`] read-only and answers with
//! the [`Command`]s the worker is to carry out; it never reaches into
//! [`super::VepicApp`], which lays the panels out and forwards their
//! commands. A panel whose state comes from the running model re-reads it in
//! `sync` when the worker publishes a new model (load, reset); a panel with
//! persisted state reads it from [`super::settings::Settings`] in `new` and writes it back in
//! `store`.

mod colour;
mod lesson;
mod material;
mod messages;
mod paint;
mod push;
mod record;
mod run;
mod scene;
mod status;
mod thermal;
mod time;
mod timeline;
mod view;

use eframe::egui::{self, Slider};

pub use colour::ColourPanel;
pub use lesson::LessonPanel;
pub use material::MaterialPanel;
pub use messages::MessageBar;
pub use paint::{PaintPanel, Tool};
pub use push::PushPanel;
pub use record::RecordPanel;
pub use run::RunPanel;
pub use scene::{ScenePanel, scene_files};
pub use status::StatusBar;
pub use thermal::ThermalPanel;
pub use time::TimePanel;
pub use timeline::TimelinePanel;
pub use view::ViewPanel;

use super::worker::{Command, PublishedFrame};

/// Below this ratio `dt_e / α` the elastic step resolves relaxation
/// (Moresi et al. 2003 use `dt_e` a fraction of the relaxation time).
pub const DT_E_WARNING: f64 = 0.2;

/// What a panel asks for: commands for the worker, in the order given.
pub type Commands = Vec<Command>;

/// A number for a panel's label: four decimals in the usual range, else scientific.
fn fmt(v: f64) -> String {
    super::number(v, 4)
}

/// A log-scale slider over four decades either side of `centre`.
fn log_slider(ui: &mut egui::Ui, value: &mut f64, centre: f64, label: &str, unit: &str) -> bool {
    let c = if centre.is_finite() && centre > 0.0 {
        centre
    } else {
        1.0
    };
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    ui.add(
        Slider::new(value, c * 1e-4..=c * 1e4)
            .logarithmic(true)
            .text(label)
            .suffix(unit)
            .custom_formatter(|v, _| fmt(v)),
    )
    .changed()
}
