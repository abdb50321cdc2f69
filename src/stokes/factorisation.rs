//! Numeric supernodal Cholesky factorisation into faer's storage, the two
//! halves of the elimination tree on two threads.
//!
//! # Why not faer's own
//!
//! faer's supernodal factorisation is left-looking and sequential over the
//! supernodes: its `Par` only splits the dense kernels of one supernode,
//! which on a 2-D grid are small (the largest front of a 128² mesh is a few
//! hundred rows), too small for two threads to pay. The nested-dissection tree, though, splits below its root
//! chain into two subtrees that share no column ([`TreeSplit`]): they are
//! factorised on two threads, and only the root chain is sequential.
//!
//! # The algorithm (right-looking, supernode by supernode)
//!
//! The matrix `P A Pᵀ` is first loaded into the factor's storage (its
//! lower-triangle entries, each to its precomputed position; every other
//! entry zero). Then, supernodes in postorder, for supernode `s` with
//! columns `c₀ … c₀+w−1` and the rows `pattern` below them, its block holds
//! `A` minus every update from its descendants, and
//!
//! ```text
//!   [ F₁₁ ]    F₁₁ = L₁₁ L₁₁ᵀ         (dense Cholesky, w × w)
//!   [ F₂₁ ]    L₂₁ = F₂₁ L₁₁⁻ᵀ        (triangular solve, m × w)
//!              U   = L₂₁ L₂₁ᵀ         (its update, m × m, lower)
//! ```
//!
//! and `U` is subtracted from the ancestors: its column `j` belongs to
//! column `pattern[j]` of the supernode `t` holding it, and its rows
//! `pattern[i]`, `i ≥ j`, are rows of `t` (the supernodal structure holds
//! every row of a descendant's pattern below the column it updates). This
//! is the same factor as faer's, `P A Pᵀ = L Lᵀ`, in the same storage;
//! only the order of the updates' sums differs (a round-off difference).
//!
//! # Two threads, one result
//!
//! The subtrees `A` and `B` update their own supernodes and those of the
//! root chain `R` only. `A` subtracts its updates to `R` from `R`'s blocks,
//! `B` into a buffer of the same shape, which is added to them before `R`
//! is factorised, on one thread or two alike: the result does not depend on
//! the number of threads or on scheduling.

use std::ops::Range;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::triangular::{BlockStructure, matmul};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::sparse::SymbolicSparseColMat;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use faer::{Accum, MatMut, MatRef, Par};

use super::StokesError;
use super::substitution::{Own, TreeSplit, supernode_pattern};

/// The factorisation's precomputed maps and its work buffers, for one
/// symbolic factorisation and one matrix pattern ([`Factorisation::new`]).
pub(super) struct Factorisation {
    /// Position in the factor's values of each lower-triangle matrix entry
    /// (the solver's CSC order, original numbering).
    load: Vec<u32>,
    /// Supernode of each permuted column.
    of_column: Vec<u32>,
    split: TreeSplit,
    /// Factorisations of fewer flops run on one thread ([`PARALLEL_FLOPS`]).
    pub(super) parallel_flops: f64,
    flops: f64,
    /// `B`'s updates to the root chain's blocks.
    root_updates: Vec<f64>,
    /// One per thread: `A` (and `R`), `B`.
    work: [Work; 2],
}

/// One thread's buffers: the update matrix, the relative row positions of
/// one target supernode, and the dense Cholesky's scratch.
struct Work {
    update: Vec<f64>,
    relative: Vec<usize>,
    stack: MemBuffer,
}

/// Supernodes at least this wide (and updates at least this wide and
/// tall) go to faer's blocked dense kernels, narrower ones to the plain
/// loops below, whose call costs nothing. Measured (two threads, 128²,
/// best of five): 2: 13.6, 4: 11.4, 8: 12.3, 16: 15.3, 32: 23.1 ms.
pub(super) const DENSE_KERNEL_WIDTH: usize = 4;

