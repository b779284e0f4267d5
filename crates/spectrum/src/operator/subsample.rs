//! Thinning a large point cloud to about a target count before its Laplacian (`--simplify` for
//! clouds): one point per cell of a voxel grid, the one nearest its cell's mean, with the cell
//! size found so that about the target number of cells is occupied. A surface sampled at spacing
//! below the cell size is then sampled at about the cell size, evenly, whatever the scanner's
//! density was (a scan's overlapping views leave some regions several times denser than others).

use std::collections::{HashMap, HashSet};

use crate::mesh::bounding_box;

/// Steps of the cell-size search; each is one pass over the points.
const SEARCH_STEPS: usize = 8;

/// Indices (ascending) of about `target` points of `positions`, one per occupied voxel; all of
/// them when there are at most `target`.
pub(crate) fn voxel_subsample(positions: &[[f64; 3]], target: usize) -> Vec<usize> {
    let n = positions.len();
    if n <= target || target == 0 {
        return (0..n).collect();
    }
    let (lo, hi) = bounding_box(positions);
    let extent = (0..3).map(|i| hi[i] - lo[i]).fold(0.0, f64::max);
    if !(extent > 0.0) {
        return (0..n).collect();
    }
    // A surface's occupied cells grow as 1 / h²: start from the extent's square split into
    // `target` cells and correct by √(count / target), keeping the best size seen.
    let mut h = extent / (target as f64).sqrt();
    let (mut best_h, mut best_count) = (h, usize::MAX);
    for _ in 0..SEARCH_STEPS {
        let count = occupied(positions, lo, h);
        if count.abs_diff(target) < best_count.abs_diff(target) {
            (best_h, best_count) = (h, count);
        }
        if count.abs_diff(target) * 50 <= target {
            break;
        }
        h *= (count as f64 / target as f64).sqrt();
    }
    let mut kept: Vec<usize> = bin(positions, lo, best_h)
        .into_values()
        .map(|members| nearest_to_mean(positions, &members))
        .collect();
    kept.sort_unstable();
    kept
}

/// The cell of size `h` (grid origin `lo`) that holds `p`.
fn cell(p: &[f64; 3], lo: [f64; 3], h: f64) -> [i64; 3] {
    [0, 1, 2].map(|d| ((p[d] - lo[d]) / h).floor() as i64)
}

/// How many cells of size `h` hold a point.
fn occupied(positions: &[[f64; 3]], lo: [f64; 3], h: f64) -> usize {
    let cells: HashSet<[i64; 3]> = positions.iter().map(|p| cell(p, lo, h)).collect();
    cells.len()
}

/// The points of each occupied cell of size `h` (grid origin `lo`), in index order.
fn bin(positions: &[[f64; 3]], lo: [f64; 3], h: f64) -> HashMap<[i64; 3], Vec<usize>> {
    let mut cells: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in positions.iter().enumerate() {
        cells.entry(cell(p, lo, h)).or_default().push(i);
    }
    cells
}

/// The member nearest the members' mean (the lowest index among equals).
fn nearest_to_mean(positions: &[[f64; 3]], members: &[usize]) -> usize {
    let mut mean = [0.0; 3];
    for &i in members {
        for d in 0..3 {
            mean[d] += positions[i][d] / members.len() as f64;
        }
    }
    let distance = |i: usize| {
        (0..3)
            .map(|d| (positions[i][d] - mean[d]).powi(2))
            .sum::<f64>()
    };
    members
        .iter()
        .copied()
        .min_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b)))
        .expect("a cell has a member")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::fibonacci_sphere;

    #[test]
    fn a_dense_sphere_is_thinned_to_about_the_target_evenly() {
        let points = fibonacci_sphere(40_000);
        let kept = voxel_subsample(&points, 4_000);
        let n = kept.len() as f64;
        assert!((n / 4000.0 - 1.0).abs() < 0.05, "{n} kept");
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        // Evenly: every kept point's nearest kept neighbour is within a few cell sizes.
        let h = (4.0 * std::f64::consts::PI / n).sqrt();
        for &i in kept.iter().step_by(97) {
            let nearest = kept
                .iter()
                .filter(|&&j| j != i)
                .map(|&j| {
                    (0..3)
                        .map(|d| (points[i][d] - points[j][d]).powi(2))
                        .sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min)
                .sqrt();
            assert!(nearest < 2.0 * h, "a gap of {nearest} around point {i}");
        }
        assert_eq!(voxel_subsample(&points, 50_000).len(), points.len());
        assert_eq!(voxel_subsample(&points, 4_000), kept, "deterministic");
    }
}
