//! Block Krylov–Schur (thick-restart block Lanczos) for the smallest eigenvalues of `S φ = λ M φ`.
//!
//! Shift-invert: with `K = S − σM = LLᵀ` (faer's sparse Cholesky, AMD ordering) the operator
//! `OP = K⁻¹M` is self-adjoint in the M-inner product and has eigenvalues `θ = 1/(λ − σ)`, so the
//! smallest λ above σ are the largest θ. A block of `b` random vectors is expanded into an
//! M-orthonormal basis `V` (full re-orthogonalization, classical Gram–Schmidt twice) with one
//! multi-right-hand-side solve per block; `H = VᵀM·OP·V` is kept block by block. At a restart the Ritz
//! pairs of `H` are tested (`‖OP y − θ y‖_M`, read off the last block's coefficients), the best
//! `k + b` Ritz vectors are kept with the last block, and expansion continues (Stewart's Krylov–Schur
//! relation, block form). A block of `b` vectors captures every copy of an eigenvalue of multiplicity
//! up to `b`. Cost per restart: the solves, plus O(n·m²) dense work for a basis of m columns.

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, Conj, Mat, MatMut, MatRef, Par, Side};

use crate::eigen::{EigenError, EigenOptions, Eigenpairs, SolverStats};
use crate::mass::Mass;
use crate::sparse::{add_diagonal, add_scaled, Csc};

/// Columns of the basis whose operator image is known, before a restart: `2k + 2b`.
pub(crate) fn basis_columns(k: usize, block: usize) -> usize {
    2 * k + 2 * block
}

/// A Cholesky factor of `K = S − σM`.
struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

impl Factor {
    fn new(k: &Csc, shift: f64) -> Result<Self, EigenError> {
        let fail = |reason: String| EigenError::Factorization { shift, reason };
        let symbolic = factorize_symbolic_cholesky(
            k.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(|e| fail(format!("{e:?}")))?;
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
            .map_err(|e| fail(format!("{e:?}")))?;
        Ok(Self { symbolic, values })
    }

    /// `rhs ← K⁻¹ rhs`.
    fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        let mut buffer = MemBuffer::new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq),
        );
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut buffer),
        );
    }
}

