//! An intrinsic triangulation: a closed, oriented, edge-manifold triangle mesh known only by its
//! connectivity and edge lengths, with Delaunay edge flips and the cotangent matrices.
//!
//! Halfedge `3f + j` is corner j of face f at construction; `next`, `tail` and `twin` describe the
//! current connectivity (flips rewire them). Every edge has exactly two halfedges running opposite
//! ways. Self-loops and multi-edges are allowed, as intrinsic flips create them.
//!
//! - Flip test: edge ij with opposite angles α, β is flipped when `w_ij = (cot α + cot β)/2 < −ε`,
//!   where in a triangle with sides (l_0 opposite the corner, l_1, l_2),
//!   `cot = (l_1² + l_2² − l_0²) / (4A)` and A is Heron's area.
//! - Flipped length: lay the two triangles out in the plane and measure the other diagonal.
//! - Matrices: `L_ij = −Σ w` over the edges ij, `L_ii = Σ_j w_ij`, `M_ii = Σ (A_f / 3)` over the
//!   corners of faces at i.

use std::collections::VecDeque;

use rayon::prelude::*;

use crate::buckets::{group_by_bucket, prefix_sums, split_by};
use crate::sparse::{from_compressed, Csc};

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct CoverMesh {
    /// Next halfedge in the same face.
    next: Vec<usize>,
    /// Tail vertex of each halfedge.
    tail: Vec<usize>,
    /// The opposite halfedge of the same edge (`usize::MAX` before [`CoverMesh::glue`]).
    twin: Vec<usize>,
    /// Edge of each halfedge.
    edge: Vec<usize>,
    /// One halfedge of each edge.
    edge_halfedge: Vec<usize>,
    /// Length of each edge.
    length: Vec<f64>,
}

impl CoverMesh {
    /// Faces with no edges yet: halfedge `3f + j` runs from `faces[f][j]` to `faces[f][(j+1)%3]`.
    pub fn with_faces(faces: &[[usize; 3]]) -> Self {
        let h = 3 * faces.len();
        let mut next = Vec::with_capacity(h);
        let mut tail = Vec::with_capacity(h);
        for (f, face) in faces.iter().enumerate() {
            for j in 0..3 {
                next.push(3 * f + (j + 1) % 3);
                tail.push(face[j]);
            }
        }
        Self {
            next,
            tail,
            twin: vec![usize::MAX; h],
            edge: vec![usize::MAX; h],
            edge_halfedge: Vec::with_capacity(h / 2),
            length: Vec::with_capacity(h / 2),
        }
    }

    /// A glued mesh: halfedge `3f + j` is corner j of face f and runs from `tail[3f + j]`;
    /// `twin`, `edge` per halfedge, one halfedge and the length per edge.
    pub fn from_parts(
        tail: Vec<usize>,
        twin: Vec<usize>,
        edge: Vec<usize>,
        edge_halfedge: Vec<usize>,
        length: Vec<f64>,
    ) -> Self {
        debug_assert!(tail.len() % 3 == 0 && twin.len() == tail.len() && edge.len() == tail.len());
        debug_assert!(edge_halfedge.len() == length.len());
        let next = (0..tail.len())
            .into_par_iter()
            .map(|h| h - h % 3 + (h % 3 + 1) % 3)
            .collect();
        Self {
            next,
            tail,
            twin,
            edge,
            edge_halfedge,
            length,
        }
    }

    /// Makes halfedges `a` and `b` (running opposite ways) one edge of the given length.
    pub fn glue(&mut self, a: usize, b: usize, length: f64) {
        debug_assert!(self.twin[a] == usize::MAX && self.twin[b] == usize::MAX);
        let e = self.length.len();
        self.twin[a] = b;
        self.twin[b] = a;
        self.edge[a] = e;
        self.edge[b] = e;
        self.edge_halfedge.push(a);
        self.length.push(length);
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.length.len()
    }

    #[inline]
    fn len_of(&self, h: usize) -> f64 {
        self.length[self.edge[h]]
    }

    /// Heron's area of the face of halfedge `h`.
    #[inline]
    fn area_at(&self, h: usize) -> f64 {
        let h1 = self.next[h];
        let h2 = self.next[h1];
        triangle_area(self.len_of(h), self.len_of(h1), self.len_of(h2))
    }

