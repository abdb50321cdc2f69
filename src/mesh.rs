//! The deformable rectilinear Q1 mesh.
//!
//! The mesh is a tensor product of node lines `x_0 < x_1 < … < x_nx` and
//! `z_0 < … < z_nz`. Node lines may move: when a wall of the box moves (the
//! paper's §4.2 compression test, or the shortening of §6) the interior node
//! lines are rescaled so that each keeps its relative position in the box.
//! Elements therefore stay axis-aligned rectangles, which makes the Jacobian
//! diagonal and constant per element, and lets a point be located by two
//! binary searches.
//!
//! Numbering: element `e = i + nx·j` (column `i`, row `j`), node
//! `n = i + (nx+1)·j`. Local nodes run anticlockwise from the lower left:
//! `(ξ, η) = (−1,−1), (+1,−1), (+1,+1), (−1,+1)`.

/// Local coordinates of the four element nodes, anticlockwise from the lower left.
pub const LOCAL_NODES: [(f64, f64); 4] = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];

/// Bilinear shape functions `N_a(ξ, η) = (1 + ξ_a ξ)(1 + η_a η)/4`.
#[inline]
pub fn shape(xi: f64, eta: f64) -> [f64; 4] {
    let a = 0.25 * (1.0 - xi);
    let b = 0.25 * (1.0 + xi);
    [a * (1.0 - eta), b * (1.0 - eta), b * (1.0 + eta), a * (1.0 + eta)]
}

/// The gradient of a Q1 field in each element ([`Mesh::element_gradients`]).
///
/// With `N_a = ¼(1 + ξ_a ξ)(1 + η_a η)`, `∂ξ/∂x = 2/h_x`, `∂η/∂z = 2/h_z`:
///
/// ```text
///   ∂v/∂x = Σ_a v_a ξ_a (1 + η_a η) / (2 h_x) = (S_ξ + η S_ξη) / (2 h_x)
///   ∂v/∂z = Σ_a v_a η_a (1 + ξ_a ξ) / (2 h_z) = (S_η + ξ S_ξη) / (2 h_z)
/// ```
///
/// with `S_ξ = Σ v_a ξ_a`, `S_η = Σ v_a η_a`, `S_ξη = Σ v_a ξ_a η_a`: four
/// coefficients per component, stored `[x₀, x_η, z₀, z_ξ]` for `v_x` then `v_z`.
#[derive(Clone, Debug, Default)]
pub struct ElementGradients {
    coefficients: Vec<[f64; 8]>,
}

impl ElementGradients {
    /// `(∂vx/∂x, ∂vx/∂z, ∂vz/∂x, ∂vz/∂z)` at a location (as [`Mesh::velocity_gradient`]).
    #[inline(always)]
    pub fn at(&self, loc: Location) -> [f64; 4] {
        let c = &self.coefficients[loc.element];
        [
            c[0] + c[1] * loc.eta,
            c[2] + c[3] * loc.xi,
            c[4] + c[5] * loc.eta,
            c[6] + c[7] * loc.xi,
        ]
    }
}

/// Where a point lies in the mesh: its element and its local coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Location {
    pub element: usize,
    pub xi: f64,
    pub eta: f64,
}

#[derive(Clone, Debug)]
pub struct Mesh {
    pub nx: usize,
    pub nz: usize,
    /// Node-line coordinates in x, `nx + 1` of them, increasing.
    pub xs: Vec<f64>,
    /// Node-line coordinates in z, `nz + 1` of them, increasing.
    pub zs: Vec<f64>,
    /// Relative positions of the node lines in `[0, 1]`, kept when walls move.
    rel_x: Vec<f64>,
    rel_z: Vec<f64>,
    /// Whether x is periodic: node column `nx` is the same as column 0.
    pub periodic_x: bool,
    /// Whether the node lines are evenly spaced in x and in z (then a point
    /// is located by one division instead of a binary search).
    uniform: (bool, bool),
    /// `n / (x_n − x_0)` and `n / (z_n − z_0)`: elements per unit length.
    inv_spacing: (f64, f64),
}

impl Mesh {
    /// A uniform mesh of `nx × nz` elements over `[x0, x1] × [z0, z1]`.
    pub fn uniform(nx: usize, nz: usize, x: [f64; 2], z: [f64; 2], periodic_x: bool) -> Self {
        let rel = |n: usize| (0..=n).map(|i| i as f64 / n as f64).collect::<Vec<_>>();
        Self::from_relative(rel(nx), rel(nz), x, z, periodic_x)
    }

