//! The model view: pan and zoom, the particles, overlays, the colour bar.

use std::sync::Arc;

use eframe::egui::{self, Color32, Pos2, Rect, Sense, Stroke, Vec2, pos2, vec2};
use eframe::egui_wgpu;

use super::particles::ParticleCallback;
use super::worker::PublishedFrame;
use crate::colour::{ColourField, ColourMap, Range, YIELDING};

/// World-to-screen transform: `screen = rect.center + (world − centre) · zoom`, z up.
#[derive(Clone, Copy, Debug)]
pub struct ViewTransform {
    pub centre: [f64; 2],
    /// Points per world unit.
    pub zoom: f32,
    /// Fit the box on the next frame (new scene, double-click).
    pub fit: bool,
    /// The user has panned or zoomed since the last fit (until then the
    /// view follows the box as the window and panels change size).
    pub moved: bool,
    pub last_rect: Rect,
}

impl Default for ViewTransform {
    fn default() -> Self {
        ViewTransform {
            centre: [0.0, 0.0],
            zoom: 1.0,
            fit: true,
            moved: false,
            last_rect: Rect::NOTHING,
        }
    }
}

impl ViewTransform {
    pub fn to_screen(self, rect: Rect, x: f64, z: f64) -> Pos2 {
        let c = rect.center();
        pos2(
            c.x + ((x - self.centre[0]) as f32) * self.zoom,
            c.y - ((z - self.centre[1]) as f32) * self.zoom,
        )
    }

    pub fn to_world(self, rect: Rect, p: Pos2) -> [f64; 2] {
        let c = rect.center();
        [
            self.centre[0] + ((p.x - c.x) / self.zoom) as f64,
            self.centre[1] - ((p.y - c.y) / self.zoom) as f64,
        ]
    }

    fn fit_box(&mut self, rect: Rect, x: [f64; 2], z: [f64; 2]) {
        let (w, h) = ((x[1] - x[0]).max(1e-300), (z[1] - z[0]).max(1e-300));
        self.centre = [0.5 * (x[0] + x[1]), 0.5 * (z[0] + z[1])];
        self.zoom = (0.94 * (rect.width() as f64 / w).min(rect.height() as f64 / h)) as f32;
        self.fit = false;
        self.moved = false;
    }
}

/// What the view draws besides the particles.
#[derive(Clone, Copy, Debug)]
pub struct Overlays {
    pub mesh: bool,
    pub arrows: bool,
    /// Contours of the nodal temperature (where the scene has one).
    pub isotherms: bool,
    /// Factor on the particles' quads (1: each covers its share of its
    /// element's lattice).
    pub point_scale: f32,
    /// Factor on the vertical displacement of the free surface, where the
    /// view draws it, and of the particles (from their reference heights).
    pub exaggeration: f32,
}

/// Isotherms drawn between the temperature limits.
pub const ISOTHERM_LEVELS: usize = 10;

/// Draws the view into the rest of `ui`; returns its rectangle (for screenshots).
pub fn show(ui: &mut egui::Ui, frame: &Arc<PublishedFrame>, view: &mut ViewTransform, overlays: Overlays) -> Rect {
    let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
    let (x0, x1, z0, z1) = bounds(frame);
    navigate(ui, view, rect, &response, [x0, x1], [z0, z1]);

    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, Color32::from_gray(18));
    // Box outline under the particles.
    let b = Rect::from_two_pos(view.to_screen(rect, x0, z0), view.to_screen(rect, x1, z1));
    painter.rect_filled(b, 0.0, Color32::from_gray(40));

    // Quads of each element's lattice (`Instance::half`), a pixel larger.
    let ppp = ui.ctx().pixels_per_point();
    painter.add(egui_wgpu::Callback::new_paint_callback(
        rect,
        ParticleCallback {
            frame: frame.clone(),
            centre: view.centre,
            zoom: view.zoom,
            size: [rect.width(), rect.height()],
            point_scale: overlays.point_scale,
            min_side: 1.0 / ppp,
            exaggeration: overlays.exaggeration,
        },
    ));

    if overlays.mesh {
        draw_mesh(&painter, view, rect, frame);
    }
    if overlays.isotherms {
        draw_isotherms(&painter, view, rect, frame);
    }
    if overlays.arrows && frame.max_speed > 0.0 {
        draw_arrows(&painter, view, rect, frame);
    }
    if !frame.topography.is_empty() {
        draw_surface(&painter, view, rect, frame, overlays.exaggeration);
    }
    // The factor said in the view's corner wherever it draws something
    // exaggerated: the free surface (even at ×1), the particles.
    if !frame.topography.is_empty() || overlays.exaggeration != 1.0 {
        painter.text(
            rect.left_top() + vec2(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            exaggeration_label(overlays.exaggeration),
            egui::FontId::proportional(13.0),
            Color32::from_gray(220),
        );
    }
    colour_bar(ui, rect, frame);
    rect
}

