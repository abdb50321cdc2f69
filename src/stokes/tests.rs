//! The solver's own checks: the free pressure constant, the pressure
//! extrapolation, the moments, and the two-part factorisation and
//! substitution against faer's.

use super::assembly::{PARALLEL_PRODUCT_ENTRIES, dot};
use super::*;
use crate::mesh::LOCAL_NODES;

/// A constant pressure is free in a closed box (every boundary node's
/// normal velocity fixed), with or without periodic sides, and is not
/// once one side is open.
#[test]
fn a_constant_pressure_is_free_only_in_a_closed_box() {
    let closed = |periodic: bool, open_right: bool| {
        let (nx, nz) = (8, 6);
        let mesh = Mesh::uniform(nx, nz, [0.0, 2.0], [0.0, 1.0], periodic);
        let mut constraints = VelocityConstraints::free(&mesh);
        for j in 0..=nz {
            for i in 0..=nx {
                let node = mesh.node(i, j);
                if !periodic && (i == 0 || (i == nx && !open_right)) {
                    constraints.fixed[2 * node] = Some(0.0);
                }
                if j == 0 || j == nz {
                    constraints.fixed[2 * node + 1] = Some(0.0);
                }
            }
        }
        let solver = StokesSolver::new(&mesh, &constraints).expect("solver");
        solver.constant_pressure_is_free(&mesh)
    };
    assert!(closed(false, false));
    assert!(closed(true, false));
    assert!(!closed(false, true));
}

/// The guess against the closed form: a pressure quadratic in time,
/// `p(t) = 1 + 2t + t²/2`, at unequal times 0, 0.1, 0.3 is
/// extrapolated to t = 0.35 exactly (1.76125; its rates 2.05 and 2.2
/// are within a factor of two); an element that jumped in the last
/// step, one whose rates differ in sign, one whose rate fell by more
/// than half, and one that did not change keep their last pressure.
#[test]
fn pressure_history_extrapolates_smooth_elements_only() {
    let p = |t: f64| 1.0 + 2.0 * t + 0.5 * t * t;
    let mut history = PressureHistory::default();
    for (t, values) in [
        (0.0, [p(0.0), 0.0, 0.0, 0.0, 3.0]),
        (0.1, [p(0.1), 0.0, 1.0, 1.0, 3.0]),
        (0.3, [p(0.3), 1.0, 0.0, 1.1, 3.0]),
    ] {
        history.record(t, &values);
    }
    let mut guess = [9.0; 5];
    assert!(history.extrapolate(0.35, &mut guess, None));
    assert!((guess[0] - 1.76125).abs() < 1e-14, "{}", guess[0]);
    assert_eq!(&guess[1..], &[1.0, 0.0, 1.1, 3.0]);

    // Not at a later time, or of another length: nothing written.
    let mut untouched = [9.0; 5];
    assert!(!history.extrapolate(0.3, &mut untouched, None));
    assert!(!history.extrapolate(0.35, &mut [9.0; 4], None));
    assert_eq!(untouched, [9.0; 5]);

    // A fourth point drops the first; an event drops those before it.
    history.record(0.4, &[p(0.4), 1.0, 0.0, 1.1, 3.0]);
    let times: Vec<f64> = history.points.iter().map(|(t, _)| *t).collect();
    assert_eq!(times, [0.1, 0.3, 0.4]);
    history.keep_from(0.3);
    assert_eq!(history.points.len(), 2);
    assert!(!history.extrapolate(0.5, &mut untouched, None), "two points: no guess");
    assert_eq!(untouched, [9.0; 5]);
}

