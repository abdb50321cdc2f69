//! Forward and back substitution with faer's supernodal Cholesky factor for
//! one right-hand side, the two halves of the elimination tree in parallel.
//!
//! # Why not faer's own solve
//!
//! A substitution reads every entry of `L` once and does two flops with
//! it: its floor is the factor's bytes at memory bandwidth, and one core
//! does not reach it. faer's `solve_in_place_with_conj` is sequential for
//! one right-hand side; on this project's 2-core machine it read the factor
//! at 15 GB/s at 128² (22 MB) and 8 GB/s at 256² (105 MB), once forward and
//! once back. The nested-dissection tree splits below its root separator
//! into two subtrees that share no column: their supernodes are
//! substituted on two threads, and only the root chain is sequential.
//!
//! # Storage (faer's supernodal layout)
//!
//! Supernode `s` holds the columns `c₀ … c₀+w−1` of `L` in the permuted
//! numbering. Its values are one column-major `(w + m) × w` block: the top
//! `w × w` part is the lower-triangular diagonal block `L₁₁`; the bottom
//! `m × w` part `L₂₁` has the rows `pattern[0 … m−1]`, ascending and all
//! beyond the supernode. `A = Pᵀ L Lᵀ P` with `(P b)[i] = b[fwd[i]]`.
//!
//! # The two passes
//!
//! `L y = P b`, supernodes in order: `y_s ← L₁₁⁻¹ y_s` column by column,
//! then `y[pattern] −= L₂₁ y_s` (accumulated in a dense temporary, then
//! scattered).
//!
//! `Lᵀ z = y`, supernodes in reverse: gather `g = z[pattern]`, then for
//! `j = w−1 … 0`: `z_j = (y_j − L₂₁[:, j]·g − Σ_{i>j} L₁₁[i, j] z_i) / L₁₁[j, j]`.
//!
//! Then `x = Pᵀ z`, i.e. `x[fwd[i]] = z[i]`.
//!
//! # The split
//!
//! The supernodes are numbered in a postorder of their elimination tree
//! (checked when the split is built), so a subtree is a contiguous range of
//! supernodes and of columns. From the root down the chain of only
//! children to the first supernode `b` with several children; those
//! children's subtrees are cut into two consecutive groups `A` and `B` of
//! about equal factor size, and the rest, `b` and the chain above it, is the
//! root part `R`. A column of `A` is an ancestor of no column of `B` and the
//! reverse, so forward, `A` and `B` write their own columns and the rows of
//! `R` only: each into its own buffer for `R`, added to `y_R` (A's, then
//! B's) before `R` is substituted. Back, `R` is substituted first; then `A`
//! and `B` read `z_R` and write their own columns. The partition and the
//! order of every sum are fixed by the factor's structure alone, so the
//! result does not depend on the number of threads or on scheduling.

use std::ops::Range;

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};

/// The two subtrees below the root chain and the root chain itself
/// (module doc, "The split"): supernodes `parts[0]` (`A`), `parts[1]`
/// (`B`, empty where no split was found) and `parts[2]` (`R`), and the
/// first columns of `B` and `R`. The numeric factorisation
/// ([`super::factorisation`]) splits its work the same way.
#[derive(Debug, Clone)]
pub(super) struct TreeSplit {
    pub(super) parts: [Range<usize>; 3],
    pub(super) col_b: usize,
    pub(super) col_r: usize,
}

