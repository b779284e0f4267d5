//! The left singular vectors of a 3 × k matrix as Eigen 3.3's `JacobiSVD<MatrixXd>(X, ComputeThinU)`
//! computes them, signs included: robust-laplacian takes its point normals from it, and the sign
//! of a normal decides the orientation and order of that point's fan triangles, which the tufted
//! cover's tie-breaking sees (see [`crate::pointcloud`]).
//!
//! For k > 3 (Eigen's "more columns than rows" preconditioner): scale X by `1 / max |x_ij|`, take the
//! column-pivoted Householder QR `Xᵀ P = Q R` (pivot: largest remaining column norm, norms downdated
//! as LAPACK's xGEQP3 does), set `W = Rᵀ` (3 × 3) and `U = P`; sweep two-sided 2 × 2 Jacobi SVDs over
//! (p, q) = (1, 0), (2, 0), (2, 1) until every off-diagonal entry of W is below `2ε · max |w_ii|`,
//! accumulating the left rotations into U; negate column i of U where `w_ii < 0`; sort the
//! singular values `|w_ii|` in descending order (a selection sort, as Eigen's). For k = 3 the QR
//! step is skipped (`W = X / scale`, `U = I`). Cost O(k) per matrix.
//!
//! The arithmetic follows Eigen's operation by operation but not its vectorized summation order,
//! so values agree to rounding and signs wherever they are not decided by rounding.

/// A plane rotation (c, s) in Eigen's convention: applied on the left to rows (x, y) it gives
/// `x ← c x + s y`, `y ← −s x + c y`.
#[derive(Debug, Clone, Copy)]
struct Rotation {
    c: f64,
    s: f64,
}

impl Rotation {
    fn transpose(self) -> Self {
        Self {
            c: self.c,
            s: -self.s,
        }
    }

    fn compose(self, other: Self) -> Self {
        Self {
            c: self.c * other.c - self.s * other.s,
            s: self.c * other.s + self.s * other.c,
        }
    }

    /// Eigen's `makeJacobi(x, y, z)`: the rotation that diagonalizes the symmetric [[x, y], [y, z]].
    fn jacobi(x: f64, y: f64, z: f64) -> Self {
        let deno = 2.0 * y.abs();
        if deno < f64::MIN_POSITIVE {
            return Self { c: 1.0, s: 0.0 };
        }
        let tau = (x - z) / deno;
        let w = (tau * tau + 1.0).sqrt();
        let t = if tau > 0.0 {
            1.0 / (tau + w)
        } else {
            1.0 / (tau - w)
        };
        let sign_t = if t > 0.0 { 1.0 } else { -1.0 };
        let n = 1.0 / (t * t + 1.0).sqrt();
        Self {
            c: n,
            s: -sign_t * (y / y.abs()) * t.abs() * n,
        }
    }
}

/// Rows p and q of `m` ← the rotation applied on the left.
fn rotate_rows(m: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rotation) {
    for col in 0..3 {
        let (x, y) = (m[p][col], m[q][col]);
        m[p][col] = j.c * x + j.s * y;
        m[q][col] = -j.s * x + j.c * y;
    }
}

/// Columns p and q of `m` ← `m · J` (Eigen's `applyOnTheRight(p, q, j)`).
fn rotate_cols(m: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rotation) {
    let j = j.transpose();
    for row in m.iter_mut() {
        let (x, y) = (row[p], row[q]);
        row[p] = j.c * x + j.s * y;
        row[q] = -j.s * x + j.c * y;
    }
}

/// Eigen's `real_2x2_jacobi_svd` of the (p, q) block of `w`: (left, right) rotations.
fn jacobi_2x2(w: &[[f64; 3]; 3], p: usize, q: usize) -> (Rotation, Rotation) {
    let mut m = [[w[p][p], w[p][q]], [w[q][p], w[q][q]]];
    let t = m[0][0] + m[1][1];
    let d = m[1][0] - m[0][1];
    let rot1 = if d.abs() < f64::MIN_POSITIVE {
        Rotation { c: 1.0, s: 0.0 }
    } else {
        let u = t / d;
        let tmp = (1.0 + u * u).sqrt();
        Rotation {
            c: u / tmp,
            s: 1.0 / tmp,
        }
    };
    for col in 0..2 {
        let (x, y) = (m[0][col], m[1][col]);
        m[0][col] = rot1.c * x + rot1.s * y;
        m[1][col] = -rot1.s * x + rot1.c * y;
    }
    let right = Rotation::jacobi(m[0][0], m[0][1], m[1][1]);
    (rot1.compose(right.transpose()), right)
}

