//! A sparse Cholesky factor `P K Pᵀ = L Lᵀ` ([`Factor`]: faer's numeric factorization, simplicial or
//! supernodal) and its solve `K X = B` for a block of right-hand sides, interleaved row by row.
//!
//! faer's own multi-right-hand-side solve walks the factor supernode by supernode with a dense
//! triangular solve and a dense product each; on the small supernodes of a surface mesh (most
//! have 1 to 10 columns) the calls cost more than the arithmetic. Here the block is stored as
//! `n` rows of `B` values, so every entry of `L` is read once per triangle and applied to all `B`
//! right-hand sides by one short vector operation, in two tight loops: the forward solve as
//! column updates (`x_r ← x_r − L_rj x_j` over the rows r of column j) and the backward solve as
//! column dot products (`x_j ← (x_j − Σ_r L_rj x_r) / L_jj`).
//!
//! A simplicial factor is read as supernodes of one column: faer stores each of its columns as
//! the diagonal entry then the entries below it, which is a supernode's column-major layout.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::reborrow::ReborrowMut;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use faer::{MatMut, Par, Side};

use crate::sparse::Csc;

/// The widest block solved in one sweep; wider blocks are solved `MAX_LANES` columns at a time.
pub(crate) const MAX_LANES: usize = 8;

/// The numeric Cholesky factor of a symmetric positive definite `K`, with its solve scratch.
pub(crate) struct Factor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    layout: Layout,
    values: Vec<f64>,
    /// The right-hand sides interleaved.
    rows: Vec<f64>,
}

impl Factor {
    /// Factors `k` (both triangles stored) with its symbolic analysis; the error is faer's
    /// (K not positive definite).
    pub(crate) fn new(
        symbolic: Arc<SymbolicCholesky<usize>>,
        k: &Csc,
        block: usize,
    ) -> Result<Self, String> {
        let mut values = vec![0.0; symbolic.len_val()];
        let mut buffer = MemBuffer::new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        symbolic
            .factorize_numeric_llt(
                &mut values,
                k.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|e| format!("{e:?}"))?;
        Ok(Self {
            layout: Layout::new(&symbolic),
            symbolic,
            values,
            rows: Vec::with_capacity(k.nrows() * block.min(MAX_LANES)),
        })
    }

    /// `rhs ← K⁻¹ rhs`.
    pub(crate) fn solve_in_place(&mut self, rhs: MatMut<'_, f64>) {
        solve_in_place(
            &self.symbolic,
            &self.layout,
            &self.values,
            rhs,
            &mut self.rows,
        );
    }
}

/// One supernode of `L`: columns `start..start + width`, the rows below its diagonal block
/// (`pattern`, in the permuted numbering) and its values, column-major with
/// `width + pattern.len()` rows (the diagonal block first; its upper triangle is not read).
struct Supernode<'a> {
    start: usize,
    width: usize,
    pattern: &'a [u32],
    values: &'a [f64],
}

/// The supernodes of a factor, flattened once for the ~20 block solves of an eigensolve: the
/// sweeps walk a slice instead of a boxed iterator over faer's structure, and the rows below each
/// diagonal block are 32-bit (half the index bytes of faer's).
pub(crate) struct Layout {
    nodes: Vec<Node>,
    rows: Vec<u32>,
}

/// One supernode's place in [`Layout`] and in the factor's values.
#[derive(Clone, Copy)]
struct Node {
    start: u32,
    width: u32,
    rows: (u32, u32),
    values: (usize, usize),
}