    /// `cot(angle opposite h) / 2` in the face of `h`.
    #[inline]
    fn half_cot(&self, h: usize) -> f64 {
        let h1 = self.next[h];
        let h2 = self.next[h1];
        let (l0, l1, l2) = (self.len_of(h), self.len_of(h1), self.len_of(h2));
        let area = triangle_area(l0, l1, l2);
        (-l0 * l0 + l1 * l1 + l2 * l2) / (4.0 * area) / 2.0
    }

    /// The cotan weight `(cot α + cot β)/2` of edge `e`.
    pub fn weight(&self, e: usize) -> f64 {
        let h = self.edge_halfedge[e];
        self.half_cot(h) + self.half_cot(self.twin[h])
    }

    /// The length of the other diagonal of the two triangles at `h`'s edge, laid out flat.
    fn flipped_length(&self, ha1: usize) -> f64 {
        // Face A: ha1 = v2→v0, ha2 = v0→v1, ha3 = v1→v2; face B: hb1 = v0→v2, hb2 = v2→v3,
        // hb3 = v3→v0. The new edge joins v1 and v3.
        let ha2 = self.next[ha1];
        let ha3 = self.next[ha2];
        let hb1 = self.twin[ha1];
        let hb2 = self.next[hb1];
        let hb3 = self.next[hb2];
        let (l01, l12, l23, l30, l02) = (
            self.len_of(ha2),
            self.len_of(ha3),
            self.len_of(hb2),
            self.len_of(hb3),
            self.len_of(ha1),
        );
        let p3 = [0.0, 0.0];
        let p0 = [l30, 0.0];
        let p2 = layout_triangle_vertex(p3, p0, l02, l23);
        let p1 = layout_triangle_vertex(p2, p0, l01, l12);
        ((p1[0] - p3[0]).powi(2) + (p1[1] - p3[1]).powi(2)).sqrt()
    }

    /// Flips edge `e` if its weight is below `−eps` and the flip is possible; true if flipped.
    fn flip_if_not_delaunay(&mut self, e: usize, eps: f64) -> bool {
        let ha1 = self.edge_halfedge[e];
        let ha2 = self.next[ha1];
        let ha3 = self.next[ha2];
        let hb1 = self.twin[ha1];
        let hb2 = self.next[hb1];
        let hb3 = self.next[hb2];
        if ha2 == hb1 || hb2 == ha1 {
            return false; // an edge to a degree-1 vertex
        }
        if !(self.weight(e) < -eps) {
            return false;
        }
        let new_length = self.flipped_length(ha1);
        if !new_length.is_finite() {
            return false;
        }
        let (vc, vd) = (self.tail[ha3], self.tail[hb3]);
        // Face A becomes ha1 (vc→vd), hb3 (vd→vb), ha2 (vb→vc); face B becomes hb1 (vd→vc),
        // ha3 (vc→va), hb2 (va→vd).
        self.next[ha1] = hb3;
        self.next[hb3] = ha2;
        self.next[ha2] = ha1;
        self.next[hb1] = ha3;
        self.next[ha3] = hb2;
        self.next[hb2] = hb1;
        self.tail[ha1] = vc;
        self.tail[hb1] = vd;
        self.length[e] = new_length;
        true
    }

    /// Flips edges until every weight is at least `−eps` (a FIFO queue over all edges, refilled
    /// with the four neighbours of each flipped edge). Returns the number of flips.
    ///
    /// The queue starts with every edge in index order. Which of them fail the test before any
    /// flip is decided in parallel; the serial pass then re-tests only those and the edges next
    /// to a flip since (their weight may have changed), so the flips and their order are those of
    /// the plain serial queue.
    pub fn flip_to_delaunay(&mut self, eps: f64) -> usize {
        let m = self.edge_count();
        let mut suspect: Vec<bool> = (0..m)
            .into_par_iter()
            .map(|e| self.weight(e) < -eps)
            .collect();
        let mut queue: VecDeque<usize> = VecDeque::new();
        let mut queued = vec![true; m];
        let mut flips = 0;
        let mut first_pass = 0..m;
        loop {
            let e = match first_pass.next() {
                Some(e) => e,
                None => match queue.pop_front() {
                    Some(e) => e,
                    None => break,
                },
            };
            queued[e] = false;
            if !suspect[e] || !self.flip_if_not_delaunay(e, eps) {
                continue;
            }
            flips += 1;
            let h = self.edge_halfedge[e];
            let t = self.twin[h];
            let around = [
                self.next[h],
                self.next[self.next[h]],
                self.next[t],
                self.next[self.next[t]],
            ];
            for n in around {
                let ne = self.edge[n];
                suspect[ne] = true;
                if !queued[ne] {
                    queued[ne] = true;
                    queue.push_back(ne);
                }
            }
        }
        flips
    }

