//! Block Krylov–Schur (thick-restart block Lanczos) for the smallest eigenvalues of `S φ = λ M φ`.
//!
//! Shift-invert: with `K = S − σM = LLᵀ` (faer's sparse Cholesky, ordered by AMD or, for large
//! meshes, `ordering.rs`'s nested dissection; the analysis memoized by [`crate::symbolic`]; the
//! block solves by `block_solve.rs`) the operator
//! `OP = K⁻¹M` is self-adjoint in the M-inner product and has eigenvalues `θ = 1/(λ − σ)`, so the
//! smallest λ above σ are the largest θ. A block of `b` random vectors is expanded into an
//! M-orthonormal basis `V` (full re-orthogonalization: a pass over the newest blocks, then classical
//! Gram–Schmidt over all of V, repeated only when it cancels more than half the norm, skipped in
//! an eigenvalue-only solve for a block that carries only one step's rounding) with one
//! multi-right-hand-side solve per block; `H = VᵀM·OP·V` is kept block by block. Between restarts
//! (once the basis could hold k pairs; every block, or every second or third while the residual is
//! far from the tolerance: `TestSchedule`) the Ritz pairs of `H` are tested (`‖OP y − θ y‖_M`,
//! read off the last block's coefficients); when the basis is full, the best `(k + m) / 2` Ritz
//! vectors are kept with the last block, and expansion continues (Stewart's Krylov–Schur relation,
//! block form). All n-sized buffers are allocated once. A block of `b` vectors captures every copy
//! of an eigenvalue of multiplicity up to `b`. Cost per restart: the solves, plus O(n·m²) dense
//! work for a basis of m columns.
//!
//! A lumped (diagonal) M is first brought to standard form, `x = M^½ φ`: the operator becomes
//! `M^½ K⁻¹ M^½`, symmetric in the Euclidean inner product, so the orthogonalization multiplies
//! nothing by M (each product was a read and a write of an n × b block; `InnerProduct`).

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::linalg::matmul::matmul;
use faer::reborrow::{IntoConst, Reborrow, ReborrowMut};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::basis_dots::transpose_product;
use crate::block_solve::Factor;
use crate::eigen::{EigenError, EigenOptions, Eigenpairs, SolverStats};
use crate::mass::Mass;
use crate::phase_times::{Phase, PhaseTimes};
use crate::sparse::Csc;
use crate::symbolic::cholesky_symbolic;

/// Columns of the basis whose operator image is known, before a restart: `3k + 2b`.
pub(crate) fn basis_columns(k: usize, block: usize) -> usize {
    3 * k + 2 * block
}

/// The inner product the basis is orthonormal in, and with it the operator's form: Euclidean for a
/// lumped mass (the problem in standard form, `x = M^½ φ`, `OP = M^½ K⁻¹ M^½`; holds the diagonal
/// of `M^½`), `⟨x, y⟩ = xᵀ M y` with `OP = K⁻¹ M` for a consistent one.
#[derive(Clone, Copy)]
enum InnerProduct<'a> {
    Euclidean(&'a [f64]),
    Mass(&'a Csc),
}

impl InnerProduct<'_> {
    /// `M y`, as a view: `y` itself for the Euclidean product, else written into `my`.
    fn weigh<'b>(self, y: MatRef<'b, f64>, mut my: MatMut<'b, f64>) -> MatRef<'b, f64> {
        match self {
            InnerProduct::Euclidean(_) => y,
            InnerProduct::Mass(m) => {
                sparse_dense_matmul(my.rb_mut(), Accum::Replace, m.as_ref(), y, 1.0, Par::Seq);
                my.into_const()
            }
        }
    }

    /// `out ← OP x` with the factor of `K = S − σM`.
    fn apply_operator(self, factor: &mut Factor, x: MatRef<'_, f64>, mut out: MatMut<'_, f64>) {
        match self {
            InnerProduct::Euclidean(root) => {
                out.copy_from(x);
                scale_rows(root, out.rb_mut());
                factor.solve_in_place(out.rb_mut());
                scale_rows(root, out);
            }
            InnerProduct::Mass(m) => {
                sparse_dense_matmul(out.rb_mut(), Accum::Replace, m.as_ref(), x, 1.0, Par::Seq);
                factor.solve_in_place(out);
            }
        }
    }
}

