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
//!
//! On a flat region (a mesh subdivided without smoothing: every original triangle a plane of
//! many) a collapse can leave a cap, a triangle whose three vertices are collinear. Cleaning
//! drops zero-area faces, which would cut a slit into the surface (a closed body subdivided three
//! times, to 30k vertices: 6 boundary vertices, λ1 0.73 instead of 0), so [`flip_caps`] flips the
//! edge opposite each cap's middle vertex instead: no face is dropped, the topology is kept.

use std::collections::{HashMap, HashSet};

use meshopt::{simplify_decoder, SimplifyOptions};

use crate::mesh::{bounding_box, is_flat};

/// The triangles of `triangles` decimated to about `target_vertices` vertices (the triangle count
/// scaled by target / vertices), indices into the same `positions`, caps flipped away
/// ([`flip_caps`]); `None` when there is nothing to decimate or the mesh is too large for 32-bit
/// indices.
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
    let mut kept: Vec<[usize; 3]> = kept
        .chunks_exact(3)
        .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
        .collect();
    // Caps left are dropped by cleaning; the caller refuses a pass that opened the mesh.
    flip_caps(positions, &mut kept);
    Some(kept)
}

/// Flips away the caps of `triangles`: for a zero-area triangle (a, m, b) whose vertex m lies
/// between a and b, and the triangle (a, b, c) across the edge a–b, the diagonal a–b becomes m–c:
/// (a, m, c) and (m, b, c), both of positive area, orientation kept. Repeats while flips succeed
/// (a flip may leave its neighbour a cap in turn); returns the zero-area triangles left (a cap
/// whose neighbour is flat too, or whose flip would duplicate an edge). O(faces) per round.
pub(crate) fn flip_caps(positions: &[[f64; 3]], triangles: &mut [[usize; 3]]) -> usize {
    let flat = |t: &[usize; 3]| is_flat(positions[t[0]], positions[t[1]], positions[t[2]]);
    loop {
        let caps: Vec<usize> = (0..triangles.len())
            .filter(|&i| flat(&triangles[i]))
            .collect();
        if caps.is_empty() {
            return 0;
        }
        let mut across: HashMap<(usize, usize), usize> =
            HashMap::with_capacity(3 * triangles.len());
        let mut edges: HashSet<(usize, usize)> = HashSet::with_capacity(3 * triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            for j in 0..3 {
                let (u, v) = (t[j], t[(j + 1) % 3]);
                across.insert((u, v), i);
                edges.insert((u.min(v), u.max(v)));
            }
        }
        let mut touched = vec![false; triangles.len()];
        let mut flipped = 0;
        for &i in &caps {
            if touched[i] {
                continue;
            }
            let t = triangles[i];
            // The middle vertex is opposite the longest edge.
            let length = |j: usize| {
                let (p, q) = (positions[t[(j + 1) % 3]], positions[t[(j + 2) % 3]]);
                (0..3).map(|x| (p[x] - q[x]).powi(2)).sum::<f64>()
            };
            let middle = (0..3)
                .max_by(|&x, &y| length(x).total_cmp(&length(y)))
                .expect("three corners");
            let (m, b, a) = (t[middle], t[(middle + 1) % 3], t[(middle + 2) % 3]);
            // t runs a → m → b → a; the triangle across runs a → b.
            let Some(&k) = across.get(&(a, b)) else {
                continue;
            };
            if touched[k] || k == i {
                continue;
            }
            let u = triangles[k];
            let c = u[0] + u[1] + u[2] - a - b;
            if c == m || edges.contains(&(m.min(c), m.max(c))) {
                continue;
            }
            let (first, second) = ([a, m, c], [m, b, c]);
            if flat(&first) || flat(&second) {
                continue;
            }
            triangles[i] = first;
            triangles[k] = second;
            edges.insert((m.min(c), m.max(c)));
            touched[i] = true;
            touched[k] = true;
            flipped += 1;
        }
        if flipped == 0 {
            return caps.len();
        }
    }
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

    #[test]
    fn a_cap_is_flipped_not_dropped() {
        // A square (0, 1, 2, 3) as (0, 1, 3) and (1, 2, 3), with a cap (1, 0, 4) on the bottom
        // edge, 4 its midpoint: the cap and (0, 1, 3) share the edge 0–1, oppositely oriented.
        let positions = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 2.0, 0.0],
            [0.0, 2.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        let mut triangles = vec![[1, 0, 4], [0, 1, 3], [1, 2, 3]];
        assert_eq!(flip_caps(&positions, &mut triangles), 0);
        assert_eq!(triangles, [[0, 4, 3], [4, 1, 3], [1, 2, 3]]);
    }
}
