//! The window's sandbox controls, driven through egui_kittest on the real
//! app: the boundary's push slider, the Lesson panel and the Deborah
//! experiment's button.

use std::time::Duration;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use vepic::gui::VepicApp;
use vepic::gui::settings::Settings;
use vepic::gui::worker::PublishedFrame;

use crate::common::load;

/// Long enough for a few hundred small steps on a loaded machine.
const WAIT: Duration = Duration::from_secs(300);

fn harness(name: &str, overrides: &[&str]) -> Harness<'static, VepicApp> {
    let app = VepicApp::from_scene(load(name, overrides), Settings::default(), None).expect("app");
    Harness::builder()
        .with_size(egui::vec2(1280.0, 1400.0))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), app)
}

fn wait(h: &mut Harness<'_, VepicApp>, what: &str, pred: impl Fn(&PublishedFrame) -> bool) {
    h.run_steps(1);
    assert!(h.state_mut().wait_for(WAIT, pred), "timed out waiting for {what}");
    h.run_steps(1);
}

/// The push slider changes the wall speed from the next step: on the
/// viscous compression test (top wall V = −1) the slider set to 2 makes
/// the next step move the top by `2 dt`, read from the mesh lines the
/// frame carries. Measured: −1 and −2 to 9e-16 relative.
#[test]
fn gui_push_slider_changes_the_wall_speed() {
    let mut h = harness(
        "compression-viscous.toml",
        &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"],
    );
    h.run_steps(2);
    assert_eq!(h.state().frame().push, Some(1.0));
    let speed = |f: &PublishedFrame, z0: f64| (f.mesh_zs.last().unwrap() - z0) / f.report.as_ref().unwrap().dt;
    let z0 = *h.state().frame().mesh_zs.last().unwrap();
    h.get_by_label("Step").click();
    wait(&mut h, "step 1", |f| f.step == 1);
    let v1 = speed(h.state().frame(), z0);
    assert!((v1 + 1.0).abs() < 3e-15, "1×: {v1}");
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "boundary push")
        .set_value_accesskit(2.0);
    wait(&mut h, "the push in the model", |f| f.push == Some(2.0));
    let z1 = *h.state().frame().mesh_zs.last().unwrap();
    h.get_by_label("Step").click();
    wait(&mut h, "step 2", |f| f.step == 2);
    let v2 = speed(h.state().frame(), z1);
    assert!((v2 + 2.0).abs() < 6e-15, "2×: {v2}");
    assert!(
        h.query_by_label_contains("×2.0000 the scene's").is_some(),
        "the factor is not shown"
    );
    // A scene with no prescribed velocity has no push slider.
    let mut h = harness("plate-flexure.toml", &["mesh.nx=30", "particles.per_cell=4"]);
    h.run_steps(2);
    assert_eq!(h.state().frame().push, None);
    assert!(h.query_by_label("boundary push").is_none());
    assert!(h.query_by_label("Boundary").is_none());
}

/// The Lesson panel shows the scene's description and lesson: for plate
/// flexure, what it shows, each "try this" step with what to look at and
/// the number to read, and the live value of the probe a step reads.
#[test]
fn gui_lesson_panel_shows_the_scenes_lesson() {
    let mut h = harness("plate-flexure.toml", &["mesh.nx=30", "particles.per_cell=4"]);
    h.run_steps(2);
    let lesson = h
        .state()
        .frame()
        .scene
        .lesson
        .clone()
        .expect("the flexure scene has a lesson");
    assert!((3..=5).contains(&lesson.steps.len()));
    assert!(h.query_by_label("Lesson").is_some(), "no Lesson panel");
    assert!(h.query_by_label("What it shows").is_some());
    assert!(
        h.query_by_label(&lesson.shows).is_some(),
        "the lesson's text is not shown"
    );
    for (k, s) in lesson.steps.iter().enumerate() {
        assert!(
            h.query_by_label(&format!("{}. {}", k + 1, s.action)).is_some(),
            "step {}",
            k + 1
        );
        assert!(h.query_by_label(&format!("look at: {}", s.look)).is_some());
        assert!(h.query_by_label(&format!("read: {}", s.read)).is_some());
    }
    // The description, which the window shows nowhere else, under its header.
    h.get_by_label("About this scene").click();
    h.run_steps(2);
    let description = vepic::scene::reflow(&h.state().frame().scene.description);
    assert!(h.query_by_label(&description).is_some(), "the description is not shown");
    // A step's probe, live.
    h.get_by_label("Step").click();
    wait(&mut h, "a step", |f| f.step == 1);
    assert!(
        h.query_all_by_label_contains("w_load now ").next().is_some(),
        "no live probe value"
    );
    // Hidden and shown again.
    h.get_by_label("hide »").click();
    h.run_steps(2);
    assert!(h.query_by_label("What it shows").is_none());
    h.get_by_label("« lesson").click();
    h.run_steps(2);
    assert!(h.query_by_label("What it shows").is_some());
}

