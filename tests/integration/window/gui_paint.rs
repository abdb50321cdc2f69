//! The paint tool on the real app (egui_kittest): a drag in the view paints
//! the particles within the stroke, an edit is an event of the timeline
//! (going back past it undoes it bit for bit, a branch from an edited
//! state carries it), and the edit latency.

use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use vepic::gui::VepicApp;
use vepic::gui::settings::Settings;
use vepic::gui::worker::{Command, PublishedFrame};
use vepic::model::Stroke;

use crate::common::load;

const WAIT: Duration = Duration::from_secs(120);
const SMALL: &[&str] = &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"];

fn harness(name: &str, overrides: &[&str]) -> Harness<'static, VepicApp> {
    let app = VepicApp::from_scene(load(name, overrides), Settings::default(), None).expect("app");
    Harness::builder()
        .with_size(egui::vec2(1280.0, 2000.0))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), app)
}

fn wait(h: &mut Harness<'_, VepicApp>, what: &str, pred: impl Fn(&PublishedFrame) -> bool) {
    h.run_steps(1);
    assert!(h.state_mut().wait_for(WAIT, pred), "timed out waiting for {what}");
    h.run_steps(1);
}

fn steps(h: &mut Harness<'_, VepicApp>, n: u64, to: u64) {
    for _ in 0..n {
        h.state().worker().send(Command::Step);
    }
    wait(h, "the steps", |f| f.step == to);
}

/// Every probe value and every particle's drawn position and material, as bits.
fn bits(f: &PublishedFrame) -> (Vec<Vec<u64>>, Vec<[u32; 2]>, Vec<u16>) {
    (
        f.probes
            .iter()
            .map(|p| p.values.iter().map(|v| v.to_bits()).collect())
            .collect(),
        f.instances
            .iter()
            .map(|i| [i.pos[0].to_bits(), i.pos[1].to_bits()])
            .collect(),
        f.particle_materials.clone(),
    )
}