/// `x ← diag(d) x`, row i of every column scaled by `d[i]`.
fn scale_rows(d: &[f64], mut x: MatMut<'_, f64>) {
    for j in 0..x.ncols() {
        for (xi, &di) in x.rb_mut().col_mut(j).iter_mut().zip(d) {
            *xi *= di;
        }
    }
}

/// `a b`, single-threaded (faer's operators use the global thread pool, which a batch of meshes
/// solved in parallel must not share).
fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    out
}

/// Rows per chunk of [`right_multiply_in_place`]: a chunk of a 64-column basis stays in L2 cache.
const ROW_CHUNK: usize = 256;

/// `x[:, ..t.ncols()] ← x[:, ..t.nrows()] t` in place, a chunk of rows at a time (no n-sized
/// temporary), for `t.ncols() ≤ t.nrows() ≤ x.ncols()`.
fn right_multiply_in_place(mut x: MatMut<'_, f64>, t: MatRef<'_, f64>, chunk: &mut Mat<f64>) {
    let (inner, out) = (t.nrows(), t.ncols());
    for r0 in (0..x.nrows()).step_by(ROW_CHUNK) {
        let rows = ROW_CHUNK.min(x.nrows() - r0);
        let mut c = chunk.as_mut().submatrix_mut(0, 0, rows, out);
        matmul(
            c.rb_mut(),
            Accum::Replace,
            x.rb().submatrix(r0, 0, rows, inner),
            t,
            1.0,
            Par::Seq,
        );
        x.rb_mut().submatrix_mut(r0, 0, rows, out).copy_from(c.rb());
    }
}

/// SplitMix64: a small, seedable, portable generator of start vectors.
struct SplitMix64(u64);

