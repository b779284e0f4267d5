//! The generalized symmetric eigenproblem `S φ = λ M φ`: its options, results and errors, and the
//! choice between the dense solver (small problems) and block Krylov–Schur (everything else).

use faer::Mat;

use crate::inertia::count_eigenvalues_below;
use crate::mass::Mass;
use crate::sparse::Csc;
use crate::{dense, lanczos};

/// Problems with at most this many unknowns are solved densely (all eigenpairs, exactly).
pub const DENSE_LIMIT: usize = 400;

/// Tuning of the eigensolver; the defaults suit every mesh we know of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EigenOptions {
    /// Converged when the shift-inverted residual `‖OP y − θ y‖_M ≤ tolerance · θ`; the eigenvalue
    /// error is then about `tolerance²` relative, an eigenvector's about `tolerance`. `None` picks
    /// [`EIGENVALUE_TOLERANCE`] for eigenvalues alone and [`EIGENVECTOR_TOLERANCE`] with vectors.
    pub tolerance: Option<f64>,
    /// Thick restarts before giving up with [`EigenError::NotConverged`].
    pub max_restarts: usize,
    /// Vectors per Krylov block; `None` picks `clamp(k / 4, 5, 8)`. A block at least as wide as the
    /// largest multiplicity finds every copy of a repeated eigenvalue (5: the icosahedral group's
    /// largest, the icosphere's quintuples; narrower blocks missed a copy there at k = 9 and 16).
    pub block_size: Option<usize>,
    /// Basis columns before a thick restart; `None` picks `3k + 2b`.
    pub basis_size: Option<usize>,
    /// Seed of the random start block; the same seed gives bitwise the same result.
    pub seed: u64,
    /// The shift σ (below the smallest wanted eigenvalue). `None` picks `−0.1 · 4π / area`.
    pub shift: Option<f64>,
    /// Certify the result with an inertia count (one more factorization): every eigenvalue below
    /// the top cluster must have been found; if not, the solve is repeated with wider blocks.
    pub verify: bool,
}

/// The default tolerance of an eigenvalue-only solve (the eigenvalue error is about its square,
/// relative): the loosest at which the eigenvalues still agree with a 1e-10 run to rounding, as
/// 1e-8's do, with fewer solves. Measured: `benches/RESULTS.md` (*What changed on 2026-12-24*,
/// and *Tuning measurements behind the solver's constants*).
pub const EIGENVALUE_TOLERANCE: f64 = 1e-7;

/// The default tolerance of a solve for eigenvectors: an eigenvector's error is about the
/// tolerance itself, so it is kept tighter than [`EIGENVALUE_TOLERANCE`]. Measured:
/// `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*).
pub const EIGENVECTOR_TOLERANCE: f64 = 1e-8;

impl EigenOptions {
    /// The residual tolerance of a solve, with or without eigenvectors.
    pub fn tolerance_for(&self, want_vectors: bool) -> f64 {
        self.tolerance.unwrap_or(if want_vectors {
            EIGENVECTOR_TOLERANCE
        } else {
            EIGENVALUE_TOLERANCE
        })
    }
}

impl Default for EigenOptions {
    fn default() -> Self {
        Self {
            tolerance: None,
            max_restarts: 500,
            block_size: None,
            basis_size: None,
            seed: 0x5eed_5eed,
            shift: None,
            verify: false,
        }
    }
}

/// Eigenvalues (ascending) and, if asked for, M-orthonormal eigenvectors as columns.
#[derive(Debug, Clone)]
pub struct Eigenpairs {
    pub values: Vec<f64>,
    pub vectors: Option<Mat<f64>>,
    /// How the solver got there.
    pub stats: SolverStats,
}

/// Work done by the eigensolver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SolverStats {
    /// `"dense"` or `"block-krylov-schur"` (read back: `"unknown"` for any other name).
    pub method: &'static str,
    /// Columns solved with the Cholesky factor (shift-invert applications).
    pub solves: usize,
    /// Thick restarts.
    pub restarts: usize,
    /// Krylov block width.
    pub block_size: usize,
    /// Blocks that skipped the Gram–Schmidt pass over the whole basis (eigenvalue-only solves,
    /// where a block carries only one step's rounding; see `lanczos.rs`).
    pub skipped_passes: usize,
    /// An inertia count confirmed that no eigenvalue below the top cluster was missed
    /// ([`EigenOptions::verify`]; the dense solver needs no check and leaves this false).
    pub verified: bool,
}

