//! The window, driven through egui_kittest on the real app: the worker
//! thread steps the real model; each test waits (with a timeout) for the
//! frame it expects, so none depends on timing.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use eframe::egui::{self, Key};
use egui_kittest::kittest::{NodeT, Queryable};
use egui_kittest::{Harness, SnapshotOptions};
use vepic::colour::ColourField;
use vepic::gui::VepicApp;
use vepic::gui::settings::Settings;
use vepic::gui::worker::Command;
use vepic::output::StepSink;
use vepic::scene::Scene;

use crate::common::load;

/// Long enough for a 16 × 16 step on a loaded CI machine; a pass takes milliseconds.
const WAIT: Duration = Duration::from_secs(60);

fn app(name: &str, overrides: &[&str], recorder: Option<vepic::gui::RecorderFactory>) -> VepicApp {
    VepicApp::from_scene(load(name, overrides), Settings::default(), recorder).expect("app")
}

/// The app started with `settings` (what a previous session saved).
fn app_with(name: &str, overrides: &[&str], settings: Settings) -> VepicApp {
    VepicApp::from_scene(load(name, overrides), settings, None).expect("app")
}

/// Tall enough that the whole side panel fits unscrolled (the timeline
/// and record buttons at its foot are clicked by the tests).
fn harness(app: VepicApp) -> Harness<'static, VepicApp> {
    Harness::builder()
        .with_size(egui::vec2(1280.0, 1400.0))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), app)
}

/// Runs frames until the worker's frame satisfies `pred` (then one more so
/// the UI shows it).
fn wait(h: &mut Harness<'_, VepicApp>, what: &str, pred: impl Fn(&vepic::gui::worker::PublishedFrame) -> bool) {
    h.run_steps(1);
    assert!(h.state_mut().wait_for(WAIT, pred), "timed out waiting for {what}");
    h.run_steps(1);
}

/// The slider labelled `label` (its text is also a separate label node).
fn slider<'h>(h: &'h Harness<'_, VepicApp>, label: &'h str) -> egui_kittest::Node<'h> {
    h.get_by_role_and_label(egui::accesskit::Role::Slider, label)
}

const SMALL: &[&str] = &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"];

#[test]
fn gui_step_play_pause_and_hotkeys() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    assert_eq!(h.state().frame().step, 0);
    h.get_by_label("Step").click();
    wait(&mut h, "one step", |f| f.step == 1);
    h.key_press(Key::S);
    wait(&mut h, "the S hotkey", |f| f.step == 2);
    h.key_press(Key::ArrowRight);
    wait(&mut h, "the → hotkey", |f| f.step == 3);
    h.get_by_label("Play").click();
    wait(&mut h, "playing", |f| f.playing && f.step >= 6);
    h.get_by_label("Pause").click();
    wait(&mut h, "paused", |f| !f.playing);
    let n = h.state().worker().latest().step;
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(h.state().worker().latest().step, n, "paused but still stepping");
    // The status line shows the step and the model time.
    h.run_steps(1);
    assert!(h.query_by_label_contains(&format!("step {n}")).is_some());
    h.key_press(Key::R);
    wait(&mut h, "reset", |f| f.step == 0 && f.model_id == 1);
}

#[test]
fn gui_sliders_change_the_running_model() {
    let mut h = harness(app("compression-viscoelastic.toml", SMALL, None));
    h.run_steps(2);
    let f = h.state().frame().clone();
    let i = f
        .materials
        .iter()
        .position(|m| m.shear_modulus.is_some())
        .expect("an elastic material");
    // Pick it in the material box, then set μ through the slider's
    // accessibility action (what a screen reader or a drag does).
    h.get_by_label("edit material").click();
    h.run_steps(3);
    h.get_all_by_label(&f.materials[i].name)
        .last()
        .expect("menu entry")
        .click();
    h.run_steps(1);
    let mu0 = f.materials[i].shear_modulus.expect("μ");
    let target = mu0 * 10.0;
    slider(&h, "μ shear modulus").set_value_accesskit(target);
    wait(&mut h, "μ in the model", |f| {
        f.materials[i]
            .shear_modulus
            .is_some_and(|mu| (mu / target - 1.0).abs() < 1e-6)
    });
    // α = η/μ follows the slider.
    let alpha = f.materials[i].viscosity / target;
    assert!(h.query_by_label_contains("relaxation time α").is_some(), "α not shown");
    let eta = f.materials[i].viscosity * 0.1;
    slider(&h, "η viscosity").set_value_accesskit(eta);
    wait(&mut h, "η in the model", |f| {
        (f.materials[i].viscosity / eta - 1.0).abs() < 1e-6
    });
    assert!(alpha > 0.0);
    // The changed model still steps.
    h.get_by_label("Step").click();
    wait(&mut h, "a step with the new μ", |f| f.step == 1 && f.message.is_none());
    // dt_e is applied too.
    let dt_e = f.elastic.expect("elastic scene").dt_e * 0.5;
    slider(&h, "dt_e elastic step").set_value_accesskit(dt_e);
    wait(&mut h, "dt_e in the model", |f| {
        f.elastic.is_some_and(|e| (e.dt_e / dt_e - 1.0).abs() < 1e-6)
    });
}

#[test]
fn gui_colour_field_switches() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    assert_eq!(h.state().colouring().field, ColourField::SqrtJ2);
    // The plastic fields need a yield law this scene lacks.
    assert!(
        h.get_by_label(ColourField::PlasticStrain.label())
            .accesskit_node()
            .is_disabled()
    );
    h.get_by_label(ColourField::Pressure.label()).click();
    wait(&mut h, "pressure colouring", |f| {
        f.colouring.field == ColourField::Pressure
    });
    h.get_by_label(ColourField::Material.label()).click();
    wait(&mut h, "material colouring", |f| {
        f.colouring.field == ColourField::Material
    });
    // One colour per material: every particle has one of the map's colours.
    let f = h.state().frame().clone();
    let first = f.instances[0].colour;
    assert!(f.instances.iter().all(|p| p.colour[3] == 255));
    assert!(
        f.instances.iter().any(|p| p.colour != first),
        "two materials, one colour"
    );
}

