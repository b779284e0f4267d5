//! Repairs for scanned meshes, on request ([`crate::CleanOptions`]): dropping small connected
//! components (scan debris) and filling small holes (short boundary loops).
//!
//! Both change the spectrum on purpose. A closed speck of debris adds an eigenvalue 0 (and a tiny
//! open one eigenvalues far above the k wanted), so the k smallest describe the speck as much as
//! the shape; a hole where the scanner saw nothing adds a Dirichlet boundary that raises every
//! eigenvalue. The thresholds are unit-free: a component is measured against the largest one, a
//! hole's perimeter against the square root of its component's area (a disk's rim is 3.5 √A, a
//! hemisphere's 2.5 √A, a 5 cm hole in a 0.5 m² scan 0.2 √A).

use crate::edges::EdgeTable;
use crate::mesh::{is_degenerate, is_flat, norm, sub, triangle_area, DisjointSets};

/// Drops the triangles of every connected component whose area is below `min_fraction` of the
/// largest component's (`min_fraction` ≥ 1 keeps the largest alone; ties keep all that tie; 0
/// keeps all and does no work).
/// Returns (components dropped, faces dropped); vertices are left for the caller to renumber.
pub(crate) fn drop_small_components(
    positions: &[[f64; 3]],
    triangles: &mut Vec<[usize; 3]>,
    min_fraction: f64,
) -> (usize, usize) {
    if min_fraction <= 0.0 {
        return (0, 0);
    }
    let (root, area) = component_areas(positions, triangles);
    let largest = area.iter().copied().fold(0.0, f64::max);
    let keep = |r: usize| area[r] >= min_fraction.min(1.0) * largest;
    let dropped_components = (0..area.len())
        .filter(|&r| area[r] > 0.0 && !keep(r))
        .count();
    let before = triangles.len();
    triangles.retain(|t| keep(root[t[0]]));
    (dropped_components, before - triangles.len())
}

/// For each vertex its component's root, and for each root its component's area (0 for a
/// vertex in no triangle and for non-roots).
fn component_areas(positions: &[[f64; 3]], triangles: &[[usize; 3]]) -> (Vec<usize>, Vec<f64>) {
    let mut forest = DisjointSets::new(positions.len());
    for t in triangles {
        forest.union(t[0], t[1]);
        forest.union(t[1], t[2]);
    }
    let root: Vec<usize> = (0..positions.len()).map(|v| forest.find(v)).collect();
    let mut area = vec![0.0; positions.len()];
    for t in triangles {
        area[root[t[0]]] += triangle_area(positions, t);
    }
    (root, area)
}

/// Each boundary loop's perimeter over √(area of its component): the unit-free size that
/// [`fill_holes`] compares with its ratio (a disk's rim 3.5, a 5 cm hole in a 0.5 m² scan 0.2).
pub(crate) fn loop_ratios(positions: &[[f64; 3]], triangles: &[[usize; 3]]) -> Vec<f64> {
    let edges = EdgeTable::new(positions.len(), triangles);
    let (root, area) = component_areas(positions, triangles);
    boundary_loops(positions.len(), triangles, &edges)
        .iter()
        .map(|hole| perimeter(positions, hole) / area[root[hole[0]]].sqrt())
        .collect()
}

/// The length of the closed polygon `hole`, positions' units.
fn perimeter(positions: &[[f64; 3]], hole: &[usize]) -> f64 {
    (0..hole.len())
        .map(|i| {
            norm(sub(
                positions[hole[(i + 1) % hole.len()]],
                positions[hole[i]],
            ))
        })
        .sum()
}

/// Loops longer than this are filled by a fan from their centroid instead of the O(m³)
/// minimum-area triangulation.
const MAX_DYNAMIC_LOOP: usize = 200;