/// One click on the Deborah scene runs De = 0.1, 1 and 10 from step 0 as
/// branches: three earlier runs named by their De, each with its own
/// analytic curve, which its stress follows. The analytic solution is
/// Farrington et al.'s with μ = η/(De T), recomputed for the run, so a
/// wrong μ (or the scene's curve kept) fails the comparison at De = 0.1
/// and 10. Measured: the peak errors (relative to the curve's largest
/// magnitude) are 1.04e-8, 3.52e-7 and 9.46e-7 at De = 0.1, 1, 10 (the
/// scene's curve kept at De = 0.1 would be off by 70 %).
#[test]
fn gui_deborah_experiment_runs_three_branches() {
    let mut h = harness("deborah.toml", &[]);
    h.run_steps(2);
    h.get_by_label("run De = 0.1, 1, 10").click();
    wait(&mut h, "the experiment under way", |f| f.experiment.is_some());
    wait(&mut h, "three earlier runs", |f| {
        f.experiment.is_none() && f.earlier_runs.len() == 3
    });
    let f = h.state().frame().clone();
    let labels: Vec<&str> = f.earlier_runs.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(labels, ["De = 0.1", "De = 1", "De = 10"]);
    // Back at step 0 with the scene's μ.
    assert_eq!(f.step, 0);
    assert_eq!(f.materials[0].shear_modulus, Some(1.0));
    let mut peaks = Vec::new();
    for (run, de) in f.earlier_runs.iter().zip([0.1_f64, 1.0, 10.0]) {
        let p = &run.probes[0];
        assert!(
            p.times.last().is_some_and(|&t| (t - 4.0).abs() < 1e-9),
            "{}: not run to the end",
            run.label
        );
        // The run's own analytic curve: at t = 1 (the end of loading) the
        // stress of a Maxwell layer is ηV/h (1 − e^{−1/De}) to first order in
        // V/h (the closed form differs from it by 1e-4, 1.3e-3 and 1.6e-3).
        let at = |t: f64| {
            p.times
                .iter()
                .position(|&s| (s - t).abs() < 1e-9)
                .expect("t = 1 sampled")
        };
        let a = p.analytic[at(1.0)].expect("analytic");
        let first_order = 0.1 * -(-1.0 / de).exp_m1();
        assert!(
            (a / first_order - 1.0).abs() < 5e-3,
            "{}: analytic {a} against {first_order}",
            run.label
        );
        let (max_err, scale) = p
            .values
            .iter()
            .zip(&p.analytic)
            .fold((0.0_f64, 0.0_f64), |(e, s), (v, a)| {
                let a = a.expect("analytic at every step");
                (e.max((v - a).abs()), s.max(a.abs()))
            });
        peaks.push(max_err / scale);
    }
    eprintln!("peak errors: {peaks:?}");
    for ((run, peak), bound) in f.earlier_runs.iter().zip(&peaks).zip([3.2e-8, 1.1e-6, 2.9e-6]) {
        assert!(*peak < bound, "{}: peak error {peak}", run.label);
    }
    // The plot draws each run and its analytic curve.
    h.run_steps(2);
    let drawn = h.state().probe_plot.drawn.clone();
    for l in labels {
        assert!(drawn.contains(&format!("tau_xz ({l})")), "{drawn:?}");
        assert!(drawn.contains(&format!("tau_xz analytic ({l})")), "{drawn:?}");
    }
}

/// Every shipped scene's Lesson panel draws, its description open: the
/// harness panics on a character no installed font has, so a symbol the
/// panel does not replace (`⟨T⟩`, the dot of `ε̇`) fails here.
#[test]
fn gui_lesson_panel_draws_every_scene() {
    let dir = crate::common::scene_path("");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("scenes")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "{names:?}");
    for name in &names {
        let mut h = harness(name, &[]);
        h.run_steps(2);
        if h.state().frame().scene.lesson.is_some() {
            h.get_by_label("About this scene").click();
            h.run_steps(2);
        }
        assert!(h.query_by_label("Lesson").is_some(), "{name}: no Lesson panel");
    }
}

/// The window on plate flexure at the scene's resolution with its Lesson
/// panel open, after the plate has settled (t = 3.2, 16 steps: the numbers
/// the lesson quotes): the lesson's picture.
#[test]
fn gui_snapshot_flexure_lesson() {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    vepic::gui::particles::install(&rs);
    let mut app = VepicApp::from_scene(load("plate-flexure.toml", &[]), Settings::default(), None).expect("app");
    app.status.hide_timings = true;
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 900.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), app);
    h.run_steps(2);
    for k in 1..=16 {
        h.get_by_label("Step").click();
        wait(&mut h, "a step", |f| f.step == k);
    }
    h.run_steps(3);
    assert!(h.query_by_label("What it shows").is_some());
    // Colours come from a real solve (parallel sums may differ in the last
    // bits between runs): a small tolerance, as for the other pictures.
    h.snapshot_options(
        "window_flexure_lesson",
        &egui_kittest::SnapshotOptions::new()
            .threshold(2.0)
            .max_failed_pixels(2000),
    );
}
