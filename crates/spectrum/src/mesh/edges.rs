//! The undirected edges of a triangle list (or soup) and the triangle corners that use each.
//!
//! Corner `c = 3t + i` stands for the edge from `triangles[t][i]` to `triangles[t][(i + 1) % 3]`.
//! An edge used by one corner lies on the boundary, by two is manifold, by three or more is
//! non-manifold. Built by a counting sort of the 3F corners by their edge's smaller vertex
//! (`buckets.rs`) and a stable sort by the larger one inside each (small) bucket: O(F), in
//! parallel, with a result that does not depend on the thread count.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::buckets::{group_by_bucket, prefix_sums, split_by};

/// The edges of a triangle list, sorted, with the corners of each.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdgeTable {
    /// `[a, b]` with `a < b`, in ascending order.
    pub vertices: Vec<[usize; 2]>,
    /// `of_corner[c]`: the edge of corner c.
    pub of_corner: Vec<usize>,
    /// The corners of edge e, ascending, are `corners[corner_start[e]..corner_start[e + 1]]`.
    pub corners: Vec<usize>,
    pub corner_start: Vec<usize>,
}

impl EdgeTable {
    /// The edges of `triangles`, whose indices are below `vertex_count`.
    pub fn new(vertex_count: usize, triangles: &[[usize; 3]]) -> Self {
        let key = |corner: usize| {
            let tri = &triangles[corner / 3];
            let (a, b) = (tri[corner % 3], tri[(corner % 3 + 1) % 3]);
            (a.min(b), a.max(b))
        };
        let corners = 3 * triangles.len();
        // (larger vertex, corner) by smaller vertex; corners ascending inside each bucket.
        let (start, mut bucketed) = group_by_bucket(vertex_count, corners, |range, out| {
            for corner in range {
                let (a, b) = key(corner);
                out(a, (b, corner));
            }
        });
        let buckets = split_by(&mut bucketed, start.windows(2).map(|w| w[1] - w[0]));
        buckets
            .into_par_iter()
            .for_each(|bucket| bucket.sort_by_key(|&(b, _)| b));
        // Position `at` opens an edge when its larger vertex differs from the previous one in its
        // bucket; edge ids are a prefix count over the buckets.
        let opens = |a: usize, at: usize| at == start[a] || bucketed[at].0 != bucketed[at - 1].0;
        let edges_in: Vec<usize> = (0..vertex_count)
            .into_par_iter()
            .map(|a| (start[a]..start[a + 1]).filter(|&at| opens(a, at)).count())
            .collect();
        let first_edge = prefix_sums(edges_in.iter().copied());
        let edge_count = first_edge[vertex_count];
        let mut vertices = vec![[0usize; 2]; edge_count];
        let mut corner_start = vec![corners; edge_count + 1];
        let of_corner: Vec<AtomicUsize> = (0..corners).map(|_| AtomicUsize::new(0)).collect();
        let vertex_rows = split_by(&mut vertices, edges_in.iter().copied());
        let start_rows = split_by(&mut corner_start[..edge_count], edges_in.iter().copied());
        vertex_rows
            .into_par_iter()
            .zip(start_rows)
            .enumerate()
            .for_each(|(a, (v_row, s_row))| {
                let mut local = 0;
                for at in start[a]..start[a + 1] {
                    if opens(a, at) {
                        if at != start[a] {
                            local += 1;
                        }
                        v_row[local] = [a, bucketed[at].0];
                        s_row[local] = at;
                    }
                    of_corner[bucketed[at].1].store(first_edge[a] + local, Ordering::Relaxed);
                }
            });
        Self {
            vertices,
            of_corner: of_corner.into_iter().map(AtomicUsize::into_inner).collect(),
            corners: bucketed.into_iter().map(|(_, corner)| corner).collect(),
            corner_start,
        }
    }

    /// Number of edges.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// The corners (3t + i) that use edge e, ascending.
    pub fn corners_of(&self, e: usize) -> &[usize] {
        &self.corners[self.corner_start[e]..self.corner_start[e + 1]]
    }

    /// The edge between vertices `a` and `b`, if the triangles have one.
    pub fn find(&self, a: usize, b: usize) -> Option<usize> {
        self.vertices.binary_search(&[a.min(b), a.max(b)]).ok()
    }

    /// How many triangle sides lie on edge e (1: boundary, 2: manifold).
    pub fn use_count(&self, e: usize) -> usize {
        self.corner_start[e + 1] - self.corner_start[e]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_share_one_edge() {
        let edges = EdgeTable::new(4, &[[0, 1, 2], [2, 1, 3]]);
        assert_eq!(edges.vertices, vec![[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]);
        let shared: Vec<usize> = (0..edges.len())
            .filter(|&e| edges.use_count(e) == 2)
            .collect();
        assert_eq!(shared, vec![2]);
        assert_eq!(edges.corners_of(2), &[1, 3]);
        for (c, &e) in edges.of_corner.iter().enumerate() {
            assert!(edges.corners_of(e).contains(&c));
        }
    }

    #[test]
    fn the_table_does_not_depend_on_the_thread_count() {
        let tris: Vec<[usize; 3]> = (0..500)
            .map(|i| [(i * 7) % 97, (i * 13 + 1) % 97, (i * 29 + 2) % 97])
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        let with = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| EdgeTable::new(97, &tris))
        };
        let one = with(1);
        assert_eq!(one, with(2));
        assert_eq!(one, with(5));
        // Every corner is listed once, under its own edge.
        let mut all = one.corners.clone();
        all.sort_unstable();
        assert_eq!(all, (0..3 * tris.len()).collect::<Vec<_>>());
        for (e, [a, b]) in one.vertices.iter().enumerate() {
            assert!(a < b);
            for &c in one.corners_of(e) {
                let t = tris[c / 3];
                let (x, y) = (t[c % 3], t[(c % 3 + 1) % 3]);
                assert_eq!((x.min(y), x.max(y)), (*a, *b));
            }
        }
    }
}