/// Fills every boundary loop whose perimeter is at most `max_perimeter` · √(area of its
/// component). A loop is triangulated with the least total area (dynamic programming over its
/// vertices, Barequet–Sharir; no new vertices, no edge the mesh already has), or, when that is
/// impossible or the loop is long, by a fan from a new vertex at its centroid. The fill keeps the
/// orientation of the faces around the hole (of the face on its first edge where they disagree:
/// the Laplacian never needs orientation). Needs a manifold mesh whose vertices each lie on at
/// most one boundary loop (what cleaning leaves). Returns (holes filled, faces added).
pub(crate) fn fill_holes(
    positions: &mut Vec<[f64; 3]>,
    triangles: &mut Vec<[usize; 3]>,
    max_perimeter: f64,
) -> (usize, usize) {
    let edges = EdgeTable::new(positions.len(), triangles);
    let (root, area) = component_areas(positions, triangles);
    let loops = boundary_loops(positions.len(), triangles, &edges);
    let before = triangles.len();
    let mut filled = 0;
    for mut hole in loops {
        let perimeter = perimeter(positions, &hole);
        if perimeter > max_perimeter * area[root[hole[0]]].sqrt() || is_lone_face_rim(&edges, &hole)
        {
            continue;
        }
        // The faces around the hole run v_i → v_{i+1}; the fill must run v_{i+1} → v_i.
        hole.reverse();
        let fill =
            minimum_area_fill(positions, &edges, &hole).or_else(|| centroid_fan(positions, &hole));
        if let Some((fill, centroid)) = fill {
            if let Some(c) = centroid {
                positions.push(c);
            }
            triangles.extend(fill);
            filled += 1;
        }
    }
    (filled, triangles.len() - before)
}

/// The boundary loops, each as its vertices in the direction the face on its first edge
/// traverses them (for a consistently oriented mesh, every face around it). Loops are walked over
/// the undirected boundary edges, so faces that disagree in orientation still give their loop;
/// a vertex on other than two boundary edges (cleaning leaves none) ends no loop and starts none.
fn boundary_loops(
    vertex_count: usize,
    triangles: &[[usize; 3]],
    edges: &EdgeTable,
) -> Vec<Vec<usize>> {
    const NONE: usize = usize::MAX;
    // Each boundary vertex's two boundary neighbours; a third marks it unusable.
    let mut neighbours = vec![[NONE; 2]; vertex_count];
    let mut extra = vec![false; vertex_count];
    for (e, &[a, b]) in edges.vertices.iter().enumerate() {
        if edges.use_count(e) != 1 {
            continue;
        }
        for (v, w) in [(a, b), (b, a)] {
            match neighbours[v] {
                [NONE, _] => neighbours[v][0] = w,
                [_, NONE] => neighbours[v][1] = w,
                _ => extra[v] = true,
            }
        }
    }
    let usable = |v: usize| !extra[v] && neighbours[v][1] != NONE;
    let mut seen = vec![false; vertex_count];
    let mut loops = Vec::new();
    for start in 0..vertex_count {
        if seen[start] || !usable(start) {
            continue;
        }
        let (mut hole, mut previous, mut v) = (vec![start], start, neighbours[start][0]);
        seen[start] = true;
        while usable(v) && !seen[v] {
            seen[v] = true;
            hole.push(v);
            let [x, y] = neighbours[v];
            let next = if x == previous { y } else { x };
            (previous, v) = (v, next);
        }
        if v != start || hole.len() < 3 {
            continue;
        }
        // The face on edge hole[0]–hole[1] runs one way or the other.
        let e = edges.find(hole[0], hole[1]).expect("a boundary edge");
        let c = edges.corners[edges.corner_start[e]];
        let t = &triangles[c / 3];
        if t[c % 3] != hole[0] {
            hole.reverse();
            hole.rotate_right(1);
        }
        loops.push(hole);
    }
    loops
}

/// Whether the loop `hole` is the rim of a lone triangle (its three edges all of one face), which
/// filling would close into a flat two-sided pillow instead of closing a hole.
fn is_lone_face_rim(edges: &EdgeTable, hole: &[usize]) -> bool {
    let face = |i: usize| {
        edges
            .find(hole[i], hole[(i + 1) % hole.len()])
            .map(|e| edges.corners[edges.corner_start[e]] / 3)
    };
    hole.len() == 3 && face(0).is_some() && (1..3).all(|i| face(i) == face(0))
}

/// A fill: triangles, and the centroid vertex they use (index `positions.len()`) if any.
type Fill = (Vec<[usize; 3]>, Option<[f64; 3]>);

