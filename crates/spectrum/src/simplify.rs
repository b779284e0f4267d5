//! Decimation of a large mesh before its Laplacian ([`crate::CleanOptions::simplify_to`]): the k
//! smallest eigenvalues of the linear FEM Laplacian converge as O(h²), so a million-vertex scan
//! decimated to tens of thousands of vertices keeps its low spectrum to a fraction of a percent at
//! a small part of the cost.
//!
//! meshoptimizer's simplifier (quadric error metric edge collapse) with the boundary locked: the
//! Dirichlet boundary stays where it was, and since every collapse moves a vertex onto another
//! existing vertex, the kept vertices keep their exact f64 positions (the f32 copy it works on,
//! centred on the bounding box, only steers the choice of collapses). Its `Regularize` option
//! (more even triangles, at some cost in distance to the surface) serves the FEM better: cap_1m
//! (1.0M vertices) to 30k, λ1..20 within 8.0e-4 of the full mesh's instead of 4.5e-3, and no
//! non-manifold edge where the plain metric left one (to 250k).

use meshopt::{simplify_decoder, SimplifyOptions};

use crate::mesh::bounding_box;

/// The triangles of `triangles` decimated to about `target_vertices` vertices (the triangle count
/// scaled by target / vertices), indices into the same `positions`; `None` when there is nothing
/// to decimate or the mesh is too large for 32-bit indices.
pub(crate) fn decimate(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    target_vertices: usize,
) -> Option<Vec<[usize; 3]>> {
    if target_vertices >= positions.len() || positions.len() > u32::MAX as usize {
        return None;
    }
    let (lo, hi) = bounding_box(positions);
    let centre = [0, 1, 2].map(|i| 0.5 * (lo[i] + hi[i]));
    let near: Vec<[f32; 3]> = positions
        .iter()
        .map(|p| [0, 1, 2].map(|i| (p[i] - centre[i]) as f32))
        .collect();
    let indices: Vec<u32> = triangles.iter().flatten().map(|&v| v as u32).collect();
    let ratio = target_vertices as f64 / positions.len() as f64;
    let target_triangles = ((triangles.len() as f64 * ratio).round() as usize).max(1);
    // An error bound of the whole extent: the target count alone decides where to stop.
    let kept = simplify_decoder(
        &indices,
        &near,
        3 * target_triangles,
        1.0,
        SimplifyOptions::LockBorder | SimplifyOptions::Regularize,
        None,
    );
    Some(
        kept.chunks_exact(3)
            .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::boundary_vertices;
    use crate::shapes;

    #[test]
    fn a_hemisphere_is_decimated_with_its_rim_in_place() {
        let mesh = shapes::hemisphere(40);
        let (positions, triangles) = (mesh.positions(), mesh.triangles());
        let kept = decimate(positions, triangles, positions.len() / 4).unwrap();
        let used: std::collections::BTreeSet<usize> = kept.iter().flatten().copied().collect();
        let n = used.len() as f64;
        assert!(
            (n / (positions.len() as f64 / 4.0) - 1.0).abs() < 0.15,
            "{n} vertices kept of {}",
            positions.len()
        );
        let rim = boundary_vertices(positions.len(), triangles);
        assert!(
            (0..positions.len())
                .filter(|&v| rim[v])
                .all(|v| used.contains(&v)),
            "a rim vertex was collapsed"
        );
        assert!(decimate(positions, triangles, positions.len()).is_none());
    }
}