impl SplitMix64 {
    /// Uniform in [−1, 1).
    fn next_signed_unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Column j of `a` dotted with column j of `mb` (with `mb = M b`: the M-inner products).
fn column_dots(a: MatRef<'_, f64>, mb: MatRef<'_, f64>) -> Vec<f64> {
    (0..a.ncols())
        .map(|j| {
            a.col(j)
                .iter()
                .zip(mb.col(j).iter())
                .map(|(x, y)| x * y)
                .sum()
        })
        .collect()
}

/// One classical Gram–Schmidt pass in the inner product: `c = basisᵀ M y`, `y ← y − basis c`.
/// `my` (n × y.ncols()) is scratch; returns c.
fn gram_schmidt_pass(
    inner: InnerProduct<'_>,
    basis: MatRef<'_, f64>,
    mut y: MatMut<'_, f64>,
    my: MatMut<'_, f64>,
) -> Mat<f64> {
    let c = transpose_product(basis, inner.weigh(y.rb(), my));
    matmul(y.rb_mut(), Accum::Add, basis, c.as_ref(), -1.0, Par::Seq);
    c
}

/// A full Gram–Schmidt pass whose coefficients are all at most this fraction of their column's
/// M-norm subtracts nothing: `y` is already orthogonal to the basis to that level, and the step
/// reads the basis once (`Vᵀ M y`) instead of twice. The level keeps every basis vector
/// orthogonal to the earlier ones far inside the semi-orthogonality (√ε ≈ 1.5e-8) under which
/// Lanczos' Ritz values are as accurate as with full reorthogonalization (Simon 1984); a looser
/// one skips no more passes, since the loss grows 10–100× per step where nothing is subtracted.
/// Measured: `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*).
const ORTHOGONAL_ENOUGH: f64 = 1e-11;

/// [`ORTHOGONAL_ENOUGH`] when only eigenvalues are wanted, with [`FullPasses`] skipping the
/// passes of blocks that carry only one step's rounding: the basis stays orthogonal to about
/// this level, still inside semi-orthogonality, so the eigenvalues agree with the strict solve to
/// rounding; eigenvectors would keep that loss, so a solve for them keeps the strict level.
/// Measured: `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*).
const SEMI_ORTHOGONAL_ENOUGH: f64 = 5e-10;

/// What [`orthogonalize_against`] did beyond the local pass.
struct Orthogonalized {
    /// `c` with `y_in = V c + y_out`.
    coefficients: Mat<f64>,
    /// The largest coefficient of the first full pass relative to its column's M-norm, after a
    /// local pass (`None`: no full pass, or no local pass before it).
    loss: Option<f64>,
    /// The full pass was skipped.
    skipped: bool,
    /// A full pass subtracted: `y_out` is orthogonal to the whole basis to rounding.
    cleaned: bool,
}

/// `y ← y − V Vᵀ M y` over the basis `v` (M-orthonormal columns).
///
/// First a pass over the newest `local` columns, which carry almost all of `y` in a Lanczos
/// recurrence, then, when `full`, classical Gram–Schmidt passes over the whole basis until one
/// keeps at least 1/√2 of each column's M-norm ("twice is enough", Daniel–Gragg–Kaufman–Stewart),
/// at most three, or finds nothing to subtract (coefficients within `enough` of their column's
/// norm, [`ORTHOGONAL_ENOUGH`] or [`SEMI_ORTHOGONAL_ENOUGH`]). Usually that is one
/// measuring pass: one read of the basis.
fn orthogonalize_against(
    inner: InnerProduct<'_>,
    v: MatRef<'_, f64>,
    local: usize,
    full: bool,
    enough: f64,
    mut y: MatMut<'_, f64>,
    my: &mut Mat<f64>,
) -> Orthogonalized {
    let (cols, width) = (v.ncols(), y.ncols());
    let mut my = my.as_mut().subcols_mut(0, width);
    let mut total = Mat::<f64>::zeros(cols, width);
    let lo = cols.saturating_sub(local);
    if lo > 0 {
        let c = gram_schmidt_pass(inner, v.subcols(lo, cols - lo), y.rb_mut(), my.rb_mut());
        total.as_mut().subrows_mut(lo, cols - lo).copy_from(&c);
    }
    let (mut loss, mut cleaned) = (None, false);
    // Without a local pass the full pass is the whole orthogonalization.
    let full = full || lo == 0;
    let passes = if full { 3 } else { 0 };
    for _ in 0..passes {
        let my = inner.weigh(y.rb(), my.rb_mut());
        let before = column_dots(y.rb(), my);
        let c = transpose_product(v, my);
        let relative = (0..width)
            .map(|j| c.col(j).norm_max() / before[j].sqrt())
            .fold(0.0, f64::max);
        if lo > 0 {
            loss.get_or_insert(relative);
        }
        if relative <= enough {
            break;
        }
        matmul(y.rb_mut(), Accum::Add, v, c.as_ref(), -1.0, Par::Seq);
        total += &c;
        cleaned = true;
        // ‖y − V c‖²_M = ‖y‖²_M − ‖c‖² for M-orthonormal V.
        let kept = (0..width).all(|j| {
            let removed = c.col(j).squared_norm_l2();
            before[j] - removed >= 0.5 * before[j]
        });
        if kept {
            break;
        }
    }
    Orthogonalized {
        coefficients: total,
        loss,
        skipped: !full,
        cleaned,
    }
}

/// A block whose predecessor a full pass cleaned carries only the rounding of one step (its
/// "fresh" loss); its full pass is skipped when the largest fresh loss measured so far, times
/// [`FRESH_MARGIN`], is within `enough`, and measured again every [`REMEASURE_EVERY`]th time.
/// The block after a skipped one is always measured. Where blocks after a cleaned one carry only
/// one step's rounding (the larger meshes) this skips a few full passes, each a read of the basis;
/// where they inherit a larger loss it skips none. Measured: `benches/RESULTS.md` (*What changed
/// on 2026-12-24*, and *Tuning measurements behind the solver's constants*).
struct FullPasses {
    /// The loss a full pass leaves in place.
    enough: f64,
    /// Whether passes may be skipped (eigenvalues only).
    skipping: bool,
    /// A full pass cleaned the newest block.
    after_clean: bool,
    /// The largest loss measured on a block that followed a cleaned one.
    fresh: Option<f64>,
    /// Full passes skipped since `fresh` was last measured.
    skipped: usize,
    /// Full passes skipped in all.
    total_skipped: usize,
}

/// How far below `enough` the measured fresh loss must be for a block to skip.
const FRESH_MARGIN: f64 = 2.0;

/// A measured loss above this is structural (the block meets kept Ritz vectors), not rounding.
const GRADUAL_LOSS: f64 = 1e-6;

/// Of the blocks that may skip their full pass, every this-many-th is measured.
const REMEASURE_EVERY: usize = 3;

impl FullPasses {
    /// The strict level for a solve that returns eigenvectors, else the semi-orthogonal one.
    fn new(want_vectors: bool) -> Self {
        Self {
            enough: if want_vectors {
                ORTHOGONAL_ENOUGH
            } else {
                SEMI_ORTHOGONAL_ENOUGH
            },
            skipping: !want_vectors,
            after_clean: false,
            fresh: None,
            skipped: 0,
            total_skipped: 0,
        }
    }