impl TreeSplit {
    /// The split of a supernodal factor's elimination tree; everything in
    /// `R` (one sequential part) for a tree with fewer than 4 supernodes, a
    /// forest, or one not numbered in postorder.
    pub(super) fn new(sn: &SymbolicSupernodalCholesky<u32>) -> TreeSplit {
        let n_super = sn.n_supernodes();
        let sequential = TreeSplit {
            parts: [0..0, 0..0, 0..n_super],
            col_b: 0,
            col_r: 0,
        };
        if n_super < 4 {
            return sequential;
        }
        let n = sn.nrows();
        // Supernode of each column, parent of each supernode (the one
        // holding its first row below the diagonal block).
        let mut of_column = vec![0usize; n];
        for (s, (&b, &e)) in sn.supernode_begin().iter().zip(sn.supernode_end()).enumerate() {
            of_column[b as usize..e as usize].fill(s);
        }
        let parent: Vec<Option<usize>> = (0..n_super)
            .map(|s| supernode_pattern(sn, s).first().map(|&r| of_column[r as usize]))
            .collect();
        // Subtree sizes (supernodes) and factor entries; a postorder has
        // every parent after its children and every subtree contiguous.
        let mut size = vec![1usize; n_super];
        let mut entries: Vec<usize> = (0..n_super)
            .map(|s| {
                let v = sn.col_ptr_for_val();
                (v[s + 1] - v[s]) as usize
            })
            .collect();
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n_super];
        for s in 0..n_super {
            if let Some(p) = parent[s] {
                if p <= s {
                    return sequential;
                }
                size[p] += size[s];
                entries[p] += entries[s];
                children[p].push(s);
            }
        }
        let root = n_super - 1;
        if parent[root].is_some() || size[root] != n_super {
            return sequential; // a forest: no single root chain
        }
        let mut b = root;
        while children[b].len() == 1 {
            b = children[b][0];
        }
        let kids = &children[b];
        if kids.len() < 2 {
            return sequential;
        }
        // Children's subtrees, consecutive from the first supernode of b's subtree.
        let mut start = b + 1 - size[b];
        for &c in kids {
            if c + 1 - size[c] != start {
                return sequential;
            }
            start = c + 1;
        }
        if start != b {
            return sequential;
        }
        // Cut the children into two groups of about equal factor size.
        let total: usize = kids.iter().map(|&c| entries[c]).sum();
        // After the first child whose prefix reaches half (never the last).
        let mut acc = 0;
        let last = kids.len() - 1;
        let first_group = kids[..last]
            .iter()
            .position(|&c| {
                acc += entries[c];
                2 * acc >= total
            })
            .unwrap_or(last - 1);
        let cut = kids[first_group] + 1;
        // The chain above b has one child per supernode, so b's subtree
        // starts at supernode 0.
        debug_assert_eq!(b + 1, size[b]);
        let column = |s: usize| sn.supernode_begin()[s] as usize;
        TreeSplit {
            parts: [0..cut, cut..b, b..n_super],
            col_b: column(cut),
            col_r: column(b),
        }
    }

    /// Whether the tree was split in two parts (not: a small or forest tree, one part).
    #[cfg(test)]
    pub(super) fn is_split(&self) -> bool {
        !self.parts[0].is_empty() && !self.parts[1].is_empty()
    }
}

/// The split of one symbolic factorisation ([`TreeSplit`]) and the
/// substitution's work vectors.
#[derive(Debug, Clone)]
pub(super) struct Substitution {
    split: TreeSplit,
    /// Factors with fewer entries are substituted on one thread ([`PARALLEL_ENTRIES`]).
    pub(super) parallel_entries: usize,
    /// How far ahead of the supernode being read a pass prefetches the
    /// factor, in bytes (0: not at all; [`PREFETCH_AHEAD`]).
    pub(super) prefetch_ahead: usize,
    permuted: Vec<f64>,
    /// Per part: the dense temporary, and the updates of `A` or `B` to `R`'s rows.
    dense: [Vec<f64>; 3],
    to_root: [Vec<f64>; 2],
}

/// A supernode's first column, width, row pattern below its diagonal
/// block and values (`(w + m) × w`, column-major).
pub(super) struct Supernode<'a> {
    pub(super) c0: usize,
    pub(super) w: usize,
    pub(super) pattern: &'a [u32],
    pub(super) block: &'a [f64],
}

pub(super) fn supernode<'a>(sn: &'a SymbolicSupernodalCholesky<u32>, values: &'a [f64], s: usize) -> Supernode<'a> {
    let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
    let val = sn.col_ptr_for_val();
    Supernode {
        c0: begin[s] as usize,
        w: (end[s] - begin[s]) as usize,
        pattern: supernode_pattern(sn, s),
        block: &values[val[s] as usize..val[s + 1] as usize],
    }
}

/// The rows of supernode `s` below its diagonal block.
pub(super) fn supernode_pattern(sn: &SymbolicSupernodalCholesky<u32>, s: usize) -> &[u32] {
    let r0 = sn.col_ptr_for_row_idx()[s] as usize;
    &sn.row_idx()[r0..r0 + sn.nnz_per_super()[s] as usize]
}

