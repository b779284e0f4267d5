//! The symbolic Cholesky analysis of `K = S − σM` (AMD ordering, or nested dissection into parts
//! AMD orders above `ordering::PART_LIMIT` unknowns; elimination tree, supernodes),
//! memoized per thread for the last few sparsity patterns analysed.
//!
//! Datasets of deformable shapes are often registered: every pose of a body model, every part that
//! one mask cuts from those poses, has the same connectivity, so the same pattern of K. A batch of
//! them then orders and analyses each pattern once per worker thread and only refactors the
//! numbers (measured with `examples/registered_batch.rs`: `benches/RESULTS.md`, *Registered
//! batches: the symbolic analysis memoized*). A thread
//! keeps the [`MEMO_ENTRIES`] patterns it used last (the parts A and B of a dataset alternate),
//! together at most [`MEMO_LIMIT`] stored entries: a big mesh is analysed and not kept (it gains
//! nothing from a memo and should not leave its analysis behind). Patterns compare exactly (column
//! pointers and row indices), so a reuse gives bitwise the same factor, and so the same spectrum,
//! as a fresh analysis.

use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::sync::Arc;

use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::{SupernodalThreshold, SymbolicSupernodalParams};
use faer::Side;

use crate::eigen::EigenError;
use crate::ordering::{dissection_amd, PART_LIMIT};
use crate::sparse::Csc;

/// Patterns a thread keeps.
pub const MEMO_ENTRIES: usize = 8;

/// Stored entries of K (both triangles) that a thread's patterns may hold together: a 140k-vertex
/// mesh alone, or eight of 17k; at most ~8 MB of patterns plus their analyses.
pub const MEMO_LIMIT: usize = 1 << 20;

/// Supernode amalgamation: two adjacent supernodes of at most 8 columns together merge when
/// under half the merged block would be explicit zeros. faer's default (up to 4 columns at any
/// fill, 16 at 80 %, 48 at 10 %, then 5 %) suits one factorization followed by a few solves; the
/// eigensolver runs ~20 block solves per factorization, which read every stored zero again.
/// Fewer stored zeros make the solves faster for a slightly slower factorization. The supernodal
/// layout is used at every size, also where faer's heuristic would pick the simplicial one.
/// Measured: `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*).
const SUPERNODE_RELAXATION: &[(usize, f64)] = &[(8, 0.5)];

/// A pattern and its analysis.
struct Memo {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: Arc<SymbolicCholesky<usize>>,
}

thread_local! {
    /// Most recently used first.
    static MEMO: RefCell<VecDeque<Memo>> = const { RefCell::new(VecDeque::new()) };
    static REUSES: Cell<usize> = const { Cell::new(0) };
}

/// The symbolic analysis (AMD ordering, lower triangle) of `matrix`, from this thread's memo when
/// its pattern is there. `shift` only names the matrix in an error.
pub(crate) fn cholesky_symbolic(
    matrix: &Csc,
    shift: f64,
) -> Result<Arc<SymbolicCholesky<usize>>, EigenError> {
    let pattern = matrix.symbolic();
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    let found = MEMO.with_borrow_mut(|memo| {
        let at = memo
            .iter()
            .position(|m| m.col_ptr == col_ptr && m.row_idx == row_idx)?;
        let hit = memo.remove(at).expect("found");
        let symbolic = Arc::clone(&hit.symbolic);
        memo.push_front(hit);
        Some(symbolic)
    });
    if let Some(symbolic) = found {
        REUSES.set(REUSES.get() + 1);
        return Ok(symbolic);
    }
    let params = CholeskySymbolicParams {
        supernodal_params: SymbolicSupernodalParams {
            relax: Some(SUPERNODE_RELAXATION),
        },
        // faer picks the simplicial factorization for small or sparse factors (cap_7k, a 5k
        // batch mesh) by the flops of one factorization; the eigensolver then solves ~20 blocks
        // with it, which the supernodal layout serves better (see `SUPERNODE_RELAXATION`).
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    };
    // Large patterns: nested dissection down to parts AMD orders quickly (`ordering`).
    let dissection = (pattern.nrows() > PART_LIMIT)
        .then(|| dissection_amd(pattern))
        .flatten();
    let ordering = match &dissection {
        Some((forward, inverse)) => {
            SymmetricOrdering::Custom(PermRef::new_checked(forward, inverse, forward.len()))
        }
        None => SymmetricOrdering::Amd,
    };
    let symbolic = Arc::new(
        factorize_symbolic_cholesky(pattern, Side::Lower, ordering, params).map_err(|e| {
            EigenError::Factorization {
                shift,
                reason: format!("{e:?}"),
            }
        })?,
    );
    if row_idx.len() <= MEMO_LIMIT {
        MEMO.with_borrow_mut(|memo| {
            memo.push_front(Memo {
                col_ptr: col_ptr.to_vec(),
                row_idx: row_idx.to_vec(),
                symbolic: Arc::clone(&symbolic),
            });
            let mut kept = 0;
            let keep = memo
                .iter()
                .take(MEMO_ENTRIES)
                .take_while(|m| {
                    kept += m.row_idx.len();
                    kept <= MEMO_LIMIT
                })
                .count();
            memo.truncate(keep);
        });
    }
    Ok(symbolic)
}