    fn may_skip(&self) -> bool {
        self.skipping
            && self.after_clean
            && self.skipped + 1 < REMEASURE_EVERY
            && self.fresh.is_some_and(|f| f * FRESH_MARGIN <= self.enough)
    }

    fn record(&mut self, done: &Orthogonalized) {
        if done.skipped {
            self.skipped += 1;
            self.total_skipped += 1;
        } else if self.after_clean {
            if let Some(loss) = done.loss {
                self.fresh = Some(self.fresh.map_or(loss, |f| f.max(loss)));
                self.skipped = 0;
            }
        }
        // A block that met the kept Ritz vectors (the start, after a restart: most of its norm
        // removed) leaves its successor more than rounding: that one is measured.
        self.after_clean = done.cleaned && done.loss.is_some_and(|l| l <= GRADUAL_LOSS);
    }

    /// After a thick restart the next block meets the kept Ritz vectors: it is measured.
    fn restarted(&mut self) {
        self.after_clean = false;
    }
}

/// The M-orthonormal basis and its projected operator.
struct Krylov<'a> {
    inner: InnerProduct<'a>,
    /// Basis columns (n × capacity); the first `cols` are orthonormal in `inner`.
    v: Mat<f64>,
    /// `hx[(i, j)]`: the coefficient of `v_i` in `OP v_j`, for `j < with_image`.
    hx: Mat<f64>,
    cols: usize,
    with_image: usize,
    rng: SplitMix64,
    /// Scratch, n × block: M times the block being orthogonalized.
    my: Mat<f64>,
    /// Scratch, [`ROW_CHUNK`] × capacity, for in-place products.
    chunk: Mat<f64>,
    /// Which blocks skip their full Gram–Schmidt pass.
    skips: FullPasses,
}

