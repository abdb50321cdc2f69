//! The eframe application: panels around the model view.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use eframe::egui::{self, Key, Rect};

use super::settings::Settings;
use super::view::{self, Overlays, ViewTransform};
use super::worker::{Command, PublishedFrame, Worker};
use super::{DEFAULT_SCENE_NAME, DEFAULT_SCENE_TEXT, RecorderFactory, Startup, controls, plots};
use crate::colour::Colouring;
use crate::material::Material;
use crate::scene::Scene;

/// The UI's editable copy of the running model's parameters (the sliders
/// edit it; every change is sent to the worker).
#[derive(Clone, Debug, Default)]
pub struct Edit {
    pub materials: Vec<Material>,
    /// The scene's values (slider ranges are set around them).
    pub originals: Vec<Material>,
    pub dt_max: Option<f64>,
    /// Centre of the dt slider's range.
    pub dt_base: f64,
    pub dt_e: Option<f64>,
    pub dt_e0: f64,
}

/// The window's state on the UI thread.
pub struct VepicApp {
    pub(crate) worker: Worker,
    pub(crate) frame: Arc<PublishedFrame>,
    pub settings: Settings,
    pub(crate) colouring: Colouring,
    pub(crate) selected: usize,
    pub(crate) view: ViewTransform,
    pub(crate) scene_files: Vec<PathBuf>,
    /// The "open file…" field.
    pub open_path: String,
    /// `--set`-style overrides for the next load, space separated.
    pub overrides: String,
    pub(crate) recorder: Option<RecorderFactory>,
    pub(crate) edit: Edit,
    synced_model: Option<u64>,
    /// Result of the last screenshot (written by the screenshot callback).
    pub(crate) shot: Arc<Mutex<Option<String>>>,
    pub(crate) view_rect: Rect,
    /// Hide wall-clock timings (deterministic snapshot images).
    pub hide_timings: bool,
    /// Smoothed CPU time of `show` and interval between frames, in ms.
    pub(crate) ui_ms: f64,
    pub(crate) frame_interval_ms: f64,
    last_frame: Option<Instant>,
}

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
        let colouring = settings.colouring();
        let worker = Worker::spawn(scene, colouring, recorder)?;
        worker.send(Command::SetPacing {
            steps_per_frame: settings.steps_per_frame,
            max_rate: settings.max_rate,
        });
        let frame = worker.latest();
        Ok(VepicApp {
            worker,
            frame,
            colouring,
            selected: 0,
            view: ViewTransform::default(),
            scene_files: scene_files(),
            open_path: String::new(),
            overrides: String::new(),
            recorder,
            edit: Edit::default(),
            synced_model: None,
            shot: Arc::new(Mutex::new(None)),
            view_rect: Rect::NOTHING,
            hide_timings: false,
            ui_ms: 0.0,
            frame_interval_ms: 0.0,
            last_frame: None,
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
        self.view
    }

    pub fn view_rect(&self) -> Rect {
        self.view_rect
    }

    pub fn colouring(&self) -> Colouring {
        self.colouring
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

    pub(crate) fn send(&self, c: Command) {
        self.worker.send(c);
    }

    pub(crate) fn set_colouring(&mut self, c: Colouring) {
        self.colouring = c;
        self.settings.set_colouring(&c);
        self.send(Command::SetColouring(c));
    }

    /// Loads a scene file with the overrides typed in the window.
    pub fn load(&mut self, path: PathBuf) {
        let overrides = self.overrides.split_whitespace().map(String::from).collect();
        self.settings.scene = Some(path.clone());
        self.send(Command::Load { path, overrides });
    }

    /// Sends the edited parameters of material `i` to the worker.
    pub(crate) fn push_material(&self, i: usize) {
        if let Some(m) = self.edit.materials.get(i) {
            self.send(Command::SetMaterial {
                index: i,
                viscosity: m.viscosity,
                shear_modulus: m.shear_modulus,
                cohesion: m.yield_law.as_ref().map(|l| l.cohesion),
            });
        }
    }

    /// A new model (load, reset): the sliders start from its parameters.
    fn sync_from_model(&mut self) {
        let f = &self.frame;
        self.edit.materials = f.materials.clone();
        self.edit.originals = f.materials.clone();
        self.edit.dt_max = f.dt_max;
        self.edit.dt_base = f
            .dt_max
            .unwrap_or_else(|| f.scene.spec.time.end.map_or(1.0, |e| e / 100.0).max(f64::MIN_POSITIVE));
        self.edit.dt_e = f.elastic.map(|e| e.dt_e);
        self.edit.dt_e0 = f.elastic.map_or(1.0, |e| e.dt_e);
        // Start on a material the sliders can do most with.
        self.selected = f
            .materials
            .iter()
            .position(|m| m.shear_modulus.is_some() || m.yield_law.is_some())
            .unwrap_or(0);
        self.colouring = f.colouring;
        self.view.fit = true;
        self.synced_model = Some(f.model_id);
        // A scene loaded from a file becomes the next session's first.
        if f.scene.path.exists() && f.scene.path != Path::new(DEFAULT_SCENE_NAME) {
            self.settings.scene = Some(f.scene.path.clone());
        }
    }

    fn hotkeys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (space, step, reset) = ctx.input(|i| {
            (
                i.key_pressed(Key::Space),
                i.key_pressed(Key::S) || i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::R),
            )
        });
        if space {
            self.send(Command::Play(!self.frame.playing));
        }
        if step {
            self.send(Command::Step);
        }
        if reset {
            self.send(Command::Reset);
        }
    }

    /// The whole window, inside `ui` (eframe's root, or a test harness's).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let t0 = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = last.elapsed().as_secs_f64() * 1e3;
            self.frame_interval_ms = 0.9 * self.frame_interval_ms + 0.1 * dt;
        }
        self.last_frame = Some(t0);
        let ctx = ui.ctx().clone();
        self.worker.set_context(&ctx);
        self.frame = self.worker.latest();
        if self.synced_model != Some(self.frame.model_id) {
            self.sync_from_model();
        }
        self.hotkeys(&ctx);

        egui::Panel::left("controls")
            .resizable(true)
            .default_size(320.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| controls::show(ui, self));
            });
        egui::Panel::bottom("status").show(ui, |ui| controls::status_line(ui, self));
        if self.settings.show_plot {
            let frame = self.frame.clone();
            egui::Panel::bottom("probes")
                .resizable(true)
                .default_size(190.0)
                .show(ui, |ui| plots::show(ui, &frame));
        }
        egui::CentralPanel::default().show(ui, |ui| {
            let dead = (!self.worker.alive()).then(|| "the stepper thread has stopped; reopen the window".to_string());
            if let Some(msg) = dead.or_else(|| self.frame.message.clone()) {
                egui::Frame::new()
                    .fill(egui::Color32::from_rgb(90, 20, 20))
                    .inner_margin(6.0)
                    .show(ui, |ui| {
                        ui.horizontal(|ui| {
                            ui.label(egui::RichText::new(msg).color(egui::Color32::WHITE));
                            if ui.button("Dismiss").clicked() {
                                self.send(Command::ClearMessage);
                            }
                        });
                    });
            }
            let frame = self.frame.clone();
            let overlays = Overlays {
                mesh: self.settings.show_mesh,
                arrows: self.settings.show_arrows,
                point_scale: self.settings.point_scale,
            };
            self.view_rect = view::show(ui, &frame, &mut self.view, overlays);
        });
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        self.ui_ms = 0.9 * self.ui_ms + 0.1 * ms;
    }

    /// Saves a PNG of the model view (the next frame's pixels).
    pub(crate) fn screenshot(&self, ctx: &egui::Context) {
        let rect = self.view_rect;
        let stem = self
            .frame
            .scene
            .path
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
        let path = PathBuf::from(format!("vepic-{stem}-step{}.png", self.frame.step));
        let out = self.shot.clone();
        let ctx2 = ctx.clone();
        ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(egui::ScreenshotCallback::new(
            move |img| {
                let ppp = ctx2.pixels_per_point();
                let result = save_png(&img.region(&rect, Some(ppp)), &path);
                if let Ok(mut o) = out.lock() {
                    *o = Some(match result {
                        Ok(()) => format!("saved {}", path.display()),
                        Err(e) => format!("screenshot failed: {e:#}"),
                    });
                }
                ctx2.request_repaint();
            },
        )));
    }
}

fn save_png(img: &egui::ColorImage, path: &Path) -> anyhow::Result<()> {
    let [w, h] = img.size;
    let bytes: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
    let buf = image::RgbaImage::from_raw(w as u32, h as u32, bytes).context("image size")?;
    buf.save(path).with_context(|| format!("writing {}", path.display()))
}

impl eframe::App for VepicApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.settings);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn screenshot_png_round_trips() {
        let mut img = egui::ColorImage::filled([4, 3], egui::Color32::from_rgb(10, 20, 30));
        img.pixels[5] = egui::Color32::from_rgb(200, 0, 0);
        let path = std::env::temp_dir().join(format!("vepic-shot-{}.png", std::process::id()));
        save_png(&img, &path).expect("save");
        let back = image::open(&path).expect("read back").to_rgba8();
        let _ = std::fs::remove_file(&path);
        assert_eq!(back.dimensions(), (4, 3));
        assert_eq!(back.get_pixel(1, 1).0, [200, 0, 0, 255]);
        assert_eq!(back.get_pixel(0, 0).0, [10, 20, 30, 255]);
        // A bad path is an error, not a panic.
        assert!(save_png(&img, Path::new("/nonexistent/dir/x.png")).is_err());
    }
}
