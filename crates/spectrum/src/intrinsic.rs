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

use crate::sparse::{Csc, TripletBuilder};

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
    pub fn flip_to_delaunay(&mut self, eps: f64) -> usize {
        let m = self.edge_count();
        let mut queue: VecDeque<usize> = (0..m).collect();
        let mut queued = vec![true; m];
        let mut flips = 0;
        while let Some(e) = queue.pop_front() {
            queued[e] = false;
            if !self.flip_if_not_delaunay(e, eps) {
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
    pub fn assemble(&self, vertex_count: usize, scale: f64) -> Option<(Csc, Vec<f64>)> {
        let mut mass = vec![0.0; vertex_count];
        let mut seen = vec![false; self.next.len()];
        for h in 0..self.next.len() {
            if seen[h] {
                continue;
            }
            let third = self.area_at(h) / 3.0;
            if !(third > 0.0) {
                return None;
            }
            let mut g = h;
            for _ in 0..3 {
                seen[g] = true;
                mass[self.tail[g]] += scale * third;
                g = self.next[g];
            }
        }
        let mut builder = TripletBuilder::new(vertex_count, 4 * self.edge_count());
        for e in 0..self.edge_count() {
            let w = scale * self.weight(e);
            if !w.is_finite() {
                return None;
            }
            let h = self.edge_halfedge[e];
            let (i, j) = (self.tail[h], self.tail[self.twin[h]]);
            builder.push(i, i, w);
            builder.push(j, j, w);
            builder.push(i, j, -w);
            builder.push(j, i, -w);
        }
        Some((builder.build(), mass))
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