impl Krylov<'_> {
    /// Makes `v[:, cols..cols + width]` M-orthonormal and M-orthogonal to `v[:, ..cols]`, and
    /// appends it; returns `(coefficients on v[:, ..cols], R)` with `y_in = V c + y_out R`.
    fn append_block(&mut self, width: usize, local: usize) -> (Mat<f64>, Mat<f64>) {
        let cols = self.cols;
        let (basis, rest) = self.v.as_mut().split_at_col_mut(cols);
        let y = rest.subcols_mut(0, width);
        let full = !self.skips.may_skip();
        let enough = self.skips.enough;
        let done =
            orthogonalize_against(self.inner, basis.rb(), local, full, enough, y, &mut self.my);
        self.skips.record(&done);
        let r = self.orthonormalize_block(width);
        self.cols = cols + width;
        (done.coefficients, r)
    }

    /// M-orthonormalizes `y = v[:, cols..cols + width]` (already orthogonal to the basis); returns
    /// the upper-triangular R with `y_in = y_out R`. Cholesky QR twice (`G = yᵀMy = RᵀR`,
    /// `y ← y R⁻¹`); when G is numerically rank deficient it falls back to
    /// [`Krylov::orthonormalize_block_gram_schmidt`].
    fn orthonormalize_block(&mut self, width: usize) -> Mat<f64> {
        let cols = self.cols;
        let mut r_total = Mat::<f64>::identity(width, width);
        for _ in 0..2 {
            let y = self.v.as_mut().subcols_mut(cols, width);
            let my = self.my.as_mut().subcols_mut(0, width);
            let gram = transpose_product(y.rb(), self.inner.weigh(y.rb(), my));
            let Some((r_inverse, r)) = cholesky_upper_inverse(gram.as_ref()) else {
                let r = self.orthonormalize_block_gram_schmidt(width);
                return product(r.as_ref(), r_total.as_ref());
            };
            right_multiply_in_place(y, r_inverse.as_ref(), &mut self.chunk);
            r_total = product(r.as_ref(), r_total.as_ref());
        }
        r_total
    }

    /// Modified Gram–Schmidt in the M-inner product, twice; a column that vanishes (the Krylov space
    /// is invariant) is replaced by a random vector orthogonal to everything, with a zero diagonal
    /// in R.
    fn orthonormalize_block_gram_schmidt(&mut self, width: usize) -> Mat<f64> {
        let cols = self.cols;
        let mut r = Mat::<f64>::zeros(width, width);
        for j in 0..width {
            let initial = self.m_norm(cols + j);
            for _ in 0..2 {
                for i in 0..j {
                    let c = self.m_dot(cols + i, cols + j);
                    let (yi, mut yj) = self.v.as_mut().two_cols_mut(cols + i, cols + j);
                    yj -= c * yi.as_ref();
                    r[(i, j)] += c;
                }
            }
            let norm = self.m_norm(cols + j);
            if norm > 1e-10 * initial && norm > f64::MIN_POSITIVE {
                self.v.col_mut(cols + j).iter_mut().for_each(|x| *x /= norm);
                r[(j, j)] = norm;
            } else {
                self.random_orthogonal_column(cols + j);
            }
        }
        r
    }

    /// Fills column `j ≥ cols` of `v` with a random unit vector M-orthogonal to the basis and to
    /// `v[:, cols..j]`.
    fn random_orthogonal_column(&mut self, j: usize) {
        let cols = self.cols;
        loop {
            for x in self.v.col_mut(j).iter_mut() {
                *x = self.rng.next_signed_unit();
            }
            let (basis, rest) = self.v.as_mut().split_at_col_mut(cols);
            let y = rest.subcols_mut(j - cols, 1);
            let enough = ORTHOGONAL_ENOUGH;
            orthogonalize_against(self.inner, basis.rb(), 0, true, enough, y, &mut self.my);
            for _ in 0..2 {
                for i in cols..j {
                    let c = self.m_dot(i, j);
                    let (yi, mut yj) = self.v.as_mut().two_cols_mut(i, j);
                    yj -= c * yi.as_ref();
                }
            }
            let norm = self.m_norm(j);
            if norm > 1e-8 {
                self.v.col_mut(j).iter_mut().for_each(|x| *x /= norm);
                return;
            }
        }
    }

    /// `v_aᵀ M v_b`.
    fn m_dot(&mut self, a: usize, b: usize) -> f64 {
        let mb = self.my.as_mut().subcols_mut(0, 1);
        let mb = self.inner.weigh(self.v.as_ref().subcols(b, 1), mb);
        column_dots(self.v.as_ref().subcols(a, 1), mb)[0]
    }

    fn m_norm(&mut self, a: usize) -> f64 {
        self.m_dot(a, a).max(0.0).sqrt()
    }
}