/// Factorisations of fewer flops run the two subtrees one after the other
/// (the same sums in the same order). The smallest grid measured, 32²
/// (5 MFLOP), already gains from the second thread: 0.39–0.47 against
/// 0.46–0.55 ms, best of five in three runs; at 16² (0.6 MFLOP) it does
/// not: 0.076–0.113 against 0.074–0.108 ms in three runs.
const PARALLEL_FLOPS: f64 = 2e6;

impl Factorisation {
    /// Whether the tree was split in two parts (a test's check).
    #[cfg(test)]
    pub(super) fn is_split(&self) -> bool {
        self.split.is_split()
    }

    /// The maps for `symbolic`, the factorisation of the lower-triangle
    /// pattern `pattern`; `None` for a simplicial factorisation or a factor
    /// whose values cannot be indexed by `u32`.
    pub(super) fn new(
        symbolic: &SymbolicCholesky<u32>,
        pattern: &SymbolicSparseColMat<u32>,
        flops: f64,
    ) -> Option<Factorisation> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return None;
        };
        if sn.len_val() >= u32::MAX as usize {
            return None;
        }
        let n = sn.nrows();
        let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
        let mut of_column = vec![0u32; n];
        let mut widest = 1;
        for (s, (&b, &e)) in begin.iter().zip(end).enumerate() {
            of_column[b as usize..e as usize].fill(s as u32);
            widest = widest.max((e - b) as usize);
        }
        let inverse = |i: usize| symbolic.perm().map_or(i, |p| p.arrays().1[i] as usize);
        let val = sn.col_ptr_for_val();
        let mut load = Vec::with_capacity(pattern.row_idx().len());
        for c in 0..n {
            for r in pattern.row_idx_of_col(c) {
                let (pr, pc) = (inverse(r), inverse(c));
                let (pr, pc) = if pr >= pc { (pr, pc) } else { (pc, pr) };
                let t = of_column[pc] as usize;
                let (tb, te) = (begin[t] as usize, end[t] as usize);
                let rows = supernode_pattern(sn, t);
                let row = if pr < te {
                    pr - tb
                } else {
                    (te - tb) + rows.binary_search(&(pr as u32)).ok()?
                };
                let ld = (te - tb) + rows.len();
                load.push(val[t] as u32 + ((pc - tb) * ld + row) as u32);
            }
        }
        let work = || Work {
            update: Vec::new(),
            relative: Vec::new(),
            stack: MemBuffer::new(cholesky_in_place_scratch::<f64>(widest, Par::Seq, Default::default())),
        };
        Some(Factorisation {
            load,
            of_column,
            split: TreeSplit::new(sn),
            parallel_flops: PARALLEL_FLOPS,
            flops,
            root_updates: Vec::new(),
            work: [work(), work()],
        })
    }

    /// `values_l ← L` with `P A Pᵀ = L Lᵀ`, `A` the matrix of lower-triangle
    /// `values` on the pattern and `symbolic` this was built for.
    pub(super) fn factorise(
        &mut self,
        symbolic: &SymbolicCholesky<u32>,
        values: &[f64],
        values_l: &mut [f64],
    ) -> Result<(), StokesError> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("a Factorisation is built for supernodal factors only");
        };
        values_l.fill(0.0);
        for (&a, &p) in values.iter().zip(&self.load) {
            values_l[p as usize] = a;
        }
        let val = sn.col_ptr_for_val();
        let [pa, pb, pr] = self.split.parts.clone();
        let (val_b, val_r) = (val[pb.start] as usize, val[pr.start] as usize);
        let (la, rest) = values_l.split_at_mut(val_b);
        let (lb, lr) = rest.split_at_mut(val_r - val_b);
        // (No second part, as in a tree too small or a forest: no buffer.)
        self.root_updates.clear();
        if !pb.is_empty() {
            self.root_updates.resize(lr.len(), 0.0);
        }
        let [work_a, work_b] = &mut self.work;
        let of_column = &self.of_column;
        let root_updates = &mut self.root_updates;
        let part_a = || {
            let r = factor_part(sn, of_column, pa, Own { x: la, start: 0 }, lr, val_r, work_a);
            clean_upper_state();
            r
        };
        let part_b = || {
            let r = factor_part(
                sn,
                of_column,
                pb,
                Own { x: lb, start: val_b },
                root_updates,
                val_r,
                work_b,
            );
            clean_upper_state();
            r
        };
        let (a, b) = if self.flops >= self.parallel_flops {
            rayon::join(part_a, part_b)
        } else {
            (part_a(), part_b())
        };
        a?;
        b?;
        // `B` subtracted its updates from the buffer's zeros: added, they are subtracted.
        for (l, u) in lr.iter_mut().zip(self.root_updates.iter()) {
            *l += u;
        }
        let n_values = values_l.len();
        let lr = &mut values_l[val_r..];
        let r = factor_part(
            sn,
            of_column,
            pr,
            Own { x: lr, start: val_r },
            &mut [],
            n_values,
            work_a,
        );
        clean_upper_state();
        r
    }
}