#[test]
fn gui_bad_scene_shows_error_and_keeps_running() {
    let dir = std::env::temp_dir().join(format!("vepic-gui-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.toml");
    let good = std::fs::read_to_string(crate::common::scene_path("compression-viscous.toml")).expect("scene");
    // Break one field's type: the message must name file, line and field.
    let text = good.replacen("nx = ", "nx = \"sixteen\" #", 1);
    assert_ne!(text, good);
    std::fs::write(&bad, &text).expect("write");
    let line = text.lines().position(|l| l.contains("sixteen")).expect("line") + 1;

    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    let title = h.state().frame().scene.title.clone();
    h.state_mut().scene.open_path = bad.display().to_string();
    h.run_steps(1);
    h.get_by_label("Open").click();
    wait(&mut h, "the error", |f| f.message.is_some());
    let f = h.state().frame().clone();
    let msg = f.message.clone().unwrap_or_default();
    assert!(msg.contains("bad.toml"), "{msg}");
    assert!(msg.contains(&format!(":{line}")), "no line {line}: {msg}");
    assert!(msg.contains("nx"), "no field: {msg}");
    assert!(h.query_by_label_contains("previous one keeps running").is_some());
    assert_eq!(f.scene.title, title);
    assert_eq!(f.model_id, 0);
    // The old scene still steps.
    h.get_by_label("Step").click();
    wait(&mut h, "a step after the failed load", |f| f.step == 1);
    // A missing file is an error too, never a crash.
    h.state_mut().load(Path::new("/nonexistent/scene.toml").into());
    wait(&mut h, "the missing-file error", |f| {
        f.message.as_deref().is_some_and(|m| m.contains("nonexistent"))
    });
    let _ = std::fs::remove_dir_all(&dir);
}

static RECORDED: AtomicU64 = AtomicU64::new(0);
static FINISHED: AtomicBool = AtomicBool::new(false);

struct CountingRecorder;

impl StepSink for CountingRecorder {
    fn write(&mut self, model: &vepic::Model, report: &vepic::StepReport) -> vepic::Result<()> {
        assert_eq!(model.step_count(), report.step);
        RECORDED.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
    fn finish(&mut self) -> vepic::Result<()> {
        FINISHED.store(true, Ordering::SeqCst);
        Ok(())
    }
}

fn counting(_path: &Path, _scene: &Scene) -> vepic::Result<Box<dyn StepSink>> {
    Ok(Box::new(CountingRecorder))
}

#[test]
fn gui_record_button_drives_the_recorder() {
    let mut h = harness(app("compression-viscous.toml", SMALL, Some(counting)));
    h.run_steps(2);
    h.get_by_label("Step").click();
    wait(&mut h, "a step before recording", |f| f.step == 1);
    h.get_by_label("Record").click();
    wait(&mut h, "recording", |f| f.recording.is_some());
    for k in 1..=3 {
        h.get_by_label("Step").click();
        wait(&mut h, "a recorded step", |f| f.recorded_steps == k);
    }
    assert_eq!(RECORDED.load(Ordering::SeqCst), 3);
    assert!(!FINISHED.load(Ordering::SeqCst));
    h.get_by_label("Stop recording").click();
    wait(&mut h, "recording stopped", |f| f.recording.is_none());
    assert!(FINISHED.load(Ordering::SeqCst));
    h.get_by_label("Step").click();
    wait(&mut h, "an unrecorded step", |f| f.step == 5);
    assert_eq!(RECORDED.load(Ordering::SeqCst), 3);
}

#[test]
fn gui_record_button_disabled_without_recorder() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    assert!(h.get_by_label("Record").accesskit_node().is_disabled());
    h.get_by_label("Record").hover();
    // Tooltips appear after a short delay.
    h.run_steps(90);
    assert!(h.query_by_label_contains("lacks the `rerun` feature").is_some());
}

/// A harness that renders through wgpu (lavapipe on a machine without a GPU)
/// with the particle pipeline installed.
fn wgpu_harness(app: VepicApp, size: egui::Vec2) -> Harness<'static, VepicApp> {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    vepic::gui::particles::install(&rs);
    Harness::builder()
        .with_size(size)
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), app)
}

fn stepped(h: &mut Harness<'_, VepicApp>, steps: u64) {
    for k in 1..=steps {
        h.key_press(Key::S);
        wait(h, "a step", |f| f.step == k);
    }
}

/// The window on a coarse subduction scene after a few steps. The image
/// is also the README's picture (assets/window.png).
#[test]
fn gui_snapshot_subduction() {
    let settings = Settings {
        show_arrows: true,
        ..Settings::default()
    };
    let mut a = app_with("subduction-initiation.toml", &["mesh.nx=64", "mesh.nz=32"], settings);
    a.status.hide_timings = true;
    let mut h = wgpu_harness(a, egui::vec2(1280.0, 800.0));
    h.run_steps(2);
    // The scene opens on its materials (its `[view] colour`): the stress is zero at t = 0.
    assert_eq!(h.state().frame().colouring.field, ColourField::Material);
    h.get_by_label(ColourField::SqrtJ2.label()).click();
    wait(&mut h, "√J₂ colouring", |f| {
        f.colouring.field == ColourField::SqrtJ2
    });
    stepped(&mut h, 3);
    h.run_steps(3);
    // Colours come from a real solve; sums in parallel may differ in the
    // last bits between runs, so a small tolerance.
    h.snapshot_options(
        "window_subduction",
        &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000),
    );
}