/// The free surface, its displacement exaggerated `factor` times.
fn draw_surface(painter: &egui::Painter, view: &ViewTransform, rect: Rect, frame: &PublishedFrame, factor: f32) {
    let Some(&top) = frame.mesh_zs.last() else {
        return;
    };
    let points: Vec<Pos2> = frame
        .mesh_xs
        .iter()
        .zip(&frame.topography)
        .map(|(&x, &h)| view.to_screen(rect, x, top + factor as f64 * h))
        .collect();
    painter.add(egui::Shape::line(
        points,
        Stroke::new(1.5, Color32::from_rgb(255, 230, 120)),
    ));
}

/// "vertical exaggeration ×50 of the displacement": how the view states its
/// factor (on the vertical displacement only; the box is drawn to scale).
pub fn exaggeration_label(factor: f32) -> String {
    format!("vertical exaggeration ×{} of the displacement", factor.round() as i64)
}

/// Fit (new scene, resize before any pan, double-click), drag to pan,
/// scroll or pinch to zoom about the pointer.
fn navigate(ui: &egui::Ui, view: &mut ViewTransform, rect: Rect, response: &egui::Response, x: [f64; 2], z: [f64; 2]) {
    let resized = !view.moved && rect != view.last_rect;
    view.last_rect = rect;
    if view.fit || resized || response.double_clicked() || !view.zoom.is_finite() || view.zoom <= 0.0 {
        view.fit_box(rect, x, z);
    }
    if response.dragged() {
        let d = response.drag_delta();
        view.centre[0] -= (d.x / view.zoom) as f64;
        view.centre[1] += (d.y / view.zoom) as f64;
        view.moved |= d != Vec2::ZERO;
    }
    if response.hovered() {
        let (scroll, pinch, pointer) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta(), i.pointer.hover_pos()));
        let factor = pinch * (scroll / 200.0).exp();
        if factor != 1.0
            && let Some(p) = pointer
        {
            // Zoom about the pointer: the world point under it stays put.
            let before = view.to_world(rect, p);
            view.zoom = (view.zoom * factor).clamp(1e-12, 1e12);
            let after = view.to_world(rect, p);
            view.centre[0] += before[0] - after[0];
            view.centre[1] += before[1] - after[1];
            view.moved = true;
        }
    }
}

/// The mesh lines (the mesh is rectilinear).
fn draw_mesh(painter: &egui::Painter, view: &ViewTransform, rect: Rect, frame: &PublishedFrame) {
    let (x0, x1, z0, z1) = bounds(frame);
    let s = Stroke::new(0.5, Color32::from_white_alpha(70));
    for &x in &frame.mesh_xs {
        painter.line_segment([view.to_screen(rect, x, z0), view.to_screen(rect, x, z1)], s);
    }
    for &z in &frame.mesh_zs {
        painter.line_segment([view.to_screen(rect, x0, z), view.to_screen(rect, x1, z)], s);
    }
}

/// Velocity arrows on the worker's subsampled nodes.
fn draw_arrows(painter: &egui::Painter, view: &ViewTransform, rect: Rect, frame: &PublishedFrame) {
    let (x0, x1, _, _) = bounds(frame);
    // The fastest node gets an arrow as long as the arrow spacing.
    let cols = frame
        .arrows
        .iter()
        .filter(|a| a[1] == frame.arrows[0][1])
        .count()
        .max(1);
    let len = (x1 - x0) as f32 / cols as f32 * view.zoom;
    let k = len / frame.max_speed as f32;
    let s = Stroke::new(1.2, Color32::WHITE);
    for a in &frame.arrows {
        let p = view.to_screen(rect, a[0] as f64, a[1] as f64);
        let v = vec2(a[2] * k, -a[3] * k);
        if v.length() > 0.5 {
            painter.arrow(p, v, s);
        }
    }
}

/// The isotherms: contours of the nodal temperature at
/// [`ISOTHERM_LEVELS`] levels between the frame's temperature limits.
fn draw_isotherms(painter: &egui::Painter, view: &ViewTransform, rect: Rect, frame: &PublishedFrame) {
    let (Some(t), Some((lo, hi))) = (&frame.temperature, frame.temperature_limits) else {
        return;
    };
    let levels = isotherm_levels(lo, hi, ISOTHERM_LEVELS);
    // Opaque: translucent segments would show their overlapping ends as dots.
    let s = Stroke::new(1.0, Color32::from_gray(235));
    for [a, b] in contour_segments(&frame.mesh_xs, &frame.mesh_zs, t, &levels) {
        painter.line_segment([view.to_screen(rect, a[0], a[1]), view.to_screen(rect, b[0], b[1])], s);
    }
}

