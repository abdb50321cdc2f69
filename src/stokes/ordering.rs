//! The symbolic stage, once per mesh topology and constraint pattern:
//! the equation numbering, the sparsity pattern and the assembly's gather,
//! the nested-dissection ordering and the symbolic factorisation.

use faer::dyn_stack::{MemBuffer, StackReq};
use faer::sparse::SymbolicSparseColMat;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Par, Side};

use super::assembly::kept_entries;
use super::element::divergence_operator;
use super::factorisation::Factorisation;
use super::reuse::{CgBuffers, MIN_CG_BUDGET};
use super::substitution::Substitution;
use super::{SKIP, SolverWork, StokesError, StokesSettings, StokesSolver, VelocityConstraints};
use crate::mesh::Mesh;

impl StokesSolver {
    /// Numbers the free velocity components, builds the sparsity pattern and
    /// the assembly's gather, and computes the symbolic factorisation
    /// (nested-dissection ordering) once.
    pub fn new(mesh: &Mesh, constraints: &VelocityConstraints) -> Result<Self, StokesError> {
        let (equation, n_equations) = number_equations(mesh, constraints)?;
        let element_eqs = element_equations(mesh, &equation);
        let (col_ptr, row_idx) = lower_pattern(&element_eqs, n_equations);
        let kept_per_element = element_eqs.iter().map(|q| kept_entries(q).count()).max().unwrap_or(0);
        let (gather_start, gather) = assembly_gather(&element_eqs, kept_per_element, &col_ptr, &row_idx)?;
        let nnz = row_idx.len();
        let pattern = SymbolicSparseColMat::new_checked(n_equations, n_equations, col_ptr, None, row_idx);
        let symbolic = symbolic_factorisation(mesh, &equation, &pattern)?;
        // faer's own factorisation and solve (the fallback where
        // `Factorisation::new` declines, and the tests' reference) run
        // sequentially: its parallel factorisation only splits the small
        // dense kernels of one supernode, which is slower than one thread
        // on these grids. The supernodal factor is factorised and
        // substituted on two threads by `factorisation` and
        // `substitution` instead, split along the elimination tree.
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, par),
        ]);
        let workspace = MemBuffer::try_new(req).map_err(|_| StokesError::OutOfMemory)?;
        let l_values = vec![0.0; symbolic.len_val()];
        crate::memory::advise_huge_pages(&l_values);
        let substitution = Substitution::new(&symbolic);
        let mut solver = StokesSolver {
            equation,
            n_equations,
            pattern,
            gather_start,
            gather,
            element_eqs,
            symbolic,
            values: vec![0.0; nnz],
            l_values,
            workspace,
            par,
            settings: StokesSettings::default(),
            rate_reference: 0.0,
            kept_per_element,
            element_entries: Vec::new(),
            element_rhs: Vec::new(),
            factored_values: Vec::new(),
            skip_reuse: 0,
            failures: 0,
            served: 0,
            energy_reference: 0.0,
            reuse_budget: MIN_CG_BUDGET,
            cg: CgBuffers::default(),
            substitution,
            factorisation: None,
            work: SolverWork::default(),
        };
        solver.factorisation = Factorisation::new(&solver.symbolic, &solver.pattern, solver.factor_flops());
        solver.reuse_budget = solver.reuse_budget();
        Ok(solver)
    }

    /// Whether adding a constant to every element pressure leaves the
    /// momentum equations unchanged, so that nothing fixes the pressure's
    /// level but its start: the discrete gradient of a constant,
    /// `G·1 = Σ_e A_e b_e` over the free velocity equations, vanishes. That
    /// is so where every boundary node's normal velocity is prescribed
    /// (closed walls, periodic sides): inside, the four elements around a
    /// node cancel. (The bulk law of a compressible element fixes the level
    /// too; the caller checks the compliances.)
    pub fn constant_pressure_is_free(&self, mesh: &Mesh) -> bool {
        let mut gradient = vec![0.0; self.n_equations];
        let mut scale: f64 = 0.0;
        for (e, eqs) in self.element_eqs.iter().enumerate() {
            let (hx, hz) = mesh.element_size(e);
            for (&q, b) in eqs.iter().zip(divergence_operator(hx, hz)) {
                scale = scale.max((hx * hz * b).abs());
                if q != SKIP {
                    gradient[q as usize] += hx * hz * b;
                }
            }
        }
        gradient.iter().all(|g| g.abs() <= 1e-10 * scale)
    }

    pub fn n_equations(&self) -> usize {
        self.n_equations
    }
    /// Non-zeros of the lower triangle of the velocity matrix.
    pub fn matrix_nnz(&self) -> usize {
        self.values.len()
    }
    /// Non-zeros of the Cholesky factor.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Floating-point operations of one numeric factorisation, `Σ_j c_j²`
    /// over the column counts `c_j` of the factor (the cost-model floor).
    pub fn factor_flops(&self) -> f64 {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => s.col_ptr().windows(2).map(|w| ((w[1] - w[0]) as f64).powi(2)).sum(),
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let rows = s.col_ptr_for_row_idx();
                (0..s.n_supernodes())
                    .map(|k| {
                        let ncols = (end[k] - begin[k]) as f64;
                        let below = (rows[k + 1] - rows[k]) as f64;
                        // column j (0-based in the supernode) has ncols − j + below entries
                        (0..ncols as usize)
                            .map(|j| (ncols - j as f64 + below).powi(2))
                            .sum::<f64>()
                    })
                    .sum()
            }
        }
    }
}