pub(crate) fn smallest_eigenpairs(
    stiffness: &Csc,
    mass: &Mass,
    k: usize,
    want_vectors: bool,
    shift: f64,
    block: usize,
    options: &EigenOptions,
) -> Result<Eigenpairs, EigenError> {
    let n = stiffness.nrows();
    let mut times = PhaseTimes::default();
    let mut factor = factor_shifted(stiffness, mass, shift, block, &mut times)?;
    let root_mass: Vec<f64> = match mass {
        Mass::Lumped(d) => d.iter().map(|m| m.sqrt()).collect(),
        Mass::Consistent(_) => Vec::new(),
    };
    let inner = match mass {
        Mass::Lumped(_) => InnerProduct::Euclidean(&root_mass),
        Mass::Consistent(m) => InnerProduct::Mass(m),
    };

    let max_image = options
        .basis_size
        .unwrap_or(basis_columns(k, block))
        .max(k + 2 * block);
    // Keeping half the basis beyond the k wanted vectors at a restart saved ~25% of the solves
    // against keeping k + b when convergence was tested only at restarts (cap_120k: 120 columns
    // instead of 156 at m = 72); with tests between restarts and blocks of 5, keeping 30 % to 80 %
    // of it gave the same solves on the 5k, 7k, 30k and 120k meshes.
    let keep = ((k + max_image) / 2).clamp(k, max_image - block);
    let mut krylov = Krylov::start(n, inner, max_image, block, options.seed, want_vectors);
    let mut stats = SolverStats {
        method: "block-krylov-schur",
        block_size: block,
        ..Default::default()
    };

    // The Ritz pairs are tested between restarts too, once the basis could hold them: at cap_30k
    // (blocks of 6) a test only at restarts solved 144 vectors where 126 do. How often:
    // [`TestSchedule`].
    let first_test = (k + block).min(max_image);
    let tolerance = options.tolerance_for(want_vectors);
    let mut schedule = TestSchedule::new(tolerance);
    let mut ritz;
    loop {
        if krylov.cols <= max_image {
            krylov.expand(&mut factor, &mut stats, &mut times);
        }
        let full = krylov.cols > max_image;
        let due = schedule.next_block();
        if !full && (krylov.with_image < first_test || !due) {
            continue;
        }
        let started = times.start();
        ritz = RitzPairs::of(&krylov, k, tolerance)?;
        times.stop(Phase::RayleighRitz, started);
        schedule.tested(ritz.worst_residual);
        if ritz.converged >= k {
            break;
        }
        if !full {
            continue;
        }
        if stats.restarts == options.max_restarts {
            return Err(EigenError::NotConverged {
                converged: ritz.converged,
                wanted: k,
                restarts: stats.restarts,
                worst_residual: ritz.worst_residual,
            });
        }
        let started = times.start();
        stats.restarts += 1;
        krylov.restart(&ritz, keep);
        times.stop(Phase::Restart, started);
    }

    stats.skipped_passes = krylov.skips.total_skipped;
    times.report(n, stats.solves);
    let (values, vectors) = krylov.extract(&ritz, k, shift, want_vectors)?;
    Ok(Eigenpairs {
        values,
        vectors,
        stats,
    })
}

/// The Cholesky factor of S − σM (`Mass::shifted`), with the symbolic analysis memoized, for
/// blocks of `block` right-hand sides.
fn factor_shifted(
    stiffness: &Csc,
    mass: &Mass,
    shift: f64,
    block: usize,
    times: &mut PhaseTimes,
) -> Result<Factor, EigenError> {
    let shifted = mass.shifted(stiffness, shift);
    let started = times.start();
    let symbolic = cholesky_symbolic(&shifted, shift)?;
    let factor = Factor::new(symbolic, &shifted, block)
        .map_err(|reason| EigenError::Factorization { shift, reason })?;
    drop(shifted);
    times.stop(Phase::Factor, started);
    Ok(factor)
}

impl<'a> Krylov<'a> {
    /// A basis of room for `max_image` columns with images (and one block more), started with
    /// `block` random columns (seeded by `seed`), orthonormal under `inner`.
    fn start(
        n: usize,
        inner: InnerProduct<'a>,
        max_image: usize,
        block: usize,
        seed: u64,
        want_vectors: bool,
    ) -> Self {
        let capacity = max_image + block;
        let lumped = matches!(inner, InnerProduct::Euclidean(_));
        let mut krylov = Krylov {
            inner,
            v: Mat::zeros(n, capacity),
            hx: Mat::zeros(capacity, max_image),
            cols: 0,
            with_image: 0,
            rng: SplitMix64(seed),
            // M times a block: only the consistent mass needs the room.
            my: Mat::zeros(if lumped { 0 } else { n }, block),
            chunk: Mat::zeros(ROW_CHUNK, capacity),
            skips: FullPasses::new(want_vectors),
        };
        for j in 0..block {
            for x in krylov.v.col_mut(j).iter_mut() {
                *x = krylov.rng.next_signed_unit();
            }
        }
        krylov.orthonormalize_block(block);
        krylov.cols = block;
        krylov
    }

    /// Expansion: OP applied to the newest block, orthogonalized into the next block, its
    /// coefficients into the projected matrix.
    fn expand(&mut self, factor: &mut Factor, stats: &mut SolverStats, times: &mut PhaseTimes) {
        let (first, cols) = (self.with_image, self.cols);
        let width = cols - first;
        let (old, mut new) = self.v.as_mut().split_at_col_mut(cols);
        let mut y = new.rb_mut().subcols_mut(0, width);
        let started = times.start();
        self.inner
            .apply_operator(factor, old.rb().subcols(first, width), y.rb_mut());
        stats.solves += width;
        times.stop(Phase::Solve, started);
        let started = times.start();
        let (coefficients, r) = self.append_block(width, 2 * width);
        times.stop(Phase::Orthogonalize, started);
        self.hx
            .as_mut()
            .submatrix_mut(0, first, cols, width)
            .copy_from(&coefficients);
        self.hx
            .as_mut()
            .submatrix_mut(cols, first, width, width)
            .copy_from(&r);
        self.with_image = cols;
    }