/// The triangulation of the polygon `p` (vertex indices) with the least total area whose
/// triangles are all non-degenerate and whose diagonals are not edges of the mesh already.
fn minimum_area_fill(positions: &[[f64; 3]], edges: &EdgeTable, p: &[usize]) -> Option<Fill> {
    let m = p.len();
    if m > MAX_DYNAMIC_LOOP {
        return None;
    }
    if m == 3 {
        let t = [p[0], p[1], p[2]];
        return (!is_degenerate(positions, &t)).then(|| (vec![t], None));
    }
    // cost[i][k]: least area of a triangulation of p_i..p_k (k > i + 1), INFINITY if none.
    let mut cost = vec![vec![0.0_f64; m]; m];
    let mut split = vec![vec![usize::MAX; m]; m];
    for span in 2..m {
        for i in 0..m - span {
            let k = i + span;
            cost[i][k] = f64::INFINITY;
            // p_i p_k is a diagonal unless it closes the loop (i = 0, k = m − 1).
            if !(i == 0 && k == m - 1) && edges.find(p[i], p[k]).is_some() {
                continue;
            }
            for j in i + 1..k {
                let t = [p[i], p[j], p[k]];
                if is_degenerate(positions, &t) {
                    continue;
                }
                let c = cost[i][j] + cost[j][k] + triangle_area(positions, &t);
                if c < cost[i][k] {
                    cost[i][k] = c;
                    split[i][k] = j;
                }
            }
        }
    }
    if !cost[0][m - 1].is_finite() {
        return None;
    }
    let mut fill = Vec::with_capacity(m - 2);
    let mut stack = vec![(0, m - 1)];
    while let Some((i, k)) = stack.pop() {
        if k < i + 2 {
            continue;
        }
        let j = split[i][k];
        fill.push([p[i], p[j], p[k]]);
        stack.push((i, j));
        stack.push((j, k));
    }
    Some((fill, None))
}