/// Read back from a spectrum record: every field optional, the method one of the names
/// [`SolverStats::method`] holds.
impl<'de> serde::Deserialize<'de> for SolverStats {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Default, serde::Deserialize)]
        #[serde(default)]
        struct Written {
            method: String,
            solves: usize,
            restarts: usize,
            block_size: usize,
            skipped_passes: usize,
            verified: bool,
        }
        let w = Written::deserialize(d)?;
        Ok(Self {
            method: ["dense", "block-krylov-schur"]
                .into_iter()
                .find(|known| *known == w.method)
                .unwrap_or("unknown"),
            solves: w.solves,
            restarts: w.restarts,
            block_size: w.block_size,
            skipped_passes: w.skipped_passes,
            verified: w.verified,
        })
    }
}

/// Why the eigenproblem could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EigenError {
    #[error("there are no unknowns to solve for")]
    Empty,
    #[error(
        "the eigensolver did not converge: {converged} of {wanted} eigenvalues after {restarts} \
         restarts (worst relative residual {worst_residual:.1e})"
    )]
    NotConverged {
        converged: usize,
        wanted: usize,
        restarts: usize,
        worst_residual: f64,
    },
    #[error("the shifted matrix S - σM (σ = {shift}) is not positive definite: {reason}")]
    Factorization { shift: f64, reason: String },
    #[error(
        "the inertia count finds {expected} eigenvalues below {threshold}, the solver found {found}, \
         even with blocks of {block_size}"
    )]
    MissedEigenvalues {
        expected: usize,
        found: usize,
        threshold: f64,
        block_size: usize,
    },
    #[error("the mass matrix is not positive definite (a vertex without area?)")]
    SingularMass,
}

/// The `k` smallest eigenpairs of `S φ = λ M φ` (fewer when the problem has fewer unknowns).
///
/// `S` must be symmetric positive semi-definite and `M` symmetric positive definite, both with both
/// triangles stored. `area_hint` (the mesh area) sets the default shift's scale.
pub fn smallest_eigenpairs(
    stiffness: &Csc,
    mass: &Mass,
    k: usize,
    want_vectors: bool,
    area_hint: f64,
    options: &EigenOptions,
) -> Result<Eigenpairs, EigenError> {
    let n = stiffness.nrows();
    if n == 0 || k == 0 {
        return Err(EigenError::Empty);
    }
    let block = options.block_size.unwrap_or((k / 4).clamp(5, 8)).max(1);
    // The dense solver returns every eigenpair exactly: nothing to verify.
    if n <= DENSE_LIMIT || n < 3 * lanczos::basis_columns(k, block) {
        return dense::smallest_eigenpairs(stiffness, mass, k, want_vectors);
    }
    let scale = if area_hint > 0.0 && area_hint.is_finite() {
        4.0 * std::f64::consts::PI / area_hint
    } else {
        1.0
    };
    let shift = options.shift.unwrap_or(-0.1 * scale);
    let mut block = block;
    loop {
        let pairs =
            lanczos::smallest_eigenpairs(stiffness, mass, k, want_vectors, shift, block, options)?;
        if !options.verify {
            return Ok(pairs);
        }
        let (threshold, found) = below_top_cluster(&pairs.values);
        let expected = count_eigenvalues_below(stiffness, mass, threshold)?;
        if expected == found {
            let mut pairs = pairs;
            pairs.stats.verified = true;
            return Ok(pairs);
        }
        if block >= 32 {
            return Err(EigenError::MissedEigenvalues {
                expected,
                found,
                threshold,
                block_size: block,
            });
        }
        block *= 2;
    }
}

