//! The view panel: what the model view draws (mesh, velocity arrows,
//! isotherms, particle size, the probe plot), its pan and zoom, and screenshots.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::Context as _;
use eframe::egui::{self, Rect, RichText, Slider};

use super::super::particles;
use super::super::settings::Settings;
use super::super::view::{self, Overlays, ViewTransform};
use super::PublishedFrame;

/// Owns the overlay switches, the view's transform and rectangle, and the
/// result of the last screenshot.
pub struct ViewPanel {
    overlays: Overlays,
    show_plot: bool,
    transform: ViewTransform,
    rect: Rect,
    /// The vertical exaggeration the view was last drawn with.
    drawn_exaggeration: f32,
    /// Written by the screenshot callback.
    shot: Arc<Mutex<Option<String>>>,
}

impl ViewPanel {
    pub fn new(s: &Settings) -> Self {
        ViewPanel {
            overlays: Overlays {
                mesh: s.show_mesh,
                arrows: s.show_arrows,
                isotherms: s.show_isotherms,
                point_scale: s.point_scale,
                exaggeration: 1.0,
            },
            show_plot: s.show_plot,
            transform: ViewTransform::default(),
            rect: Rect::NOTHING,
            drawn_exaggeration: 1.0,
            shot: Arc::new(Mutex::new(None)),
        }
    }

    pub fn store(&self, s: &mut Settings) {
        s.show_mesh = self.overlays.mesh;
        s.show_arrows = self.overlays.arrows;
        s.show_isotherms = self.overlays.isotherms;
        s.point_scale = self.overlays.point_scale;
        s.show_plot = self.show_plot;
    }

    /// Whether the window shows the probe plot.
    pub fn show_plot(&self) -> bool {
        self.show_plot
    }

    pub fn transform(&self) -> ViewTransform {
        self.transform
    }

    pub fn rect(&self) -> Rect {
        self.rect
    }

    /// Fit the box on the next frame (a new model).
    pub fn fit(&mut self) {
        self.transform.fit = true;
    }

    /// The view's switches and buttons (in the side panel).
    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) {
        ui.label(RichText::new("View").strong());
        ui.horizontal(|ui| {
            ui.checkbox(&mut self.overlays.mesh, "mesh");
            ui.checkbox(&mut self.overlays.arrows, "velocity");
            ui.checkbox(&mut self.show_plot, "probe plot");
        });
        if frame.temperature.is_some() {
            ui.checkbox(&mut self.overlays.isotherms, "isotherms")
                .on_hover_text(format!(
                    "contours of the temperature at {} levels between its limits",
                    view::ISOTHERM_LEVELS
                ));
        }
        ui.add(Slider::new(&mut self.overlays.point_scale, 0.2..=3.0).text("particle size"));
        ui.add(
            Slider::new(&mut self.overlays.exaggeration, 1.0..=200.0)
                .logarithmic(true)
                .integer()
                .text("vertical exaggeration"),
        )
        .on_hover_text(
            "scales the drawn vertical displacement of the particles (from their heights when the \
             model was built) and of the free surface; the box stays to scale",
        );
        if !frame.topography.is_empty() || self.overlays.exaggeration != 1.0 {
            ui.label(view::exaggeration_label(self.overlays.exaggeration));
        }
        ui.horizontal(|ui| {
            if ui
                .button("Fit")
                .on_hover_text("fit the box (or double-click the view); drag to pan, scroll to zoom")
                .clicked()
            {
                self.fit();
            }
            if ui
                .button("Screenshot")
                .on_hover_text("PNG of the model view, in the working folder")
                .clicked()
            {
                self.screenshot(ui.ctx(), frame);
            }
        });
        if let Some(s) = self.shot.lock().ok().and_then(|s| s.clone()) {
            ui.label(s);
        }
    }

    /// The model view itself, in the rest of `ui`.
    pub fn view_ui(&mut self, ui: &mut egui::Ui, frame: &Arc<PublishedFrame>) {
        // The switch stays as set for the next scene with temperature.
        let overlays = Overlays {
            isotherms: self.overlays.isotherms && frame.temperature.is_some(),
            ..self.overlays
        };
        self.rect = view::show(ui, frame, &mut self.transform, overlays);
        self.drawn_exaggeration = overlays.exaggeration;
    }

    /// The heights the last drawn view put the particles' centres at
    /// (their vertical displacement exaggerated as it was drawn, by
    /// [`particles::drawn_position`]); tests compare them between factors.
    pub fn drawn_particle_heights(&self, frame: &PublishedFrame) -> Vec<f32> {
        frame
            .instances
            .iter()
            .map(|i| particles::drawn_position(i, self.drawn_exaggeration)[1])
            .collect()
    }

    /// Saves a PNG of the model view (the next frame's pixels).
    fn screenshot(&self, ctx: &egui::Context, frame: &PublishedFrame) {
        let rect = self.rect;
        let stem = frame
            .scene
            .path
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
        let path = PathBuf::from(format!("vepic-{stem}-step{}.png", frame.step));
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