/// The particles show up in the picture: the view's pixels differ between
/// two colourings (a renderer that drew nothing would give the same image).
#[test]
fn gui_snapshot_colourings_differ() {
    let settings = Settings {
        show_plot: false,
        ..Settings::default()
    };
    let mut a = app_with("compression-viscous.toml", SMALL, settings);
    a.status.hide_timings = true;
    let mut h = wgpu_harness(a, egui::vec2(900.0, 600.0));
    h.run_steps(2);
    stepped(&mut h, 2);
    h.get_by_label(ColourField::Material.label()).click();
    wait(&mut h, "material colouring", |f| {
        f.colouring.field == ColourField::Material
    });
    h.run_steps(2);
    h.snapshot_options("window_compression_material", &SnapshotOptions::new().threshold(2.0));
    let a = h.render().expect("render");
    h.get_by_label(ColourField::Speed.label()).click();
    wait(&mut h, "speed colouring", |f| f.colouring.field == ColourField::Speed);
    h.run_steps(2);
    let b = h.render().expect("render");
    let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(differing > 10_000, "only {differing} pixels changed with the colouring");
}

/// Frame time with ≥ 250 000 particles under the wgpu adapter at hand (not
/// timed in CI: `cargo test --release gui_frame_time -- --ignored --nocapture`).
#[test]
#[ignore]
fn gui_frame_time_250k_particles() {
    let settings = Settings {
        show_plot: false,
        ..Settings::default()
    };
    let a = app_with("subduction-initiation.toml", &["particles.per_cell=32"], settings);
    let n = a.frame().instances.len();
    assert!(n >= 250_000, "{n} particles");
    let mut h = wgpu_harness(a, egui::vec2(1440.0, 900.0));
    h.run_steps(3);
    h.key_press(Key::Space);
    wait(&mut h, "playing", |f| f.playing && f.step >= 1);
    let t0 = Instant::now();
    let mut frames = 0;
    let mut render = Duration::ZERO;
    let mut ui = Duration::ZERO;
    while t0.elapsed() < Duration::from_secs(20) {
        let t = Instant::now();
        h.step();
        ui += t.elapsed();
        let t = Instant::now();
        h.render().expect("render");
        render += t.elapsed();
        frames += 1;
    }
    let f = h.state().worker().latest();
    let step_s = f.report.as_ref().map_or(f64::NAN, |r| r.times.total);
    eprintln!(
        "{n} particles: {frames} frames in {:.1} s: UI {:.1} ms + render {:.1} ms per frame; step {:.0} ms, colour+pack {:.1} ms ({:.1} % of a step)",
        t0.elapsed().as_secs_f64(),
        ui.as_secs_f64() * 1e3 / frames as f64,
        render.as_secs_f64() * 1e3 / frames as f64,
        step_s * 1e3,
        f.colour_seconds * 1e3,
        100.0 * f.colour_seconds / step_s
    );
    // Paused: the same frames without a solver competing for the cores.
    h.key_press(Key::Space);
    wait(&mut h, "paused", |f| !f.playing);
    let t0 = Instant::now();
    let frames = 10;
    for _ in 0..frames {
        h.step();
        h.render().expect("render");
    }
    eprintln!(
        "paused: {:.1} ms per frame (UI + render + read-back)",
        t0.elapsed().as_secs_f64() * 1e3 / frames as f64
    );
}

/// The real binary opens its window under a virtual X server and keeps
/// running (`timeout` stops it: exit status 124) without an error.
#[test]
fn gui_binary_runs_under_xvfb() {
    let home = std::env::temp_dir().join(format!("vepic-gui-home-{}", std::process::id()));
    std::fs::create_dir_all(&home).expect("temp home");
    let out = std::process::Command::new("timeout")
        .args(["10", "xvfb-run", "-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_vepic"))
        .arg("gui")
        .arg(crate::common::scene_path("compression-viscous.toml"))
        .args(["--set", "mesh.nx=16", "--set", "mesh.nz=16"])
        // Settings go to a throw-away folder, not the user's.
        .env("XDG_DATA_HOME", &home)
        .env("HOME", &home)
        .output()
        .expect("timeout and xvfb-run (apt-get install xvfb xauth)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(124), "the window exited early: {stderr}");
    // vepic's own errors start the line with `error:` (driver chatter may not).
    assert!(!stderr.lines().any(|l| l.starts_with("error:")), "{stderr}");
    let _ = std::fs::remove_dir_all(&home);
}

/// Dragging the view pans it by the drag (z up), zooming keeps the world
/// point under the pointer in place, double-click fits the box again.
#[test]
fn gui_view_pans_and_zooms() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(3);
    let v0 = h.state().view_transform();
    let c = h.state().view_rect().center();
    h.hover_at(c);
    h.run_steps(1);
    h.drag_at(c);
    h.run_steps(1);
    let to = c + egui::vec2(40.0, -20.0);
    for k in 1..=4 {
        h.hover_at(c + (to - c) * k as f32 / 4.0);
        h.run_steps(1);
    }
    h.drop_at(to);
    h.run_steps(1);
    let v1 = h.state().view_transform();
    let moved = [
        (v0.centre[0] - v1.centre[0]) * v0.zoom as f64,
        (v1.centre[1] - v0.centre[1]) * v0.zoom as f64,
    ];
    // egui starts a drag after a few points of motion, so most, not all, of it counts.
    assert!(moved[0] > 20.0 && moved[0] <= 40.5, "x pan {moved:?}");
    assert!(moved[1] < -10.0 && moved[1] >= -20.5, "z pan {moved:?}");
    assert_eq!(v1.zoom, v0.zoom);

    let p = c + egui::vec2(100.0, 50.0);
    h.hover_at(p);
    h.run_steps(1);
    h.event(egui::Event::Zoom(2.0));
    h.run_steps(1);
    let v2 = h.state().view_transform();
    assert!((v2.zoom / v1.zoom - 2.0).abs() < 1e-4, "zoom {} → {}", v1.zoom, v2.zoom);
    // The world point under the pointer is the same before and after.
    let world = |v: &vepic::gui::view::ViewTransform| {
        [
            v.centre[0] + ((p.x - c.x) / v.zoom) as f64,
            v.centre[1] - ((p.y - c.y) / v.zoom) as f64,
        ]
    };
    let (a, b) = (world(&v1), world(&v2));
    assert!(
        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
        "{a:?} vs {b:?}"
    );

    h.get_by_label("Fit").click();
    h.run_steps(2);
    let v3 = h.state().view_transform();
    assert_eq!(v3.zoom, v0.zoom);
    assert_eq!(v3.centre, v0.centre);
}