impl Layout {
    /// The layout of `symbolic`'s supernodes (a simplicial factor's columns as supernodes of one
    /// column: faer stores each as the diagonal entry, then the entries below it).
    pub(crate) fn new(symbolic: &SymbolicCholesky<usize>) -> Self {
        assert!(
            symbolic.nrows() < u32::MAX as usize,
            "32-bit row indices in the block solve"
        );
        let mut nodes = Vec::new();
        let mut rows = Vec::new();
        let mut push = |start: usize, width: usize, below: &[usize], values: (usize, usize)| {
            let first = rows.len() as u32;
            rows.extend(below.iter().map(|&r| r as u32));
            nodes.push(Node {
                start: start as u32,
                width: width as u32,
                rows: (first, rows.len() as u32),
                values,
            });
        };
        match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                let (col_ptr, row_idx) = (s.col_ptr(), s.row_idx());
                for j in 0..s.nrows() {
                    let (lo, hi) = (col_ptr[j], col_ptr[j + 1]);
                    debug_assert_eq!(row_idx[lo], j, "the diagonal entry comes first");
                    push(j, 1, &row_idx[lo + 1..hi], (lo, hi));
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let value_ptr = s.col_ptr_for_val();
                for k in 0..s.n_supernodes() {
                    let below = s.supernode(k).pattern();
                    push(
                        begin[k],
                        end[k] - begin[k],
                        below,
                        (value_ptr[k], value_ptr[k + 1]),
                    );
                }
            }
        }
        Self { nodes, rows }
    }

    /// Supernode `k` with its values in `values`.
    #[inline(always)]
    fn node<'a>(&'a self, k: usize, values: &'a [f64]) -> Supernode<'a> {
        let node = self.nodes[k];
        Supernode {
            start: node.start as usize,
            width: node.width as usize,
            pattern: &self.rows[node.rows.0 as usize..node.rows.1 as usize],
            values: &values[node.values.0..node.values.1],
        }
    }
}

/// `rhs ← K⁻¹ rhs` for `P K Pᵀ = L Lᵀ` given by `symbolic` and `values`; `rows` is scratch
/// that grows to `n · MAX_LANES` values.
pub(crate) fn solve_in_place(
    symbolic: &SymbolicCholesky<usize>,
    layout: &Layout,
    values: &[f64],
    mut rhs: MatMut<'_, f64>,
    rows: &mut Vec<f64>,
) {
    let mut first = 0;
    while first < rhs.ncols() {
        let lanes = MAX_LANES.min(rhs.ncols() - first);
        let block = rhs.rb_mut().subcols_mut(first, lanes);
        match lanes {
            1 => solve_lanes::<1>(symbolic, layout, values, block, rows),
            2 => solve_lanes::<2>(symbolic, layout, values, block, rows),
            3 => solve_lanes::<3>(symbolic, layout, values, block, rows),
            4 => solve_lanes::<4>(symbolic, layout, values, block, rows),
            5 => solve_lanes::<5>(symbolic, layout, values, block, rows),
            6 => solve_lanes::<6>(symbolic, layout, values, block, rows),
            7 => solve_lanes::<7>(symbolic, layout, values, block, rows),
            _ => solve_lanes::<8>(symbolic, layout, values, block, rows),
        }
        first += lanes;
    }
}

/// [`solve_in_place`] for exactly `B` columns, with AVX2 and fused multiply–adds where the CPU
/// has them (the sweeps are bound by instruction throughput: four lanes per instruction instead
/// of two, one instruction per multiply–add instead of two).
fn solve_lanes<const B: usize>(
    symbolic: &SymbolicCholesky<usize>,
    layout: &Layout,
    values: &[f64],
    rhs: MatMut<'_, f64>,
    rows: &mut Vec<f64>,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { solve_lanes_avx2_fma::<B>(symbolic, layout, values, rhs, rows) };
    }
    solve_lanes_with::<B, false>(symbolic, layout, values, rhs, rows);
}

/// [`solve_lanes_with`] compiled for AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn solve_lanes_avx2_fma<const B: usize>(
    symbolic: &SymbolicCholesky<usize>,
    layout: &Layout,
    values: &[f64],
    rhs: MatMut<'_, f64>,
    rows: &mut Vec<f64>,
) {
    solve_lanes_with::<B, true>(symbolic, layout, values, rhs, rows);
}

/// Permutes the block into interleaved rows, runs the forward then the backward sweep, and
/// permutes back; `FMA` says whether multiply–adds are fused.
#[inline(always)]
fn solve_lanes_with<const B: usize, const FMA: bool>(
    symbolic: &SymbolicCholesky<usize>,
    layout: &Layout,
    values: &[f64],
    mut rhs: MatMut<'_, f64>,
    rows: &mut Vec<f64>,
) {
    let n = symbolic.nrows();
    rows.resize(n * B, 0.0);
    let (x, _) = rows[..n * B].as_chunks_mut::<B>();
    let forward = symbolic.perm().map(|p| p.arrays().0);
    let source = |i: usize| forward.map_or(i, |f| f[i]);
    for (i, row) in x.iter_mut().enumerate() {
        let from = source(i);
        for (l, value) in row.iter_mut().enumerate() {
            *value = rhs[(from, l)];
        }
    }
    for k in 0..layout.nodes.len() {
        forward_sweep::<B, FMA>(&layout.node(k, values), x);
    }
    for k in (0..layout.nodes.len()).rev() {
        backward_sweep::<B, FMA>(&layout.node(k, values), x);
    }
    for (i, row) in x.iter().enumerate() {
        let target = source(i);
        for (l, &value) in row.iter().enumerate() {
            rhs[(target, l)] = value;
        }
    }
}

