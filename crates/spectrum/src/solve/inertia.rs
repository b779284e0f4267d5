//! Counting eigenvalues below a threshold by Sylvester's law of inertia.
//!
//! `S − τM = L D Lᵀ` is congruent to D, so the number of eigenvalues of `S φ = λ M φ` below τ equals the
//! number of negative entries of D. faer's sparse LDLᵀ does not pivot; on the indefinite shifted FEM
//! matrices met here its pivots stay well away from zero, and a zero pivot is reported, not guessed.
//! Cost: one sparse factorization.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::supernodal::SupernodalLdltRef;
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::{Par, Side};

use crate::eigen::EigenError;
use crate::mass::Mass;
use crate::sparse::Csc;
use crate::symbolic::cholesky_symbolic;

/// The number of eigenvalues of `S φ = λ M φ` strictly below `tau`.
pub fn count_eigenvalues_below(
    stiffness: &Csc,
    mass: &Mass,
    tau: f64,
) -> Result<usize, EigenError> {
    let fail = |reason: String| EigenError::Factorization { shift: tau, reason };
    let shifted = mass.shifted(stiffness, tau);
    let symbolic = cholesky_symbolic(&shifted, tau)?;
    let mut values = vec![0.0; symbolic.len_val()];
    let mut buffer = MemBuffer::new(
        symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
    );
    symbolic
        .factorize_numeric_ldlt(
            &mut values,
            shifted.as_ref(),
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        )
        .map_err(|e| fail(format!("LDLᵀ for the inertia count: {e:?}")))?;
    let mut pivots = Vec::with_capacity(shifted.nrows());
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            // Unit lower factor by columns, D on the diagonal: the first entry of each column.
            let (col_ptr, row_idx) = (s.col_ptr(), s.row_idx());
            for j in 0..s.nrows() {
                let first = col_ptr[j];
                debug_assert_eq!(row_idx[first], j);
                pivots.push(values[first]);
            }
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let factor = SupernodalLdltRef::new(s, &values);
            for node in 0..s.n_supernodes() {
                let block = factor.supernode(node).val();
                for i in 0..block.ncols() {
                    pivots.push(block[(i, i)]);
                }
            }
        }
    }
    if pivots.iter().any(|&d| d == 0.0 || !d.is_finite()) {
        return Err(fail(
            "a zero pivot: τ is an eigenvalue to rounding; move it".into(),
        ));
    }
    Ok(pivots.iter().filter(|&&d| d < 0.0).count())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laplacian::{BoundaryCondition, Laplacian};
    use crate::mass::MassKind;
    use crate::shapes;

    #[test]
    fn counts_the_icosphere_levels() {
        // Eigenvalues about 0, 2 (×3), 6 (×5), 12 (×7).
        let mesh = shapes::icosphere(3);
        for kind in [MassKind::Lumped, MassKind::Consistent] {
            let l = Laplacian::assemble(&mesh, kind, BoundaryCondition::Neumann);
            let count = |tau| count_eigenvalues_below(&l.stiffness, &l.mass, tau).unwrap();
            assert_eq!(
                [count(-0.5), count(1.0), count(4.0), count(9.0), count(15.0)],
                [0, 1, 4, 9, 16]
            );
        }
    }
}