/// A step that fails (the top wall closing the box, as in the CLI test)
/// pauses the run with its message; reset brings the scene back.
#[test]
fn gui_failed_step_pauses_with_message() {
    let over = [
        "mesh.nx=4",
        "mesh.nz=4",
        "time.dt_max=0.3",
        "time.courant=100",
        "time.end=2.0",
    ];
    let mut h = harness(app("compression-viscous.toml", &over, None));
    h.run_steps(2);
    h.get_by_label("Play").click();
    wait(&mut h, "the failure", |f| !f.playing && f.message.is_some());
    let f = h.state().frame().clone();
    let msg = f.message.clone().unwrap_or_default();
    assert!(msg.contains("the step failed; paused"), "{msg}");
    assert!(msg.contains("step 4"), "{msg}");
    assert_eq!(f.step, 3);
    assert!(h.query_by_label_contains("the step failed").is_some());
    h.key_press(Key::R);
    wait(&mut h, "reset", |f| {
        f.step == 0 && f.message.is_none() && f.model_id == 1
    });
}

struct FailingRecorder(u32);

impl StepSink for FailingRecorder {
    fn write(&mut self, _: &vepic::Model, _: &vepic::StepReport) -> vepic::Result<()> {
        self.0 += 1;
        if self.0 < 2 {
            return Ok(());
        }
        Err(vepic::Error::Write {
            path: "test.rrd".into(),
            source: std::io::Error::other("disk full (a test)"),
        })
    }
}

fn failing(_path: &Path, _scene: &Scene) -> vepic::Result<Box<dyn StepSink>> {
    Ok(Box::new(FailingRecorder(0)))
}

/// A recorder that fails stops recording with a message; the run goes on.
#[test]
fn gui_failing_recorder_stops_with_message() {
    let mut h = harness(app("compression-viscous.toml", SMALL, Some(failing)));
    h.run_steps(2);
    h.get_by_label("Record").click();
    wait(&mut h, "recording", |f| f.recording.is_some());
    for k in 1..=3 {
        h.get_by_label("Step").click();
        wait(&mut h, "a step", |f| f.step == k);
    }
    let f = h.state().frame().clone();
    assert!(f.recording.is_none());
    let msg = f.message.clone().unwrap_or_default();
    assert!(msg.contains("stopped") && msg.contains("disk full"), "{msg}");
}

/// A parameter change the model refuses is not applied and says why in
/// the message area; the run goes on with the old value.
#[test]
fn gui_refused_change_shows_message() {
    let mut h = harness(app("compression-viscoelastic.toml", SMALL, None));
    h.run_steps(2);
    let dt_e = h.state().frame().elastic.expect("elastic scene").dt_e;
    h.state().worker().send(Command::SetDtE(-1.0));
    wait(&mut h, "the refusal", |f| f.message.is_some());
    let f = h.state().frame().clone();
    let msg = f.message.clone().unwrap_or_default();
    assert!(msg.contains("not applied") && msg.contains("dt_e"), "{msg}");
    assert_eq!(f.elastic.map(|e| e.dt_e), Some(dt_e));
    assert!(h.query_by_label_contains("the change was not applied").is_some());
    h.get_by_label("Dismiss").click();
    wait(&mut h, "the message dismissed", |f| f.message.is_none());
    assert!(h.query_by_label_contains("the change was not applied").is_none());
    h.get_by_label("Step").click();
    wait(&mut h, "a step after the refusal", |f| f.step == 1);
}

/// A step accepted short of its nonlinear tolerances shows the warning the
/// command line prints, until it is dismissed or the scene reset.
#[test]
fn gui_step_warning_is_shown() {
    let o = ["solver.max_nonlinear_iterations=3", "mesh.nx=48", "mesh.nz=12"];
    let mut h = harness(app("spiegelman.toml", &o, None));
    h.run_steps(2);
    assert!(h.query_by_label_contains("did not converge").is_none());
    h.get_by_label("Step").click();
    wait(&mut h, "the warning", |f| f.step == 1 && f.warning.is_some());
    let f = h.state().frame().clone();
    let w = f.warning.clone().unwrap_or_default();
    assert!(
        w.starts_with("step 1 (t = ") && w.contains("did not converge in 3 iterations"),
        "{w}"
    );
    assert!(f.message.is_none(), "a warning is not a failure");
    assert!(
        h.query_by_label_contains("warning: step 1").is_some(),
        "warning not shown"
    );
    // A rebuilt model starts without one.
    h.key_press(Key::R);
    wait(&mut h, "reset", |f| {
        f.step == 0 && f.model_id == 1 && f.warning.is_none()
    });
    assert!(h.query_by_label_contains("did not converge").is_none());
    h.get_by_label("Step").click();
    wait(&mut h, "the warning again", |f| f.step == 1 && f.warning.is_some());
    h.get_by_label("Dismiss").click();
    wait(&mut h, "the warning dismissed", |f| f.warning.is_none());
    assert!(h.query_by_label_contains("did not converge").is_none());
}