    /// The cotan Laplacian and lumped mass on `vertex_count` vertices, both times `scale`;
    /// `None` if a face has zero area or a weight is not finite.
    ///
    /// Faces and edges are evaluated in parallel; every sum is taken in a fixed order (masses
    /// by face in order of their smallest halfedge, matrix entries by edge index), so the result
    /// does not depend on the number of threads. Self-loops add nothing (`w − w + w − w = 0`).
    pub fn assemble(&self, vertex_count: usize, scale: f64) -> Option<(Csc, Vec<f64>)> {
        let h_count = self.next.len();
        // A face is listed at its smallest halfedge.
        let thirds: Vec<f64> = (0..h_count)
            .into_par_iter()
            .map(|h| {
                let h1 = self.next[h];
                if h < h1 && h < self.next[h1] {
                    self.area_at(h) / 3.0
                } else {
                    f64::NAN // not a face's first halfedge (NaN is never > 0 below)
                }
            })
            .collect();
        // The lumped mass is a serial scatter: it runs beside the (parallel) edge weights.
        let lumped_mass = || {
            let mut mass = vec![0.0; vertex_count];
            for (h, &third) in thirds.iter().enumerate() {
                let h1 = self.next[h];
                if !(h < h1 && h < self.next[h1]) {
                    continue;
                }
                if !(third > 0.0) {
                    return None;
                }
                let mut g = h;
                for _ in 0..3 {
                    mass[self.tail[g]] += scale * third;
                    g = self.next[g];
                }
            }
            Some(mass)
        };
        let (mass, weights) = rayon::join(lumped_mass, || {
            (0..self.edge_count())
                .into_par_iter()
                .map(|e| scale * self.weight(e))
                .collect::<Vec<f64>>()
        });
        let mass = mass?;
        if !weights.iter().all(|w| w.is_finite()) {
            return None;
        }
        // Off-diagonal entries grouped by column, by edge index within a column.
        let ends: Vec<(usize, usize)> = self
            .edge_halfedge
            .par_iter()
            .map(|&h| (self.tail[h], self.tail[self.twin[h]]))
            .collect();
        let (start, mut entries) = group_by_bucket(vertex_count, ends.len(), |range, out| {
            for e in range {
                let (i, j) = ends[e];
                if i != j {
                    out(i, (j, weights[e]));
                    out(j, (i, weights[e]));
                }
            }
        });
        // Each column: rows sorted (stable), duplicates summed in edge order, the diagonal
        // Σ w inserted in place.
        let mut slices = split_by(&mut entries, start.windows(2).map(|w| w[1] - w[0]));
        // (diagonal, stored entries) of each column, its entries sorted; a column with no edge
        // stores nothing (not even its zero diagonal).
        let shape: Vec<(f64, usize)> = slices
            .par_iter_mut()
            .map(|column| {
                let diagonal: f64 = column.iter().map(|&(_, w)| w).sum();
                column.sort_by_key(|&(r, _)| r);
                let runs = column.chunk_by(|a, b| a.0 == b.0).count();
                (diagonal, if runs == 0 { 0 } else { 1 + runs })
            })
            .collect();
        let col_ptr = prefix_sums(shape.iter().map(|&(_, stored)| stored));
        let mut row_idx = vec![0usize; col_ptr[vertex_count]];
        let mut values = vec![0.0f64; col_ptr[vertex_count]];
        let rows = split_by(&mut row_idx, shape.iter().map(|&(_, stored)| stored));
        let vals = split_by(&mut values, shape.iter().map(|&(_, stored)| stored));
        slices
            .into_par_iter()
            .zip(rows)
            .zip(vals)
            .zip(&shape)
            .enumerate()
            .filter(|(_, (((column, _), _), _))| !column.is_empty())
            .for_each(|(c, (((column, rows), vals), &(diagonal, _)))| {
                let mut at = 0;
                let mut put = |r: usize, v: f64| {
                    rows[at] = r;
                    vals[at] = v;
                    at += 1;
                };
                let (below, above) = column.split_at(column.partition_point(|&(r, _)| r < c));
                for run in below.chunk_by(|a, b| a.0 == b.0) {
                    put(run[0].0, run.iter().fold(0.0, |v, &(_, w)| v - w));
                }
                put(c, diagonal);
                for run in above.chunk_by(|a, b| a.0 == b.0) {
                    put(run[0].0, run.iter().fold(0.0, |v, &(_, w)| v - w));
                }
            });
        Some((
            from_compressed(vertex_count, col_ptr, row_idx, values),
            mass,
        ))
    }
}