/// The equation number of each (node, component), `SKIP` where the
/// component is fixed; periodic copies share their original's. Returns the
/// numbering and the number of equations.
fn number_equations(mesh: &Mesh, constraints: &VelocityConstraints) -> Result<(Vec<u32>, usize), StokesError> {
    let n_nodes = mesh.n_nodes();
    let mut equation = vec![SKIP; 2 * n_nodes];
    let mut n_eq = 0u32;
    for n in 0..n_nodes {
        let k = mesh.periodic_node(n);
        if k != n {
            continue; // numbered with its periodic original
        }
        for c in 0..2 {
            if constraints.fixed[2 * n + c].is_none() {
                equation[2 * n + c] = n_eq;
                n_eq += 1;
            }
        }
    }
    // Periodic copies share their original's equations.
    for n in 0..n_nodes {
        let k = mesh.periodic_node(n);
        if k != n {
            equation[2 * n] = equation[2 * k];
            equation[2 * n + 1] = equation[2 * k + 1];
        }
    }
    let n_equations = n_eq as usize;
    if n_equations == 0 {
        return Err(StokesError::NoUnknowns);
    }
    Ok((equation, n_equations))
}

/// For each element, the equations of its eight local velocity components.
fn element_equations(mesh: &Mesh, equation: &[u32]) -> Vec<[u32; 8]> {
    let n_el = mesh.n_elements();
    (0..n_el)
        .map(|e| {
            let nodes = mesh.element_nodes(e);
            let mut q = [SKIP; 8];
            for a in 0..4 {
                q[2 * a] = equation[2 * nodes[a]];
                q[2 * a + 1] = equation[2 * nodes[a] + 1];
            }
            q
        })
        .collect()
}

/// The lower triangle's CSC pattern `(col_ptr, row_idx)`: the pairs of
/// equations that share an element, rows sorted within each column.
fn lower_pattern(element_eqs: &[[u32; 8]], n_equations: usize) -> (Vec<u32>, Vec<u32>) {
    let mut cols: Vec<Vec<u32>> = vec![Vec::with_capacity(18); n_equations];
    for q in element_eqs {
        for &r in q {
            if r == SKIP {
                continue;
            }
            for &c in q {
                if c != SKIP && r >= c {
                    cols[c as usize].push(r);
                }
            }
        }
    }
    let mut col_ptr = Vec::with_capacity(n_equations + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0u32);
    for col in cols.iter_mut() {
        col.sort_unstable();
        col.dedup();
        row_idx.extend_from_slice(col);
        col_ptr.push(row_idx.len() as u32);
    }
    (col_ptr, row_idx)
}