/// The moment form equals direct particle quadrature of `Bᵀ C B`.
#[test]
fn moments_match_direct_quadrature() {
    let (hx, hz) = (0.3, 0.7);
    let pts = [
        (-0.3, 0.2, 1.5, 2.0),
        (0.5, -0.6, 0.7, 1.0),
        (0.9, 0.9, 0.2, 5.0),
        (-0.8, -0.1, 0.4, 0.3),
    ];
    let mut m = [0.0; 6];
    let mut direct = [0.0; 64];
    for &(xi, et, w, eta) in &pts {
        let we = w * eta;
        add_viscosity_moments(&mut m, we, xi, et);
        // rows of B for (δ, γ): δ = Σ X_a u_a − Z_a w_a, γ = Σ Z_a u_a + X_a w_a
        let mut bd = [0.0; 8];
        let mut bg = [0.0; 8];
        for (a, &(xa, ea)) in LOCAL_NODES.iter().enumerate() {
            let x = xa * (1.0 + ea * et) / (2.0 * hx);
            let z = ea * (1.0 + xa * xi) / (2.0 * hz);
            bd[2 * a] = x;
            bd[2 * a + 1] = -z;
            bg[2 * a] = z;
            bg[2 * a + 1] = x;
        }
        for i in 0..8 {
            for j in 0..8 {
                direct[8 * i + j] += we * (bd[i] * bd[j] + bg[i] * bg[j]);
            }
        }
    }
    let k = element_stiffness(hx, hz, &m);
    for i in 0..64 {
        assert!(
            (k[i] - direct[i]).abs() < 1e-12 * (1.0 + direct[i].abs()),
            "{i}: {} {}",
            k[i],
            direct[i]
        );
    }
}

/// A solver for an `nx × nz` box (free slip, or periodic in x with a
/// fixed base and top), its matrix assembled from a viscosity that
/// varies by `contrast` between elements, and factorised.
fn factorised_box(nx: usize, nz: usize, periodic: bool, contrast: f64) -> StokesSolver {
    let mesh = Mesh::uniform(nx, nz, [0.0, 2.0], [0.0, 1.0], periodic);
    let mut constraints = VelocityConstraints::free(&mesh);
    for j in 0..=nz {
        for i in 0..=nx {
            let node = mesh.node(i, j);
            if !periodic && (i == 0 || i == nx) {
                constraints.fixed[2 * node] = Some(0.0);
            }
            if j == 0 || j == nz {
                constraints.fixed[2 * node + 1] = Some(0.0);
                if periodic && j == 0 {
                    constraints.fixed[2 * node] = Some(0.0);
                }
            }
        }
    }
    let mut coeffs = ElementCoefficients::zeros(mesh.n_elements());
    for e in 0..mesh.n_elements() {
        let (hx, hz) = mesh.element_size(e);
        let eta = contrast.powf(((e * 7919) % 101) as f64 / 100.0);
        add_viscosity_moments(&mut coeffs.viscosity_moments[e], hx * hz * eta, 0.2, -0.1);
    }
    let mut solver = StokesSolver::new(&mesh, &constraints).expect("solver");
    solver.assemble(&mesh, &constraints, &coeffs);
    solver.factorise(&mut StokesStats::default()).expect("factor");
    solver
}

/// The grids the factorisation and the substitution are checked on
/// against faer: `(nx, nz, periodic, viscosity contrast)`: free slip,
/// periodic, a long box, contrasts to 1e6, and one too small to split.
const GRIDS: &[(usize, usize, bool, f64)] = &[
    (2, 1, false, 1.0),
    (8, 6, false, 1e3),
    (40, 24, false, 1e6),
    (32, 8, true, 1e2),
    (96, 12, false, 1.0),
];

/// `max |K (K₀⁻¹ b) − b|`: the residual of a solve with the solver's
/// factor, in its current matrix.
fn solve_residual(solver: &mut StokesSolver, b: &[f64]) -> f64 {
    let mut x = b.to_vec();
    solver.solve_with_factor(&mut x);
    let mut kx = vec![0.0; b.len()];
    solver.multiply(&x, &mut kx, &mut Vec::new());
    kx.iter().zip(b).fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
}