/// Heron's formula `√(s(s−a)(s−b)(s−c))`, clamped at 0.
#[inline]
pub fn triangle_area(a: f64, b: f64, c: f64) -> f64 {
    let s = (a + b + c) / 2.0;
    (s * (s - a) * (s - b) * (s - c)).max(0.0).sqrt()
}

/// The point C with `|BC| = l_bc`, `|CA| = l_ca`, to the left of A→B.
fn layout_triangle_vertex(pa: [f64; 2], pb: [f64; 2], l_bc: f64, l_ca: f64) -> [f64; 2] {
    let d = [pb[0] - pa[0], pb[1] - pa[1]];
    let l_ab = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let area = triangle_area(l_ab, l_bc, l_ca);
    let h = 2.0 * area / l_ab;
    let w = (l_ab * l_ab - l_bc * l_bc + l_ca * l_ca) / (2.0 * l_ab);
    let u = [d[0] / l_ab, d[1] / l_ab];
    let perp = [-u[1], u[0]];
    [
        pa[0] + w * u[0] + h * perp[0],
        pa[1] + w * u[1] + h * perp[1],
    ]
}

/// An orthonormal pair perpendicular to `v` (geometry-central's `buildTangentBasis`).
pub fn tangent_basis(v: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    use crate::mesh::{cross, dot, norm};
    let n = norm(v);
    let u = [v[0] / n, v[1] / n, v[2] / n];
    let test = if dot([1.0, 0.0, 0.0], u).abs() > 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let x = cross(test, u);
    let xn = norm(x);
    let x = [x[0] / xn, x[1] / xn, x[2] / xn];
    let y = cross(u, x);
    let yn = norm(y);
    (x, [y[0] / yn, y[1] / yn, y[2] / yn])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_non_delaunay_quad_is_flipped() {
        // A rhombus split along its long diagonal (the angles opposite it are obtuse), front and
        // back sheets glued along the rim: a closed "pillow".
        let mut m = CoverMesh::with_faces(&[[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]]);
        let long = 2.0;
        let side = (1.0f64 + 0.3 * 0.3).sqrt();
        // Front: 0→1, 1→2, 2→0 | 0→2, 2→3, 3→0. Back: 0→2, 2→1, 1→0 | 0→3, 3→2, 2→0.
        m.glue(2, 3, long); // 2→0 with 0→2 (front faces share the diagonal)
        m.glue(6, 11, long); // back faces share it too
        m.glue(0, 8, side); // 0→1 / 1→0
        m.glue(1, 7, side); // 1→2 / 2→1
        m.glue(4, 10, side); // 2→3 / 3→2
        m.glue(5, 9, side); // 3→0 / 0→3
        assert!(m.weight(0) < 0.0);
        let flips = m.flip_to_delaunay(1e-6);
        assert_eq!(flips, 2);
        assert!((m.length[0] - 0.6).abs() < 1e-12);
        for e in 0..m.edge_count() {
            assert!(m.weight(e) >= -1e-6);
        }
        let (_, mass) = m.assemble(4, 0.5).unwrap();
        let total: f64 = mass.iter().sum();
        assert!((total - 0.6).abs() < 1e-12);
    }
}