/// `n` levels at the centres of `n` equal bins of `[lo, hi]` (none on the
/// limits themselves, which the fixed sides hold all along).
pub fn isotherm_levels(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Vec::new();
    }
    (0..n).map(|k| lo + (hi - lo) * (k as f64 + 0.5) / n as f64).collect()
}

/// Marching squares on the rectilinear mesh: the segments, in world
/// coordinates, where the bilinear field of the nodal values `t` (node
/// `(i, j)` at `i + xs.len() · j`) crosses each level, with the crossing on
/// each cell edge interpolated linearly. A saddle cell (all four edges
/// crossed) is split by the cell's mean value, the bilinear field's value at
/// its centre.
pub fn contour_segments(xs: &[f64], zs: &[f64], t: &[f64], levels: &[f64]) -> Vec<[[f64; 2]; 2]> {
    let (nx, nz) = (xs.len(), zs.len());
    let mut out = Vec::new();
    if nx < 2 || nz < 2 || t.len() < nx * nz {
        return out;
    }
    for j in 0..nz - 1 {
        for i in 0..nx - 1 {
            // Corners counter-clockwise from the lower left.
            let p = [
                [xs[i], zs[j]],
                [xs[i + 1], zs[j]],
                [xs[i + 1], zs[j + 1]],
                [xs[i], zs[j + 1]],
            ];
            let v = [
                t[i + nx * j],
                t[i + 1 + nx * j],
                t[i + 1 + nx * (j + 1)],
                t[i + nx * (j + 1)],
            ];
            if v.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let (vmin, vmax) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            for &level in levels {
                if level < vmin || level > vmax {
                    continue;
                }
                let above = v.map(|x| x >= level);
                // Edge k joins corners k and k + 1.
                let cross = |k: usize| -> Option<[f64; 2]> {
                    let (a, b) = (k, (k + 1) % 4);
                    if above[a] == above[b] {
                        return None;
                    }
                    let s = (level - v[a]) / (v[b] - v[a]);
                    Some([p[a][0] + s * (p[b][0] - p[a][0]), p[a][1] + s * (p[b][1] - p[a][1])])
                };
                let e: [Option<[f64; 2]>; 4] = [cross(0), cross(1), cross(2), cross(3)];
                let crossed: Vec<[f64; 2]> = e.iter().flatten().copied().collect();
                match crossed.len() {
                    2 => out.push([crossed[0], crossed[1]]),
                    4 => {
                        let centre_above = 0.25 * v.iter().sum::<f64>() >= level;
                        let [Some(e0), Some(e1), Some(e2), Some(e3)] = e else {
                            continue;
                        };
                        if centre_above == above[0] {
                            // Corners 0 and 2 connect through the centre:
                            // the lines cut off corners 1 and 3.
                            out.push([e0, e1]);
                            out.push([e2, e3]);
                        } else {
                            out.push([e3, e0]);
                            out.push([e1, e2]);
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    out
}

/// The box: first and last mesh lines.
fn bounds(frame: &PublishedFrame) -> (f64, f64, f64, f64) {
    (
        frame.mesh_xs.first().copied().unwrap_or(0.0),
        frame.mesh_xs.last().copied().unwrap_or(1.0),
        frame.mesh_zs.first().copied().unwrap_or(0.0),
        frame.mesh_zs.last().copied().unwrap_or(1.0),
    )
}

/// A colour-bar tick: three decimals in the usual range, else scientific.
fn fmt(v: f64) -> String {
    super::number(v, 3)
}

/// Colour bar with field name and units in the view's top-right corner.
fn colour_bar(ui: &egui::Ui, view: Rect, frame: &PublishedFrame) {
    let painter = ui.painter_at(view);
    let c = &frame.colouring;
    let font = egui::FontId::proportional(12.0);
    let text = Color32::from_gray(230);
    let unit = match c.field.unit() {
        // A field without units, or one that is its own unit (nondimensional temperature).
        "" => String::new(),
        u if u == c.field.label() => String::new(),
        u => format!(" [{u}]"),
    };
    let title = format!("{}{}", c.field.label(), unit);
    let right = view.right() - 12.0;
    let top = view.top() + 10.0;
    painter.text(pos2(right, top), egui::Align2::RIGHT_TOP, &title, font.clone(), text);
    if c.field == ColourField::Material || c.map == ColourMap::Categorical {
        for (i, m) in frame.materials.iter().enumerate() {
            let y = top + 20.0 + i as f32 * 16.0;
            let [r, g, b] = ColourMap::Categorical.rgb(i as f64);
            let sw = Rect::from_min_size(pos2(right - 12.0, y), vec2(12.0, 12.0));
            painter.rect_filled(sw, 2.0, Color32::from_rgb(r, g, b));
            painter.text(
                pos2(right - 18.0, y),
                egui::Align2::RIGHT_TOP,
                &m.name,
                font.clone(),
                text,
            );
        }
        return;
    }
    let bar = Rect::from_min_size(pos2(right - 16.0, top + 22.0), vec2(16.0, 200.0));
    let steps = 64;
    for k in 0..steps {
        let t = 1.0 - (k as f64 + 0.5) / steps as f64;
        let [r, g, b] = c.map.rgb(t);
        let h = bar.height() / steps as f32;
        painter.rect_filled(
            Rect::from_min_size(pos2(bar.left(), bar.top() + k as f32 * h), vec2(bar.width(), h + 0.5)),
            0.0,
            Color32::from_rgb(r, g, b),
        );
    }
    painter.rect_stroke(bar, 0.0, Stroke::new(1.0, text), egui::StrokeKind::Outside);
    let r: Range = frame.range;
    let mid = if r.log && r.min > 0.0 {
        (r.min * r.max).sqrt()
    } else {
        0.5 * (r.min + r.max)
    };
    for (v, y) in [(r.max, bar.top()), (mid, bar.center().y), (r.min, bar.bottom())] {
        painter.text(
            pos2(bar.left() - 6.0, y),
            egui::Align2::RIGHT_CENTER,
            fmt(v),
            font.clone(),
            text,
        );
    }
    let mut foot = vec![if r.log { "log" } else { "linear" }.to_string()];
    foot.push(if c.fixed.is_some() { "fixed" } else { "auto" }.into());
    painter.text(
        pos2(right, bar.bottom() + 20.0),
        egui::Align2::RIGHT_TOP,
        foot.join(", "),
        font.clone(),
        text,
    );
    if c.field == ColourField::YieldState {
        let y = bar.bottom() + 38.0;
        let [r, g, b] = YIELDING;
        painter.rect_filled(
            Rect::from_min_size(pos2(right - 12.0, y), Vec2::splat(12.0)),
            2.0,
            Color32::from_rgb(r, g, b),
        );
        painter.text(pos2(right - 18.0, y), egui::Align2::RIGHT_TOP, "yielding", font, text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotherms_of_a_linear_field_are_straight_lines_at_their_levels() {
        // T = 1 − z on a 4 × 3 mesh: each level is one horizontal line at z = 1 − level.
        let xs = [0.0, 0.25, 0.5, 0.75, 1.0];
        let zs = [0.0, 0.4, 0.7, 1.0];
        let t: Vec<f64> = zs.iter().flat_map(|&z| xs.iter().map(move |_| 1.0 - z)).collect();
        let levels = isotherm_levels(0.0, 1.0, 10);
        assert_eq!(levels.len(), 10);
        assert!((levels[0] - 0.05).abs() < 1e-12 && (levels[9] - 0.95).abs() < 1e-12);
        let segs = contour_segments(&xs, &zs, &t, &levels);
        // One segment per cell column and level (no level lies on a node row).
        assert_eq!(segs.len(), 4 * 10);
        for [a, b] in &segs {
            assert!((a[1] - b[1]).abs() < 1e-12, "not horizontal: {a:?} {b:?}");
            let level = 1.0 - a[1];
            assert!(levels.iter().any(|l| (l - level).abs() < 1e-12), "z = {}", a[1]);
            assert!((b[0] - a[0]).abs() > 0.2);
        }
        // No limits, no levels; a short field, no segments.
        assert!(isotherm_levels(1.0, 1.0, 10).is_empty());
        assert!(contour_segments(&xs, &zs, &t[..3], &levels).is_empty());
    }

    #[test]
    fn a_saddle_cell_gives_two_segments() {
        let (xs, zs) = ([0.0, 1.0], [0.0, 1.0]);
        // Nodes (0,0) and (1,1) hot, (1,0) and (0,1) cold; the mean 0.5 is
        // above 0.4, so the hot corners connect and the lines cut off the
        // cold ones: each segment has one end on the bottom or top edge.
        let t = [1.0, 0.0, 0.0, 1.0];
        let segs = contour_segments(&xs, &zs, &t, &[0.4]);
        assert_eq!(segs.len(), 2);
        // The segment round the cold corner (1, 0) joins (0.6, 0) and (1, 0.4).
        let near = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12;
        assert!(
            segs.iter().any(|[a, b]| near(*a, [0.6, 0.0]) && near(*b, [1.0, 0.4])),
            "{segs:?}"
        );
    }
}
