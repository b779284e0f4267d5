//! Boundary vertices: the endpoints of edges that belong to exactly one triangle.

use crate::edges::EdgeTable;

/// `true` for each vertex of a boundary edge (an edge with one incident triangle).
///
/// A closed surface has none. The Dirichlet condition removes exactly these vertices.
pub fn boundary_vertices(vertex_count: usize, triangles: &[[usize; 3]]) -> Vec<bool> {
    boundary_vertices_of(vertex_count, &EdgeTable::new(vertex_count, triangles))
}

/// [`boundary_vertices`] from an edge table already built.
pub fn boundary_vertices_of(vertex_count: usize, edges: &EdgeTable) -> Vec<bool> {
    let mut on_boundary = vec![false; vertex_count];
    for (e, &[a, b]) in edges.vertices.iter().enumerate() {
        if edges.use_count(e) == 1 {
            on_boundary[a] = true;
            on_boundary[b] = true;
        }
    }
    on_boundary
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fan_has_only_its_centre_inside() {
        // A hexagonal fan around vertex 0.
        let tris: Vec<[usize; 3]> = (0..6).map(|i| [0, 1 + i, 1 + (i + 1) % 6]).collect();
        let b = boundary_vertices(7, &tris);
        assert!(!b[0]);
        assert!(b[1..].iter().all(|&x| x));
    }

    #[test]
    fn a_tetrahedron_is_closed() {
        let tris = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]];
        assert!(boundary_vertices(4, &tris).iter().all(|&x| !x));
    }
}