impl Substitution {
    /// The split of a supernodal factor, or `None` for a simplicial one
    /// (which is solved by faer).
    pub(super) fn new(symbolic: &SymbolicCholesky<u32>) -> Option<Substitution> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return None;
        };
        Some(Substitution {
            split: TreeSplit::new(sn),
            parallel_entries: PARALLEL_ENTRIES,
            prefetch_ahead: if symbolic.len_val() >= PREFETCH_ENTRIES {
                PREFETCH_AHEAD
            } else {
                0
            },
            permuted: Vec::new(),
            dense: Default::default(),
            to_root: Default::default(),
        })
    }

    /// Whether the tree was split in two parts (not: a small or forest tree, solved on one thread).
    #[cfg(test)]
    pub(super) fn is_split(&self) -> bool {
        self.split.is_split()
    }

    /// `v ← A⁻¹ v` for `A = Pᵀ L Lᵀ P`, `values` the factor of `symbolic`
    /// (the factorisation this split was built for): [`Self::forward_in_place`]
    /// then [`Self::backward_into`].
    pub(super) fn solve_in_place(&mut self, symbolic: &SymbolicCholesky<u32>, values: &[f64], v: &mut [f64]) {
        self.forward_pass(symbolic, values, v);
        self.backward_into(symbolic, values, v);
    }

    /// The forward half of a solve, [`Self::forward_pass`]; returns `‖y‖²`,
    /// which is `bᵀ A⁻¹ b` (`A⁻¹ = Pᵀ L⁻ᵀ L⁻¹ P`, so
    /// `bᵀ A⁻¹ b = (L⁻¹ P b)ᵀ (L⁻¹ P b)`): the preconditioned residual norm
    /// CG stops on, known before the backward half is read.
    pub(super) fn forward_in_place(&mut self, symbolic: &SymbolicCholesky<u32>, values: &[f64], v: &[f64]) -> f64 {
        self.forward_pass(symbolic, values, v);
        dot(&self.permuted, &self.permuted)
    }

    /// `y = L⁻¹ P b` for `b = v`, kept in the work vector for
    /// [`Self::backward_into`].
    fn forward_pass(&mut self, symbolic: &SymbolicCholesky<u32>, values: &[f64], v: &[f64]) {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("a Substitution is built for supernodal factors only");
        };
        let n = v.len();
        let x = &mut self.permuted;
        x.resize(n, 0.0);
        match symbolic.perm() {
            Some(perm) => {
                for (xi, &f) in x.iter_mut().zip(perm.arrays().0) {
                    *xi = v[f as usize];
                }
            }
            None => x.copy_from_slice(v),
        }
        let [pa, pb, pr] = self.split.parts.clone();
        let (col_b, col_r, parallel_entries) = (self.split.col_b, self.split.col_r, self.parallel_entries);
        let ahead = self.prefetch_ahead;
        let [dense_a, dense_b, dense_r] = &mut self.dense;
        let [root_a, root_b] = &mut self.to_root;
        let n_root = n - col_r;
        let (xa, rest) = x.split_at_mut(col_b);
        let (xb, xr) = rest.split_at_mut(col_r - col_b);
        root_a.clear();
        root_a.resize(n_root, 0.0);
        root_b.clear();
        root_b.resize(n_root, 0.0);
        join(
            values.len() >= parallel_entries,
            || forward(sn, (values, ahead), pa, Own { x: xa, start: 0 }, root_a, col_r, dense_a),
            || {
                forward(
                    sn,
                    (values, ahead),
                    pb,
                    Own { x: xb, start: col_b },
                    root_b,
                    col_r,
                    dense_b,
                )
            },
        );
        for ((x, a), b) in xr.iter_mut().zip(root_a.iter()).zip(root_b.iter()) {
            *x -= a;
            *x -= b;
        }
        forward(
            sn,
            (values, ahead),
            pr,
            Own { x: xr, start: col_r },
            &mut [],
            n,
            dense_r,
        );
    }

    /// The backward half of a solve after [`Self::forward_in_place`]:
    /// `z = L⁻ᵀ y`, and `v = Pᵀ z`.
    pub(super) fn backward_into(&mut self, symbolic: &SymbolicCholesky<u32>, values: &[f64], v: &mut [f64]) {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("a Substitution is built for supernodal factors only");
        };
        let x = &mut self.permuted;
        let n = x.len();
        debug_assert_eq!(n, v.len(), "backward_into follows forward_in_place of the same size");
        let [pa, pb, pr] = self.split.parts.clone();
        let (col_b, col_r, parallel_entries) = (self.split.col_b, self.split.col_r, self.parallel_entries);
        let ahead = self.prefetch_ahead;
        let [dense_a, dense_b, dense_r] = &mut self.dense;
        let (xa, rest) = x.split_at_mut(col_b);
        let (xb, xr) = rest.split_at_mut(col_r - col_b);
        backward(sn, (values, ahead), pr, Own { x: xr, start: col_r }, &[], n, dense_r);
        let xr = &*xr;
        join(
            values.len() >= parallel_entries,
            || backward(sn, (values, ahead), pa, Own { x: xa, start: 0 }, xr, col_r, dense_a),
            || backward(sn, (values, ahead), pb, Own { x: xb, start: col_b }, xr, col_r, dense_b),
        );
        match symbolic.perm() {
            Some(perm) => {
                for (&xi, &f) in x.iter().zip(perm.arrays().0) {
                    v[f as usize] = xi;
                }
            }
            None => v.copy_from_slice(x),
        }
    }
}