/// U (columns: left singular vectors, by descending singular value) of the 3 × k matrix whose
/// columns are `columns`, as Eigen's JacobiSVD returns it; None for k < 3.
pub fn left_singular_vectors(columns: &[[f64; 3]]) -> Option<[[f64; 3]; 3]> {
    let k = columns.len();
    if k < 3 {
        return None;
    }
    let mut scale = columns
        .iter()
        .flat_map(|c| c.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if scale == 0.0 {
        scale = 1.0;
    }
    let mut w = [[0.0; 3]; 3];
    let mut u = [[0.0; 3]; 3];
    if k == 3 {
        for (j, c) in columns.iter().enumerate() {
            for i in 0..3 {
                w[i][j] = c[i] / scale;
            }
        }
        u = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    } else {
        // B = (X / scale)ᵀ, k × 3, stored by column.
        let mut b: [Vec<f64>; 3] =
            std::array::from_fn(|c| columns.iter().map(|x| x[c] / scale).collect());
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut direct: [f64; 3] = std::array::from_fn(|c| norm(&b[c]));
        let mut updated = direct;
        let downdate_threshold = f64::EPSILON.sqrt();
        let mut transpositions = [0usize; 3];
        for kk in 0..3 {
            let mut biggest = kk;
            for c in kk + 1..3 {
                if updated[c] > updated[biggest] {
                    biggest = c;
                }
            }
            transpositions[kk] = biggest;
            if biggest != kk {
                b.swap(kk, biggest);
                updated.swap(kk, biggest);
                direct.swap(kk, biggest);
            }
            // Householder vector of b[kk][kk..]: v = (1, essential), H = I − τ v vᵀ.
            let col = &mut b[kk];
            let tail_sq: f64 = col[kk + 1..].iter().map(|x| x * x).sum();
            let c0 = col[kk];
            let (tau, beta) = if tail_sq <= f64::MIN_POSITIVE {
                for x in &mut col[kk + 1..] {
                    *x = 0.0;
                }
                (0.0, c0)
            } else {
                let mut beta = (c0 * c0 + tail_sq).sqrt();
                if c0 >= 0.0 {
                    beta = -beta;
                }
                for x in &mut col[kk + 1..] {
                    *x /= c0 - beta;
                }
                ((beta - c0) / beta, beta)
            };
            col[kk] = beta;
            let essential: Vec<f64> = col[kk + 1..].to_vec();
            for j in kk + 1..3 {
                let target = &mut b[j];
                if k - kk == 1 {
                    target[kk] *= 1.0 - tau;
                } else if tau != 0.0 {
                    let dot: f64 = essential
                        .iter()
                        .zip(&target[kk + 1..])
                        .map(|(e, x)| e * x)
                        .sum::<f64>()
                        + target[kk];
                    target[kk] -= tau * dot;
                    for (x, e) in target[kk + 1..].iter_mut().zip(&essential) {
                        *x -= tau * e * dot;
                    }
                }
            }
            for j in kk + 1..3 {
                if updated[j] != 0.0 {
                    let t = b[j][kk].abs() / updated[j];
                    let t = ((1.0 + t) * (1.0 - t)).max(0.0);
                    let ratio = updated[j] / direct[j];
                    if t * ratio * ratio <= downdate_threshold {
                        direct[j] = norm(&b[j][kk + 1..]);
                        updated[j] = direct[j];
                    } else {
                        updated[j] *= t.sqrt();
                    }
                }
            }
        }
        for i in 0..3 {
            for j in 0..=i {
                w[i][j] = b[i][j]; // W = Rᵀ, R[j][i] = b[i][j] for j ≤ i
            }
        }
        let mut indices = [0usize, 1, 2];
        for (kk, &t) in transpositions.iter().enumerate() {
            indices.swap(kk, t);
        }
        for (i, &row) in indices.iter().enumerate() {
            u[row][i] = 1.0;
        }
    }
    let precision = 2.0 * f64::EPSILON;
    let mut max_diag = (0..3).map(|i| w[i][i].abs()).fold(0.0f64, f64::max);
    let mut finished = false;
    while !finished {
        finished = true;
        for p in 1..3 {
            for q in 0..p {
                let threshold = f64::MIN_POSITIVE.max(precision * max_diag);
                if w[p][q].abs() > threshold || w[q][p].abs() > threshold {
                    finished = false;
                    let (left, right) = jacobi_2x2(&w, p, q);
                    rotate_rows(&mut w, p, q, left);
                    rotate_cols(&mut u, p, q, left.transpose());
                    rotate_cols(&mut w, p, q, right);
                    max_diag = max_diag.max(w[p][p].abs().max(w[q][q].abs()));
                }
            }
        }
    }
    let mut sv = [0.0; 3];
    for i in 0..3 {
        sv[i] = w[i][i].abs();
        if w[i][i] < 0.0 {
            for row in u.iter_mut() {
                row[i] = -row[i];
            }
        }
    }
    for i in 0..3 {
        let mut pos = i;
        for j in i + 1..3 {
            if sv[j] > sv[pos] {
                pos = j;
            }
        }
        if pos != i {
            sv.swap(i, pos);
            for row in u.iter_mut() {
                row.swap(i, pos);
            }
        }
    }
    Some(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// U is orthonormal, diagonalizes X Xᵀ, and orders the singular values descending.
    fn check(cols: &[[f64; 3]]) {
        let u = left_singular_vectors(cols).unwrap();
        let proj = |c: usize| -> Vec<f64> {
            cols.iter()
                .map(|x| (0..3).map(|r| u[r][c] * x[r]).sum::<f64>())
                .collect()
        };
        let p: Vec<Vec<f64>> = (0..3).map(proj).collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let sv: Vec<f64> = p.iter().map(|v| dot(v, v)).collect();
        assert!(sv[0] >= sv[1] && sv[1] >= sv[2], "{sv:?}");
        for a in 0..3 {
            for b in 0..3 {
                let d: f64 = (0..3).map(|r| u[r][a] * u[r][b]).sum();
                assert!((d - f64::from(u8::from(a == b))).abs() < 1e-14);
                if a != b {
                    assert!(dot(&p[a], &p[b]).abs() < 1e-12 * sv[0]);
                }
            }
        }
    }

    #[test]
    fn u_is_orthonormal_diagonalizing_and_ordered() {
        let cols: Vec<[f64; 3]> = (0..12)
            .map(|i| {
                let t = i as f64;
                [3.0 * t.cos(), 2.0 * t.sin() + 0.5, 0.1 * (1.7 * t).sin()]
            })
            .collect();
        check(&cols);
        check(&cols[..3]);
        assert!(left_singular_vectors(&cols[..2]).is_none());
    }
}
