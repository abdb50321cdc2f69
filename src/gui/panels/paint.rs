//! The paint tool: a brush, a line (a band along a dragged segment) or a
//! rectangle, a material of the scene's table, and "Save as scene…".
//!
//! While the tool is on, a drag in the view draws the stroke (its outline
//! only, on the UI thread); on release the whole stroke goes to the worker
//! as one [`Command::Paint`], which changes the particles between steps
//! (the UI never touches them). A painted particle starts as a fresh
//! particle of its new material: no stored stress, no plastic strain; its
//! pressure and the temperature stay ([`crate::model::Stroke`]'s module).

use std::path::PathBuf;

use eframe::egui::{self, Color32, Pos2, Rect, RichText, Sense};

use super::{Command, Commands, PublishedFrame};
use crate::gui::view::ViewTransform;
use crate::model::Stroke;

/// The tool's shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Tool {
    /// Off: a drag pans the view.
    #[default]
    Off,
    Brush,
    Line,
    Rectangle,
}

/// Owns the tool, the material, the sizes (as fractions of the box
/// height until the user sets them), the stroke being dragged and the
/// path "Save as scene…" writes to.
pub struct PaintPanel {
    pub tool: Tool,
    pub material: usize,
    /// Brush radius, in model units (None: 4 % of the box height).
    pub radius: Option<f64>,
    /// Line width, in model units (None: 4 % of the box height).
    pub width: Option<f64>,
    /// The points of the stroke being dragged, in model coordinates.
    dragging: Vec<[f64; 2]>,
    pub save_path: String,
}

impl Default for PaintPanel {
    fn default() -> Self {
        PaintPanel {
            tool: Tool::Off,
            material: 0,
            radius: None,
            width: None,
            dragging: Vec::new(),
            save_path: "edited.toml".into(),
        }
    }
}

/// The default size of a brush or band: 4 % of the box height.
fn default_size(frame: &PublishedFrame) -> f64 {
    match (frame.mesh_zs.first(), frame.mesh_zs.last()) {
        (Some(a), Some(b)) if b > a => 0.04 * (b - a),
        _ => 0.05,
    }
}

impl PaintPanel {
    /// A new model: the material picked is its last one that is not its first
    /// (a scene's background comes first), the sizes follow the new box.
    pub fn sync(&mut self, frame: &PublishedFrame) {
        self.material = frame.materials.len().saturating_sub(1).min(1);
        self.radius = None;
        self.width = None;
        self.dragging.clear();
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame) -> Commands {
        let mut out = Vec::new();
        ui.label(RichText::new("Paint").strong());
        ui.horizontal(|ui| {
            for (tool, label, hint) in [
                (Tool::Off, "pan", "a drag in the view pans it"),
                (Tool::Brush, "brush", "paint a disc of the radius along the drag"),
                (
                    Tool::Line,
                    "line",
                    "paint a band of the width along the dragged segment",
                ),
                (Tool::Rectangle, "rectangle", "paint the dragged rectangle"),
            ] {
                ui.selectable_value(&mut self.tool, tool, label).on_hover_text(hint);
            }
        });
        if frame.materials.is_empty() {
            return out;
        }
        self.material = self.material.min(frame.materials.len() - 1);
        egui::ComboBox::from_label("paint material")
            .selected_text(frame.materials[self.material].name.clone())
            .show_ui(ui, |ui| {
                for (i, m) in frame.materials.iter().enumerate() {
                    ui.selectable_value(&mut self.material, i, &m.name);
                }
            });
        let size = default_size(frame);
        let speed = 0.01 * size;
        let mut radius = self.radius.unwrap_or(size);
        let r = ui.add(
            egui::DragValue::new(&mut radius)
                .speed(speed)
                .range(1e-9..=f64::MAX)
                .prefix("brush radius "),
        );
        if r.changed() {
            self.radius = Some(radius);
        }
        let mut width = self.width.unwrap_or(size);
        let w = ui.add(
            egui::DragValue::new(&mut width)
                .speed(speed)
                .range(1e-9..=f64::MAX)
                .prefix("line width "),
        );
        if w.changed() {
            self.width = Some(width);
        }
        ui.label(
            "a painted particle starts as a fresh one of its material: no stored stress, no plastic strain \
             (its pressure and temperature stay); the edit acts from the next step, and going back past it \
             undoes it",
        );
        if let Some(note) = &frame.edit_note {
            ui.label(format!("{} edits; last: {note}", frame.edits.len()));
        }
        ui.horizontal(|ui| {
            let l = ui.label("scene file");
            ui.add(egui::TextEdit::singleline(&mut self.save_path).desired_width(160.0))
                .labelled_by(l.id);
        });
        let hint = if frame.step == 0 {
            "the scene with the edits as [[geometry]] entries: `vepic run` reproduces this start"
        } else {
            "after the first step: the scene, and a checkpoint (.npz) of the edited state beside it"
        };
        if ui.button("Save as scene…").on_hover_text(hint).clicked() {
            out.push(Command::SaveScene(PathBuf::from(self.save_path.trim())));
        }
        out
    }

