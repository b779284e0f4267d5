//! The eigensolvers, which know nothing of meshes: [`eigen::smallest_eigenpairs`] picks the dense
//! solver (`dense`, tiny problems) or shift-invert block Krylov–Schur ([`lanczos`]) on faer's sparse
//! Cholesky, factored after the [`ordering`] (nested dissection for large problems) and the memoized
//! [`symbolic`] analysis; the block solves (`block_solve`) and the basis dot products
//! (`basis_dots`) are our own; [`inertia`] certifies a result by Sylvester's law; `phase_times`
//! times the phases under the `phase-times` feature.

pub(crate) mod basis_dots;
pub(crate) mod block_solve;
pub(crate) mod dense;
pub mod eigen;
pub mod inertia;
pub mod lanczos;
pub mod ordering;
pub(crate) mod phase_times;
pub mod symbolic;
