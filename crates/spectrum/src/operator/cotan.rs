//! The linear-FEM stiffness matrix (the cotangent Laplacian).
//!
//! For an edge ij with opposite angles α and β (one angle on a boundary edge),
//! `S_ij = -(cot α + cot β) / 2` and `S_ii = -Σ_j S_ij`. S is symmetric positive semi-definite with
//! the constants in its kernel; it is dimensionless (invariant under scaling of the mesh).
//! In triangle (p_a, p_b, p_c) the angle at c has `cot = (a - c)·(b - c) / |(a - c) × (b - c)|`.

use crate::edges::EdgeTable;
use crate::mesh::{cross, dot, norm, sub, Mesh};
use crate::sparse::{from_compressed, Csc};

/// Assembles S for every vertex of `mesh`. Cost O(F).
pub fn stiffness(mesh: &Mesh) -> Csc {
    stiffness_on(mesh, mesh.edges())
}

/// [`stiffness`] with the mesh's edge table already built. The pattern comes straight from the
/// table (column v: its neighbours below v, v, its neighbours above v, all ascending), so no
/// triplets are sorted; the weight of an edge sums its corners' half-cotangents in corner order.
pub fn stiffness_on(mesh: &Mesh, edges: &EdgeTable) -> Csc {
    let (p, triangles) = (mesh.positions(), mesh.triangles());
    let n = mesh.vertex_count();
    let half_cot = |corner: usize| {
        let t = &triangles[corner / 3];
        let i = corner % 3;
        let (a, b, c) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
        let double_area = norm(cross(sub(p[a], p[c]), sub(p[b], p[c])));
        0.5 * dot(sub(p[a], p[c]), sub(p[b], p[c])) / double_area
    };
    let weight: Vec<f64> = (0..edges.len())
        .map(|e| edges.corners_of(e).iter().map(|&c| half_cot(c)).sum())
        .collect();
    // Column v holds `below[v]` rows under the diagonal (edges (w, v), w < v), the diagonal, and
    // the edges (v, w) with w > v.
    let mut below = vec![0usize; n];
    let mut above = vec![0usize; n];
    for &[a, b] in &edges.vertices {
        above[a] += 1;
        below[b] += 1;
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    for v in 0..n {
        col_ptr.push(col_ptr[v] + below[v] + 1 + above[v]);
    }
    let nnz = col_ptr[n];
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0; nnz];
    // Fill pointers: the lower part from the column start, the upper part after the diagonal.
    let mut lower: Vec<usize> = col_ptr[..n].to_vec();
    let mut upper: Vec<usize> = (0..n).map(|v| col_ptr[v] + below[v] + 1).collect();
    let mut diagonal = vec![0.0; n];
    // Edges ascend by (a, b): rows a arrive in column b in ascending order, rows b in column a too.
    for (&[a, b], &w) in edges.vertices.iter().zip(&weight) {
        row_idx[lower[b]] = a;
        values[lower[b]] = -w;
        lower[b] += 1;
        row_idx[upper[a]] = b;
        values[upper[a]] = -w;
        upper[a] += 1;
        diagonal[a] += w;
        diagonal[b] += w;
    }
    for v in 0..n {
        let at = col_ptr[v] + below[v];
        row_idx[at] = v;
        values[at] = diagonal[v];
    }
    from_compressed(n, col_ptr, row_idx, values)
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
