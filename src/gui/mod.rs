//! The interactive window (feature `gui`): eframe + egui on wgpu.
//!
//! The stepper runs on a worker thread ([`worker`]); after every batch of
//! steps it publishes an immutable [`worker::PublishedFrame`] (particle
//! positions and colours packed for the GPU, the last step report, probe
//! history) behind a mutex, and the UI only clones the `Arc` of the latest
//! one, so no frame ever waits on a solve. The UI talks back through a
//! command channel (play, step, parameter changes, scene loads). Particles
//! are drawn by one instanced draw call in an egui-wgpu paint callback
//! ([`particles`]).
//!
//! Who owns what:
//! - [`worker`]'s thread: the [`crate::Model`], the recorder, probe histories, messages and the last step warning.
//! - [`VepicApp`]: the worker handle, the latest frame, the settings no panel owns (the last scene); it lays the panels out and forwards their commands.
//! - [`panels::ScenePanel`]: the scene files, the typed "open file…" path and `--set` overrides.
//! - [`panels::RunPanel`]: the pacing (steps/frame, max steps/s); play, step, reset and their hotkeys.
//! - [`panels::ColourPanel`]: the chosen colouring (field, map, log, fixed limits).
//! - [`panels::MaterialPanel`]: the selected material, its edited copies and the model's values at load.
//! - [`panels::PushPanel`]: the edited boundary push and the model's at load (the centre of its slider's range).
//! - [`panels::LessonPanel`]: whether it is open (the lesson and description come with the frame's scene; the Deborah experiment's runs are built from it and run by the worker).
//! - [`panels::ThermalPanel`]: the edited Rayleigh number and the scene's (the centre of its slider's range).
//! - [`panels::TimePanel`]: the edited dt cap and dt_e and the centres of their slider ranges.
//! - [`panels::ViewPanel`]: mesh/arrow/isotherm/probe-plot switches, particle size, pan and zoom, screenshots.
//! - [`panels::RecordPanel`]: the recording's file name; whether the build can record.
//! - [`panels::MessageBar`]: nothing (the failure message and the step warning come with the frame).
//! - [`panels::StatusBar`]: the UI's own smoothed timings; whether wall-clock timings show.
//! - [`plots`]: nothing (the probe plot is drawn from the frame's probe histories).
//!
//! The core library never imports this module.

pub mod app;
pub mod panels;
pub mod particles;
pub mod plots;
pub mod settings;
pub mod timeline;
pub mod view;
pub mod worker;

use std::path::{Path, PathBuf};

pub use app::VepicApp;

use crate::output::StepSink;

/// Opens a recorder writing to `path` for `scene`: a [`StepSink`] that the
/// worker thread drives after each step while the record button is on.
pub type RecorderFactory = fn(path: &Path, scene: &crate::scene::Scene) -> crate::Result<Box<dyn StepSink>>;

/// The scene the window opens when none is given (paper §6), shipped inside
/// the binary so the window opens from any directory.
pub const DEFAULT_SCENE_TEXT: &str = include_str!("../../scenes/subduction-initiation.toml");
/// The name the shipped default scene goes by in messages.
pub const DEFAULT_SCENE_NAME: &str = "scenes/subduction-initiation.toml";

/// What the window starts with.
#[derive(Clone, Debug, Default)]
pub struct Startup {
    /// Scene file; `None` is the last scene of the previous session, else the default.
    pub scene: Option<PathBuf>,
    /// `--set`-style overrides for that scene.
    pub overrides: Vec<String>,
}

/// Opens the window and runs until it is closed.
pub fn run(startup: Startup, recorder: Option<RecorderFactory>) -> anyhow::Result<()> {
    // A scene named on the command line that cannot load is the user's
    // input error (exit status 2), reported before any window opens.
    if let Some(p) = &startup.scene {
        crate::scene::Scene::load(p, &startup.overrides)?;
    }
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("vepic")
            .with_inner_size([1440.0, 900.0]),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "vepic",
        options,
        Box::new(move |cc| {
            let rs = cc
                .wgpu_render_state
                .as_ref()
                .ok_or_else(|| anyhow::anyhow!("eframe started without a wgpu render state"))?;
            particles::install(rs);
            let app = VepicApp::new(cc.egui_ctx.clone(), cc.storage, &startup, recorder)?;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window failed: {e}"))
}

/// The `.rrd` recorder behind the record button, where the build has it.
#[cfg(feature = "rerun")]
fn rerun_recorder(path: &Path, scene: &crate::scene::Scene) -> crate::Result<Box<dyn StepSink>> {
    let recorder = crate::record::Recorder::create(path, scene, crate::record::RecordOptions::default())?;
    Ok(Box::new(recorder))
}

/// The recorder factory of this build: Rerun's with the feature `rerun`,
/// none without (the record button is then disabled and says why).
pub fn default_recorder() -> Option<RecorderFactory> {
    #[cfg(feature = "rerun")]
    {
        Some(rerun_recorder)
    }
    #[cfg(not(feature = "rerun"))]
    {
        None
    }
}

/// A number for a label: `decimals` decimals for magnitudes in [1e-2, 1e4),
/// else scientific with `decimals − 1` (0 as "0").
pub(crate) fn number(v: f64, decimals: usize) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.decimals$}")
    } else {
        format!("{v:.*e}", decimals.saturating_sub(1))
    }
}