    /// A mesh whose node lines sit at the given relative positions (each list
    /// starts at 0, ends at 1 and increases) in the box `[x0, x1] × [z0, z1]`.
    pub fn from_relative(rel_x: Vec<f64>, rel_z: Vec<f64>, x: [f64; 2], z: [f64; 2], periodic_x: bool) -> Self {
        let nx = rel_x.len() - 1;
        let nz = rel_z.len() - 1;
        let even = |r: &[f64]| {
            let n = (r.len() - 1) as f64;
            r.iter().enumerate().all(|(i, &v)| (v - i as f64 / n).abs() < 1e-14)
        };
        let uniform = (even(&rel_x), even(&rel_z));
        let mut mesh = Mesh {
            uniform,
            inv_spacing: (0.0, 0.0),
            nx,
            nz,
            xs: vec![0.0; nx + 1],
            zs: vec![0.0; nz + 1],
            rel_x,
            rel_z,
            periodic_x,
        };
        mesh.set_box(x, z);
        mesh
    }

    /// Moves the walls of the box to `[x0, x1] × [z0, z1]`, rescaling the
    /// interior node lines (paper §4.2: "the mesh is simply scaled to the new
    /// aspect ratio without altering the number of elements").
    pub fn set_box(&mut self, x: [f64; 2], z: [f64; 2]) {
        for (xi, r) in self.xs.iter_mut().zip(&self.rel_x) {
            *xi = x[0] + r * (x[1] - x[0]);
        }
        for (zi, r) in self.zs.iter_mut().zip(&self.rel_z) {
            *zi = z[0] + r * (z[1] - z[0]);
        }
        // Exact ends, whatever the rounding above did.
        self.xs[0] = x[0];
        self.xs[self.nx] = x[1];
        self.zs[0] = z[0];
        self.zs[self.nz] = z[1];
        self.inv_spacing = (self.nx as f64 / (x[1] - x[0]), self.nz as f64 / (z[1] - z[0]));
    }

    pub fn x_range(&self) -> [f64; 2] {
        [self.xs[0], self.xs[self.nx]]
    }
    pub fn z_range(&self) -> [f64; 2] {
        [self.zs[0], self.zs[self.nz]]
    }
    pub fn width(&self) -> f64 {
        self.xs[self.nx] - self.xs[0]
    }
    pub fn height(&self) -> f64 {
        self.zs[self.nz] - self.zs[0]
    }

    pub fn n_elements(&self) -> usize {
        self.nx * self.nz
    }
    pub fn n_nodes(&self) -> usize {
        (self.nx + 1) * (self.nz + 1)
    }
    #[inline]
    pub fn node(&self, i: usize, j: usize) -> usize {
        i + (self.nx + 1) * j
    }
    #[inline]
    pub fn element(&self, i: usize, j: usize) -> usize {
        i + self.nx * j
    }
    /// Column and row of element `e`.
    #[inline]
    pub fn element_ij(&self, e: usize) -> (usize, usize) {
        (e % self.nx, e / self.nx)
    }
    /// The four nodes of element `e`, anticlockwise from the lower left.
    #[inline]
    pub fn element_nodes(&self, e: usize) -> [usize; 4] {
        let (i, j) = self.element_ij(e);
        [
            self.node(i, j),
            self.node(i + 1, j),
            self.node(i + 1, j + 1),
            self.node(i, j + 1),
        ]
    }
    /// Width and height of element `e`.
    #[inline]
    pub fn element_size(&self, e: usize) -> (f64, f64) {
        let (i, j) = self.element_ij(e);
        (self.xs[i + 1] - self.xs[i], self.zs[j + 1] - self.zs[j])
    }
    /// Coordinates of node `n`.
    #[inline]
    pub fn node_position(&self, n: usize) -> (f64, f64) {
        let i = n % (self.nx + 1);
        let j = n / (self.nx + 1);
        (self.xs[i], self.zs[j])
    }
    /// The smallest element edge.
    pub fn min_spacing(&self) -> f64 {
        let dx = self.xs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        let dz = self.zs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        dx.min(dz)
    }

