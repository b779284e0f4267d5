//! A truncated spectrum and the recipe that made it.

use faer::Mat;

use crate::eigen::{smallest_eigenpairs, EigenError, EigenOptions, SolverStats};
use crate::laplacian::{BoundaryCondition, Laplacian, LaplacianKind};
use crate::mass::MassKind;
use crate::mesh::Mesh;
use crate::mesh::VertexMap;

/// How a spectrum is computed. Two spectra are comparable only when their recipes agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Recipe {
    /// Number of eigenvalues requested.
    pub k: usize,
    pub bc: BoundaryCondition,
    pub mass: MassKind,
    /// Which Laplacian; absent in JSON written before point clouds existed, meaning cotan.
    #[serde(default)]
    pub laplacian: LaplacianKind,
}

impl Default for Recipe {
    /// k = 20, Dirichlet, lumped mass: the paper's recipe.
    fn default() -> Self {
        Self {
            k: 20,
            bc: BoundaryCondition::Dirichlet,
            mass: MassKind::Lumped,
            laplacian: LaplacianKind::Cotan,
        }
    }
}

/// Eigenvalues of magnitude at most this fraction of the largest one are 0 within the solver's
/// accuracy ([`zero_level`]).
pub const ZERO_FRACTION: f64 = 1e-10;

/// The magnitude below which an eigenvalue among `eigenvalues` is 0 within the solver's accuracy:
/// [`ZERO_FRACTION`] · max(max |λ|, 1 / `area`) (the shape's area when known: λ·A is unit-free, a
/// sphere's λ2·A = 8π, so 1 / A is the spectrum's scale even when every λ computed is 0, as for
/// k closed components). A closed surface's λ1 = 0 comes out as ±1e-14 relative to its λ_k (the
/// shift-invert solves' rounding, and the residual tolerance's error ≈ tolerance² λ); a Dirichlet
/// λ1, however small the boundary, is many orders above 1e-10 λ_k.
pub fn zero_level(eigenvalues: &[f64], area: Option<f64>) -> f64 {
    let scale = area.filter(|a| *a > 0.0).map_or(0.0, |a| 1.0 / a);
    ZERO_FRACTION * eigenvalues.iter().fold(scale, |m: f64, v| m.max(v.abs()))
}

/// The k smallest eigenvalues of a mesh, ascending, in (file units)⁻², with what made them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Spectrum {
    pub eigenvalues: Vec<f64>,
    pub recipe: Recipe,
    pub vertices: usize,
    pub faces: usize,
    /// Surface area, file units².
    pub area: f64,
    pub boundary_vertices: usize,
    pub components: usize,
    pub solver: SolverStats,
}

impl Spectrum {
    /// True when the mesh has fewer unknowns than `recipe.k`, so fewer eigenvalues exist.
    pub fn is_truncated(&self) -> bool {
        self.eigenvalues.len() < self.recipe.k
    }
}

/// Why a spectrum could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    #[error(
        "every one of the {vertices} vertices is on the boundary, so the Dirichlet problem has no \
         unknowns; use --bc neumann or a finer mesh"
    )]
    NoInterior { vertices: usize },
    #[error("k must be at least 1")]
    ZeroK,
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("the tufted and point-cloud Laplacians have lumped mass only")]
    LumpedOnly,
    #[error(transparent)]
    Tufted(#[from] crate::tufted::TuftedError),
    #[error(transparent)]
    PointCloud(#[from] crate::pointcloud::PointCloudError),
}

/// Computes the spectrum of `mesh` by `recipe`; with `want_vectors`, also the eigenfunctions as
/// columns of a (vertices × count) matrix, M-orthonormal, zero on the boundary under Dirichlet.
///
/// `recipe.laplacian` picks the operator: tufted (mollification 1e-5) or the point-cloud
/// Laplacian of the mesh's vertices (default [`crate::PointCloudOptions`]) work on a clean mesh
/// too. This is [`crate::compute`] on a mesh already built: files, arrays and other options go
/// there.
pub fn compute_spectrum(
    mesh: &Mesh,
    recipe: &Recipe,
    options: &EigenOptions,
    want_vectors: bool,
) -> Result<(Spectrum, Option<Mat<f64>>), SpectrumError> {
    use crate::pipeline::{solve, Operand, SpectrumOptions};
    if recipe.laplacian != LaplacianKind::Cotan && recipe.mass != MassKind::Lumped {
        return Err(SpectrumError::LumpedOnly);
    }
    let options = SpectrumOptions {
        recipe: *recipe,
        eigen: options.clone(),
        vectors: want_vectors,
        ..SpectrumOptions::default()
    };
    let every_vertex = VertexMap::identity(mesh.vertex_count());
    let solved = match recipe.laplacian {
        LaplacianKind::Cotan => solve(Operand::Cotan(mesh), &options, &every_vertex)?,
        LaplacianKind::Tufted => {
            let raw = crate::tufted::RawMesh::from_mesh(mesh);
            solve(Operand::Tufted(&raw), &options, &every_vertex)?
        }
        LaplacianKind::PointCloud => {
            let (cloud, _) = crate::pointcloud::PointCloud::new(mesh.positions())?;
            let rows = VertexMap::from_sources(cloud.source_indices(), cloud.input_count());
            solve(Operand::Cloud(&cloud), &options, &rows)?
        }
    };
    Ok(solved)
}

/// Sizes of the shape a [`Laplacian`] was built from, copied into its [`Spectrum`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeCounts {
    pub vertices: usize,
    pub faces: usize,
    /// File units²; sets the eigensolver's default shift.
    pub area: f64,
    pub components: usize,
}

