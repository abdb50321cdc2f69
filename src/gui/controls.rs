//! The control panel (scene, run, colouring, material and time sliders,
//! view, recording) and the status line.

use std::path::PathBuf;

use eframe::egui::{self, Color32, RichText, Slider};

use super::app::VepicApp;
use super::worker::Command;
use crate::colour::{ColourField, ColourMap, Colouring};

/// Below this ratio `dt_e / α` the elastic step resolves relaxation
/// (Moresi et al. 2003 use `dt_e` a fraction of the relaxation time).
pub const DT_E_WARNING: f64 = 0.2;

fn fmt(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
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

pub fn show(ui: &mut egui::Ui, app: &mut VepicApp) {
    let frame = app.frame.clone();
    let scene = frame.scene.clone();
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
            for p in &app.scene_files {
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
            egui::TextEdit::singleline(&mut app.open_path)
                .hint_text("open file…")
                .desired_width(190.0),
        )
        .on_hover_text("path of a scene file");
        if ui.button("Open").clicked() && !app.open_path.trim().is_empty() {
            choice = Some(PathBuf::from(app.open_path.trim()));
        }
    });
    ui.horizontal(|ui| {
        ui.label("--set");
        ui.add(
            egui::TextEdit::singleline(&mut app.overrides)
                .hint_text("mesh.nx=32 particles.per_cell=9")
                .desired_width(200.0),
        )
        .on_hover_text("overrides applied to the next scene loaded, as `vepic run --set`");
    });
    if let Some(p) = choice {
        app.load(p);
    }

    ui.separator();
    ui.horizontal(|ui| {
        let play = if frame.playing { "Pause" } else { "Play" };
        if ui.button(play).on_hover_text("Space").clicked() {
            app.send(Command::Play(!frame.playing));
        }
        if ui.button("Step").on_hover_text("S or the right arrow key").clicked() {
            app.send(Command::Step);
        }
        if ui
            .button("Reset")
            .on_hover_text("R — rebuild from the scene (slider edits are lost)")
            .clicked()
        {
            app.send(Command::Reset);
        }
    });
    if frame.finished {
        ui.label("reached the scene's end time");
    }
    let mut pacing = false;
    ui.horizontal(|ui| {
        pacing |= ui
            .add(egui::DragValue::new(&mut app.settings.steps_per_frame).range(1..=200))
            .on_hover_text("steps between pictures (more: faster on small meshes)")
            .changed();
        ui.label("steps/frame");
        pacing |= ui
            .add(
                egui::DragValue::new(&mut app.settings.max_rate)
                    .range(0.0..=1000.0)
                    .speed(0.5),
            )
            .on_hover_text("real-time budget: steps per second at most (0: unlimited)")
            .changed();
        ui.label("max steps/s");
    });
    if pacing {
        app.send(Command::SetPacing {
            steps_per_frame: app.settings.steps_per_frame,
            max_rate: app.settings.max_rate,
        });
    }

    ui.separator();
    colour_controls(ui, app);
    ui.separator();
    material_controls(ui, app);
    ui.separator();
    time_controls(ui, app);
    ui.separator();
    view_controls(ui, app);
    ui.separator();
    record_controls(ui, app);
}