    /// Largest ratio of an element's long side to its short side.
    pub fn max_aspect_ratio(&self) -> f64 {
        let ext = |v: &[f64]| {
            v.windows(2)
                .map(|w| w[1] - w[0])
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)))
        };
        let (xmin, xmax) = ext(&self.xs);
        let (zmin, zmax) = ext(&self.zs);
        (xmax / zmin).max(zmax / xmin)
    }

    /// Wraps x into the box when the mesh is periodic in x.
    #[inline]
    pub fn wrap_x(&self, x: f64) -> f64 {
        if !self.periodic_x {
            return x;
        }
        let [x0, x1] = self.x_range();
        // Most points are inside already: no division for them (`%` on
        // floats is a libm call, 5 % of a periodic step's time).
        if x >= x0 && x < x1 {
            return x;
        }
        let w = x1 - x0;
        let mut r = (x - x0) % w;
        if r < 0.0 {
            r += w;
        }
        x0 + r
    }

    /// Whether `(x, z)` lies in the closed box.
    #[inline]
    pub fn contains(&self, x: f64, z: f64) -> bool {
        let [x0, x1] = self.x_range();
        let [z0, z1] = self.z_range();
        (self.periodic_x || (x >= x0 && x <= x1)) && z >= z0 && z <= z1
    }

    /// Locates `(x, z)`: the element containing it and the local coordinates
    /// there. Points outside the box are `None` (x is wrapped first when periodic).
    #[inline(always)]
    pub fn locate(&self, x: f64, z: f64) -> Option<Location> {
        let x = self.wrap_x(x);
        if !self.contains(x, z) {
            return None;
        }
        let (i, xi) = axis_locate(&self.xs, x, self.uniform.0, self.inv_spacing.0);
        let (j, eta) = axis_locate(&self.zs, z, self.uniform.1, self.inv_spacing.1);
        Some(Location {
            element: self.element(i, j),
            xi,
            eta,
        })
    }

    /// Locates a point, clamping it into the box first (for points that round-off
    /// or an explicit step carried a hair outside a closed wall).
    #[inline(always)]
    pub fn locate_clamped(&self, x: f64, z: f64) -> Location {
        let [x0, x1] = self.x_range();
        let [z0, z1] = self.z_range();
        let x = if self.periodic_x {
            self.wrap_x(x)
        } else {
            x.clamp(x0, x1)
        };
        let z = z.clamp(z0, z1);
        self.locate(x, z).expect("a clamped point lies in the box")
    }

    /// Global position of local coordinates `(ξ, η)` in element `e`.
    #[inline]
    pub fn global_position(&self, e: usize, xi: f64, eta: f64) -> (f64, f64) {
        let (i, j) = self.element_ij(e);
        (
            self.xs[i] + 0.5 * (xi + 1.0) * (self.xs[i + 1] - self.xs[i]),
            self.zs[j] + 0.5 * (eta + 1.0) * (self.zs[j + 1] - self.zs[j]),
        )
    }

    /// The velocity-node index of node `(i, j)` once periodicity is applied:
    /// with a periodic x the last node column is the first.
    #[inline]
    pub fn periodic_node(&self, n: usize) -> usize {
        if self.periodic_x {
            let i = n % (self.nx + 1);
            if i == self.nx {
                return n - self.nx;
            }
        }
        n
    }

    /// The element's four nodes with periodicity applied (the indices at
    /// which nodal fields hold their values).
    #[inline]
    pub fn element_field_nodes(&self, e: usize) -> [usize; 4] {
        let (i, j) = self.element_ij(e);
        let i1 = if self.periodic_x && i + 1 == self.nx { 0 } else { i + 1 };
        let row = self.nx + 1;
        [i + row * j, i1 + row * j, i1 + row * (j + 1), i + row * (j + 1)]
    }

    /// Interpolates a nodal field (two components per node, `[vx0, vz0, vx1, …]`).
    #[inline(always)]
    pub fn interpolate_vector(&self, field: &[f64], loc: Location) -> (f64, f64) {
        let nodes = self.element_field_nodes(loc.element);
        let n = shape(loc.xi, loc.eta);
        let mut v = (0.0, 0.0);
        for a in 0..4 {
            let k = nodes[a];
            v.0 += n[a] * field[2 * k];
            v.1 += n[a] * field[2 * k + 1];
        }
        v
    }

    /// The velocity gradient of a nodal field in every element, as the
    /// coefficients [`ElementGradients::at`] evaluates at a point: the
    /// per-particle passes (stress update, yield, spin) then read eight
    /// numbers per element instead of the element's four nodes, its size
    /// and its index arithmetic per particle.
    pub fn element_gradients(&self, field: &[f64]) -> ElementGradients {
        use rayon::prelude::*;
        let coefficients = (0..self.n_elements())
            .into_par_iter()
            .map(|e| {
                let nodes = self.element_field_nodes(e);
                let (hx, hz) = self.element_size(e);
                // Σ_a v_a ξ_a, Σ_a v_a η_a, Σ_a v_a ξ_a η_a per component.
                let mut s = [[0.0; 3]; 2];
                for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
                    for (c, sc) in s.iter_mut().enumerate() {
                        let v = field[2 * nodes[a] + c];
                        sc[0] += v * xa;
                        sc[1] += v * ea;
                        sc[2] += v * xa * ea;
                    }
                }
                let (fx, fz) = (1.0 / (2.0 * hx), 1.0 / (2.0 * hz));
                [
                    s[0][0] * fx,
                    s[0][2] * fx,
                    s[0][1] * fz,
                    s[0][2] * fz,
                    s[1][0] * fx,
                    s[1][2] * fx,
                    s[1][1] * fz,
                    s[1][2] * fz,
                ]
            })
            .collect();
        ElementGradients { coefficients }
    }

    /// Velocity gradient `(∂vx/∂x, ∂vx/∂z, ∂vz/∂x, ∂vz/∂z)` of a nodal field at a point.
    #[inline]
    pub fn velocity_gradient(&self, field: &[f64], loc: Location) -> [f64; 4] {
        let nodes = self.element_field_nodes(loc.element);
        let (hx, hz) = self.element_size(loc.element);
        let mut g = [0.0; 4];
        for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
            let dndx = xa * (1.0 + ea * loc.eta) / (2.0 * hx);
            let dndz = ea * (1.0 + xa * loc.xi) / (2.0 * hz);
            let k = nodes[a];
            let (vx, vz) = (field[2 * k], field[2 * k + 1]);
            g[0] += dndx * vx;
            g[1] += dndz * vx;
            g[2] += dndx * vz;
            g[3] += dndz * vz;
        }
        g
    }
}