/// The entries of the solver's supernodal factor: each supernode's
/// lower-triangular diagonal block and the rows below it (not the
/// diagonal block's strict upper part, which neither factorisation uses).
fn factor_entries(solver: &StokesSolver) -> Vec<f64> {
    use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
    let SymbolicCholeskyRaw::Supernodal(sn) = solver.symbolic.raw() else {
        panic!("supernodal");
    };
    let mut out = Vec::new();
    for s in 0..sn.n_supernodes() {
        let substitution::Supernode { w, pattern, block, .. } = substitution::supernode(sn, &solver.l_values, s);
        let ld = w + pattern.len();
        for j in 0..w {
            out.extend_from_slice(&block[j * ld + j..(j + 1) * ld]);
        }
    }
    out
}

/// The two-part factorisation computes faer's factor: entry by entry to
/// round-off, on grids whose tree it splits (free slip, periodic, a long
/// box, contrasts to 1e6, one with supernodes wide enough for the
/// blocked kernels) and on one too small to, on one thread and on two.
#[test]
fn factorisation_matches_faer() {
    let pool = crate::threads::stepping_pool().expect("pool");
    for &(nx, nz, periodic, contrast) in GRIDS.iter().chain(&[(64, 64, false, 1e4)]) {
        let mut solver = factorised_box(nx, nz, periodic, contrast);
        // Two threads whatever the size (the default runs small factors on one).
        let f = solver.factorisation.as_mut().expect("supernodal");
        f.parallel_flops = 0.0;
        if nx * nz >= 64 {
            assert!(f.is_split(), "{nx}×{nz}: the tree was not split");
        }
        solver.factorise(&mut StokesStats::default()).expect("factor");
        let ours = factor_entries(&solver);
        solver.factorise_with_faer().expect("faer factorisation");
        let theirs = factor_entries(&solver);
        let scale = theirs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let d = ours.iter().zip(&theirs).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // measured: 1.1e-15 (2 × 1) to 3.0e-13 (40 × 24, contrast 1e6)
        // of the largest entry: the penalty makes the matrix stiff, and
        // the two sum the updates in different orders
        assert!(d <= 1e-12 * scale, "{nx}×{nz}: {d:e} of {scale:e}");
        // As accurate: the residual of a solve with either factor.
        let m = solver.n_equations;
        let b: Vec<f64> = (0..m).map(|i| ((i * 53) % 97) as f64 / 97.0 - 0.5).collect();
        let with_faer = solve_residual(&mut solver, &b);
        solver.factorise(&mut StokesStats::default()).expect("factor");
        let with_ours = solve_residual(&mut solver, &b);
        // measured: 0.5 to 1.15 × faer's
        assert!(
            with_ours <= 2.5 * with_faer,
            "{nx}×{nz}: residual {with_ours:e} against faer's {with_faer:e}"
        );
        // One thread gives the same factor to the bit.
        let f = solver.factorisation.as_mut().expect("supernodal");
        f.parallel_flops = f64::INFINITY;
        solver.factorise(&mut StokesStats::default()).expect("factor");
        assert!(ours == factor_entries(&solver), "{nx}×{nz}: one thread and two differ");
    }
    assert!(pool.current_num_threads() >= 1);
}

/// The two-part substitution solves the factorised system: its result
/// equals faer's sequential solve to round-off, on grids whose tree it
/// splits (free slip, periodic, a long box) and on one too small to.
#[test]
fn substitution_matches_faer_solve() {
    for &(nx, nz, periodic, contrast) in GRIDS {
        let mut solver = factorised_box(nx, nz, periodic, contrast);
        let split = solver.substitution.as_ref().expect("supernodal").is_split();
        if nx * nz >= 64 {
            assert!(split, "{nx}×{nz}: the tree was not split");
        }
        let m = solver.n_equations;
        let b: Vec<f64> = (0..m).map(|i| ((i * 37) % 101) as f64 / 101.0 - 0.3).collect();
        let mut ours = b.clone();
        solver.solve_with_factor(&mut ours);
        let mut theirs = b.clone();
        solver.solve_with_faer(&mut theirs);
        let scale = theirs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let diff = ours.iter().zip(&theirs).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        // measured: 3.2e-16 to 3.2e-15 of the largest component (the
        // most at 96 × 12)
        assert!(diff <= 1e-14 * scale, "{nx}×{nz}: {diff:e} of {scale:e}");
        // The forward half alone gives CG's stopping number
        // `bᵀ K⁻¹ b = ‖L⁻¹ P b‖²`, here against `bᵀ` faer's full solve.
        // measured: 0 to 1.05e-15 relative (the most at 40 × 24)
        let energy = solver.precondition_forward(&b, &mut vec![0.0; m]);
        let reference = dot(&b, &theirs);
        let rel = (energy - reference).abs() / reference.abs();
        assert!(
            rel <= 3e-15,
            "{nx}×{nz}: ‖L⁻¹Pb‖² {energy:e} against bᵀK⁻¹b {reference:e}"
        );
    }
}