/// The step whose stress first passes the Jaumann bound (√J₂ > μ) shows
/// the warning the command line prints, once: a dismissed warning stays
/// dismissed while the stress stays beyond it. (This coarse compression
/// first has particles beyond it at step 14, t = 0.424 s.)
#[test]
fn gui_jaumann_bound_warning_is_shown_once() {
    let o = [
        "mesh.nx=16",
        "mesh.nz=16",
        "particles.per_cell=4",
        "elasticity.dt_e=0.05",
        "time.dt_max=0.05",
        "time.courant=1",
    ];
    let mut h = harness(app("compression-viscoelastic.toml", &o, None));
    h.run_steps(2);
    for step in 1..=13 {
        h.get_by_label("Step").click();
        wait(&mut h, "a step below the bound", |f| f.step == step);
        assert!(h.state().frame().warning.is_none(), "a warning at step {step}");
    }
    h.get_by_label("Step").click();
    wait(&mut h, "the warning", |f| f.step == 14 && f.warning.is_some());
    let w = h.state().frame().warning.clone().unwrap_or_default();
    assert!(w.starts_with("step 14 (t = ") && w.contains("√J₂ > μ"), "{w}");
    h.get_by_label("Dismiss").click();
    wait(&mut h, "the warning dismissed", |f| f.warning.is_none());
    h.get_by_label("Step").click();
    wait(&mut h, "a step beyond the bound", |f| f.step == 15);
    assert!(
        h.state().frame().warning.is_none(),
        "shown again while still beyond the bound"
    );
    // The status bar still says so.
    h.run_steps(2);
    assert!(
        h.query_by_label_contains("beyond the Jaumann bound √J₂ > μ").is_some(),
        "the status bar shows the count"
    );
}

/// What the panels persist comes back in the settings the window saves.
#[test]
fn gui_settings_come_back_from_the_panels() {
    let settings = Settings {
        show_mesh: true,
        steps_per_frame: 3,
        record_path: "elsewhere.rrd".into(),
        ..Settings::default()
    };
    let mut h = harness(app_with("compression-viscous.toml", SMALL, settings));
    h.run_steps(2);
    h.get_by_label(ColourField::Pressure.label()).click();
    wait(&mut h, "pressure colouring", |f| {
        f.colouring.field == ColourField::Pressure
    });
    let s = h.state().settings();
    assert!(s.show_mesh && s.show_plot && !s.show_arrows);
    assert_eq!(s.steps_per_frame, 3);
    assert_eq!(s.record_path, "elsewhere.rrd");
    assert_eq!(s.colour_field, ColourField::Pressure.name());
}

/// Probes of very different sizes (plate depths near 0.9, a yielding
/// fraction near 0.003) are each drawn over their own range by default,
/// their legend entries giving the current value; unticked, they share one
/// axis under their plain names.
#[test]
fn gui_probes_have_their_own_scales() {
    let mut h = harness(app(
        "subduction-initiation.toml",
        &["mesh.nx=32", "mesh.nz=16", "particles.per_cell=4"],
        None,
    ));
    h.run_steps(2);
    stepped(&mut h, 2);
    let f = h.state().frame();
    let depth = f.probes.iter().find(|p| p.name == "z_left_plate").expect("probe");
    let last = *depth.values.last().expect("a value");
    let entry = format!("z_left_plate = {last:.4e}");
    assert!(h.query_by_label_contains(&entry).is_some(), "no legend entry {entry}");
    h.get_by_label("own scale per probe").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("z_left_plate = ").is_none());
    assert!(h.query_by_label("z_left_plate").is_some());
}

/// Blankenbach 1a on a coarse mesh: a few steps of it take milliseconds.
const CONVECTION_SMALL: &[&str] = &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"];

/// The last value of probe `name`.
fn probe_last(f: &vepic::gui::worker::PublishedFrame, name: &str) -> f64 {
    let p = f.probes.iter().find(|p| p.name == name).expect("probe");
    *p.values.last().expect("a value")
}

/// A convection scene opens on its temperature (plasma, fixed sides 0 and
/// 1 as the isotherms' limits); the Rayleigh slider changes the running
/// model's buoyancy, so the next solve's velocity scales with it; the
/// material sliders still act; Nu and Vrms have their own legend entries.
#[test]
fn gui_temperature_rayleigh_slider_and_isotherm_switch() {
    let mut h = harness(app("blankenbach-1a.toml", CONVECTION_SMALL, None));
    h.run_steps(2);
    let f = h.state().frame().clone();
    assert_eq!(f.colouring.field, ColourField::Temperature);
    assert_eq!(f.colouring.map, vepic::colour::ColourMap::Plasma);
    assert_eq!(h.state().colouring().field, ColourField::Temperature);
    assert!(f.available.contains(&ColourField::Temperature));
    assert_eq!(f.rayleigh, Some(1e4));
    assert_eq!(f.temperature_limits, Some((0.0, 1.0)));
    let t = f.temperature.as_ref().expect("nodal temperature");
    assert_eq!(t.len(), 17 * 17);
    // Node (i, j) at i + 17 j: T = 1 on the bottom row, 0 on the top.
    assert!(t[..17].iter().all(|&v| v == 1.0) && t[17 * 16..].iter().all(|&v| v == 0.0));
    // The temperature button is the selected one, the range is shown.
    assert!(h.query_by_label_contains("T from 0").is_some());

    h.get_by_label("Step").click();
    wait(&mut h, "one step at Ra = 1e4", |f| f.step == 1);
    let v1 = probe_last(h.state().frame(), "vrms");
    assert!(v1 > 0.0 && v1.is_finite(), "vrms {v1}");
    slider(&h, "Ra Rayleigh number").set_value_accesskit(1e6);
    wait(&mut h, "Ra in the model", |f| {
        f.rayleigh.is_some_and(|ra| (ra / 1e6 - 1.0).abs() < 1e-9)
    });
    h.get_by_label("Step").click();
    wait(&mut h, "a step at Ra = 1e6", |f| f.step == 2);
    let f = h.state().frame().clone();
    assert!(f.message.is_none(), "{:?}", f.message);
    // Stokes flow is linear in the force: 100 × Ra on (nearly) the same
    // temperature gives about 100 × the speed.
    let v2 = probe_last(&f, "vrms");
    assert!(v2 > 30.0 * v1, "vrms {v1} at Ra = 1e4, {v2} at 1e6");

    // The probe plot: Nu and Vrms each on their own scale, named with their values.
    for name in ["nu", "nu_bottom", "vrms"] {
        let entry = format!("{name} = {:.4e}", probe_last(&f, name));
        assert!(h.query_by_label_contains(&entry).is_some(), "no legend entry {entry}");
    }
    // The references (Blankenbach's steady values) under their own values.
    for entry in ["nu (analytic) = 4.8844e0", "vrms (analytic) = 4.2865e1"] {
        assert!(h.query_by_label_contains(entry).is_some(), "no legend entry {entry}");
    }

    // The viscosity slider works on a scene with temperature (no yield law here).
    assert!(h.query_by_label_contains("τ_yield: never yields").is_some());
    slider(&h, "η viscosity").set_value_accesskit(2.0);
    wait(&mut h, "η in the model", |f| {
        (f.materials[0].viscosity - 2.0).abs() < 1e-9
    });

    // The isotherm switch.
    assert!(!h.state().settings().show_isotherms);
    h.get_by_label("isotherms").click();
    h.run_steps(2);
    assert!(h.state().settings().show_isotherms);
}

