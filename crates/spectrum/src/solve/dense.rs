//! Small generalized eigenproblems, solved densely: with `M = L Lᵀ`, the eigenvalues of
//! `L⁻¹ S L⁻ᵀ` (a diagonal `L = M^{1/2}` when the mass is lumped). Cost O(n³); used for n ≤ a few
//! hundred, where it returns every eigenpair.

use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Par, Side};

use crate::eigen::{EigenError, Eigenpairs, SolverStats};
use crate::mass::Mass;
use crate::sparse::Csc;

pub(crate) fn smallest_eigenpairs(
    stiffness: &Csc,
    mass: &Mass,
    k: usize,
    want_vectors: bool,
) -> Result<Eigenpairs, EigenError> {
    let n = stiffness.nrows();
    let mut c = stiffness.to_dense();
    let mut cholesky = None;
    match mass {
        Mass::Lumped(d) => {
            if d.iter().any(|&x| !(x > 0.0)) {
                return Err(EigenError::SingularMass);
            }
            for j in 0..n {
                for i in 0..n {
                    c[(i, j)] /= (d[i] * d[j]).sqrt();
                }
            }
        }
        Mass::Consistent(m) => {
            let llt = m
                .to_dense()
                .llt(Side::Lower)
                .map_err(|_| EigenError::SingularMass)?;
            let l = llt.L().to_owned();
            solve_lower_triangular_in_place(l.as_ref(), c.as_mut(), Par::Seq);
            let mut ct = c.transpose().to_owned();
            solve_lower_triangular_in_place(l.as_ref(), ct.as_mut(), Par::Seq);
            c = ct;
            cholesky = Some(l);
        }
    }
    // Symmetrize away rounding before the symmetric eigensolver.
    for j in 0..n {
        for i in 0..j {
            let avg = 0.5 * (c[(i, j)] + c[(j, i)]);
            c[(i, j)] = avg;
            c[(j, i)] = avg;
        }
    }
    let evd = c
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| EigenError::Factorization {
            shift: 0.0,
            reason: format!("dense eigensolver failed: {e:?}"),
        })?;
    let count = k.min(n);
    let s = evd.S();
    let values: Vec<f64> = (0..count).map(|i| s[i]).collect();
    let vectors = want_vectors.then(|| {
        let mut u = evd.U().subcols(0, count).to_owned();
        match (mass, &cholesky) {
            (Mass::Lumped(d), _) => {
                for j in 0..count {
                    for i in 0..n {
                        u[(i, j)] /= d[i].sqrt();
                    }
                }
            }
            (Mass::Consistent(_), Some(l)) => {
                solve_upper_triangular_in_place(l.transpose(), u.as_mut(), Par::Seq);
            }
            (Mass::Consistent(_), None) => unreachable!("consistent mass always has its factor"),
        }
        u
    });
    Ok(Eigenpairs {
        values,
        vectors,
        stats: SolverStats {
            method: "dense",
            ..Default::default()
        },
    })
}