/// A fan `(p_i, p_{i+1}, c)` from a new vertex c at the centroid of `p`, if none of its
/// triangles is degenerate.
fn centroid_fan(positions: &[[f64; 3]], p: &[usize]) -> Option<Fill> {
    let m = p.len();
    let mut c = [0.0; 3];
    for &v in p {
        for (ci, x) in c.iter_mut().zip(positions[v]) {
            *ci += x / m as f64;
        }
    }
    let at = positions.len();
    let fill: Vec<[usize; 3]> = (0..m).map(|i| [p[i], p[(i + 1) % m], at]).collect();
    let flat = (0..m).any(|i| is_flat(positions[p[i]], positions[p[(i + 1) % m]], c));
    (!flat).then_some((fill, Some(c)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    /// The directed edges of `triangles`, each as (from, to).
    fn directed(triangles: &[[usize; 3]]) -> Vec<(usize, usize)> {
        triangles
            .iter()
            .flat_map(|t| (0..3).map(move |i| (t[i], t[(i + 1) % 3])))
            .collect()
    }

    /// A closed, consistently oriented mesh: every directed edge appears once and its reverse once.
    fn assert_closed_and_oriented(triangles: &[[usize; 3]]) {
        let mut d = directed(triangles);
        d.sort_unstable();
        assert!(
            d.windows(2).all(|w| w[0] != w[1]),
            "a directed edge repeats"
        );
        for &(a, b) in &d {
            assert!(
                d.binary_search(&(b, a)).is_ok(),
                "edge {a}-{b} has one face"
            );
        }
    }

    /// An icosphere with the faces around one vertex removed: one pentagonal hole.
    fn sphere_with_hole() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let sphere = shapes::icosphere(2);
        let positions = sphere.positions().to_vec();
        let triangles: Vec<[usize; 3]> = sphere
            .triangles()
            .iter()
            .copied()
            .filter(|t| !t.contains(&0))
            .collect();
        (positions, triangles)
    }

    #[test]
    fn a_small_hole_is_filled_closed_and_oriented() {
        let (mut positions, mut triangles) = sphere_with_hole();
        let faces = triangles.len();
        let (filled, added) = fill_holes(&mut positions, &mut triangles, 1.0);
        assert_eq!((filled, added), (1, 3), "a pentagon takes three triangles");
        assert_eq!(triangles.len(), faces + 3);
        assert_closed_and_oriented(&triangles);
    }

    #[test]
    fn a_hole_above_the_threshold_is_left() {
        let (mut positions, mut triangles) = sphere_with_hole();
        let faces = triangles.len();
        // The pentagon's perimeter is ~0.16 √A on a unit icosphere of level 2.
        assert_eq!(fill_holes(&mut positions, &mut triangles, 0.05), (0, 0));
        assert_eq!(triangles.len(), faces);
    }

    #[test]
    fn a_long_loop_gets_a_centroid_fan() {
        // An icosphere's lower half: its rim, over MAX_DYNAMIC_LOOP vertices, is closed by a fan
        // from a new centre vertex.
        let sphere = shapes::icosphere(6);
        let mut positions = sphere.positions().to_vec();
        let mut triangles: Vec<[usize; 3]> = sphere
            .triangles()
            .iter()
            .copied()
            .filter(|t| t.iter().map(|&v| positions[v][2]).sum::<f64>() < 0.0)
            .collect();
        let rim = crate::boundary::boundary_vertices(positions.len(), &triangles)
            .iter()
            .filter(|&&b| b)
            .count();
        assert!(rim > MAX_DYNAMIC_LOOP, "{rim}");
        let n = positions.len();
        assert_eq!(fill_holes(&mut positions, &mut triangles, 10.0), (1, rim));
        assert_eq!(positions.len(), n + 1);
        assert_closed_and_oriented(&triangles);
    }

    #[test]
    fn faces_that_disagree_in_orientation_still_give_their_loop() {
        // The ring-built disk's faces are not consistently oriented (the Laplacian never needs
        // it); its rim is still one loop, and the fill leaves every edge in exactly two faces.
        let disk = shapes::disk(20);
        let (mut positions, mut triangles) = (disk.positions().to_vec(), disk.triangles().to_vec());
        let (filled, added) = fill_holes(&mut positions, &mut triangles, 10.0);
        assert_eq!(filled, 1);
        assert!(added > 0);
        let edges = EdgeTable::new(positions.len(), &triangles);
        assert!((0..edges.len()).all(|e| edges.use_count(e) == 2));
    }

    #[test]
    fn an_isolated_triangle_is_not_closed_into_a_pillow() {
        let mut positions = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let mut triangles = vec![[0, 1, 2]];
        assert_eq!(fill_holes(&mut positions, &mut triangles, 100.0), (0, 0));
        assert_eq!(triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn the_centroid_fan_of_a_square() {
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let (fill, centroid) = centroid_fan(&positions, &[0, 1, 2, 3]).unwrap();
        assert_eq!(centroid, Some([0.5, 0.5, 0.0]));
        assert_eq!(fill, vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]);
    }

    #[test]
    fn the_minimum_area_fill_skips_existing_diagonals() {
        // Square 0-1-2-3 with the diagonal 0-2 already an edge (of a triangle elsewhere): the fill
        // must use 1-3.
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 0.5, 1.0],
        ];
        let others = [[0, 2, 4]];
        let edges = EdgeTable::new(5, &others);
        let (fill, centroid) = minimum_area_fill(&positions, &edges, &[0, 1, 2, 3]).unwrap();
        assert_eq!(centroid, None);
        assert!(
            fill.iter().all(|t| t.contains(&1) && t.contains(&3)),
            "{fill:?}"
        );
    }

    #[test]
    fn small_components_are_dropped_by_area() {
        let big = shapes::icosphere(2);
        let mut positions = big.positions().to_vec();
        let mut triangles = big.triangles().to_vec();
        let n = positions.len();
        // A speck: a tetrahedron of edge ~0.01.
        positions.extend([
            [5.0, 0.0, 0.0],
            [5.01, 0.0, 0.0],
            [5.0, 0.01, 0.0],
            [5.0, 0.0, 0.01],
        ]);
        for t in [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]] {
            triangles.push(t.map(|v| v + n));
        }
        let faces = big.triangles().len();
        let mut all = triangles.clone();
        assert_eq!(drop_small_components(&positions, &mut all, 0.0), (0, 0));
        assert_eq!(
            drop_small_components(&positions, &mut triangles, 0.01),
            (1, 4)
        );
        assert_eq!(triangles.len(), faces);
        assert!(triangles.iter().all(|t| t.iter().all(|&v| v < n)));
    }
}