fn colour_controls(ui: &mut egui::Ui, app: &mut VepicApp) {
    let frame = app.frame.clone();
    ui.label(RichText::new("Colour by").strong());
    let mut c = app.colouring;
    for f in ColourField::ALL {
        let enabled = frame.available.contains(&f);
        let r = ui
            .add_enabled(enabled, egui::Button::selectable(c.field == f, f.label()))
            .on_disabled_hover_text("this scene has no yield law");
        if r.clicked() && c.field != f {
            c = Colouring::new(f);
        }
    }
    egui::ComboBox::from_label("colour map")
        .selected_text(c.map.name())
        .show_ui(ui, |ui| {
            for m in ColourMap::ALL {
                ui.selectable_value(&mut c.map, m, m.name());
            }
        });
    ui.horizontal(|ui| {
        ui.checkbox(&mut c.log, "log");
        let mut fixed = c.fixed.is_some();
        if ui
            .checkbox(&mut fixed, "fixed limits")
            .on_hover_text("off: limits from the data every frame")
            .changed()
        {
            c.fixed = fixed.then_some((frame.range.min, frame.range.max));
        }
    });
    if let Some((lo, hi)) = c.fixed.as_mut() {
        let speed = (*hi - *lo).abs() * 1e-3;
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(lo).speed(speed).prefix("min "));
            ui.add(egui::DragValue::new(hi).speed(speed).prefix("max "));
        });
    }
    if c != app.colouring {
        app.set_colouring(c);
    }
}

fn material_controls(ui: &mut egui::Ui, app: &mut VepicApp) {
    let frame = app.frame.clone();
    ui.label(RichText::new("Material").strong());
    if app.edit.materials.is_empty() {
        return;
    }
    let names: Vec<String> = app.edit.materials.iter().map(|m| m.name.clone()).collect();
    egui::ComboBox::from_label("edit material")
        .selected_text(names.get(app.selected).cloned().unwrap_or_default())
        .show_ui(ui, |ui| {
            for (i, n) in names.iter().enumerate() {
                ui.selectable_value(&mut app.selected, i, n);
            }
        });
    let i = app.selected.min(app.edit.materials.len() - 1);
    let Some(orig) = app.edit.originals.get(i).cloned() else {
        return;
    };
    let mut changed = false;
    {
        let m = &mut app.edit.materials[i];
        changed |= log_slider(ui, &mut m.viscosity, orig.viscosity, "η viscosity", "");
        if let (Some(mu), Some(mu0)) = (m.shear_modulus.as_mut(), orig.shear_modulus) {
            changed |= log_slider(ui, mu, mu0, "μ shear modulus", "");
        } else {
            ui.label("μ: purely viscous (a modulus needs a new scene)");
        }
        if let (Some(law), Some(law0)) = (m.yield_law.as_mut(), orig.yield_law.as_ref()) {
            changed |= log_slider(ui, &mut law.cohesion, law0.cohesion, "τ_yield cohesion", "");
        } else {
            ui.label("τ_yield: never yields");
        }
    }
    if changed {
        app.push_material(i);
    }
    let m = &app.edit.materials[i];
    let tu = &frame.scene.time_unit;
    if let Some(alpha) = m.relaxation_time() {
        ui.label(format!("relaxation time α = η/μ = {} {tu}", fmt(alpha)));
        if let Some(dt_e) = app.edit.dt_e {
            let ratio = dt_e / alpha;
            ui.label(format!("dt_e / α = {}", fmt(ratio)));
            if ratio > DT_E_WARNING {
                ui.label(
                    RichText::new(format!(
                        "warning: dt_e > {DT_E_WARNING} α: the elastic step does not resolve stress relaxation"
                    ))
                    .color(Color32::from_rgb(255, 170, 60)),
                );
            }
        }
        if let Some(end) = frame.scene.spec.time.end {
            ui.label(format!("Deborah number α / t_end = {}", fmt(alpha / end)));
        }
    } else {
        ui.label("no elasticity: α = 0 (viscous)");
    }
}

fn time_controls(ui: &mut egui::Ui, app: &mut VepicApp) {
    let tu = app.frame.scene.time_unit.clone();
    ui.label(RichText::new("Time step").strong());
    let mut cap = app.edit.dt_max.is_some();
    let mut changed = ui
        .checkbox(&mut cap, "cap dt")
        .on_hover_text("off: Courant (and elastic) limits only")
        .changed();
    if cap {
        let mut dt = app.edit.dt_max.unwrap_or(app.edit.dt_base);
        changed |= log_slider(ui, &mut dt, app.edit.dt_base, "dt max", &tu);
        app.edit.dt_max = Some(dt);
    } else {
        app.edit.dt_max = None;
    }
    if changed {
        app.send(Command::SetDtMax(app.edit.dt_max));
    }
    if let Some(mut dt_e) = app.edit.dt_e {
        if log_slider(ui, &mut dt_e, app.edit.dt_e0, "dt_e elastic step", &tu) {
            app.send(Command::SetDtE(dt_e));
        }
        app.edit.dt_e = Some(dt_e);
    }
}

