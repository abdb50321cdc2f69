//! The eframe application: the panels laid out around the model view.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use eframe::egui::{self, Rect};

use super::panels::{
    ColourPanel, Commands, LessonPanel, MaterialPanel, MessageBar, PaintPanel, PushPanel, RecordPanel, RunPanel,
    ScenePanel, StatusBar, ThermalPanel, TimePanel, TimelinePanel, ViewPanel,
};
use super::plots::ProbePlot;
use super::settings::Settings;
use super::view::ViewTransform;
use super::worker::{Command, PublishedFrame, Worker};
use super::{DEFAULT_SCENE_NAME, DEFAULT_SCENE_TEXT, RecorderFactory, Startup};
use crate::colour::Colouring;
use crate::scene::Scene;

pub use super::panels::scene_files;

/// The window's state on the UI thread: the worker handle, the frame it
/// last published, the panels (each owns its own state) and the settings
/// no panel owns.
pub struct VepicApp {
    worker: Worker,
    frame: Arc<PublishedFrame>,
    /// The model the panels last re-read their parameters from.
    synced_model: Option<u64>,
    /// The branch (rewind) the panels last re-read their parameters from.
    synced_branch: u64,
    /// The settings as loaded; the panels' own are written into a copy on save.
    settings: Settings,
    pub scene: ScenePanel,
    pub run: RunPanel,
    pub colour: ColourPanel,
    pub material: MaterialPanel,
    pub push: PushPanel,
    pub lesson: LessonPanel,
    pub paint: PaintPanel,
    pub thermal: ThermalPanel,
    pub time: TimePanel,
    pub timeline: TimelinePanel,
    pub view: ViewPanel,
    pub record: RecordPanel,
    pub messages: MessageBar,
    pub status: StatusBar,
    pub probe_plot: ProbePlot,
    /// The names of the profile curves drawn last (tests read them).
    pub profile_curves: Vec<String>,
}

impl VepicApp {
    /// The app as eframe starts it: the scene from the command line, else
    /// the last session's, else the shipped default.
    pub fn new(
        ctx: egui::Context,
        storage: Option<&dyn eframe::Storage>,
        startup: &Startup,
        recorder: Option<RecorderFactory>,
    ) -> anyhow::Result<VepicApp> {
        let settings: Settings = storage
            .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
            .unwrap_or_default();
        let scene = match &startup.scene {
            Some(p) => Scene::load(p, &startup.overrides).with_context(|| format!("loading {}", p.display()))?,
            None => settings
                .scene
                .as_ref()
                .and_then(|p| Scene::load(p, &[]).ok())
                .map_or_else(
                    || {
                        Scene::from_text(Path::new(DEFAULT_SCENE_NAME), DEFAULT_SCENE_TEXT, &startup.overrides)
                            .context("the shipped default scene")
                    },
                    Ok,
                )?,
        };
        let app = VepicApp::from_scene(scene, settings, recorder)?;
        app.worker.set_context(&ctx);
        Ok(app)
    }

    /// The app on `scene` (tests build it this way).
    pub fn from_scene(scene: Scene, settings: Settings, recorder: Option<RecorderFactory>) -> anyhow::Result<VepicApp> {
        let worker = Worker::spawn(scene, settings.colouring(), recorder)?;
        let run = RunPanel::new(&settings);
        worker.send(run.pacing());
        let frame = worker.latest();
        Ok(VepicApp {
            worker,
            frame,
            synced_model: None,
            synced_branch: 0,
            scene: ScenePanel::default(),
            run,
            colour: ColourPanel::new(&settings),
            material: MaterialPanel::default(),
            push: PushPanel::default(),
            lesson: LessonPanel::default(),
            paint: PaintPanel::default(),
            thermal: ThermalPanel::default(),
            time: TimePanel::default(),
            timeline: TimelinePanel::default(),
            view: ViewPanel::new(&settings),
            record: RecordPanel::new(&settings, recorder.is_some()),
            messages: MessageBar,
            status: StatusBar::default(),
            probe_plot: ProbePlot::default(),
            profile_curves: Vec::new(),
            settings,
        })
    }

    /// The latest frame the UI shows.
    pub fn frame(&self) -> &Arc<PublishedFrame> {
        &self.frame
    }

    /// The worker, to wait on it (tests).
    pub fn worker(&self) -> &Worker {
        &self.worker
    }

    /// The model view's transform and rectangle (tests of pan and zoom).
    pub fn view_transform(&self) -> ViewTransform {
        self.view.transform()
    }

    pub fn view_rect(&self) -> Rect {
        self.view.rect()
    }

    pub fn colouring(&self) -> Colouring {
        self.colour.colouring()
    }

    /// What the window saves between launches: the settings it started
    /// with, updated by every panel that persists something.
    pub fn settings(&self) -> Settings {
        let mut s = self.settings.clone();
        self.run.store(&mut s);
        self.colour.store(&mut s);
        self.view.store(&mut s);
        self.record.store(&mut s);
        s
    }

