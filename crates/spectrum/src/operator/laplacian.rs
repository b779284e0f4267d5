//! The discrete Laplace–Beltrami operator as the matrix pair (S, M), with a boundary condition.
//!
//! The eigenproblem `S φ = λ M φ` has λ in (file units)⁻². Dirichlet removes the boundary vertices'
//! rows and columns (φ = 0 there, exactly, as opposed to a penalty); Neumann keeps every vertex.

use crate::boundary::boundary_vertices_of;
use crate::cotan::stiffness_on;
use crate::mass::{Mass, MassKind};
use crate::mesh::Mesh;
use crate::sparse::{principal_submatrix, Csc};

/// Boundary condition on the mesh boundary (edges with one face).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryCondition {
    /// φ = 0 on the boundary (the paper's choice): boundary vertices are removed.
    #[default]
    Dirichlet,
    /// ∂φ/∂n = 0 on the boundary: the natural condition, every vertex kept.
    Neumann,
}

impl BoundaryCondition {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            BoundaryCondition::Dirichlet => "dirichlet",
            BoundaryCondition::Neumann => "neumann",
        }
    }
}

/// Which discrete Laplacian made S and M; recorded in every [`crate::Recipe`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum LaplacianKind {
    /// Linear FEM on a clean manifold mesh ([`crate::cotan`], [`crate::mass`]).
    #[default]
    Cotan,
    /// Sharp & Crane's tufted Laplacian of any triangle soup ([`crate::tufted`]).
    Tufted,
    /// Sharp & Crane's point-cloud Laplacian ([`crate::pointcloud`]).
    PointCloud,
}

impl LaplacianKind {
    /// Every kind, the default first.
    pub const ALL: [LaplacianKind; 3] = [
        LaplacianKind::Cotan,
        LaplacianKind::Tufted,
        LaplacianKind::PointCloud,
    ];

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            LaplacianKind::Cotan => "cotan",
            LaplacianKind::Tufted => "tufted",
            LaplacianKind::PointCloud => "point-cloud",
        }
    }
}

/// Stiffness and mass on the unknowns of one boundary condition.
#[derive(Debug, Clone)]
pub struct Laplacian {
    /// Cotangent stiffness S (dimensionless), both triangles stored.
    pub stiffness: Csc,
    /// Mass M (file units²).
    pub mass: Mass,
    /// `unknowns[r]` is the mesh vertex of row r.
    pub unknowns: Vec<usize>,
    /// Mesh vertex count (rows before the boundary condition).
    pub vertex_count: usize,
    /// Vertices on the boundary.
    pub boundary_vertex_count: usize,
    pub boundary_condition: BoundaryCondition,
}

impl Laplacian {
    /// Assembles S and M for `mesh` and applies `bc`. Cost O(F).
    pub fn assemble(mesh: &Mesh, mass: MassKind, bc: BoundaryCondition) -> Self {
        let n = mesh.vertex_count();
        let edges = mesh.edges();
        let s = stiffness_on(mesh, edges);
        let m = Mass::assemble(mesh, mass);
        let on_boundary = boundary_vertices_of(n, edges);
        let boundary_vertex_count = on_boundary.iter().filter(|&&b| b).count();
        if bc == BoundaryCondition::Neumann || boundary_vertex_count == 0 {
            return Self {
                stiffness: s,
                mass: m,
                unknowns: (0..n).collect(),
                vertex_count: n,
                boundary_vertex_count,
                boundary_condition: bc,
            };
        }
        let (new_index, unknowns) = kept_rows(n, |v| !on_boundary[v]);
        let interior = unknowns.len();
        Self {
            stiffness: principal_submatrix(&s, &new_index, interior),
            mass: m.restrict(&new_index, interior),
            unknowns,
            vertex_count: n,
            boundary_vertex_count,
            boundary_condition: bc,
        }
    }

    /// S and a lumped mass on every vertex, restricted to the vertices with positive mass (a vertex
    /// that no triangle uses has none) and, under Dirichlet, off the boundary.
    ///
    /// As for meshes, Dirichlet with no boundary vertex at all is the Neumann problem.
    pub fn from_lumped(
        stiffness: Csc,
        mass: Vec<f64>,
        on_boundary: &[bool],
        bc: BoundaryCondition,
    ) -> Self {
        let n = mass.len();
        let used = |v: usize| mass[v] > 0.0;
        let boundary_vertex_count = (0..n).filter(|&v| used(v) && on_boundary[v]).count();
        let drop_boundary = bc == BoundaryCondition::Dirichlet && boundary_vertex_count > 0;
        let (new_index, unknowns) = kept_rows(n, |v| used(v) && !(drop_boundary && on_boundary[v]));
        let m = unknowns.len();
        let (stiffness, mass) = if m == n {
            (stiffness, Mass::Lumped(mass))
        } else {
            (
                principal_submatrix(&stiffness, &new_index, m),
                Mass::Lumped(mass).restrict(&new_index, m),
            )
        };
        Self {
            stiffness,
            mass,
            unknowns,
            vertex_count: n,
            boundary_vertex_count,
            boundary_condition: bc,
        }
    }

    /// Number of unknowns (rows of S).
    pub fn dim(&self) -> usize {
        self.unknowns.len()
    }

    /// Which row each vertex is (none: a boundary vertex under Dirichlet, or one without mass).
    pub fn rows(&self) -> crate::mesh::VertexMap {
        crate::mesh::VertexMap::from_sources(&self.unknowns, self.vertex_count)
    }
}

/// The vertices of `0..n` that `keep` keeps, in order: each vertex's row (None where dropped) and
/// each row's vertex.
fn kept_rows(n: usize, keep: impl Fn(usize) -> bool) -> (Vec<Option<usize>>, Vec<usize>) {
    let mut new_index = vec![None; n];
    let mut unknowns = Vec::with_capacity(n);
    for v in 0..n {
        if keep(v) {
            new_index[v] = Some(unknowns.len());
            unknowns.push(v);
        }
    }
    (new_index, unknowns)
}