/// `out ← M x`.
fn apply_mass(mass: &Mass, x: MatRef<'_, f64>, mut out: MatMut<'_, f64>) {
    match mass {
        Mass::Lumped(d) => {
            for j in 0..x.ncols() {
                let (xj, oj) = (x.col(j), out.rb_mut().col_mut(j));
                for (o, (&xi, &di)) in oj.iter_mut().zip(xj.iter().zip(d)) {
                    *o = di * xi;
                }
            }
        }
        Mass::Consistent(m) => {
            sparse_dense_matmul(out, Accum::Replace, m.as_ref(), x, 1.0, Par::Seq)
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

/// The M-orthonormal basis and its projected operator.
struct Krylov<'a> {
    mass: &'a Mass,
    /// Basis columns (n × capacity); the first `cols` are M-orthonormal.
    v: Mat<f64>,
    /// `hx[(i, j)]`: the coefficient of `v_i` in `OP v_j`, for `j < with_image`.
    hx: Mat<f64>,
    cols: usize,
    with_image: usize,
    rng: SplitMix64,
}

impl Krylov<'_> {
    /// `y ← y − V Vᵀ M y` twice over the first `cols` basis vectors; returns the coefficients.
    fn orthogonalize_against_basis(&self, mut y: MatMut<'_, f64>) -> Mat<f64> {
        let basis = self.v.as_ref().subcols(0, self.cols);
        let mut total = Mat::<f64>::zeros(self.cols, y.ncols());
        let mut my = Mat::<f64>::zeros(y.nrows(), y.ncols());
        for _ in 0..2 {
            apply_mass(self.mass, y.rb(), my.as_mut());
            let coefficients = product(basis.transpose(), my.as_ref());
            matmul(
                y.rb_mut(),
                Accum::Add,
                basis,
                coefficients.as_ref(),
                -1.0,
                Par::Seq,
            );
            total += &coefficients;
        }
        total
    }

    /// M-orthonormalizes the columns of `y` (already orthogonal to the basis); returns the
    /// upper-triangular R with `y_in = y_out R`. Cholesky QR twice (`G = yᵀMy = RᵀR`,
    /// `y ← y R⁻¹`), which is two small GEMMs; when G is numerically rank deficient it falls back to
    /// [`Krylov::orthonormalize_block_gram_schmidt`].
    fn orthonormalize_block(&mut self, y: &mut Mat<f64>) -> Mat<f64> {
        let width = y.ncols();
        let mut r_total = Mat::<f64>::identity(width, width);
        let mut my = Mat::<f64>::zeros(y.nrows(), width);
        for _ in 0..2 {
            apply_mass(self.mass, y.as_ref(), my.as_mut());
            let gram = product(y.transpose(), my.as_ref());
            let Some(r_inverse_and_r) = cholesky_upper_inverse(gram.as_ref()) else {
                let r = self.orthonormalize_block_gram_schmidt(y);
                return product(r.as_ref(), r_total.as_ref());
            };
            let (r_inverse, r) = r_inverse_and_r;
            *y = product(y.as_ref(), r_inverse.as_ref());
            r_total = product(r.as_ref(), r_total.as_ref());
        }
        r_total
    }

    /// Modified Gram–Schmidt in the M-inner product, twice; a column that vanishes (the Krylov space
    /// is invariant) is replaced by a random vector orthogonal to everything, with a zero diagonal
    /// in R.
    fn orthonormalize_block_gram_schmidt(&mut self, y: &mut Mat<f64>) -> Mat<f64> {
        let (n, width) = (y.nrows(), y.ncols());
        let mut r = Mat::<f64>::zeros(width, width);
        let mut my = Mat::<f64>::zeros(n, 1);
        for j in 0..width {
            let initial = self.m_norm(y.as_ref().subcols(j, 1), &mut my);
            for _ in 0..2 {
                for i in 0..j {
                    let c = self.m_dot(y.as_ref().subcols(i, 1), y.as_ref().subcols(j, 1), &mut my);
                    let (yi, mut yj) = y.as_mut().two_cols_mut(i, j);
                    yj -= c * yi.as_ref();
                    r[(i, j)] += c;
                }
            }
            let norm = self.m_norm(y.as_ref().subcols(j, 1), &mut my);
            if norm > 1e-10 * initial && norm > f64::MIN_POSITIVE {
                y.col_mut(j).iter_mut().for_each(|x| *x /= norm);
                r[(j, j)] = norm;
            } else {
                self.random_orthogonal_column(y, j, &mut my);
            }
        }
        r
    }

    /// Fills column `j` of `y` with a random unit vector M-orthogonal to the basis and to `y[:, ..j]`.
    fn random_orthogonal_column(&mut self, y: &mut Mat<f64>, j: usize, my: &mut Mat<f64>) {
        loop {
            for x in y.col_mut(j).iter_mut() {
                *x = self.rng.next_signed_unit();
            }
            self.orthogonalize_against_basis(y.as_mut().subcols_mut(j, 1));
            for _ in 0..2 {
                for i in 0..j {
                    let c = self.m_dot(y.as_ref().subcols(i, 1), y.as_ref().subcols(j, 1), my);
                    let (yi, mut yj) = y.as_mut().two_cols_mut(i, j);
                    yj -= c * yi.as_ref();
                }
            }
            let norm = self.m_norm(y.as_ref().subcols(j, 1), my);
            if norm > 1e-8 {
                y.col_mut(j).iter_mut().for_each(|x| *x /= norm);
                return;
            }
        }
    }

    fn m_dot(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>, mb: &mut Mat<f64>) -> f64 {
        apply_mass(self.mass, b, mb.as_mut());
        a.col(0)
            .iter()
            .zip(mb.col(0).iter())
            .map(|(x, y)| x * y)
            .sum()
    }

    fn m_norm(&self, a: MatRef<'_, f64>, ma: &mut Mat<f64>) -> f64 {
        self.m_dot(a, a, ma).max(0.0).sqrt()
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
    let shifted = match mass {
        Mass::Lumped(d) => add_diagonal(
            stiffness,
            &d.iter().map(|&m| -shift * m).collect::<Vec<_>>(),
        ),
        Mass::Consistent(m) => add_scaled(stiffness, -shift, m),
    };
    let factor = Factor::new(&shifted, shift)?;
    drop(shifted);

    let max_image = options
        .basis_size
        .unwrap_or(basis_columns(k, block))
        .max(k + 2 * block);
    let keep = k + block;
    let capacity = max_image + block;
    let mut krylov = Krylov {
        mass,
        v: Mat::zeros(n, capacity),
        hx: Mat::zeros(capacity, max_image),
        cols: 0,
        with_image: 0,
        rng: SplitMix64(options.seed),
    };
    let mut stats = SolverStats {
        method: "block-krylov-schur",
        block_size: block,
        ..Default::default()
    };

    let mut start = Mat::<f64>::zeros(n, block);
    for j in 0..block {
        for x in start.col_mut(j).iter_mut() {
            *x = krylov.rng.next_signed_unit();
        }
    }
    krylov.orthonormalize_block(&mut start);
    krylov.v.as_mut().subcols_mut(0, block).copy_from(&start);
    krylov.cols = block;

    let mut worst_residual = f64::INFINITY;
    let mut converged = 0;
    for restart in 0..=options.max_restarts {
        // Expand: OP applied to the newest block, orthogonalized into the next block.
        while krylov.cols <= max_image {
            let (first, width) = (krylov.with_image, krylov.cols - krylov.with_image);
            let mut y = Mat::<f64>::zeros(n, width);
            apply_mass(mass, krylov.v.as_ref().subcols(first, width), y.as_mut());
            factor.solve_in_place(y.as_mut());
            stats.solves += width;
            let coefficients = krylov.orthogonalize_against_basis(y.as_mut());
            let r = krylov.orthonormalize_block(&mut y);
            let cols = krylov.cols;
            krylov
                .hx
                .as_mut()
                .submatrix_mut(0, first, cols, width)
                .copy_from(&coefficients);
            krylov
                .hx
                .as_mut()
                .submatrix_mut(cols, first, width, width)
                .copy_from(&r);
            krylov.v.as_mut().subcols_mut(cols, width).copy_from(&y);
            krylov.with_image = cols;
            krylov.cols = cols + width;
        }

        // Rayleigh–Ritz on the columns with a known image.
        let (m, width) = (krylov.with_image, krylov.cols - krylov.with_image);
        let mut h = krylov.hx.as_ref().submatrix(0, 0, m, m).to_owned();
        for j in 0..m {
            for i in 0..j {
                let avg = 0.5 * (h[(i, j)] + h[(j, i)]);
                h[(i, j)] = avg;
                h[(j, i)] = avg;
            }
        }
        let (theta, ritz) = symmetric_eigen_descending(h.as_ref())?;
        // Residual of Ritz pair j: the last block's coefficients times its Ritz vector.
        let tail = product(krylov.hx.as_ref().submatrix(m, 0, width, m), ritz.as_ref());
        let residual = |j: usize| tail.col(j).norm_l2() / theta[j].abs();
        converged = (0..k.min(m))
            .take_while(|&j| residual(j) <= options.tolerance)
            .count();
        worst_residual = (0..k.min(m)).map(residual).fold(0.0, f64::max);
        if converged >= k || restart == options.max_restarts {
            if converged < k {
                break;
            }
            if theta[..k].iter().any(|&t| !(t > 0.0)) {
                return Err(EigenError::Factorization {
                    shift,
                    reason: "a Ritz value is not positive, so σ is not below the spectrum".into(),
                });
            }
            let values = theta[..k].iter().map(|&t| shift + 1.0 / t).collect();
            let vectors = want_vectors
                .then(|| product(krylov.v.as_ref().subcols(0, m), ritz.as_ref().subcols(0, k)));
            return Ok(Eigenpairs {
                values,
                vectors,
                stats,
            });
        }

        // Thick restart: keep the best Ritz vectors and the last block.
        stats.restarts += 1;
        let kept = product(
            krylov.v.as_ref().subcols(0, m),
            ritz.as_ref().subcols(0, keep),
        );
        let last = krylov.v.as_ref().subcols(m, width).to_owned();
        krylov.v.as_mut().subcols_mut(0, keep).copy_from(&kept);
        krylov.v.as_mut().subcols_mut(keep, width).copy_from(&last);
        krylov.hx.fill(0.0);
        for j in 0..keep {
            krylov.hx[(j, j)] = theta[j];
        }
        krylov
            .hx
            .as_mut()
            .submatrix_mut(keep, 0, width, keep)
            .copy_from(tail.as_ref().subcols(0, keep));
        krylov.with_image = keep;
        krylov.cols = keep + width;
    }
    Err(EigenError::NotConverged {
        converged,
        wanted: k,
        restarts: stats.restarts,
        worst_residual,
    })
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