    /// Waits until the worker has published a frame satisfying `pred`, and
    /// shows it from then on.
    pub fn wait_for(&mut self, timeout: Duration, pred: impl Fn(&PublishedFrame) -> bool) -> bool {
        match self.worker.wait_for(timeout, pred) {
            Some(f) => {
                self.frame = f;
                true
            }
            None => false,
        }
    }

    /// Loads a scene file with the overrides typed in the window.
    pub fn load(&mut self, path: PathBuf) {
        let c = self.scene.load(path);
        self.dispatch(vec![c]);
    }

    /// Sends the panels' commands to the worker; a scene asked for becomes
    /// the next session's first.
    fn dispatch(&mut self, commands: Commands) {
        for c in commands {
            if let Command::Load { path, .. } = &c {
                self.settings.scene = Some(path.clone());
            }
            self.worker.send(c);
        }
    }

    /// A new model (load, reset): the panels re-read its parameters.
    fn sync_from_model(&mut self) {
        let f = self.frame.clone();
        self.material.sync(&f);
        self.push.sync(&f);
        self.paint.sync(&f);
        self.thermal.sync(&f);
        self.time.sync(&f);
        self.colour.sync(&f);
        self.view.fit();
        self.synced_model = Some(f.model_id);
        // A scene loaded from a file becomes the next session's first.
        if f.scene.path.exists() && f.scene.path != Path::new(DEFAULT_SCENE_NAME) {
            self.settings.scene = Some(f.scene.path.clone());
        }
    }

    /// The whole window, inside `ui` (eframe's root, or a test harness's).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let t0 = self.status.frame_begins();
        let ctx = ui.ctx().clone();
        self.worker.set_context(&ctx);
        self.frame = self.worker.latest();
        if self.synced_model != Some(self.frame.model_id) {
            self.sync_from_model();
        } else if self.synced_branch != self.frame.branch {
            // Back to a snapshot: its parameters, the same view.
            let f = self.frame.clone();
            self.material.resync(&f);
            self.push.resync(&f);
            self.thermal.sync(&f);
            self.time.sync(&f);
        }
        self.synced_branch = self.frame.branch;
        let frame = self.frame.clone();
        let mut commands = self.run.hotkeys(&ctx, &frame);

        egui::Panel::left("controls")
            .resizable(true)
            .default_size(320.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| commands.extend(self.controls(ui, &frame)));
            });
        if LessonPanel::has_content(&frame) {
            // Its own id open and closed: a closed panel is a strip, not
            // the open one's remembered width.
            let panel = if self.lesson.open {
                egui::Panel::right("lesson").resizable(true).default_size(300.0)
            } else {
                egui::Panel::right("lesson closed").resizable(false).exact_size(70.0)
            };
            panel.show(ui, |ui| commands.extend(self.lesson.ui(ui, &frame)));
        }
        egui::Panel::bottom("status").show(ui, |ui| self.status.ui(ui, &frame));
        if self.view.show_plot() {
            egui::Panel::bottom("probes")
                .resizable(true)
                .default_size(190.0)
                .show(ui, |ui| commands.extend(self.probe_plot.ui(ui, &frame)));
            if !frame.profiles.is_empty() {
                egui::Panel::bottom("profiles")
                    .resizable(true)
                    .default_size(170.0)
                    .show(ui, |ui| self.profile_curves = super::plots::profiles_ui(ui, &frame));
            }
        }
        egui::CentralPanel::default().show(ui, |ui| {
            commands.extend(self.messages.ui(ui, &frame, self.worker.alive()));
            self.view.view_ui(ui, &frame);
            commands.extend(self.paint.view_ui(ui, &frame, self.view.rect(), self.view.transform()));
        });
        self.dispatch(commands);
        self.status.frame_ends(t0);
    }

    /// The side panel: the panels one under the other.
    fn controls(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let mut out = self.scene.ui(ui, frame);
        ui.separator();
        out.extend(self.run.ui(ui, frame));
        ui.separator();
        out.extend(self.colour.ui(ui, frame));
        ui.separator();
        out.extend(self.material.ui(ui, frame));
        ui.separator();
        if self.push.has_push() {
            out.extend(self.push.ui(ui, frame));
            ui.separator();
        }
        if frame.temperature.is_some() {
            out.extend(self.thermal.ui(ui, frame));
            ui.separator();
        }
        out.extend(self.time.ui(ui, frame));
        ui.separator();
        self.view.ui(ui, frame);
        ui.separator();
        out.extend(self.record.ui(ui, frame));
        ui.separator();
        out.extend(self.timeline.ui(ui, frame));
        ui.separator();
        out.extend(self.paint.ui(ui, frame));
        out
    }
}

impl eframe::App for VepicApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.settings());
    }
}