/// Factors with fewer entries are substituted on one thread (the two
/// parts one after the other, the same sums in the same order): waking the
/// second thread pays from a few hundred thousand entries (two threads
/// took 0.6× one thread's time at 128², 2.8 M entries, and about the same
/// at 32², 60 k). `vepic bench --timing` prints the solve's time per
/// resolution.
const PARALLEL_ENTRIES: usize = 250_000;

/// How far ahead the passes prefetch the factor (bytes), and from what
/// factor size. A pass streams the factor once, supernode after supernode
/// in storage order (backwards for the back substitution), but one core
/// read it at 8–9 GB/s at 256² against the 24–25 GB/s that two copying
/// threads move: the hardware prefetcher stops at each 4 KiB boundary and
/// keeps too few lines in flight. Asking for the factor this far ahead
/// (one `prefetcht0` per 64-byte line, each line once) cut a 256²
/// substitution by a quarter, with the gain largest between 64 and
/// 256 KiB ahead. A factor that stays in the cache between passes (128²,
/// 22 MB) gains nothing and pays the instructions, so only factors beyond
/// 64 MB, which no cache here holds, are prefetched. `vepic bench --timing
/// --resolutions 128,256` prints the step's solve time at both sizes.
const PREFETCH_AHEAD: usize = 64 << 10;
const PREFETCH_ENTRIES: usize = 8 << 20;

/// The byte offset of `part` in `whole` (a subslice of it).
fn byte_offset(whole: &[f64], part: &[f64]) -> usize {
    part.as_ptr() as usize - whole.as_ptr() as usize
}

/// Runs `a` and `b`, on two threads when `parallel`.
fn join(parallel: bool, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
    if parallel {
        rayon::join(a, b);
    } else {
        a();
        b();
    }
}

/// The entries a part owns of a vector: `x[i]` is entry `start + i` (here
/// the columns a part substitutes; in [`super::factorisation`] the factor
/// values a part factorises).
pub(super) struct Own<'a> {
    pub(super) x: &'a mut [f64],
    pub(super) start: usize,
}

/// Forward substitution over the supernodes `range`, whose columns are
/// `own`'s; updates to rows from `root_start` on go to `root` (indexed from
/// `root_start`), all others to `own`.
fn forward(
    sn: &SymbolicSupernodalCholesky<u32>,
    (values, ahead): (&[f64], usize),
    range: Range<usize>,
    own: Own<'_>,
    root: &mut [f64],
    root_start: usize,
    t: &mut Vec<f64>,
) {
    let Own { x, start } = own;
    let mut prefetched = 0; // bytes of `values` asked for so far
    for s in range {
        let Supernode { c0, w, pattern, block } = supernode(sn, values, s);
        let (m, ld) = (pattern.len(), w + pattern.len());
        if ahead > 0 {
            // The supernodes lie in `values` in the order this pass reads them.
            let end = byte_offset(values, block) + 8 * block.len();
            let to = (end + ahead).min(8 * values.len());
            crate::memory::prefetch(values, prefetched.max(end)..to);
            prefetched = prefetched.max(to);
        }
        t.clear();
        t.resize(m, 0.0);
        let xs = &mut x[c0 - start..c0 - start + w];
        for j in 0..w {
            let col = &block[j * ld..j * ld + w];
            let xj = xs[j] / col[j];
            xs[j] = xj;
            for (xi, &l) in xs[j + 1..].iter_mut().zip(&col[j + 1..]) {
                *xi -= l * xj;
            }
        }
        // t = L₂₁ y_s, four columns at a time: one pass over t per four
        // columns of L₂₁ instead of one per column.
        let below = |j: usize| &block[j * ld + w..(j + 1) * ld];
        let mut j = 0;
        while j + 4 <= w {
            let (x0, x1, x2, x3) = (xs[j], xs[j + 1], xs[j + 2], xs[j + 3]);
            let columns = below(j).iter().zip(below(j + 1)).zip(below(j + 2)).zip(below(j + 3));
            for (ti, (((&l0, &l1), &l2), &l3)) in t.iter_mut().zip(columns) {
                *ti += (l0 * x0 + l1 * x1) + (l2 * x2 + l3 * x3);
            }
            j += 4;
        }
        for (k, &xk) in xs.iter().enumerate().skip(j) {
            for (ti, &l) in t.iter_mut().zip(below(k)) {
                *ti += l * xk;
            }
        }
        let split = pattern.partition_point(|&p| (p as usize) < root_start);
        for (&p, &ti) in pattern[..split].iter().zip(&t[..split]) {
            x[p as usize - start] -= ti;
        }
        for (&p, &ti) in pattern[split..].iter().zip(&t[split..]) {
            root[p as usize - root_start] += ti;
        }
    }
}