fn distance_to_segment([x, z]: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dz * dz;
    let t = if l2 > 0.0 {
        (((x - a[0]) * dx + (z - a[1]) * dz) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x - a[0] - t * dx).hypot(z - a[1] - t * dz)
}

/// A brush dragged across the subduction scene's plate with the tool
/// picked in the panel paints exactly the particles within its radius of
/// the dragged path (counted here from the drawn positions and the path
/// the tool sent, without the model's shapes), and none outside; the
/// stroke is one timeline edit. Particles within 1e-5 of the brush's edge
/// (f32 positions) are left out of the comparison; measured: 0 of them,
/// 48 particles painted at 16 × 16, 4 ppc.
#[test]
fn gui_brush_drag_paints_exactly_the_particles_within_the_stroke() {
    let mut h = harness("subduction-initiation.toml", SMALL);
    h.run_steps(2);
    steps(&mut h, 2, 2);
    let before = h.state().frame().clone();
    let fault = before.materials.iter().position(|m| m.name == "fault").expect("fault") as u16;
    h.get_by_label("brush").click();
    h.run_steps(1);
    h.get_by_label("paint material").click();
    h.run_steps(2);
    h.get_all_by_label("fault").last().expect("menu entry").click();
    h.run_steps(1);
    h.state_mut().paint.radius = Some(0.061);
    h.run_steps(1);
    let (rect, view) = (h.state().view_rect(), h.state().view_transform());
    let screen = |x: f64, z: f64| {
        let c = rect.center();
        egui::pos2(
            c.x + ((x - view.centre[0]) as f32) * view.zoom,
            c.y - ((z - view.centre[1]) as f32) * view.zoom,
        )
    };
    let (a, b) = (screen(0.7, 0.7), screen(1.6, 0.78));
    h.hover_at(a);
    h.run_steps(1);
    h.drag_at(a);
    h.run_steps(1);
    for k in 1..=8 {
        h.hover_at(a + (b - a) * k as f32 / 8.0);
        h.run_steps(1);
    }
    h.drop_at(b);
    wait(&mut h, "the edit", |f| f.edits.len() == 1);
    let after = h.state().frame().clone();
    assert_eq!(after.step, 2, "the edit took a step");
    let edit = &after.edits[0];
    let Stroke::Brush { path, radius } = &edit.stroke else {
        panic!("not a brush: {:?}", edit.stroke)
    };
    assert_eq!(*radius, 0.061);
    assert!(path.len() >= 2, "the path {path:?}");
    let (mut painted, mut edge) = (0, 0);
    for (p, i) in after.instances.iter().enumerate() {
        let point = [i.pos[0] as f64, i.pos[1] as f64];
        let d = if path.len() == 1 {
            distance_to_segment(point, path[0], path[0])
        } else {
            path.windows(2)
                .map(|w| distance_to_segment(point, w[0], w[1]))
                .fold(f64::INFINITY, f64::min)
        };
        if (d - radius).abs() < 1e-5 {
            edge += 1;
            continue;
        }
        let changed = after.particle_materials[p] != before.particle_materials[p];
        let expected = d < *radius && before.particle_materials[p] != fault;
        assert_eq!(changed, expected, "particle {p} at distance {d} of the path");
        if d < *radius {
            assert_eq!(after.particle_materials[p], fault, "particle {p} inside");
        }
        painted += changed as usize;
    }
    println!("{painted} painted, {edge} on the edge, report {:?}", edit.report);
    assert_eq!(painted + edge, edit.report.changed);
    assert!(painted > 16, "{painted} particles painted");
    assert!(after.snapshots.iter().any(|s| s.0 == 2), "no snapshot before the edit");
}

/// A line dragged with the line tool lays a band of the width set: the
/// particles it changes are those within w/2 of the dragged segment's line
/// whose projection falls on it (counted here in the segment's frame from
/// the drawn positions), and the farthest of them lies within a particle
/// spacing of w/2. Measured at 16 × 16, 4 ppc (spacing 0.125 across, 0.03125
/// up): 0.1 wide, the farthest changed particle 0.0459 from the line.
#[test]
fn gui_line_drag_paints_a_band_of_the_set_width() {
    let mut h = harness("subduction-initiation.toml", SMALL);
    h.run_steps(2);
    let before = h.state().frame().clone();
    h.get_by_label("line").click();
    h.run_steps(1);
    h.state_mut().paint.width = Some(0.1);
    h.state_mut().paint.material = 0;
    h.run_steps(1);
    let (rect, view) = (h.state().view_rect(), h.state().view_transform());
    let screen = |x: f64, z: f64| {
        let c = rect.center();
        egui::pos2(
            c.x + ((x - view.centre[0]) as f32) * view.zoom,
            c.y - ((z - view.centre[1]) as f32) * view.zoom,
        )
    };
    let (a, b) = (screen(2.5, 0.62), screen(3.2, 0.85));
    h.hover_at(a);
    h.run_steps(1);
    h.drag_at(a);
    h.run_steps(1);
    for k in 1..=4 {
        h.hover_at(a + (b - a) * k as f32 / 4.0);
        h.run_steps(1);
    }
    h.drop_at(b);
    wait(&mut h, "the edit", |f| f.edits.len() == 1);
    let after = h.state().frame().clone();
    let Stroke::Line { from, to, width } = after.edits[0].stroke else {
        panic!("not a line: {:?}", after.edits[0].stroke)
    };
    assert_eq!(width, 0.1);
    let (dx, dz) = (to[0] - from[0], to[1] - from[1]);
    let length = dx.hypot(dz);
    let (tx, tz) = (dx / length, dz / length);
    let mut farthest = 0.0f64;
    for (p, i) in after.instances.iter().enumerate() {
        let (qx, qz) = (i.pos[0] as f64 - from[0], i.pos[1] as f64 - from[1]);
        let (along, across) = (qx * tx + qz * tz, -qx * tz + qz * tx);
        if (across.abs() - 0.5 * width).abs() < 1e-5 || along.abs() < 1e-5 || (along - length).abs() < 1e-5 {
            continue;
        }
        let within = (0.0..=length).contains(&along) && across.abs() <= 0.5 * width;
        let changed = after.particle_materials[p] != before.particle_materials[p];
        assert_eq!(
            changed,
            within && before.particle_materials[p] != 0,
            "particle {p} at ({along}, {across})"
        );
        if changed {
            farthest = farthest.max(across.abs());
        }
    }
    println!("farthest painted particle {farthest:.4} from the line, width {width}");
    assert!(
        farthest <= 0.5 * width && farthest > 0.5 * width - 0.03125,
        "farthest {farthest}"
    );
}

/// Going back past an edit restores the unedited model bit for bit (the
/// steps after it repeat the unedited run's probes, positions and
/// materials), and a branch from a snapshot after the edit carries it: it
/// replays the edited run and differs from the unedited one.
#[test]
fn gui_rewind_past_an_edit_and_a_branch_from_an_edited_state() {
    let mut h = harness("subduction-initiation.toml", SMALL);
    h.run_steps(2);
    h.state().worker().send(Command::SetTimeline {
        every: 5,
        budget: 1 << 30,
    });
    steps(&mut h, 12, 12);
    let unedited = bits(h.state().frame());
    let fault = h
        .state()
        .frame()
        .materials
        .iter()
        .position(|m| m.name == "fault")
        .expect("fault");

    h.state().worker().send(Command::Rewind { step: 5 });
    wait(&mut h, "back to 5", |f| f.branch == 1 && f.step == 5);
    steps(&mut h, 2, 7);
    h.state().worker().send(Command::Paint {
        stroke: Stroke::Line {
            from: [0.9, 0.66],
            to: [1.5, 0.84],
            width: 0.08,
        },
        material: fault,
    });
    wait(&mut h, "the edit", |f| f.edits.len() == 1);
    assert!(h.state().frame().edits[0].report.changed > 0);
    assert_eq!(
        h.state().frame().snapshots.iter().map(|s| s.0).collect::<Vec<_>>(),
        vec![0, 5, 7],
        "the snapshot before the edit"
    );
    steps(&mut h, 5, 12);
    let edited = bits(h.state().frame());
    assert_eq!(edited.0[0][..7], unedited.0[0][..7], "the steps before the edit");
    assert_ne!(edited.0, unedited.0, "the edit changed nothing");
    assert_ne!(edited.2, unedited.2, "the edit changed no material");

    // A branch from the snapshot after the edit: it is still there.
    h.state().worker().send(Command::Rewind { step: 10 });
    wait(&mut h, "back to 10", |f| f.branch == 2 && f.step == 10);
    assert_eq!(h.state().frame().edits.len(), 1, "the edit before step 10");
    steps(&mut h, 2, 12);
    let branch = bits(h.state().frame());
    assert_eq!(branch, edited, "the branch from the edited state");
    assert_ne!(branch.0, unedited.0);

    // Back past the edit: undone, bit for bit.
    h.state().worker().send(Command::Rewind { step: 7 });
    wait(&mut h, "back to 7", |f| f.branch == 3 && f.step == 7);
    assert!(h.state().frame().edits.is_empty(), "the edit was not dropped");
    steps(&mut h, 5, 12);
    assert_eq!(
        bits(h.state().frame()),
        unedited,
        "going back past the edit did not undo it"
    );
}

/// The latency of an edit on the subduction scene at 128 × 64 (16 ppc,
/// 131 072 particles): from the command to the first published frame
/// that shows it, paused (the edit alone: paint, then colour and pack the
/// frame) and playing (at most one step plus the edit and a frame). Not
/// timed in CI: `scripts/test --test integration gui_paint::gui_edit_latency
/// -- --ignored --nocapture`. Measured on 2 shared cores: 67.5 ms paused,
/// 534 ms playing, one step 415 ms.
#[test]
#[ignore]
fn gui_edit_latency_subduction_128x64() {
    let mut h = harness("subduction-initiation.toml", &[]);
    h.run_steps(2);
    steps(&mut h, 1, 1);
    let fault = h
        .state()
        .frame()
        .materials
        .iter()
        .position(|m| m.name == "fault")
        .expect("fault");
    let stroke = |k: f64| Stroke::Brush {
        path: vec![[0.5 + k, 0.7], [0.8 + k, 0.78]],
        radius: 0.05,
    };
    let t0 = Instant::now();
    h.state().worker().send(Command::Paint {
        stroke: stroke(0.0),
        material: fault,
    });
    assert!(h.state_mut().wait_for(WAIT, |f| f.edits.len() == 1));
    let paused = t0.elapsed();
    let t1 = Instant::now();
    steps(&mut h, 1, 2);
    let step = t1.elapsed();
    h.state().worker().send(Command::Play(true));
    assert!(h.state_mut().wait_for(WAIT, |f| f.playing && f.step >= 3));
    let t2 = Instant::now();
    h.state().worker().send(Command::Paint {
        stroke: stroke(1.5),
        material: fault,
    });
    assert!(h.state_mut().wait_for(WAIT, |f| f.edits.len() == 2));
    let playing = t2.elapsed();
    h.state().worker().send(Command::Play(false));
    println!(
        "edit → published frame: paused {:.1} ms, playing {:.1} ms; one step {:.1} ms",
        paused.as_secs_f64() * 1e3,
        playing.as_secs_f64() * 1e3,
        step.as_secs_f64() * 1e3
    );
    assert!(
        playing < 2 * step + paused + Duration::from_secs(1),
        "the edit waited more than a step and a frame"
    );
}

/// The subduction scene at 64 × 32 with a second weak zone painted at
/// another angle (a band of the fault material, dipping the other way) and
/// a block of plate painted into the mantle, three steps on, coloured by
/// material (the scene's opening field). The image shows the edits in the
/// window (tests/snapshots/window_subduction_painted.png).
#[test]
fn gui_snapshot_painted_subduction() {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    vepic::gui::particles::install(&rs);
    let mut a = VepicApp::from_scene(
        load("subduction-initiation.toml", &["mesh.nx=64", "mesh.nz=32"]),
        Settings::default(),
        None,
    )
    .expect("app");
    a.status.hide_timings = true;
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, app: &mut VepicApp| app.show(ui), a);
    h.run_steps(2);
    let materials = h.state().frame().materials.clone();
    let index = |name: &str| materials.iter().position(|m| m.name == name).expect(name);
    h.state().worker().send(Command::Paint {
        stroke: Stroke::Line {
            from: [3.1, 0.7],
            to: [2.95, 0.8],
            width: 0.04,
        },
        material: index("fault"),
    });
    h.state().worker().send(Command::Paint {
        stroke: Stroke::Rectangle {
            a: [0.8, 0.4],
            b: [1.2, 0.55],
        },
        material: index("plate"),
    });
    wait(&mut h, "the edits", |f| f.edits.len() == 2);
    steps(&mut h, 3, 3);
    h.run_steps(3);
    h.snapshot_options(
        "window_subduction_painted",
        &egui_kittest::SnapshotOptions::new()
            .threshold(2.0)
            .max_failed_pixels(2000),
    );
}

