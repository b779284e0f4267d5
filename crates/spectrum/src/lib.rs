//! Linear-FEM Laplace–Beltrami spectra of triangle meshes.
//!
//! The pipeline follows the data: a mesh file ([`io`]) becomes a polygon soup, then a clean manifold
//! [`Mesh`]; the cotangent stiffness S ([`cotan`]) and the mass M ([`mass`]) form a [`Laplacian`]
//! under a [`BoundaryCondition`] (exact Dirichlet by default); the k smallest eigenvalues of
//! `S φ = λ M φ` come from shift-invert block Krylov–Schur on faer's sparse Cholesky ([`lanczos`];
//! its block solves are our own, with the right-hand sides interleaved),
//! or a dense solver for tiny problems, and are returned as a [`Spectrum`] that carries its
//! [`Recipe`]. Eigenvalues are in (file units)⁻²: scaling a mesh by s divides them by s².
//!
//! ```no_run
//! use spectrum::{load_mesh, compute_spectrum, CleanOptions, EigenOptions, Recipe};
//!
//! let (mesh, _report) = load_mesh("hand.obj".as_ref(), &CleanOptions::default())?;
//! let (spectrum, _) = compute_spectrum(&mesh, &Recipe::default(), &EigenOptions::default(), false)?;
//! println!("λ1 = {} (area {})", spectrum.eigenvalues[0], spectrum.area);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

// Rooms by stage: reading files, the mesh and its cleaning, the operators, the eigensolvers; the
// entry point, the spectrum and its record at the top. Every module keeps its old path too
// (`spectrum::cotan`, `spectrum::lanczos`, ...), re-exported below.
pub mod io;
pub mod mesh;
pub mod notes;
pub mod operator;
pub mod pipeline;
pub mod record;
pub mod solve;
pub mod spectrum;

pub use mesh::{boundary, edges, shapes};
pub(crate) use mesh::{buckets, repair, weld};
pub(crate) use operator::subsample;
pub use operator::{cotan, intrinsic, laplacian, mass, pointcloud, sparse, svd3, tufted};
pub(crate) use solve::{basis_dots, block_solve, dense, phase_times};
pub use solve::{eigen, inertia, lanczos, ordering, symbolic};

use std::path::{Path, PathBuf};

/// Whether the CPU has AVX2 and FMA, which the block solve and the basis dot products use where
/// present (checked at run time; the result is cached by the standard library).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

pub use eigen::{
    smallest_eigenpairs, EigenError, EigenOptions, Eigenpairs, SolverStats, EIGENVALUE_TOLERANCE,
    EIGENVECTOR_TOLERANCE,
};
pub use io::{LoadError, PolygonSoup};
pub use laplacian::{BoundaryCondition, Laplacian, LaplacianKind};
pub use mass::{Mass, MassKind};
pub use mesh::{CleanOptions, CleanReport, Holes, Mesh, MeshError, VertexMap};
pub use notes::Note;
pub use pipeline::{compute, operator, Computed, Operator, Report, Source, SpectrumOptions};
pub use pointcloud::{CloudReport, PointCloud, PointCloudError, PointCloudOptions};
pub use record::{FailureRecord, SpectrumRecord};
pub use spectrum::{
    compute_spectrum, spectrum_of_laplacian, zero_level, Recipe, ShapeCounts, Spectrum,
    SpectrumError,
};
pub use tufted::{RawMesh, TuftedError};

/// Any failure on the way from a file to a spectrum, with the file it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: {source}", path.display())]
    Load { path: PathBuf, source: LoadError },
    #[error("{}: {source}", path.display())]
    Mesh { path: PathBuf, source: MeshError },
    #[error("{}: {source}", path.display())]
    PointCloud {
        path: PathBuf,
        source: PointCloudError,
    },
    #[error("{}: {source}", path.display())]
    Tufted { path: PathBuf, source: TuftedError },
    #[error("{}: {source}", path.display())]
    Spectrum {
        path: PathBuf,
        source: SpectrumError,
    },
}

impl Error {
    /// The problem without the file's name (for a record that names the file in its own field).
    pub fn problem(&self) -> String {
        match self {
            Error::Load { source, .. } => source.to_string(),
            Error::Mesh { source, .. } => source.to_string(),
            Error::PointCloud { source, .. } => source.to_string(),
            Error::Tufted { source, .. } => source.to_string(),
            Error::Spectrum { source, .. } => source.to_string(),
        }
    }
}

/// Reads a mesh file (by extension: obj, gltf, glb, ply, off, stl) and cleans it into a [`Mesh`].
pub fn load_mesh(path: &Path, options: &CleanOptions) -> Result<(Mesh, CleanReport), Error> {
    let soup = io::read_path(path).map_err(|source| Error::Load {
        path: path.to_owned(),
        source,
    })?;
    Mesh::from_soup(&soup, options).map_err(|source| Error::Mesh {
        path: path.to_owned(),
        source,
    })
}