impl ShapeCounts {
    /// The counts of a triangle mesh whose every vertex a triangle uses ([`Mesh`], or a
    /// [`crate::RawMesh`]).
    pub fn of_triangles(positions: &[[f64; 3]], triangles: &[[usize; 3]]) -> Self {
        Self {
            vertices: positions.len(),
            faces: triangles.len(),
            area: crate::mesh::surface_area(positions, triangles),
            components: crate::mesh::component_count(positions.len(), triangles),
        }
    }
}

/// The spectrum of an assembled `laplacian` (any [`LaplacianKind`]); `recipe.k`, `recipe.bc` and
/// `recipe.laplacian` must describe how it was built. Eigenvectors, if asked for, have one row per
/// `shape.vertices`, zero where the vertex is not an unknown.
pub fn spectrum_of_laplacian(
    laplacian: &Laplacian,
    recipe: &Recipe,
    options: &EigenOptions,
    want_vectors: bool,
    shape: ShapeCounts,
) -> Result<(Spectrum, Option<Mat<f64>>), SpectrumError> {
    spectrum_in_order(laplacian, recipe, options, want_vectors, shape, None)
}

/// [`spectrum_of_laplacian`] with the eigenvector rows in the order of `input` (each input vertex
/// → the shape's vertex) when given: the solver's rows go there in one copy.
pub(crate) fn spectrum_in_order(
    laplacian: &Laplacian,
    recipe: &Recipe,
    options: &EigenOptions,
    want_vectors: bool,
    shape: ShapeCounts,
    input: Option<&VertexMap>,
) -> Result<(Spectrum, Option<Mat<f64>>), SpectrumError> {
    if recipe.k == 0 {
        return Err(SpectrumError::ZeroK);
    }
    if laplacian.dim() == 0 {
        return Err(SpectrumError::NoInterior {
            vertices: shape.vertices,
        });
    }
    let pairs = smallest_eigenpairs(
        &laplacian.stiffness,
        &laplacian.mass,
        recipe.k,
        want_vectors,
        shape.area,
        options,
    )?;
    let vectors = pairs.vectors.map(|v| {
        let rows = match input {
            Some(input) => input.then(&laplacian.rows()),
            None => laplacian.rows(),
        };
        rows.to_input_order(&v)
    });
    let spectrum = Spectrum {
        eigenvalues: pairs.values,
        recipe: *recipe,
        vertices: shape.vertices,
        faces: shape.faces,
        area: shape.area,
        boundary_vertices: laplacian.boundary_vertex_count,
        components: shape.components,
        solver: pairs.stats,
    };
    Ok((spectrum, vectors))
}

#[cfg(test)]
mod tests {
    use super::zero_level;

    #[test]
    fn a_closed_surfaces_rounding_zero_is_below_the_level() {
        let closed: [f64; 5] = [-1.276756e-14, 2.917, 2.92, 8.8, 61.7];
        assert!(closed[0].abs() <= zero_level(&closed, None));
        assert!(closed[1] > zero_level(&closed, None));
        assert_eq!(zero_level(&[], None), 0.0);
        // Every eigenvalue 0 (k closed components): the area gives the scale.
        let components: [f64; 3] = [-2.5e-13, -1.7e-13, 6.8e-14];
        assert!(components
            .iter()
            .all(|l| l.abs() <= zero_level(&components, Some(0.5))));
    }
}