/// The two-part product with the lower triangle is the matrix faer
/// factorised: `K (K⁻¹ b) = b`, on grids below and above the size from
/// which it uses two threads.
#[test]
fn product_inverts_the_solve() {
    for (nx, nz) in [(6, 4), (64, 48)] {
        let mut solver = factorised_box(nx, nz, false, 10.0);
        let parallel = solver.matrix_nnz() >= PARALLEL_PRODUCT_ENTRIES;
        assert_eq!(parallel, nx > 6, "{nx}×{nz}: {} entries", solver.matrix_nnz());
        let m = solver.n_equations;
        let b: Vec<f64> = (0..m).map(|i| ((i * 53) % 97) as f64 / 97.0 - 0.5).collect();
        let scale = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let diff = solve_residual(&mut solver, &b);
        // measured: 4.8e-12 at 6 × 4 and 2.0e-11 at 64 × 48 of the
        // largest entry of b (the penalty, 1e4 × the viscosity, makes
        // K stiff)
        assert!(diff <= 6e-11 * scale, "{nx}×{nz}: {diff:e}");
    }
}

/// A matrix that is not positive definite is refused, not factorised
/// (nor a panic), wherever the bad entry sits: a negative, an infinite
/// or a NaN diagonal entry in a narrow supernode (the scalar loops), in
/// a wide one (faer's blocked kernels) and in the root separator's.
#[test]
fn factorisation_refuses_what_is_not_positive_definite() {
    use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
    let mut solver = factorised_box(40, 24, false, 10.0);
    let SymbolicCholeskyRaw::Supernodal(sn) = solver.symbolic.raw() else {
        panic!("supernodal");
    };
    let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
    let width = |s: usize| (end[s] - begin[s]) as usize;
    let n_super = sn.n_supernodes();
    let narrow = (0..n_super)
        .find(|&s| width(s) < factorisation::DENSE_KERNEL_WIDTH)
        .expect("a narrow supernode");
    let wide = (0..n_super - 1)
        .find(|&s| width(s) >= factorisation::DENSE_KERNEL_WIDTH)
        .expect("a wide supernode");
    let root = n_super - 1;
    assert!(width(root) >= factorisation::DENSE_KERNEL_WIDTH);
    let columns: Vec<usize> = [narrow, wide, root].iter().map(|&s| begin[s] as usize).collect();
    let fwd: Vec<usize> = solver
        .symbolic
        .perm()
        .expect("ordering")
        .arrays()
        .0
        .iter()
        .map(|&i| i as usize)
        .collect();
    let good = solver.values.clone();
    for permuted in columns {
        let c = fwd[permuted];
        // The diagonal is the first entry of its column (rows ascending, r ≥ c).
        let k = solver.pattern.col_ptr()[c] as usize;
        assert_eq!(solver.pattern.row_idx()[k] as usize, c);
        for bad in [-1.0, f64::INFINITY, f64::NAN] {
            solver.values.clone_from(&good);
            solver.values[k] = bad * good[k].abs();
            let result = solver.factorise(&mut StokesStats::default());
            assert!(
                matches!(result, Err(StokesError::NotPositiveDefinite)),
                "column {permuted} set to {bad}: {result:?}"
            );
        }
    }
    solver.values.clone_from(&good);
    solver.factorise(&mut StokesStats::default()).expect("the good matrix");
}