/// The assembly as a gather ([`StokesSolver`]'s `gather_start`, `gather`):
/// for each matrix entry, the kept element-matrix entries
/// ([`kept_entries`]) that add up to it.
fn assembly_gather(
    element_eqs: &[[u32; 8]],
    kept_per_element: usize,
    col_ptr: &[u32],
    row_idx: &[u32],
) -> Result<(Vec<u32>, Vec<u32>), StokesError> {
    let n_el = element_eqs.len();
    let position = |r: u32, c: u32| -> u32 {
        let (r, c) = if r >= c { (r, c) } else { (c, r) };
        let start = col_ptr[c as usize] as usize;
        let end = col_ptr[c as usize + 1] as usize;
        let k = row_idx[start..end].binary_search(&r).expect("entry in pattern");
        (start + k) as u32
    };
    // Each element's kept entries and the matrix entry each adds to.
    let mut scatter = vec![SKIP; n_el * kept_per_element];
    for (q, s) in element_eqs
        .iter()
        .zip(scatter.chunks_exact_mut(kept_per_element.max(1)))
    {
        for (slot, flat) in kept_entries(q).enumerate() {
            s[slot] = position(q[flat / 8], q[flat % 8]);
        }
    }
    let nnz = row_idx.len();
    // The scatter inverted: for each matrix entry, the element-matrix
    // entries that add up to it, in element order and within an element
    // in the order `8 i + j` (the order of the serial scatter, so the
    // sums are the same to the bit).
    let mut gather_start = vec![0u32; nnz + 1];
    for &pos in &scatter {
        if pos != SKIP {
            gather_start[pos as usize + 1] += 1;
        }
    }
    for k in 0..nnz {
        gather_start[k + 1] += gather_start[k];
    }
    let mut next = gather_start.clone();
    let mut gather = vec![0u32; gather_start[nnz] as usize];
    for (flat, &pos) in scatter.iter().enumerate() {
        if pos != SKIP {
            gather[next[pos as usize] as usize] = u32::try_from(flat).map_err(|_| {
                StokesError::Factorisation("the assembly would keep more than 2³² element-matrix entries".into())
            })?;
            next[pos as usize] += 1;
        }
    }
    Ok((gather_start, gather))
}

/// The symbolic Cholesky factorisation of `pattern` in the nested-dissection
/// order of the node grid.
fn symbolic_factorisation(
    mesh: &Mesh,
    equation: &[u32],
    pattern: &SymbolicSparseColMat<u32>,
) -> Result<SymbolicCholesky<u32>, StokesError> {
    let n_equations = pattern.nrows();
    let (fwd, inv) = nested_dissection(mesh, equation, n_equations);
    let perm = faer::perm::PermRef::new_checked(&fwd, &inv, n_equations);
    factorize_symbolic_cholesky(
        pattern.as_ref(),
        Side::Lower,
        SymmetricOrdering::Custom(perm),
        // Always supernodal: faer picks the simplicial (column by
        // column) factorisation below a flop-per-entry ratio that the
        // grids up to 32² fall under, where the supernodal one
        // factorises about twice as fast; from 64² up faer chooses it
        // itself. Larger relaxed supernodes (more explicit zeros for
        // denser blocks) are no faster at any size. `vepic bench
        // --timing --resolutions 16,32,64` prints the factorisation's
        // time per resolution.
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        },
    )
    .map_err(|e| StokesError::Factorisation(format!("{e:?}")))
}

/// Geometric nested dissection of the node grid (George 1973): split the
/// longer side of a node box at its middle node line, order the two halves
/// recursively, then the separator. On a 2-D grid of `n` nodes this gives
/// `O(n log n)` fill and `O(n^1.5)` factorisation flops, the optimum for
/// direct solvers, and measured here it beats AMD (see the README's
/// performance section). With periodic x, node column 0 (which touches
/// both ends) is the first separator. Returns `(fwd, inv)` over equations:
/// `fwd[new] = old`.
fn nested_dissection(mesh: &Mesh, equation: &[u32], n_equations: usize) -> (Vec<u32>, Vec<u32>) {
    fn split(i0: usize, i1: usize, j0: usize, j1: usize, out: &mut Vec<(usize, usize)>) {
        let (w, h) = (i1 - i0, j1 - j0);
        if w == 0 || h == 0 {
            return;
        }
        if w * h <= 16 {
            for j in j0..j1 {
                for i in i0..i1 {
                    out.push((i, j));
                }
            }
            return;
        }
        if w >= h {
            let m = i0 + w / 2;
            split(i0, m, j0, j1, out);
            split(m + 1, i1, j0, j1, out);
            for j in j0..j1 {
                out.push((m, j));
            }
        } else {
            let m = j0 + h / 2;
            split(i0, i1, j0, m, out);
            split(i0, i1, m + 1, j1, out);
            for i in i0..i1 {
                out.push((i, m));
            }
        }
    }
    let mut order = Vec::with_capacity(mesh.n_nodes());
    if mesh.periodic_x {
        split(1, mesh.nx, 0, mesh.nz + 1, &mut order);
        for j in 0..=mesh.nz {
            order.push((0, j));
        }
    } else {
        split(0, mesh.nx + 1, 0, mesh.nz + 1, &mut order);
    }
    let mut fwd = Vec::with_capacity(n_equations);
    for (i, j) in order {
        let n = mesh.node(i, j);
        for c in 0..2 {
            let q = equation[2 * n + c];
            if q != SKIP {
                fwd.push(q);
            }
        }
    }
    debug_assert_eq!(fwd.len(), n_equations);
    let mut inv = vec![0u32; n_equations];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old as usize] = new as u32;
    }
    (fwd, inv)
}