fn view_controls(ui: &mut egui::Ui, app: &mut VepicApp) {
    ui.label(RichText::new("View").strong());
    ui.horizontal(|ui| {
        ui.checkbox(&mut app.settings.show_mesh, "mesh");
        ui.checkbox(&mut app.settings.show_arrows, "velocity");
        ui.checkbox(&mut app.settings.show_plot, "probe plot");
    });
    ui.add(Slider::new(&mut app.settings.point_scale, 0.2..=3.0).text("particle size"));
    ui.horizontal(|ui| {
        if ui
            .button("Fit")
            .on_hover_text("fit the box (or double-click the view); drag to pan, scroll to zoom")
            .clicked()
        {
            app.view.fit = true;
        }
        if ui
            .button("Screenshot")
            .on_hover_text("PNG of the model view, in the working folder")
            .clicked()
        {
            app.screenshot(ui.ctx());
        }
    });
    if let Some(s) = app.shot.lock().ok().and_then(|s| s.clone()) {
        ui.label(s);
    }
}

fn record_controls(ui: &mut egui::Ui, app: &mut VepicApp) {
    let frame = app.frame.clone();
    ui.label(RichText::new("Rerun recording").strong());
    let have = app.recorder.is_some();
    ui.horizontal(|ui| {
        let l = ui.label("file");
        ui.add_enabled(
            have && frame.recording.is_none(),
            egui::TextEdit::singleline(&mut app.settings.record_path).desired_width(200.0),
        )
        .labelled_by(l.id);
    });
    if let Some(path) = &frame.recording {
        ui.label(format!("recording {} ({} steps)", path.display(), frame.recorded_steps));
        if ui.button("Stop recording").clicked() {
            app.send(Command::StopRecording);
        }
    } else if ui
        .add_enabled(have, egui::Button::new("Record"))
        .on_hover_text("record every step to a Rerun .rrd file")
        .on_disabled_hover_text("this build lacks the `rerun` feature")
        .clicked()
    {
        app.send(Command::StartRecording(PathBuf::from(app.settings.record_path.trim())));
    }
}

/// Model time, step, dt, nonlinear iterations and where the time of a step goes.
pub fn status_line(ui: &mut egui::Ui, app: &VepicApp) {
    let f = &app.frame;
    let tu = &f.scene.time_unit;
    let mut parts = vec![
        format!("t = {} {tu}", fmt(f.time)),
        format!("step {}", f.step),
        format!("{} particles", f.instances.len()),
    ];
    if let Some(r) = &f.report {
        parts.push(format!("dt = {} {tu}", fmt(r.dt)));
        parts.push(format!(
            "nonlinear: {} it{}",
            r.nonlinear.iterations,
            if r.nonlinear.converged || r.nonlinear.iterations <= 1 {
                ""
            } else {
                " (not converged)"
            }
        ));
        if !app.hide_timings {
            let t = &r.times;
            let ms = |s: f64| format!("{:.0}", s * 1e3);
            let stages: Vec<String> = t.iter().map(|(s, v)| format!("{} {}", s.label(), ms(v))).collect();
            parts.push(format!("{} ms/step = {}", ms(t.total), stages.join(" + ")));
        }
    }
    if !app.hide_timings {
        parts.push(format!("colour+pack {:.1} ms", f.colour_seconds * 1e3));
        parts.push(format!(
            "UI {:.1} ms/frame ({:.0} ms between frames)",
            app.ui_ms, app.frame_interval_ms
        ));
    }
    ui.label(parts.join("   "));
}