/// Columns of a supernode applied together in one pass over its rows below the diagonal block:
/// each such row of `x` is loaded (and stored) once per group, each group's `x_j` stay in
/// registers.
const GROUP: usize = 4;

impl Supernode<'_> {
    /// The parts below the diagonal block of columns `first..first + G`.
    #[inline(always)]
    fn columns_below<const G: usize>(&self, first: usize) -> [&[f64]; G] {
        let (w, p) = (self.width, self.pattern.len());
        std::array::from_fn(|g| {
            let at = (first + g) * (w + p) + w;
            &self.values[at..at + p]
        })
    }
}

/// Runs `$kernel::<B, FMA, G>(node, first, x)` over a supernode's columns in groups of
/// [`GROUP`], the last group narrower (a macro, not a function pointer, so that the kernels are
/// inlined into the AVX2 build).
macro_rules! in_column_groups {
    ($kernel:ident, $node:expr, $x:expr) => {{
        let (node, x) = ($node, $x);
        let mut first = 0;
        while first < node.width {
            match node.width - first {
                1 => $kernel::<B, FMA, 1>(node, first, x),
                2 => $kernel::<B, FMA, 2>(node, first, x),
                3 => $kernel::<B, FMA, 3>(node, first, x),
                _ => $kernel::<B, FMA, GROUP>(node, first, x),
            }
            first += GROUP;
        }
    }};
}

/// `L x = b` restricted to one supernode: the diagonal block's triangular solve on its own rows
/// `x_top`, then `x_r ← x_r − Σ_j L_rj x_j` for the rows r below it.
#[inline(always)]
fn forward_sweep<const B: usize, const FMA: bool>(node: &Supernode<'_>, x: &mut [[f64; B]]) {
    let (w, ld) = (node.width, node.width + node.pattern.len());
    let top = &mut x[node.start..node.start + w];
    for j in 0..w {
        let column = &node.values[j * ld..j * ld + w];
        let xj = {
            let row = &mut top[j];
            for value in row.iter_mut() {
                *value /= column[j];
            }
            *row
        };
        for (row, &l) in top[j + 1..].iter_mut().zip(&column[j + 1..]) {
            axpy::<B, FMA>(row, -l, &xj);
        }
    }
    in_column_groups!(subtract_products, node, x);
}

/// `x_r ← x_r − Σ_{j ∈ first..first + G} L_rj x_j` for the rows r below the diagonal block.
#[inline(always)]
fn subtract_products<const B: usize, const FMA: bool, const G: usize>(
    node: &Supernode<'_>,
    first: usize,
    x: &mut [[f64; B]],
) {
    let columns = node.columns_below::<G>(first);
    let tops: [[f64; B]; G] = std::array::from_fn(|g| x[node.start + first + g]);
    for (t, &r) in node.pattern.iter().enumerate() {
        let mut sum = [0.0; B];
        for g in 0..G {
            axpy::<B, FMA>(&mut sum, columns[g][t], &tops[g]);
        }
        for (value, s) in x[r as usize].iter_mut().zip(sum) {
            *value -= s;
        }
    }
}

/// `Lᵀ x = y` restricted to one supernode: `x_j ← x_j − Σ_r L_rj x_r` over the rows r below the
/// diagonal block (already solved), then the diagonal block's transposed triangular solve, last
/// column first.
#[inline(always)]
fn backward_sweep<const B: usize, const FMA: bool>(node: &Supernode<'_>, x: &mut [[f64; B]]) {
    let (w, ld) = (node.width, node.width + node.pattern.len());
    in_column_groups!(subtract_dots, node, &mut *x);
    let top = &mut x[node.start..node.start + w];
    for j in (0..w).rev() {
        let column = &node.values[j * ld..j * ld + w];
        let mut sum = [0.0; B];
        for (row, &l) in top[j + 1..].iter().zip(&column[j + 1..]) {
            axpy::<B, FMA>(&mut sum, l, row);
        }
        for (value, s) in top[j].iter_mut().zip(sum) {
            *value = (*value - s) / column[j];
        }
    }
}