    /// Thick restart: keep the best `keep` Ritz vectors and the last block.
    fn restart(&mut self, ritz: &RitzPairs, keep: usize) {
        let (m, width) = (self.with_image, self.cols - self.with_image);
        // The kept vectors and the last block must fit in the m columns being replaced
        // (m ≥ max_image + 1 − b ≥ k + b + 1, so at least k are kept).
        let keep = keep.min(m - width);
        right_multiply_in_place(
            self.v.as_mut(),
            ritz.vectors.as_ref().subcols(0, keep),
            &mut self.chunk,
        );
        for j in 0..width {
            let (front, back) = self.v.as_mut().split_at_col_mut(m);
            front.col_mut(keep + j).copy_from(back.col(j));
        }
        self.hx.fill(0.0);
        for j in 0..keep {
            self.hx[(j, j)] = ritz.values[j];
        }
        self.hx
            .as_mut()
            .submatrix_mut(keep, 0, width, keep)
            .copy_from(ritz.tail.as_ref().subcols(0, keep));
        self.with_image = keep;
        self.cols = keep + width;
        self.skips.restarted();
    }

    /// Extraction: the k eigenvalues λ = σ + 1/θ of the converged Ritz values θ and, with
    /// `want_vectors`, their vectors in the original variables (M-orthonormal).
    fn extract(
        &self,
        ritz: &RitzPairs,
        k: usize,
        shift: f64,
        want_vectors: bool,
    ) -> Result<(Vec<f64>, Option<Mat<f64>>), EigenError> {
        let theta = &ritz.values;
        if theta[..k].iter().any(|&t| !(t > 0.0)) {
            return Err(EigenError::Factorization {
                shift,
                reason: "a Ritz value is not positive, so σ is not below the spectrum".into(),
            });
        }
        let values = theta[..k].iter().map(|&t| shift + 1.0 / t).collect();
        let m = self.with_image;
        let vectors = want_vectors.then(|| {
            let mut phi = product(
                self.v.as_ref().subcols(0, m),
                ritz.vectors.as_ref().subcols(0, k),
            );
            if let InnerProduct::Euclidean(root) = self.inner {
                let inverse: Vec<f64> = root.iter().map(|r| 1.0 / r).collect();
                scale_rows(&inverse, phi.as_mut());
            }
            phi
        });
        Ok((values, vectors))
    }
}

/// When to solve the projected eigenproblem between restarts. A test costs O(m³) (m ≤ 3k + 2b),
/// which on a small mesh is a sizeable fraction of a block's cost (measured:
/// `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*)); so
/// while the worst residual is predicted, from its rate of decrease over the last tests, to need
/// many more blocks, up to two blocks go untested (half the predicted distance, so the test lands
/// before the predicted convergence).
struct TestSchedule {
    tolerance: f64,
    /// Blocks expanded so far.
    block: usize,
    /// Block of the next test.
    next: usize,
    /// Block and worst residual of the last test.
    last: Option<(usize, f64)>,
}

impl TestSchedule {
    fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            block: 0,
            next: 0,
            last: None,
        }
    }

    /// Counts a block; whether the Ritz pairs are due for a test.
    fn next_block(&mut self) -> bool {
        self.block += 1;
        self.block >= self.next
    }

    fn tested(&mut self, worst_residual: f64) {
        let mut wait = 0;
        if let Some((block, previous)) = self.last {
            let blocks = (self.block - block) as f64;
            let rate = (worst_residual / previous).powf(1.0 / blocks);
            if rate < 1.0 && worst_residual > self.tolerance {
                let predicted = (self.tolerance / worst_residual).ln() / rate.ln();
                wait = ((0.5 * predicted).floor() as usize).min(2);
            }
        }
        self.last = Some((self.block, worst_residual));
        self.next = self.block + 1 + wait;
    }
}