/// Factorises the supernodes `range` in order, whose values are `own`'s:
/// updates to supernodes beyond the range are subtracted from `root` (the
/// values from position `root_start` on), all others from `own`.
fn factor_part(
    sn: &SymbolicSupernodalCholesky<u32>,
    of_column: &[u32],
    range: Range<usize>,
    block: Own<'_>,
    root: &mut [f64],
    root_start: usize,
    work: &mut Work,
) -> Result<(), StokesError> {
    let Own { x: own, start } = block;
    let (begin, end, val) = (sn.supernode_begin(), sn.supernode_end(), sn.col_ptr_for_val());
    let Work {
        update,
        relative,
        stack,
    } = work;
    for s in range.clone() {
        let (v0, v1) = (val[s] as usize - start, val[s + 1] as usize - start);
        let (head, tail) = own.split_at_mut(v1);
        let panel = &mut head[v0..];
        let pattern = supernode_pattern(sn, s);
        let (w, m) = ((end[s] - begin[s]) as usize, pattern.len());
        let ld = w + m;
        factor_panel(panel, w, ld, stack).map_err(|_| StokesError::NotPositiveDefinite)?;
        if m == 0 {
            continue;
        }
        // U = L₂₁ L₂₁ᵀ, lower triangle, column-major m × m.
        update.clear();
        update.resize(m * m, 0.0);
        outer_product(panel, w, ld, m, update);
        // Subtract U from the supernodes that hold its columns.
        let mut j = 0;
        while j < m {
            let t = of_column[pattern[j] as usize] as usize;
            let (tb, te) = (begin[t] as usize, end[t] as usize);
            let j_end = j + pattern[j..].partition_point(|&p| (p as usize) < te);
            let rows = supernode_pattern(sn, t);
            let wt = te - tb;
            let ldt = wt + rows.len();
            relative.clear();
            let mut k = 0;
            for &r in &pattern[j..] {
                let r = r as usize;
                if r < te {
                    relative.push(r - tb);
                } else {
                    while (rows[k] as usize) < r {
                        k += 1;
                    }
                    debug_assert_eq!(rows[k] as usize, r, "a descendant's row missing from its ancestor");
                    relative.push(wt + k);
                }
            }
            let target: &mut [f64] = if t < range.end {
                &mut tail[val[t] as usize - start - v1..]
            } else {
                &mut root[val[t] as usize - root_start..]
            };
            for jj in j..j_end {
                let column = &mut target[(pattern[jj] as usize - tb) * ldt..][..ldt];
                let u = &update[jj * m..(jj + 1) * m];
                for (&r, &x) in relative[jj - j..].iter().zip(&u[jj..]) {
                    column[r] -= x;
                }
            }
            j = j_end;
        }
    }
    Ok(())
}

