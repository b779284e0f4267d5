//! The linear-FEM stiffness matrix (the cotangent Laplacian).
//!
//! For an edge ij with opposite angles α and β (one angle on a boundary edge),
//! `S_ij = -(cot α + cot β) / 2` and `S_ii = -Σ_j S_ij`. S is symmetric positive semi-definite with
//! the constants in its kernel; it is dimensionless (invariant under scaling of the mesh).
//! In triangle (p_a, p_b, p_c) the angle at c has `cot = (a - c)·(b - c) / |(a - c) × (b - c)|`.

use crate::mesh::{cross, dot, norm, sub, Mesh};
use crate::sparse::{Csc, TripletBuilder};

/// Assembles S for every vertex of `mesh`. Cost O(F).
pub fn stiffness(mesh: &Mesh) -> Csc {
    let p = mesh.positions();
    let n = mesh.vertex_count();
    let mut diagonal = vec![0.0; n];
    let mut builder = TripletBuilder::new(n, 6 * mesh.face_count() + n);
    for t in mesh.triangles() {
        let (p0, p1, p2) = (p[t[0]], p[t[1]], p[t[2]]);
        let double_area = norm(cross(sub(p1, p0), sub(p2, p0)));
        // Corner i is opposite the edge (i + 1, i + 2).
        for i in 0..3 {
            let (c, a, b) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
            let half_cot = 0.5 * dot(sub(p[a], p[c]), sub(p[b], p[c])) / double_area;
            builder.push_symmetric(a, b, -half_cot);
            diagonal[a] += half_cot;
            diagonal[b] += half_cot;
        }
    }
    for (i, d) in diagonal.into_iter().enumerate() {
        builder.push(i, i, d);
    }
    builder.build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_triangle_weights() {
        // Right angle at vertex 0: cot 90° = 0, the two 45° angles have cot 1.
        let mesh = Mesh::from_triangles(
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        )
        .unwrap();
        let s = stiffness(&mesh);
        let dense = s.to_dense();
        assert!((dense[(1, 2)] - 0.0).abs() < 1e-15);
        assert!((dense[(0, 1)] + 0.5).abs() < 1e-15);
        assert!((dense[(0, 2)] + 0.5).abs() < 1e-15);
        for i in 0..3 {
            let row: f64 = (0..3).map(|j| dense[(i, j)]).sum();
            assert!(row.abs() < 1e-15, "rows sum to zero");
        }
    }
}
