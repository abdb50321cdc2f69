//! Shapes that assign materials to particles. Shapes are applied in order;
//! a later shape overrides an earlier one where they overlap.

/// A region of the plane.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// The whole box.
    Everywhere,
    /// The horizontal layer `z_min ≤ z ≤ z_max`.
    Layer { z: [f64; 2] },
    /// The rectangle `[x_min, x_max] × [z_min, z_max]`.
    Rectangle { x: [f64; 2], z: [f64; 2] },
    /// A disc.
    Circle { centre: [f64; 2], radius: f64 },
    /// A simple polygon (even–odd rule), vertices in order.
    Polygon { vertices: Vec<[f64; 2]> },
    /// The band of width `width` along the segment `from → to`: the points
    /// within `width / 2` of the segment's line whose projection falls on
    /// the segment (a rectangle turned to the segment, flat ends).
    Band { from: [f64; 2], to: [f64; 2], width: f64 },
    /// Below the curve `z = z0 + a cos(2π x / λ)` (the Rayleigh–Taylor interface).
    BelowCosine { z0: f64, amplitude: f64, wavelength: f64 },
}

impl Shape {
    /// Whether `(x, z)` lies in the shape (boundaries included).
    pub fn contains(&self, x: f64, z: f64) -> bool {
        match self {
            Shape::Everywhere => true,
            Shape::Layer { z: [a, b] } => z >= *a && z <= *b,
            Shape::Rectangle {
                x: [x0, x1],
                z: [z0, z1],
            } => x >= *x0 && x <= *x1 && z >= *z0 && z <= *z1,
            Shape::Circle {
                centre: [cx, cz],
                radius,
            } => {
                let dx = x - cx;
                let dz = z - cz;
                dx * dx + dz * dz <= radius * radius
            }
            Shape::Polygon { vertices } => {
                let mut inside = false;
                let n = vertices.len();
                for i in 0..n {
                    let [xa, za] = vertices[i];
                    let [xb, zb] = vertices[(i + 1) % n];
                    if (za > z) != (zb > z) {
                        let t = (z - za) / (zb - za);
                        if x < xa + t * (xb - xa) {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
            Shape::Band { from, to, width } => {
                // With d = to − from and q = (x, z) − from: the projection
                // q·d / |d|² lies in [0, 1], and the distance from the line,
                // |d × q| / |d|, is at most width / 2 (squared, so no root).
                let (dx, dz) = (to[0] - from[0], to[1] - from[1]);
                let (qx, qz) = (x - from[0], z - from[1]);
                let length2 = dx * dx + dz * dz;
                let along = qx * dx + qz * dz;
                let across = dx * qz - dz * qx;
                along >= 0.0 && along <= length2 && 4.0 * across * across <= width * width * length2
            }
            Shape::BelowCosine {
                z0,
                amplitude,
                wavelength,
            } => z <= z0 + amplitude * (2.0 * std::f64::consts::PI * x / wavelength).cos(),
        }
    }

    /// Area of the shape, where it has a closed form (for validation messages).
    pub fn area(&self) -> Option<f64> {
        match self {
            Shape::Rectangle {
                x: [x0, x1],
                z: [z0, z1],
            } => Some((x1 - x0) * (z1 - z0)),
            Shape::Circle { radius, .. } => Some(std::f64::consts::PI * radius * radius),
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let twice: f64 = (0..n)
                    .map(|i| {
                        let [xa, za] = vertices[i];
                        let [xb, zb] = vertices[(i + 1) % n];
                        xa * zb - xb * za
                    })
                    .sum();
                Some(0.5 * twice.abs())
            }
            Shape::Band { from, to, width } => Some(width * (to[0] - from[0]).hypot(to[1] - from[1])),
            _ => None,
        }
    }
}

/// A shape, the material it assigns and, optionally, the initial
/// deviatoric stress `(τ_xx, τ_xz)` of its particles.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub shape: Shape,
    pub material: u16,
    pub initial_stress: Option<[f64; 2]>,
}

/// The material at `(x, z)`: the last region containing the point.
pub fn material_at(regions: &[Region], x: f64, z: f64) -> Option<u16> {
    regions
        .iter()
        .rev()
        .find(|r| r.shape.contains(x, z))
        .map(|r| r.material)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_contains() {
        let tri = Shape::Polygon {
            vertices: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        };
        assert!(tri.contains(0.2, 0.2));
        assert!(!tri.contains(0.8, 0.8));
        assert!((tri.area().unwrap() - 0.5).abs() < 1e-15);
    }

    /// A band along the diagonal of the unit square, 0.2 wide: the point
    /// 0.1/√2·(1, −1) off its middle is on its edge, a little further is
    /// out, and the ends are flat (a point beyond `to` along the line is out).
    #[test]
    fn band_contains() {
        let band = Shape::Band {
            from: [0.0, 0.0],
            to: [1.0, 1.0],
            width: 0.2,
        };
        let off = 0.1 / 2f64.sqrt();
        assert!(band.contains(0.5 + 0.99 * off, 0.5 - 0.99 * off));
        assert!(!band.contains(0.5 + 1.01 * off, 0.5 - 1.01 * off));
        assert!(band.contains(0.0, 0.0));
        assert!(!band.contains(1.01, 1.01));
        assert!((band.area().unwrap() - 0.2 * 2f64.sqrt()).abs() < 1e-15);
    }
}