/// `[F₁₁; F₂₁] ← [L₁₁; L₂₁]` in place (the panel of one supernode, `ld × w`
/// column-major, `ld = w + m`): the dense Cholesky of the top and the
/// triangular solve of the bottom. Narrow panels column by column
/// (right-looking: column `j` scaled, then subtracted from the columns
/// after it), wide ones with faer's blocked kernels.
fn factor_panel(panel: &mut [f64], w: usize, ld: usize, stack: &mut MemBuffer) -> Result<(), ()> {
    if w >= DENSE_KERNEL_WIDTH {
        let l = MatMut::from_column_major_slice_mut(&mut panel[..ld * w], ld, w);
        let (mut top, bottom) = l.split_at_row_mut(w);
        cholesky_in_place(
            top.as_mut(),
            Default::default(),
            Par::Seq,
            MemStack::new(stack),
            Default::default(),
        )
        .map_err(|_| ())?;
        solve_lower_triangular_in_place(top.as_ref(), bottom.transpose_mut(), Par::Seq);
        return Ok(());
    }
    for j in 0..w {
        let (left, right) = panel.split_at_mut((j + 1) * ld);
        let column = &mut left[j * ld..];
        let d = column[j];
        // Not positive, NaN or infinite (as faer's kernels refuse it).
        if !(d > 0.0 && d.is_finite()) {
            return Err(());
        }
        let diagonal = d.sqrt();
        column[j] = diagonal;
        let inverse = 1.0 / diagonal;
        column[j + 1..].iter_mut().for_each(|x| *x *= inverse);
        let column = &*column;
        for k in j + 1..w {
            let ljk = column[k];
            let target = &mut right[(k - j - 1) * ld..(k - j) * ld];
            for (t, &l) in target[k..].iter_mut().zip(&column[k..]) {
                *t -= l * ljk;
            }
        }
    }
    Ok(())
}

/// `update ← L₂₁ L₂₁ᵀ` (lower triangle, `m × m` column-major, zeroed by the
/// caller) from the panel's bottom `m × w` block.
fn outer_product(panel: &[f64], w: usize, ld: usize, m: usize, update: &mut [f64]) {
    if w >= DENSE_KERNEL_WIDTH && m >= DENSE_KERNEL_WIDTH {
        let l = MatRef::from_column_major_slice(&panel[..ld * w], ld, w);
        let bottom = l.split_at_row(w).1;
        let u = MatMut::from_column_major_slice_mut(update, m, m);
        matmul(
            u,
            BlockStructure::TriangularLower,
            Accum::Replace,
            bottom,
            BlockStructure::Rectangular,
            bottom.transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
        return;
    }
    for k in 0..w {
        let lk = &panel[k * ld + w..(k + 1) * ld];
        for (jj, &a) in lk.iter().enumerate() {
            let column = &mut update[jj * m..(jj + 1) * m];
            for (u, &l) in column[jj..].iter_mut().zip(&lk[jj..]) {
                *u += l * a;
            }
        }
    }
}

/// Clears the upper halves of the vector registers (`vzeroupper`) on the
/// calling thread after faer's dense kernels.
///
/// Those kernels use 256- and 512-bit registers and return with their
/// upper halves in use; SSE code that runs next on that thread (the C
/// library's `sincos` in the particle passes) then pays for every
/// instruction until they are cleared. Measured on the 128 × 64
/// subduction step, with the factorisation's second part on the worker
/// thread: particle pass 7.0 against 3.9–4.4 ms and history 2.8 against
/// 1.7–1.8 ms without and with this call; the results are the same to
/// the bit.
fn clean_upper_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked just above).
        unsafe { zeroupper() }
    }
}

/// `vzeroupper`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zeroupper() {
    std::arch::x86_64::_mm256_zeroupper();
}