    /// The stroke the points dragged so far make with the tool (None
    /// before the drag has two points, except a brush's single dab).
    fn stroke(&self, frame: &PublishedFrame) -> Option<Stroke> {
        let size = default_size(frame);
        let (first, last) = (*self.dragging.first()?, *self.dragging.last()?);
        match self.tool {
            Tool::Off => None,
            Tool::Brush => Some(Stroke::Brush {
                path: self.dragging.clone(),
                radius: self.radius.unwrap_or(size),
            }),
            Tool::Line => (first != last).then(|| Stroke::Line {
                from: first,
                to: last,
                width: self.width.unwrap_or(size),
            }),
            Tool::Rectangle => {
                (first[0] != last[0] && first[1] != last[1]).then_some(Stroke::Rectangle { a: first, b: last })
            }
        }
    }

    /// Over the model view (`rect`, drawn with `view`): while the tool is
    /// on, takes the view's drags, draws the stroke's outline and, on
    /// release, sends it.
    pub fn view_ui(&mut self, ui: &mut egui::Ui, frame: &PublishedFrame, rect: Rect, view: ViewTransform) -> Commands {
        if self.tool == Tool::Off || !rect.is_positive() {
            self.dragging.clear();
            return Vec::new();
        }
        let response = ui.interact(rect, ui.scope_id().with("paint tool"), Sense::drag());
        let world = |p: Pos2| view.to_world(rect, p);
        if let Some(p) = response
            .interact_pointer_pos()
            .filter(|_| response.dragged() || response.drag_started())
        {
            let w = world(p);
            match self.tool {
                Tool::Brush => {
                    if self.dragging.last() != Some(&w) {
                        self.dragging.push(w);
                    }
                }
                _ => {
                    if self.dragging.is_empty() {
                        self.dragging.push(w);
                    } else {
                        self.dragging.truncate(1);
                        self.dragging.push(w);
                    }
                }
            }
        }
        if let Some(stroke) = self.stroke(frame) {
            outline(&ui.painter_at(rect), &stroke, rect, view);
        }
        if response.drag_stopped() {
            let stroke = self.stroke(frame);
            self.dragging.clear();
            if let Some(stroke) = stroke {
                return vec![Command::Paint {
                    stroke,
                    material: self.material,
                }];
            }
        }
        Vec::new()
    }
}

/// The stroke's outline on the view: the discs and bands of a brush, the
/// band of a line, the rectangle.
fn outline(painter: &egui::Painter, stroke: &Stroke, rect: Rect, view: ViewTransform) {
    let s = egui::Stroke::new(1.5, Color32::from_rgb(255, 255, 255));
    let to = |p: [f64; 2]| view.to_screen(rect, p[0], p[1]);
    for shape in stroke.shapes() {
        match shape {
            crate::geometry::Shape::Circle { centre, radius } => {
                painter.circle_stroke(to(centre), (radius * view.zoom as f64) as f32, s);
            }
            crate::geometry::Shape::Band { from, to: end, width } => {
                let (dx, dz) = (end[0] - from[0], end[1] - from[1]);
                let l = dx.hypot(dz);
                let (nx, nz) = (-dz / l * 0.5 * width, dx / l * 0.5 * width);
                let corners = [
                    [from[0] + nx, from[1] + nz],
                    [end[0] + nx, end[1] + nz],
                    [end[0] - nx, end[1] - nz],
                    [from[0] - nx, from[1] - nz],
                ];
                painter.add(egui::Shape::closed_line(corners.iter().map(|&c| to(c)).collect(), s));
            }
            crate::geometry::Shape::Rectangle { x, z } => {
                let r = Rect::from_two_pos(to([x[0], z[0]]), to([x[1], z[1]]));
                painter.rect_stroke(r, 0.0, s, egui::StrokeKind::Middle);
            }
            _ => {}
        }
    }
    painter.text(
        rect.left_bottom() + egui::vec2(8.0, -8.0),
        egui::Align2::LEFT_BOTTOM,
        stroke.describe(),
        egui::FontId::proportional(12.0),
        Color32::from_gray(230),
    );
}