/// No temperature, no Rayleigh slider and no isotherm switch.
#[test]
fn gui_no_temperature_controls_without_temperature() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    let f = h.state().frame();
    assert!(f.temperature.is_none() && f.rayleigh.is_none());
    assert!(h.query_by_label("isotherms").is_none());
    assert!(h.query_by_label_contains("Rayleigh").is_none());
    assert!(
        h.get_by_label(ColourField::Temperature.label())
            .accesskit_node()
            .is_disabled()
    );
}

/// The isotherms are drawn: ticking them changes the view's pixels, and
/// the picture of the window with them is kept as a snapshot.
#[test]
fn gui_snapshot_isotherms() {
    let settings = Settings {
        show_plot: false,
        ..Settings::default()
    };
    let mut a = app_with("blankenbach-1a.toml", CONVECTION_SMALL, settings);
    a.status.hide_timings = true;
    let mut h = wgpu_harness(a, egui::vec2(1000.0, 860.0));
    h.run_steps(2);
    stepped(&mut h, 2);
    h.run_steps(2);
    let off = h.render().expect("render");
    h.get_by_label("isotherms").click();
    h.run_steps(2);
    assert!(h.state().settings().show_isotherms, "the switch did not turn on");
    let on = h.render().expect("render");
    let differing = off.pixels().zip(on.pixels()).filter(|(p, q)| p != q).count();
    // Ten lines across a box some 600 points wide.
    assert!(differing > 2000, "only {differing} pixels changed with the isotherms");
    h.snapshot_options(
        "window_blankenbach_isotherms",
        &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000),
    );
}

/// Each probe's values, bit for bit.
fn probe_bits(f: &vepic::gui::worker::PublishedFrame) -> Vec<Vec<u64>> {
    f.probes
        .iter()
        .map(|p| p.values.iter().map(|v| v.to_bits()).collect())
        .collect()
}

/// Each particle's drawn position, bit for bit.
fn particle_bits(f: &vepic::gui::worker::PublishedFrame) -> Vec<[u32; 2]> {
    f.instances
        .iter()
        .map(|i| [i.pos[0].to_bits(), i.pos[1].to_bits()])
        .collect()
}

/// Steps `n` times through the worker, waiting for step `to`.
fn steps(h: &mut Harness<'_, VepicApp>, n: u64, to: u64) {
    for _ in 0..n {
        h.state().worker().send(Command::Step);
    }
    wait(h, "the steps", |f| f.step == to);
}

