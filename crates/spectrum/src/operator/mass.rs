//! The linear-FEM mass matrix, lumped or consistent, in file units squared.
//!
//! Consistent: per triangle of area A, `A/6` on the diagonal and `A/12` off it.
//! Lumped: the row sums of the consistent matrix, `M_ii = (area of the triangles at i) / 3`.
//! Both have total `Σ_ij M_ij = area`.

use crate::mesh::{triangle_area, Mesh};
use crate::sparse::{add_diagonal, add_scaled, principal_submatrix, Csc, TripletBuilder};

/// Which mass matrix the eigenproblem uses.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MassKind {
    /// Diagonal, area/3 per vertex (the paper's authors' choice).
    #[default]
    Lumped,
    /// The exact P1 Galerkin mass matrix.
    Consistent,
}

impl MassKind {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            MassKind::Lumped => "lumped",
            MassKind::Consistent => "consistent",
        }
    }
}

/// An assembled mass matrix.
#[derive(Debug, Clone)]
pub enum Mass {
    /// The diagonal of a lumped mass matrix.
    Lumped(Vec<f64>),
    /// A consistent mass matrix, both triangles stored.
    Consistent(Csc),
}

impl Mass {
    /// Assembles the mass matrix of `kind` for `mesh`. Cost O(F).
    pub fn assemble(mesh: &Mesh, kind: MassKind) -> Self {
        let p = mesh.positions();
        match kind {
            MassKind::Lumped => {
                let mut diagonal = vec![0.0; mesh.vertex_count()];
                for t in mesh.triangles() {
                    let third = triangle_area(p, t) / 3.0;
                    for &v in t {
                        diagonal[v] += third;
                    }
                }
                Mass::Lumped(diagonal)
            }
            MassKind::Consistent => {
                let n = mesh.vertex_count();
                let mut builder = TripletBuilder::new(n, 9 * mesh.face_count());
                for t in mesh.triangles() {
                    let area = triangle_area(p, t);
                    for i in 0..3 {
                        builder.push(t[i], t[i], area / 6.0);
                        builder.push_symmetric(t[i], t[(i + 1) % 3], area / 12.0);
                    }
                }
                Mass::Consistent(builder.build())
            }
        }
    }

    /// Which kind of mass matrix this is.
    pub fn kind(&self) -> MassKind {
        match self {
            Mass::Lumped(_) => MassKind::Lumped,
            Mass::Consistent(_) => MassKind::Consistent,
        }
    }

    /// Matrix size.
    pub fn dim(&self) -> usize {
        match self {
            Mass::Lumped(d) => d.len(),
            Mass::Consistent(m) => m.nrows(),
        }
    }

    /// The sum of all entries: the area the matrix represents.
    pub fn total(&self) -> f64 {
        match self {
            Mass::Lumped(d) => d.iter().sum(),
            Mass::Consistent(m) => m.val().iter().sum(),
        }
    }

    /// `S − σ M`, the matrix a shift-invert solver or an inertia count factors.
    pub fn shifted(&self, stiffness: &Csc, shift: f64) -> Csc {
        match self {
            Mass::Lumped(d) => add_diagonal(
                stiffness,
                &d.iter().map(|&m| -shift * m).collect::<Vec<_>>(),
            ),
            Mass::Consistent(m) => add_scaled(stiffness, -shift, m),
        }
    }

    /// The principal submatrix on the rows and columns with `new_index[i] = Some(_)`.
    pub fn restrict(&self, new_index: &[Option<usize>], new_n: usize) -> Self {
        match self {
            Mass::Lumped(d) => {
                let mut out = vec![0.0; new_n];
                for (i, j) in new_index.iter().enumerate() {
                    if let Some(j) = *j {
                        out[j] = d[i];
                    }
                }
                Mass::Lumped(out)
            }
            Mass::Consistent(m) => Mass::Consistent(principal_submatrix(m, new_index, new_n)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_masses_total_the_area() {
        let mesh = Mesh::from_triangles(
            vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [2.0, 3.0, 0.0],
                [0.0, 3.0, 0.0],
            ],
            &[[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        for kind in [MassKind::Lumped, MassKind::Consistent] {
            let m = Mass::assemble(&mesh, kind);
            assert!((m.total() - 6.0).abs() < 1e-14, "{kind:?}");
            assert_eq!(m.kind(), kind);
        }
    }
}