/// Interval index and local coordinate in `[−1, 1]` of `x` along one axis
/// of node lines `v` (`x` inside `[v_0, v_n]`). Evenly spaced lines need
/// no search and no division.
#[inline(always)]
fn axis_locate(v: &[f64], x: f64, uniform: bool, inv_spacing: f64) -> (usize, f64) {
    let n = v.len() - 1;
    if uniform {
        let t = (x - v[0]) * inv_spacing;
        let i = (t as usize).min(n - 1);
        (i, (2.0 * (t - i as f64) - 1.0).clamp(-1.0, 1.0))
    } else {
        let i = interval(v, x);
        (i, (2.0 * (x - v[i]) / (v[i + 1] - v[i]) - 1.0).clamp(-1.0, 1.0))
    }
}

/// Index `i` of the interval `[v_i, v_{i+1}]` containing `x` (clamped to the ends).
#[inline]
fn interval(v: &[f64], x: f64) -> usize {
    let n = v.len() - 1;
    // First node line strictly greater than x, minus one.
    let k = v.partition_point(|&vi| vi <= x);
    k.saturating_sub(1).min(n - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 × 2 mesh of unequal elements on [0, 2] × [−1, 1].
    fn unequal_mesh() -> Mesh {
        Mesh::from_relative(
            vec![0.0, 0.1, 0.5, 1.0],
            vec![0.0, 0.3, 1.0],
            [0.0, 2.0],
            [-1.0, 1.0],
            false,
        )
    }

    #[test]
    fn locate_and_back() {
        let m = unequal_mesh();
        for &(x, z) in &[(0.05, -0.9), (1.9, 0.99), (0.2, -0.4), (2.0, 1.0), (0.0, -1.0)] {
            let loc = m.locate(x, z).unwrap();
            let (gx, gz) = m.global_position(loc.element, loc.xi, loc.eta);
            assert!((gx - x).abs() < 1e-14 && (gz - z).abs() < 1e-14);
        }
        assert!(m.locate(2.1, 0.0).is_none());
    }

    /// A bilinear field is in the Q1 space: its gradient from the element
    /// coefficients must be the closed form everywhere, on unequal elements.
    #[test]
    fn element_gradients_of_a_bilinear_field_are_exact() {
        let m = unequal_mesh();
        // v_x = 1 + 2x − 3z + 0.5xz, v_z = −2 + x + 4z − 1.5xz.
        let field: Vec<f64> = (0..m.n_nodes())
            .flat_map(|n| {
                let (x, z) = m.node_position(n);
                [1.0 + 2.0 * x - 3.0 * z + 0.5 * x * z, -2.0 + x + 4.0 * z - 1.5 * x * z]
            })
            .collect();
        let g = m.element_gradients(&field);
        for &(x, z) in &[(0.05, -0.9), (1.9, 0.99), (0.2, -0.4), (1.3, 0.1)] {
            let loc = m.locate(x, z).unwrap();
            let want = [2.0 + 0.5 * z, -3.0 + 0.5 * x, 1.0 - 1.5 * z, 4.0 - 1.5 * x];
            for (got, want) in g.at(loc).iter().zip(want) {
                assert!((got - want).abs() < 1e-12, "{got} against {want} at ({x}, {z})");
            }
            let direct = m.velocity_gradient(&field, loc);
            for (a, b) in g.at(loc).iter().zip(direct) {
                assert!((a - b).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rescaling_keeps_relative_positions() {
        let mut m = Mesh::uniform(4, 4, [0.0, 1.0], [0.0, 1.0], false);
        m.set_box([0.0, 1.0], [0.0, 0.5]);
        assert!((m.zs[2] - 0.25).abs() < 1e-15);
    }
}