/// `x_j ← x_j − Σ_r L_rj x_r` for `j ∈ first..first + G`, over the rows r below the diagonal
/// block.
#[inline(always)]
fn subtract_dots<const B: usize, const FMA: bool, const G: usize>(
    node: &Supernode<'_>,
    first: usize,
    x: &mut [[f64; B]],
) {
    let columns = node.columns_below::<G>(first);
    let mut sums = [[0.0; B]; G];
    for (t, &r) in node.pattern.iter().enumerate() {
        let xr = x[r as usize];
        for g in 0..G {
            axpy::<B, FMA>(&mut sums[g], columns[g][t], &xr);
        }
    }
    for (g, sum) in sums.iter().enumerate() {
        for (value, s) in x[node.start + first + g].iter_mut().zip(sum) {
            *value -= s;
        }
    }
}

/// `y ← y + a x` over the B lanes, fused when `FMA`.
#[inline(always)]
fn axpy<const B: usize, const FMA: bool>(y: &mut [f64; B], a: f64, x: &[f64; B]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi = if FMA {
            a.mul_add(xi, *yi)
        } else {
            *yi + a * xi
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::cholesky::{
        factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymmetricOrdering,
    };
    use faer::sparse::linalg::SupernodalThreshold;
    use faer::{Conj, Mat, Par, Side};

    /// The interleaved solve agrees with faer's for both factor layouts, block widths below, at and
    /// above [`MAX_LANES`], with and without fused multiply–adds.
    #[test]
    fn matches_faer_simplicial_and_supernodal() {
        let k = crate::sparse::grid_laplacians(30, 1, 0.1);
        let n = k.nrows();
        for threshold in [
            SupernodalThreshold::FORCE_SIMPLICIAL,
            SupernodalThreshold::FORCE_SUPERNODAL,
        ] {
            let symbolic = Arc::new(
                factorize_symbolic_cholesky(
                    k.symbolic(),
                    Side::Lower,
                    SymmetricOrdering::Amd,
                    CholeskySymbolicParams {
                        supernodal_flop_ratio_threshold: threshold,
                        ..Default::default()
                    },
                )
                .unwrap(),
            );
            let factor = Factor::new(Arc::clone(&symbolic), &k, 8).unwrap();
            let values = &factor.values;
            for width in [1, 3, 6, 8, 11] {
                let b = Mat::<f64>::from_fn(n, width, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0);
                let mut expected = b.clone();
                let mut scratch =
                    MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(width, Par::Seq));
                LltRef::new(&symbolic, values).solve_in_place_with_conj(
                    Conj::No,
                    expected.as_mut(),
                    Par::Seq,
                    MemStack::new(&mut scratch),
                );
                let mut got = b.clone();
                let layout = &factor.layout;
                solve_in_place(&symbolic, layout, values, got.as_mut(), &mut Vec::new());
                let scale = expected.norm_max();
                assert!((&got - &expected).norm_max() <= 1e-13 * scale);
                if width == 6 {
                    // The portable path, which this machine may not otherwise take.
                    let mut portable = b.clone();
                    solve_lanes_with::<6, false>(
                        &symbolic,
                        layout,
                        values,
                        portable.as_mut(),
                        &mut Vec::new(),
                    );
                    assert!((&portable - &expected).norm_max() <= 1e-13 * scale);
                }
                // And it solves the system.
                let mut kx = Mat::<f64>::zeros(n, width);
                faer::sparse::linalg::matmul::sparse_dense_matmul(
                    kx.as_mut(),
                    faer::Accum::Replace,
                    k.as_ref(),
                    got.as_ref(),
                    1.0,
                    Par::Seq,
                );
                // k holds the lower triangle's mirror too (push_symmetric), so K x = b.
                assert!((&kx - &b).norm_max() <= 1e-12 * b.norm_max());
            }
        }
    }
}