/// The Rayleigh–Ritz pairs of the columns with a known image, `H y = θ y` with `H = VᵀM·OP·V`
/// (symmetrized), θ descending, and their residuals `‖OP V y − θ V y‖_M`, read off the last
/// block's coefficients.
struct RitzPairs {
    values: Vec<f64>,
    vectors: Mat<f64>,
    /// The last block's coefficients times each Ritz vector (width × m).
    tail: Mat<f64>,
    /// How many of the leading k pairs have a relative residual within tolerance, in order.
    converged: usize,
    worst_residual: f64,
}

impl RitzPairs {
    fn of(krylov: &Krylov<'_>, k: usize, tolerance: f64) -> Result<Self, EigenError> {
        let (m, width) = (krylov.with_image, krylov.cols - krylov.with_image);
        let mut h = krylov.hx.as_ref().submatrix(0, 0, m, m).to_owned();
        for j in 0..m {
            for i in 0..j {
                let avg = 0.5 * (h[(i, j)] + h[(j, i)]);
                h[(i, j)] = avg;
                h[(j, i)] = avg;
            }
        }
        let (values, vectors) = symmetric_eigen_descending(h.as_ref())?;
        let tail = product(
            krylov.hx.as_ref().submatrix(m, 0, width, m),
            vectors.as_ref(),
        );
        let residual = |j: usize| tail.col(j).norm_l2() / values[j].abs();
        let converged = (0..k.min(m))
            .take_while(|&j| residual(j) <= tolerance)
            .count();
        let worst_residual = (0..k.min(m)).map(residual).fold(0.0, f64::max);
        Ok(Self {
            values,
            vectors,
            tail,
            converged,
            worst_residual,
        })
    }
}

/// Eigenvalues of a small symmetric matrix in descending order, with eigenvectors as columns.
fn symmetric_eigen_descending(h: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), EigenError> {
    let m = h.nrows();
    let mut s = Diag::<f64>::zeros(m);
    let mut u = Mat::<f64>::zeros(m, m);
    let mut buffer = MemBuffer::new(self_adjoint_evd_scratch::<f64>(
        m,
        ComputeEigenvectors::Yes,
        Par::Seq,
        Default::default(),
    ));
    self_adjoint_evd(
        h,
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    )
    .map_err(|e| EigenError::Factorization {
        shift: 0.0,
        reason: format!("projected eigensolver: {e:?}"),
    })?;
    let theta: Vec<f64> = (0..m).rev().map(|i| s.column_vector()[i]).collect();
    let mut descending = Mat::<f64>::zeros(m, m);
    for j in 0..m {
        descending.col_mut(j).copy_from(u.col(m - 1 - j));
    }
    Ok((theta, descending))
}

/// For a small symmetric positive definite `g = RᵀR`, returns `(R⁻¹, R)`; `None` when g is not
/// safely positive definite (a pivot below 1e-20 of the largest diagonal entry).
fn cholesky_upper_inverse(g: MatRef<'_, f64>) -> Option<(Mat<f64>, Mat<f64>)> {
    let w = g.nrows();
    let largest = (0..w).map(|i| g[(i, i)]).fold(0.0, f64::max);
    // Cholesky g = L Lᵀ by columns.
    let mut l = Mat::<f64>::zeros(w, w);
    for j in 0..w {
        let mut d = g[(j, j)];
        for p in 0..j {
            d -= l[(j, p)] * l[(j, p)];
        }
        if !(d > 1e-20 * largest) {
            return None;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..w {
            let mut x = g[(i, j)];
            for p in 0..j {
                x -= l[(i, p)] * l[(j, p)];
            }
            l[(i, j)] = x / d;
        }
    }
    // R = Lᵀ; R⁻¹ by back substitution on the identity.
    let r = l.transpose().to_owned();
    let mut r_inverse = Mat::<f64>::zeros(w, w);
    for c in 0..w {
        for i in (0..=c).rev() {
            let mut x = if i == c { 1.0 } else { 0.0 };
            for p in i + 1..=c {
                x -= r[(i, p)] * r_inverse[(p, c)];
            }
            r_inverse[(i, c)] = x / r[(i, i)];
        }
    }
    Some((r_inverse, r))
}
