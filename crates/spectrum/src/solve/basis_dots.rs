//! `Vᵀ Y` for a tall basis `V` (n × m) and a narrow block `Y` (n × b, b ≤ [`MAX_WIDTH`]): the
//! inner products that Gram–Schmidt needs at every Krylov step.
//!
//! faer's gemm packs `Vᵀ` into panels before it multiplies, which reads and writes the whole basis
//! once more than the product needs; for b ≤ 8 the product is a set of dot products that stream
//! each column of `V` once, with all b columns of `Y` (and their row chunk, from cache) against it.
//! With AVX2 and FMA, two columns of `V` are taken at a time (b ≤ 5: 2b accumulators in registers)
//! or one (b ≤ 8); elsewhere (no AVX2+FMA, wider blocks, columns not contiguous) faer's product.
//! Measured against faer's `matmul`: `benches/RESULTS.md` (*What changed on 2026-12-21/22*, and
//! *Tuning measurements behind the solver's constants*).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

/// The widest `Y` the dot-product kernel takes.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) const MAX_WIDTH: usize = 8;

/// `aᵀ b` (a.ncols() × b.ncols()).
pub(crate) fn transpose_product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    #[cfg(target_arch = "x86_64")]
    if crate::has_avx2_fma() {
        if let Some(c) = avx2::transpose_product(a, b) {
            return c;
        }
    }
    faer_product(a, b)
}

/// `aᵀ b` by faer's gemm.
fn faer_product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.ncols(), b.ncols());
    matmul(
        out.as_mut(),
        Accum::Replace,
        a.transpose(),
        b,
        1.0,
        Par::Seq,
    );
    out
}

/// The columns of `m` as slices, if each is contiguous.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn columns(m: MatRef<'_, f64>) -> Option<Vec<&[f64]>> {
    (0..m.ncols())
        .map(|j| m.col(j).try_as_col_major().map(|c| c.as_slice()))
        .collect()
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use faer::{Mat, MatRef};

    use super::{columns, MAX_WIDTH};

    /// `aᵀ b` with the AVX2 kernel, or `None` where it does not apply (b too wide, a column not
    /// contiguous). The caller has checked that the CPU has AVX2 and FMA.
    pub(super) fn transpose_product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Option<Mat<f64>> {
        if b.ncols() == 0 || b.ncols() > MAX_WIDTH || a.nrows() != b.nrows() {
            return None;
        }
        let (v, y) = (columns(a)?, columns(b)?);
        let mut c = Mat::<f64>::zeros(v.len(), y.len());
        // SAFETY: the caller checked AVX2 and FMA; all slices have a.nrows() elements.
        unsafe {
            match y.len() {
                1 => fill::<1, 2>(&v, &y, &mut c),
                2 => fill::<2, 2>(&v, &y, &mut c),
                3 => fill::<3, 2>(&v, &y, &mut c),
                4 => fill::<4, 2>(&v, &y, &mut c),
                5 => fill::<5, 2>(&v, &y, &mut c),
                6 => fill::<6, 1>(&v, &y, &mut c),
                7 => fill::<7, 1>(&v, &y, &mut c),
                _ => fill::<8, 1>(&v, &y, &mut c),
            }
        }
        Some(c)
    }

    /// `c[(i, j)] = v_i · y_j`, `P` columns of `v` at a time.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill<const W: usize, const P: usize>(v: &[&[f64]], y: &[&[f64]], c: &mut Mat<f64>) {
        let y: &[&[f64]; W] = y.try_into().expect("W columns");
        let mut i = 0;
        while i < v.len() {
            let group = P.min(v.len() - i);
            // A short last group repeats its first column (the repeat's sums are not stored).
            let cols: [&[f64]; P] = std::array::from_fn(|p| v[i + p.min(group - 1)]);
            let sums = dots::<W, P>(&cols, y);
            for (p, row) in sums.iter().enumerate().take(group) {
                for (j, &s) in row.iter().enumerate() {
                    c[(i + p, j)] = s;
                }
            }
            i += group;
        }
    }

    /// `[v_p · y_j]` for P columns of v and W of y, all of one length: 4 rows per step, P · W
    /// accumulators, the tail (length mod 4) added after the lanes' sum.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dots<const W: usize, const P: usize>(
        v: &[&[f64]; P],
        y: &[&[f64]; W],
    ) -> [[f64; W]; P] {
        let n = y[0].len();
        let quads = n / 4;
        let mut acc = [[_mm256_setzero_pd(); W]; P];
        for q in 0..quads {
            let at = 4 * q;
            // SAFETY (the loads): at + 4 ≤ n for every slice (all have length n).
            let mut x = [_mm256_setzero_pd(); P];
            for p in 0..P {
                x[p] = unsafe { _mm256_loadu_pd(v[p].as_ptr().add(at)) };
            }
            for j in 0..W {
                let yj = unsafe { _mm256_loadu_pd(y[j].as_ptr().add(at)) };
                for p in 0..P {
                    acc[p][j] = _mm256_fmadd_pd(x[p], yj, acc[p][j]);
                }
            }
        }
        let mut sums = [[0.0; W]; P];
        for p in 0..P {
            for j in 0..W {
                let mut lanes = [0.0; 4];
                // SAFETY: lanes holds 4 f64.
                unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc[p][j]) };
                let mut s = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
                for r in 4 * quads..n {
                    s = v[p][r].mul_add(y[j][r], s);
                }
                sums[p][j] = s;
            }
        }
        sums
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel agrees with faer's product for every width up to and past [`MAX_WIDTH`], odd
    /// basis sizes (a short last group), lengths with and without a tail, and strided views.
    #[test]
    fn matches_faer() {
        for n in [1, 3, 4, 37, 1000] {
            let a = Mat::<f64>::from_fn(n, 11, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.3);
            let b = Mat::<f64>::from_fn(n, 10, |i, j| ((i * 3 + j * 5) % 11) as f64 - 4.7);
            for m in [1, 2, 5, 11] {
                for w in 1..=10 {
                    let (a, b) = (a.as_ref().subcols(0, m), b.as_ref().subcols(0, w));
                    let expected = faer_product(a, b);
                    let got = transpose_product(a, b);
                    let scale = expected.norm_max().max(1.0);
                    assert!(
                        (&got - &expected).norm_max() <= 1e-13 * scale,
                        "n {n} m {m} w {w}"
                    );
                }
            }
            // Rows of a transposed matrix are not contiguous columns: faer's product serves.
            let at = a.transpose().to_owned();
            let view = at.as_ref().transpose();
            let got = transpose_product(view.subcols(0, 3), b.as_ref().subcols(0, 2));
            let expected = faer_product(a.as_ref().subcols(0, 3), b.as_ref().subcols(0, 2));
            assert!((&got - &expected).norm_max() <= 1e-13 * expected.norm_max().max(1.0));
        }
    }
}