/// "Save as scene…" before the first step writes the scene with the edit
/// as `[[geometry]]`: the model built from it has the painted materials of
/// the window's model, particle for particle (saved through the panel's
/// button). After a step (saved through the worker's command) it writes
/// the scene and a checkpoint beside it that holds the edited materials.
#[test]
fn gui_save_as_scene_reproduces_the_edited_model() {
    let mut h = harness("subduction-initiation.toml", SMALL);
    h.run_steps(2);
    let fault = h
        .state()
        .frame()
        .materials
        .iter()
        .position(|m| m.name == "fault")
        .expect("fault");
    h.state().worker().send(Command::Paint {
        stroke: Stroke::Brush {
            path: vec![[2.6, 0.7], [3.0, 0.77]],
            radius: 0.07,
        },
        material: fault,
    });
    wait(&mut h, "the edit", |f| f.edits.len() == 1);
    let dir = std::env::temp_dir().join(format!("vepic-gui-paint-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("edited.toml");
    h.state_mut().paint.save_path = path.display().to_string();
    h.run_steps(1);
    h.get_by_label("Save as scene…").click();
    wait(&mut h, "the save", |f| f.checkpoint_note.is_some());
    let painted = h.state().frame().particle_materials.clone();
    let scene = vepic::scene::Scene::load(&path, &[]).expect("the saved scene");
    let model = vepic::Model::new(scene.spec).expect("model");
    assert_eq!(model.swarm().material, painted, "the saved scene's materials");

    steps(&mut h, 1, 1);
    h.state().worker().send(Command::SaveScene(path.clone()));
    wait(&mut h, "the second save", |f| {
        f.message.is_some() || f.checkpoint_note.as_ref().is_some_and(|n| n.contains("step 1"))
    });
    assert_eq!(h.state().frame().message, None);
    let ck = vepic::checkpoint::Checkpoint::read(&path.with_extension("npz")).expect("the checkpoint");
    assert_eq!(ck.state.swarm.material, h.state().frame().particle_materials);
}