/// A threshold just below the largest eigenvalue's cluster (1e-6 relative), and how many of
/// `values` (ascending) lie below it. Copies inside the top cluster cannot be told from the
/// (k+1)-th eigenvalue, but they do not change the values returned.
fn below_top_cluster(values: &[f64]) -> (f64, usize) {
    let top = *values.last().expect("at least one eigenvalue");
    let scale = values.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    let threshold = top - 1e-6 * scale;
    (threshold, values.iter().filter(|&&v| v < threshold).count())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{shapes, BoundaryCondition, Laplacian, MassKind};

    /// The default block finds every copy of the icosphere's triples, quintuples and the split
    /// l = 3 level (a 3 and a 4) for every k up to 30, as the dense solver does; blocks of 3 and 4
    /// missed one at k = 9 and k = 16. (k below the block width restarts with fewer columns than
    /// the basis holds: k = 3 once kept more vectors than fit.)
    #[test]
    fn the_default_block_finds_every_copy_on_the_icosphere() {
        let mesh = shapes::icosphere(3);
        let laplacian = Laplacian::assemble(&mesh, MassKind::Lumped, BoundaryCondition::Neumann);
        let (s, m) = (&laplacian.stiffness, &laplacian.mass);
        let exact = dense::smallest_eigenpairs(s, m, 30, false).unwrap().values;
        for k in 1..=30 {
            let pairs = smallest_eigenpairs(
                s,
                m,
                k,
                false,
                4.0 * std::f64::consts::PI,
                &Default::default(),
            )
            .unwrap();
            assert_eq!(pairs.stats.method, "block-krylov-schur");
            for (got, want) in pairs.values.iter().zip(&exact) {
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "k = {k}: {got} vs {want}"
                );
            }
        }
    }

    /// An eigenvalue-only solve (tolerance 1e-7, some full Gram–Schmidt passes skipped:
    /// `lanczos.rs`'s `FullPasses`) gives the eigenvalues of the solve for eigenvectors (1e-8,
    /// none skipped) to rounding (measured: 4 passes skipped, 1.2e-14 apart); the hemisphere has more
    /// unknowns than `ordering::PART_LIMIT`, so both solves factor with the nested-dissection
    /// ordering.
    #[test]
    fn skipping_full_passes_leaves_the_eigenvalues_at_rounding() {
        let mesh = shapes::hemisphere(90);
        let laplacian = Laplacian::assemble(&mesh, MassKind::Lumped, BoundaryCondition::Dirichlet);
        let (s, m) = (&laplacian.stiffness, &laplacian.mass);
        assert!(s.nrows() > crate::ordering::PART_LIMIT);
        let solve =
            |vectors| smallest_eigenpairs(s, m, 20, vectors, mesh.area(), &Default::default());
        let (fast, strict) = (solve(false).unwrap(), solve(true).unwrap());
        assert!(fast.stats.skipped_passes > 0, "{:?}", fast.stats);
        assert_eq!(strict.stats.skipped_passes, 0);
        for (a, b) in fast.values.iter().zip(&strict.values) {
            assert!((a - b).abs() <= 1e-13 * b, "{a} vs {b}");
        }
    }

    /// `M x` for either mass.
    fn times_mass(mass: &Mass, x: faer::MatRef<'_, f64>) -> Mat<f64> {
        match mass {
            Mass::Lumped(d) => Mat::from_fn(x.nrows(), x.ncols(), |i, j| d[i] * x[(i, j)]),
            Mass::Consistent(m) => m.as_ref() * x,
        }
    }

    /// The Krylov solver's eigenvectors are M-orthonormal and solve `S φ = λ M φ`, with either
    /// mass, on a hemisphere large enough for thick restarts: the basis stays orthogonal where the
    /// orthogonalization skips its update pass ([`lanczos`]'s `ORTHOGONAL_ENOUGH`, 1e-11; measured
    /// |ΦᵀMΦ − I| 3.4e-12 lumped, 2.2e-14 when every pass updates). The residual bound is loose:
    /// the 1e-8 tolerance is on the shift-inverted residual, which leaves up to 9.4e-7 here.
    #[test]
    fn eigenvectors_are_mass_orthonormal_with_small_residuals() {
        let mesh = shapes::hemisphere(60);
        for kind in [MassKind::Lumped, MassKind::Consistent] {
            let laplacian = Laplacian::assemble(&mesh, kind, BoundaryCondition::Dirichlet);
            let (s, m) = (&laplacian.stiffness, &laplacian.mass);
            let pairs =
                smallest_eigenpairs(s, m, 20, true, mesh.area(), &Default::default()).unwrap();
            assert_eq!(pairs.stats.method, "block-krylov-schur");
            assert!(pairs.stats.restarts > 0, "{:?}", pairs.stats);
            let phi = pairs.vectors.unwrap();
            let m_phi = times_mass(m, phi.as_ref());
            let gram = phi.transpose() * &m_phi;
            let identity = Mat::<f64>::identity(20, 20);
            let loss = (&gram - &identity).norm_max();
            assert!(loss <= 1e-10, "{kind:?}: |ΦᵀMΦ − I| = {loss:e}");
            let s_phi = s.as_ref() * phi.as_ref();
            for (j, &lambda) in pairs.values.iter().enumerate() {
                let residual = (s_phi.col(j) - lambda * m_phi.col(j)).norm_l2();
                let scale = lambda * m_phi.col(j).norm_l2();
                assert!(
                    residual <= 1e-5 * scale,
                    "{kind:?}: residual {j} {residual:e} of {scale:e}"
                );
            }
        }
    }

    #[test]
    fn the_threshold_sits_below_the_top_cluster() {
        let (threshold, below) = below_top_cluster(&[0.0, 2.0, 2.0, 2.0, 6.0, 6.0 + 1e-9]);
        assert_eq!(below, 4);
        assert!(threshold > 2.0 && threshold < 6.0);
    }
}