/// Back substitution over the supernodes `range` in reverse, whose columns
/// are `own`'s; rows from `root_start` on are read from `root`.
fn backward(
    sn: &SymbolicSupernodalCholesky<u32>,
    (values, ahead): (&[f64], usize),
    range: Range<usize>,
    own: Own<'_>,
    root: &[f64],
    root_start: usize,
    g: &mut Vec<f64>,
) {
    let Own { x, start } = own;
    let mut prefetched = usize::MAX; // bytes of `values` from here on asked for
    for s in range.rev() {
        let Supernode { c0, w, pattern, block } = supernode(sn, values, s);
        if ahead > 0 {
            // Backwards through `values`, as this pass reads the supernodes.
            let begin = byte_offset(values, block);
            let from = begin.saturating_sub(ahead);
            crate::memory::prefetch(values, from..prefetched.min(begin));
            prefetched = prefetched.min(from);
        }
        let ld = w + pattern.len();
        let split = pattern.partition_point(|&p| (p as usize) < root_start);
        g.clear();
        g.extend(pattern[..split].iter().map(|&p| x[p as usize - start]));
        g.extend(pattern[split..].iter().map(|&p| root[p as usize - root_start]));
        // d_j = L₂₁[:, j] · g for every column first (they do not depend on
        // z_s), four columns at a time: one pass over g per four columns.
        let m = g.len();
        g.resize(m + w, 0.0);
        let (g, d) = g.split_at_mut(m);
        let below = |j: usize| &block[j * ld + w..(j + 1) * ld];
        let mut j = 0;
        while j + 4 <= w {
            let sums = dot4([below(j), below(j + 1), below(j + 2), below(j + 3)], g);
            d[j..j + 4].copy_from_slice(&sums);
            j += 4;
        }
        for (k, dk) in d.iter_mut().enumerate().skip(j) {
            *dk = dot(below(k), g);
        }
        let c = c0 - start;
        for j in (0..w).rev() {
            let col = &block[j * ld..j * ld + w];
            let mut sum = x[c + j] - d[j];
            for (i, &l) in col[j + 1..].iter().enumerate() {
                sum -= l * x[c + j + 1 + i];
            }
            x[c + j] = sum / col[j];
        }
    }
}

/// The four dot products `a[k] · b`, two partial sums each, in one pass over `b`.
#[inline]
fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    let n = b.len();
    let pairs = n / 2 * 2;
    let mut s = [[0.0; 2]; 4];
    for i in (0..pairs).step_by(2) {
        let (b0, b1) = (b[i], b[i + 1]);
        for k in 0..4 {
            s[k][0] += a[k][i] * b0;
            s[k][1] += a[k][i + 1] * b1;
        }
    }
    let mut out = [0.0; 4];
    for k in 0..4 {
        out[k] = s[k][0] + s[k][1];
        if pairs < n {
            out[k] += a[k][pairs] * b[pairs];
        }
    }
    out
}

/// `a · b` with four partial sums, so that the loop vectorises.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    let mut s = [0.0; 4];
    for (x, y) in ac.zip(bc) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}
