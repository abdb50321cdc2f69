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
}