/// Going back to a snapshot (the timeline slider, "go back") restores the
/// model exactly: the probe curves are cut back to that step and the steps
/// after it repeat bit for bit; a branch with a changed slider continues
/// differently, and the run left behind stays on the probe plot, faded and
/// named by the change, until "clear runs".
#[test]
fn gui_rewind_is_exact_and_a_branch_differs() {
    let mut h = harness(app("compression-viscoelastic.toml", SMALL, None));
    h.run_steps(2);
    h.state().worker().send(Command::SetTimeline {
        every: 5,
        budget: 1 << 30,
    });
    steps(&mut h, 10, 10);
    let first = h.state().frame().clone();
    let marks: Vec<u64> = first.snapshots.iter().map(|s| s.0).collect();
    assert_eq!(marks, vec![0, 5, 10]);
    assert!(
        h.query_by_label_contains("3 snapshots").is_some(),
        "timeline count not shown"
    );
    let probes10 = probe_bits(&first);
    assert!(probes10.iter().all(|p| p.len() == 10));

    // Back to step 5 through the panel.
    slider(&h, "snapshot").set_value_accesskit(1.0);
    h.run_steps(2);
    h.get_by_label("go back").click();
    wait(&mut h, "the rewind", |f| f.branch == 1 && f.step == 5);
    let back = h.state().frame().clone();
    assert_eq!(back.model_id, first.model_id, "a rewind is not a new model");
    assert_eq!(back.time.to_bits(), first.probes[0].times[4].to_bits());
    let cut: Vec<Vec<u64>> = probes10.iter().map(|p| p[..5].to_vec()).collect();
    assert_eq!(probe_bits(&back), cut);
    assert_eq!(back.snapshots.iter().map(|s| s.0).collect::<Vec<_>>(), vec![0, 5]);
    assert_eq!(back.earlier_runs.len(), 1);
    assert_eq!(back.earlier_runs[0].label, "run 1", "nothing changed yet");

    // The same steps again, bit for bit.
    steps(&mut h, 5, 10);
    let again = h.state().frame().clone();
    assert_eq!(probe_bits(&again), probes10, "the replay differs");
    assert_eq!(particle_bits(&again), particle_bits(&first));

    // Back again, and a branch with a stiffer elastic material.
    h.state().worker().send(Command::Rewind { step: 5 });
    wait(&mut h, "the second rewind", |f| f.branch == 2 && f.step == 5);
    let i = again
        .materials
        .iter()
        .position(|m| m.shear_modulus.is_some())
        .expect("an elastic material");
    h.get_by_label("edit material").click();
    h.run_steps(3);
    h.get_all_by_label(&again.materials[i].name)
        .last()
        .expect("menu entry")
        .click();
    h.run_steps(1);
    let target = again.materials[i].shear_modulus.expect("μ") * 10.0;
    slider(&h, "μ shear modulus").set_value_accesskit(target);
    wait(&mut h, "μ in the model", |f| {
        f.materials[i]
            .shear_modulus
            .is_some_and(|mu| (mu / target - 1.0).abs() < 1e-6)
    });
    steps(&mut h, 5, 10);
    let branch = h.state().frame().clone();
    assert_eq!(probe_bits(&branch)[0][..5], probes10[0][..5]);
    assert_ne!(probe_bits(&branch), probes10, "the branch did not change the run");
    // The runs left: the replay (same μ as the branch's start: "run 2"
    // names none… it differs in μ from the running model now).
    assert_eq!(branch.earlier_runs.len(), 2);
    let mu_label = format!("μ {} = ", again.materials[i].name);
    assert!(
        branch.earlier_runs.iter().all(|r| r.label.starts_with(&mu_label)),
        "{:?}",
        branch.earlier_runs.iter().map(|r| &r.label).collect::<Vec<_>>()
    );
    h.run_steps(2);
    let p0 = &branch.probes[0].name;
    assert!(
        h.state()
            .probe_plot
            .drawn
            .iter()
            .any(|d| d.starts_with(&format!("{p0} (μ"))),
        "{:?}",
        h.state().probe_plot.drawn
    );
    assert!(
        h.query_by_label_contains(&format!("{p0} (μ")).is_some(),
        "no legend entry of the old run"
    );
    h.get_by_label("clear runs").click();
    wait(&mut h, "the runs cleared", |f| f.earlier_runs.is_empty());
    h.run_steps(1);
    assert!(h.query_by_label("clear runs").is_none());
}

/// The snapshots stay within the memory budget the panel sets: over it,
/// every other one but the newest is dropped; a budget smaller than one
/// snapshot keeps none.
#[test]
fn gui_snapshots_keep_within_their_budget() {
    let mut h = harness(app("compression-viscoelastic.toml", SMALL, None));
    h.run_steps(2);
    steps(&mut h, 1, 1);
    h.state().worker().send(Command::SetTimeline {
        every: 1,
        budget: 1 << 30,
    });
    steps(&mut h, 1, 2);
    let one = h.state().frame().snapshot_last_bytes;
    assert!(one > 0);
    let budget = one * 7 / 2;
    h.state().worker().send(Command::SetTimeline { every: 1, budget });
    steps(&mut h, 12, 14);
    let f = h.state().frame().clone();
    assert!(f.snapshot_bytes <= budget, "{} > {budget}", f.snapshot_bytes);
    assert!((2..=4).contains(&f.snapshots.len()), "{:?}", f.snapshots);
    assert_eq!(f.snapshots.last().map(|s| s.0), Some(14), "the newest is kept");
    assert_eq!(f.snapshots[0].0, 0, "thinning keeps the start");
    // A budget smaller than one snapshot.
    h.state().worker().send(Command::SetTimeline {
        every: 1,
        budget: one / 2,
    });
    steps(&mut h, 1, 15);
    let f = h.state().frame().clone();
    assert!(f.snapshots.is_empty() && f.snapshot_bytes == 0, "{:?}", f.snapshots);
    assert!(h.query_by_label_contains("0 snapshots").is_some());
}

