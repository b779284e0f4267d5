//! Welding: vertices that stand for one point of the surface merged into one, before anything
//! else in cleaning looks at the faces. Exact welding (equal coordinates) undoes the split corners
//! of STL and glTF; welding within a tolerance closes cracks where scanned views were stitched
//! or coordinates were rounded apart.

use std::collections::HashMap;

use crate::mesh::{bounding_box, dot, sub, CleanOptions, DisjointSets};

/// For each vertex of the soup, the vertex it is welded into (itself when none), as `options`
/// asks: nothing without `weld`, exact equality, and closeness within `weld_tolerance` times the
/// bounding box's diagonal (of the referenced vertices).
pub(crate) fn representatives(
    positions: &[[f64; 3]],
    referenced: &[bool],
    options: &CleanOptions,
) -> Vec<usize> {
    if !options.weld {
        return (0..positions.len()).collect();
    }
    let exact = exact(positions, referenced);
    if options.weld_tolerance > 0.0 {
        let distance = options.weld_tolerance * diagonal(positions, referenced);
        if distance > 0.0 {
            return within(positions, referenced, &exact, distance);
        }
    }
    exact
}

/// For each vertex, the first referenced vertex with bitwise-equal coordinates (`-0.0` equals `0.0`).
fn exact(positions: &[[f64; 3]], referenced: &[bool]) -> Vec<usize> {
    let key = |p: &[f64; 3]| p.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
    let mut order: Vec<usize> = (0..positions.len()).filter(|&v| referenced[v]).collect();
    order.sort_unstable_by_key(|&v| (key(&positions[v]), v));
    let mut representative: Vec<usize> = (0..positions.len()).collect();
    let mut group_start = 0;
    for i in 1..=order.len() {
        if i == order.len() || key(&positions[order[i]]) != key(&positions[order[group_start]]) {
            let first = order[group_start];
            for &v in &order[group_start..i] {
                representative[v] = first;
            }
            group_start = i;
        }
    }
    representative
}

/// The bounding box's diagonal of the referenced vertices (0 for none).
fn diagonal(positions: &[[f64; 3]], referenced: &[bool]) -> f64 {
    let used = positions.iter().zip(referenced).filter(|(_, &r)| r);
    let (lo, hi) = bounding_box(used.map(|(p, _)| p));
    if lo[0] > hi[0] {
        return 0.0;
    }
    let d = sub(hi, lo);
    dot(d, d).sqrt()
}

/// Welds every pair of referenced vertices closer than `distance` (and, transitively, their
/// chains), on top of the exact weld `exact`; each group is represented by its lowest-numbered
/// vertex, at that vertex's position. Neighbours are found in a grid of `distance`-sized cells
/// (the 27 around a vertex's own), so the cost is linear in the vertices for any tolerance below
/// the spacing of the mesh.
fn within(
    positions: &[[f64; 3]],
    referenced: &[bool],
    exact: &[usize],
    distance: f64,
) -> Vec<usize> {
    let cell = |p: &[f64; 3]| p.map(|c| (c / distance).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    // Only the representatives of the exact weld take part; the others follow them.
    let mut forest = DisjointSets::new(positions.len());
    for v in (0..positions.len()).filter(|&v| referenced[v] && exact[v] == v) {
        let c = cell(&positions[v]);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(others) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &u in others {
                        let d = sub(positions[u], positions[v]);
                        if dot(d, d) <= distance * distance {
                            forest.union(u, v);
                        }
                    }
                }
            }
        }
        grid.entry(c).or_default().push(v);
    }
    // The lowest vertex of each group: groups are visited from their lowest member up.
    let mut lowest = vec![usize::MAX; positions.len()];
    let mut representative: Vec<usize> = (0..positions.len()).collect();
    for v in 0..positions.len() {
        if !referenced[v] {
            continue;
        }
        let root = forest.find(exact[v]);
        if lowest[root] == usize::MAX {
            lowest[root] = v;
        }
        representative[v] = lowest[root];
    }
    representative
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(weld_tolerance: f64) -> CleanOptions {
        CleanOptions {
            weld_tolerance,
            ..Default::default()
        }
    }

    #[test]
    fn exact_welding_merges_equal_coordinates_only() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [-0.0, 0.0, 0.0],
            [1.0, 1e-12, 0.0],
        ];
        let all = [true; 4];
        assert_eq!(representatives(&p, &all, &options(0.0)), vec![0, 1, 0, 3]);
        let off = CleanOptions {
            weld: false,
            ..Default::default()
        };
        assert_eq!(representatives(&p, &all, &off), vec![0, 1, 2, 3]);
    }

    #[test]
    fn welding_within_a_tolerance_chains_and_keeps_the_lowest() {
        // Diagonal √2 ≈ 1.414; tolerance 1e-6 of it ≈ 1.4e-6.
        let p = [
            [1.0, 1.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 1.0 + 1e-6, 0.0],
            [1.0, 1.0 + 2e-6, 0.0],
            [0.0, 0.0, 1e-5],
            [0.5, 0.5, 0.0],
        ];
        let all = [true; 6];
        // 0–2 and 2–3 are within 1.4e-6 (0–3 is not: chained); 1–4 is 1e-5 apart.
        assert_eq!(
            representatives(&p, &all, &options(1e-6)),
            vec![0, 1, 0, 0, 4, 5]
        );
        // An unreferenced vertex is neither welded nor a target.
        let some = [true, true, false, true, true, true];
        assert_eq!(
            representatives(&p, &some, &options(1e-6)),
            vec![0, 1, 2, 3, 4, 5]
        );
    }
}