/// Empties this thread's memo (its memory, and the reuse: the next matrices are analysed anew).
pub fn forget_on_this_thread() {
    MEMO.with_borrow_mut(VecDeque::clear);
}

/// How many analyses this thread has taken from its memo (for tests).
#[cfg(test)]
pub(crate) fn reuses_on_this_thread() -> usize {
    REUSES.get()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laplacian::{BoundaryCondition, Laplacian};
    use crate::mass::MassKind;
    use crate::{compute_spectrum, shapes, EigenOptions, Mesh, Recipe};

    /// The hemisphere with every vertex moved (same connectivity, another geometry).
    fn bent(rings: usize) -> Mesh {
        shapes::hemisphere(rings).map_positions(|p| {
            [
                p[0] * (1.0 + 0.3 * p[2]),
                p[1],
                p[2] * 0.8 + 0.1 * p[0] * p[0],
            ]
        })
    }

    #[test]
    fn a_second_mesh_with_the_same_connectivity_reuses_the_analysis_bitwise() {
        let recipe = Recipe::default();
        let options = EigenOptions::default();
        let (first, second) = (shapes::hemisphere(40), bent(40));
        // A fresh thread has an empty memo: these are analyses from scratch.
        let fresh = std::thread::spawn(move || {
            let s = compute_spectrum(&second, &Recipe::default(), &EigenOptions::default(), false);
            (s.unwrap().0.eigenvalues, reuses_on_this_thread())
        })
        .join()
        .unwrap();
        assert_eq!(fresh.1, 0);
        let before = reuses_on_this_thread();
        compute_spectrum(&first, &recipe, &options, false).unwrap();
        let reused = compute_spectrum(&bent(40), &recipe, &options, false)
            .unwrap()
            .0;
        assert_eq!(reuses_on_this_thread(), before + 1);
        assert_eq!(reused.eigenvalues, fresh.0);
        assert_ne!(
            reused.eigenvalues,
            compute_spectrum(&first, &recipe, &options, false)
                .unwrap()
                .0
                .eigenvalues
        );
    }

    #[test]
    fn other_patterns_are_analysed_anew_and_kept_too() {
        let a = Laplacian::assemble(
            &shapes::hemisphere(30),
            MassKind::Lumped,
            BoundaryCondition::Dirichlet,
        );
        let b = Laplacian::assemble(
            &shapes::hemisphere(31),
            MassKind::Lumped,
            BoundaryCondition::Dirichlet,
        );
        let before = reuses_on_this_thread();
        let sa = cholesky_symbolic(&a.stiffness, 0.0).unwrap();
        let sb = cholesky_symbolic(&b.stiffness, 0.0).unwrap();
        assert_eq!(reuses_on_this_thread(), before);
        assert_ne!(sa.nrows(), sb.nrows());
        // Alternating patterns are both kept.
        let again = [&b, &a, &b].map(|l| cholesky_symbolic(&l.stiffness, 0.0).unwrap());
        assert!(Arc::ptr_eq(&sb, &again[0]) && Arc::ptr_eq(&sa, &again[1]));
        assert_eq!(reuses_on_this_thread(), before + 3);
        forget_on_this_thread();
        let fresh = cholesky_symbolic(&b.stiffness, 0.0).unwrap();
        assert!(!Arc::ptr_eq(&sb, &fresh));
        assert_eq!(reuses_on_this_thread(), before + 3);
    }
}