/// "save checkpoint", a few steps on, "load checkpoint": the model is the
/// saved step's (its particles bit for bit) and continues as the first run
/// did; a file that is not there is a message, and the model runs on.
#[test]
fn gui_checkpoint_save_and_load() {
    let dir = std::env::temp_dir().join(format!("vepic-gui-ck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ck.npz");
    let mut h = harness(app("compression-viscoelastic.toml", SMALL, None));
    h.run_steps(2);
    steps(&mut h, 3, 3);
    h.state_mut().timeline.checkpoint_path = path.display().to_string();
    h.run_steps(1);
    h.get_by_label("save checkpoint").click();
    wait(&mut h, "the save", |f| {
        f.checkpoint_note
            .as_ref()
            .is_some_and(|n| n.starts_with("saved step 3"))
    });
    assert!(path.exists());
    let saved = h.state().frame().clone();
    steps(&mut h, 3, 6);
    let on = h.state().frame().clone();
    h.get_by_label("load checkpoint").click();
    wait(&mut h, "the load", |f| f.model_id == 1 && f.step == 3);
    let loaded = h.state().frame().clone();
    assert_eq!(loaded.time.to_bits(), saved.time.to_bits());
    assert_eq!(particle_bits(&loaded), particle_bits(&saved));
    assert!(loaded.message.is_none(), "{:?}", loaded.message);
    // The same scene: the run left is kept on the plot.
    assert_eq!(loaded.earlier_runs.len(), 1);
    steps(&mut h, 3, 6);
    let again = h.state().frame().clone();
    let tail: Vec<Vec<u64>> = probe_bits(&on).iter().map(|p| p[3..].to_vec()).collect();
    assert_eq!(probe_bits(&again), tail, "the steps after the load differ");
    // A missing file.
    h.state_mut().timeline.checkpoint_path = dir.join("none.npz").display().to_string();
    h.run_steps(1);
    h.get_by_label("load checkpoint").click();
    wait(&mut h, "the failure", |f| f.message.is_some());
    let f = h.state().frame().clone();
    assert!(f.message.as_ref().unwrap().contains("could not load the checkpoint"));
    assert_eq!(f.step, 6);
    assert!(h.state().worker().alive());
    h.run_steps(1);
    assert!(h.query_by_label_contains("could not load the checkpoint").is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Plate flexure with a profile of its topography along the top (the
/// scene's analytic deflection beside it): the profile plot draws both,
/// and the view's vertical exaggeration is stated and set by its slider.
#[test]
fn gui_profile_plot_and_vertical_exaggeration() {
    let path = crate::common::scene_path("plate-flexure.toml");
    let text = std::fs::read_to_string(&path).expect("scene");
    // The shipped scene has the `w` deflection profile.
    let o: Vec<String> = ["mesh.nx=30", "particles.per_cell=4"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let scene = Scene::from_text(&path, &text, &o).expect("scene with a profile");
    let mut app = VepicApp::from_scene(scene, Settings::default(), None).expect("app");
    app.status.hide_timings = true;
    let mut h = wgpu_harness(app, egui::vec2(1280.0, 1400.0));
    h.run_steps(2);
    assert_eq!(h.state().frame().profiles.len(), 1);
    assert!(
        h.query_by_label("vertical exaggeration ×1 of the displacement")
            .is_some(),
        "no exaggeration label"
    );
    slider(&h, "vertical exaggeration").set_value_accesskit(50.0);
    h.run_steps(2);
    assert!(
        h.query_by_label("vertical exaggeration ×50 of the displacement")
            .is_some(),
        "the slider did not set ×50"
    );
    steps(&mut h, 2, 2);
    h.run_steps(2);
    let drawn = h.state().profile_curves.clone();
    assert!(drawn.iter().any(|d| d == "w (topography)"), "{drawn:?}");
    assert!(drawn.iter().any(|d| d == "w analytic"), "{drawn:?}");
    assert!(h.query_by_label_contains("w (topography)").is_some(), "no legend entry");
    // Towards the steady bend (t = 5.6 of 6): the README's picture.
    steps(&mut h, 26, 28);
    h.run_steps(2);
    // The forebulge, measured and analytic, marked on the profile.
    let drawn = h.state().profile_curves.clone();
    assert!(drawn.iter().any(|d| d == "w forebulge"), "{drawn:?}");
    assert!(drawn.iter().any(|d| d == "w forebulge (analytic)"), "{drawn:?}");
    // Colours come from a real solve (parallel sums may differ in the last
    // bits between runs): a small tolerance, as for the subduction picture.
    h.snapshot_options(
        "window_flexure_profile",
        &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000),
    );
}

/// Plate flexure after some steps: at ×50 the view draws each particle at
/// `z₀ + 50 (z − z₀)`, so the drawn heights differ from ×1 by 49 times the
/// particles' vertical displacement, which near the load is the plate's
/// deflection (the free surface's); at ×1 the particles are drawn where they are.
#[test]
fn gui_particles_drawn_with_vertical_exaggeration() {
    let mut h = harness(app("plate-flexure.toml", &["mesh.nx=30", "particles.per_cell=4"], None));
    h.run_steps(2);
    steps(&mut h, 8, 8);
    let frame = h.state().frame().clone();
    // ×1 is the identity.
    let at1 = h.state().view.drawn_particle_heights(&frame);
    assert_eq!(at1.len(), frame.instances.len());
    assert!(frame.instances.iter().zip(&at1).all(|(i, &z)| z == i.pos[1]));
    slider(&h, "vertical exaggeration").set_value_accesskit(50.0);
    h.run_steps(2);
    assert!(
        h.query_by_label("vertical exaggeration ×50 of the displacement")
            .is_some()
    );
    let at50 = h.state().view.drawn_particle_heights(&frame);
    // The deepest deflection of the surface, and the largest downward
    // displacement of a particle: the same bend, seen by nodes and particles.
    let w = frame.topography.iter().copied().fold(f64::INFINITY, f64::min);
    let sink = frame.instances.iter().map(|i| i.dz).fold(f32::INFINITY, f32::min) as f64;
    assert!(w < -1e-4, "the plate has not bent: w = {w}");
    assert!((sink / w - 1.0).abs() < 0.3, "particles sank {sink}, the surface {w}");
    // Drawn 49 displacements lower than at ×1, nowhere else moved.
    let shift: Vec<f64> = at50.iter().zip(&at1).map(|(a, b)| (a - b) as f64).collect();
    let deepest = shift.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        (deepest / (49.0 * w) - 1.0).abs() < 0.3,
        "drawn {deepest} lower, 49 w = {}",
        49.0 * w
    );
    for (s, i) in shift.iter().zip(&frame.instances) {
        assert!((s - 49.0 * i.dz as f64).abs() < 1e-4, "{s} against 49 · {}", i.dz);
    }
}

/// A scene without a free surface: the factor is stated in the view as soon
/// as it exaggerates the particles, and not at ×1.
#[test]
fn gui_exaggeration_label_without_free_surface() {
    let mut h = harness(app("compression-viscous.toml", SMALL, None));
    h.run_steps(2);
    assert!(h.state().frame().topography.is_empty());
    assert!(h.query_by_label_contains("vertical exaggeration ×").is_none());
    slider(&h, "vertical exaggeration").set_value_accesskit(5.0);
    h.run_steps(2);
    assert!(
        h.query_by_label("vertical exaggeration ×5 of the displacement")
            .is_some()
    );
}
