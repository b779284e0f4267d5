//! The tufted Laplacian of Sharp & Crane, "A Laplacian for Nonmanifold Triangle Meshes" (SGP 2020):
//! a cotangent Laplacian for any triangle soup (non-manifold edges and vertices, degenerate and
//! badly shaped triangles), as geometry-central's `buildTuftedLaplacian` computes it.
//!
//! 1. Edge lengths `l_ij = |p_i − p_j|` on the soup's edges (vertex pairs).
//! 2. Intrinsic mollification: with `δ = factor · mean(l)`, every length grows by
//!    `ε = max(0, max over corners (l_c − l_a − l_b + δ))`, so each triangle satisfies the triangle
//!    inequality with margin δ (zero-area triangles become thin but valid).
//! 3. The tufted cover: every triangle gets a front and a back copy; around each edge the incident
//!    triangles are sorted by dihedral angle and consecutive ones glued front to back, so the cover
//!    is a closed, oriented, edge-manifold surface covering the input twice.
//! 4. Intrinsic Delaunay flips on the cover's edge lengths ([`crate::intrinsic`]) until every edge
//!    has cotan weight `w_ij = (cot α + cot β)/2 ≥ −1e-6`.
//! 5. `S = ½ L_cot`, `M = ½ diag(area of the cover's triangles at i / 3)` (the ½ undoes the double
//!    cover). S is dimensionless and M in file units², so eigenvalues scale as s⁻².
//!
//! Cost O(F log F) plus the flips (a few per edge in practice). On a clean manifold mesh of
//! Delaunay triangles the result is the cotangent Laplacian with lumped mass.

use rayon::prelude::*;

use crate::boundary::boundary_vertices_of;
use crate::buckets::concat_map;
use crate::edges::EdgeTable;
use crate::intrinsic::{tangent_basis, CoverMesh};
use crate::io::PolygonSoup;
use crate::laplacian::{BoundaryCondition, Laplacian};
use crate::mesh::{
    drop_duplicate_faces, drop_unused, norm, referenced_vertices, sub, triangulate, CleanOptions,
    CleanReport, Mesh, MeshError, VertexMap,
};
use crate::repair;
use crate::sparse::Csc;
use crate::weld;

/// geometry-central's tolerance: an edge is flipped when its cotan weight is below `−DELAUNAY_EPS`.
pub const DELAUNAY_EPS: f64 = 1e-6;

/// S and the lumped mass of the tufted Laplacian, on every vertex of the soup.
#[derive(Debug, Clone)]
pub struct TuftedMatrices {
    /// Stiffness (dimensionless), both triangles stored; rows of unused vertices are empty.
    pub stiffness: Csc,
    /// Lumped mass (file units²); 0 for a vertex that no triangle uses.
    pub mass: Vec<f64>,
    pub stats: TuftedStats,
}

/// What building a tufted Laplacian did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct TuftedStats {
    /// Intrinsic edge flips done.
    pub flips: usize,
    /// The mollification ε added to every edge length (file units).
    pub mollification: f64,
}

/// Why the tufted Laplacian could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TuftedError {
    #[error("there are no triangles")]
    NoTriangles,
    #[error("triangle {triangle} repeats a vertex; drop such triangles before building")]
    RepeatedVertex { triangle: usize },
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFinite { vertex: usize },
    #[error(
        "a triangle has zero area after mollification (factor {factor:e}); use a positive \
         --mollify such as 1e-5"
    )]
    Degenerate { factor: f64 },
}

/// A triangle mesh as the tufted Laplacian takes it: any number of triangles on an edge, any
/// vertex, zero-area triangles kept (mollification gives them a shape).
///
/// [`RawMesh::from_soup`] welds bitwise-equal vertices (unless disabled), triangulates polygons as
/// fans, drops triangles with a repeated vertex and repeated triangles (same three vertices), and
/// drops unreferenced vertices; indices out of range and non-finite referenced positions are refused.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMesh {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
}

impl RawMesh {
    /// Cleans a soup as described on the type. `split_nonmanifold_vertices` is ignored.
    pub fn from_soup(
        soup: &PolygonSoup,
        options: &CleanOptions,
    ) -> Result<(Self, CleanReport), MeshError> {
        Self::from_soup_mapped(soup, options).map(|(mesh, report, _)| (mesh, report))
    }

    /// [`RawMesh::from_soup`], and which vertex each of the soup's vertices became (as
    /// [`crate::Mesh::from_soup_mapped`]).
    pub fn from_soup_mapped(
        soup: &PolygonSoup,
        options: &CleanOptions,
    ) -> Result<(Self, CleanReport, VertexMap), MeshError> {
        let n = soup.positions.len();
        let polygon_count = soup.polygon_count();
        let referenced = referenced_vertices(soup)?;
        let mut report = CleanReport::default();
        let representative = weld::representatives(&soup.positions, &referenced, options);
        report.welded_vertices = (0..n)
            .filter(|&v| referenced[v] && representative[v] != v)
            .count();
        let mut triangles = Vec::with_capacity(polygon_count);
        let mut corners = Vec::new();
        for f in 0..polygon_count {
            corners.clear();
            corners.extend(soup.polygon(f).iter().map(|&v| representative[v]));
            if corners.len() > 3 {
                report.triangulated_polygons += 1;
            }
            triangulate(&corners, &mut triangles, &mut report.degenerate_faces);
        }
        let before = triangles.len();
        triangles.retain(|t: &[usize; 3]| t[0] != t[1] && t[1] != t[2] && t[2] != t[0]);
        report.degenerate_faces += before - triangles.len();
        if triangles.is_empty() {
            return Err(MeshError::AllDegenerate {
                faces: polygon_count,
            });
        }
        let edges = EdgeTable::new(n, &triangles);
        report.duplicate_faces = drop_duplicate_faces(&mut triangles, &edges);
        // Hole filling needs a manifold boundary and is not done here; small components are.
        (report.dropped_components, report.dropped_component_faces) = repair::drop_small_components(
            &soup.positions,
            &mut triangles,
            options.min_component_fraction,
        );
        let (positions, new_index) = drop_unused(&soup.positions, &mut triangles);
        report.unreferenced_vertices = (0..n).filter(|&v| !referenced[v]).count();
        let map = VertexMap::new(
            (0..n)
                .map(|v| referenced[v].then(|| new_index[representative[v]]))
                .collect(),
        );
        Ok((
            Self {
                positions,
                triangles,
            },
            report,
            map,
        ))
    }

    /// The triangles of a clean [`Mesh`].
    pub fn from_mesh(mesh: &Mesh) -> Self {
        Self {
            positions: mesh.positions().to_vec(),
            triangles: mesh.triangles().to_vec(),
        }
    }

    /// Vertex positions, file units.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Triangles as indices into [`RawMesh::positions`].
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// Number of vertices (every one is used by a triangle).
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    /// Surface area of the triangles, file units² (before mollification).
    pub fn area(&self) -> f64 {
        crate::mesh::surface_area(&self.positions, &self.triangles)
    }

    /// Number of connected components (vertices joined by triangle edges).
    pub fn component_count(&self) -> usize {
        crate::mesh::component_count(self.vertex_count(), &self.triangles)
    }

    /// The same mesh with every position mapped by `f`.
    pub fn map_positions(&self, f: impl Fn([f64; 3]) -> [f64; 3]) -> Self {
        Self {
            positions: self.positions.iter().map(|&p| f(p)).collect(),
            triangles: self.triangles.clone(),
        }
    }
}

impl Laplacian {
    /// The tufted Laplacian of `mesh` (see [`tufted_laplacian`]) under `bc`; the boundary is the
    /// vertices of edges with exactly one triangle (an edge with three or more is not boundary).
    pub fn tufted(
        mesh: &RawMesh,
        mollify: f64,
        bc: BoundaryCondition,
    ) -> Result<(Self, TuftedStats), TuftedError> {
        let edges = EdgeTable::new(mesh.vertex_count(), mesh.triangles());
        let t = tufted_laplacian_on(mesh.positions(), mesh.triangles(), &edges, mollify, 1.0)?;
        let on_boundary = boundary_vertices_of(mesh.vertex_count(), &edges);
        Ok((
            Self::from_lumped(t.stiffness, t.mass, &on_boundary, bc),
            t.stats,
        ))
    }
}

/// Builds the tufted Laplacian of `triangles` over `positions` (see the module documentation),
/// with both matrices multiplied by `scale` (1 for meshes; the point-cloud Laplacian uses 1/3).
pub fn tufted_laplacian(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    mollify: f64,
    scale: f64,
) -> Result<TuftedMatrices, TuftedError> {
    let edges = EdgeTable::new(positions.len(), triangles);
    tufted_laplacian_on(positions, triangles, &edges, mollify, scale)
}

/// [`tufted_laplacian`] with the soup's edge table already built.
fn tufted_laplacian_on(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    edges: &EdgeTable,
    mollify: f64,
    scale: f64,
) -> Result<TuftedMatrices, TuftedError> {
    if triangles.is_empty() {
        return Err(TuftedError::NoTriangles);
    }
    // The first bad triangle, as a serial scan would find it.
    let problem = |(t, tri): (usize, &[usize; 3])| {
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] {
            return Some(TuftedError::RepeatedVertex { triangle: t });
        }
        tri.iter()
            .find(|&&v| !positions[v].iter().all(|c| c.is_finite()))
            .map(|&vertex| TuftedError::NonFinite { vertex })
    };
    if let Some(e) = triangles.par_iter().enumerate().find_map_first(problem) {
        return Err(e);
    }
    let mut lengths: Vec<f64> = edges
        .vertices
        .par_iter()
        .map(|&[a, b]| norm(sub(positions[a], positions[b])))
        .collect();
    let mollification = if mollify > 0.0 {
        mollify_lengths(&mut lengths, &edges.of_corner, mollify)
    } else {
        0.0
    };
    let mut cover = build_cover(positions, triangles, edges, &lengths);
    let flips = cover.flip_to_delaunay(DELAUNAY_EPS);
    let (stiffness, mass) = cover
        .assemble(positions.len(), 0.5 * scale)
        .ok_or(TuftedError::Degenerate { factor: mollify })?;
    Ok(TuftedMatrices {
        stiffness,
        mass,
        stats: TuftedStats {
            flips,
            mollification,
        },
    })
}

/// Adds `ε = max(0, max_corners(l_c − l_a − l_b + δ))`, `δ = factor · mean(l)`, to every length.
fn mollify_lengths(lengths: &mut [f64], of_corner: &[usize], factor: f64) -> f64 {
    let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
    let delta = factor * mean;
    let eps = of_corner
        .par_chunks_exact(3)
        .map(|corners| {
            let l = [
                lengths[corners[0]],
                lengths[corners[1]],
                lengths[corners[2]],
            ];
            (0..3).fold(0.0f64, |eps, i| {
                eps.max(l[(i + 2) % 3] - l[i] - l[(i + 1) % 3] + delta)
            })
        })
        .reduce(|| 0.0, f64::max);
    lengths.par_iter_mut().for_each(|l| *l += eps);
    eps
}

/// The tufted cover of the soup: triangle t becomes cover faces 2t (front, same corners) and
/// 2t + 1 (back, corners reversed); around each soup edge the faces are glued in angular order.
fn build_cover(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    edges: &EdgeTable,
    lengths: &[f64],
) -> CoverMesh {
    // Cover face 2t is triangle t, face 2t + 1 is (t0, t2, t1): halfedge 6t + r.
    let tail: Vec<usize> = (0..6 * triangles.len())
        .into_par_iter()
        .map(|h| {
            let t = &triangles[h / 6];
            [t[0], t[1], t[2], t[0], t[2], t[1]][h % 6]
        })
        .collect();
    let (by_edge, start) = (&edges.corners, &edges.corner_start);
    // geometry-central numbers edges by first use (`by_edge` lists each edge's corners in
    // ascending order, so that is the edge's first corner).
    let order: Vec<usize> = (0..edges.of_corner.len())
        .into_par_iter()
        .filter_map(|corner| {
            let e = edges.of_corner[corner];
            (by_edge[start[e]] == corner).then_some(e)
        })
        .collect();
    // The gluing around each edge is independent of the others: chunks of a fixed size (so the
    // result does not depend on the thread count) in parallel.
    const CHUNK: usize = 4096;
    let chunks: Vec<(Vec<Glue>, Vec<Glue>)> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut finals = Vec::with_capacity(chunk.len());
            let mut later = Vec::with_capacity(2 * chunk.len());
            let mut scratch = (Vec::new(), Vec::new());
            for &e in chunk {
                let corners = &by_edge[start[e]..start[e + 1]];
                glue_around_edge(
                    positions,
                    triangles,
                    corners,
                    lengths[e],
                    &mut scratch,
                    &mut finals,
                    &mut later,
                );
            }
            (finals, later)
        })
        .collect();
    // Edge numbers: the final glue of the edge at position p in `order` is edge p; the other
    // glues follow, by position and then in gluing order.
    let mut position = vec![0usize; order.len()];
    let mut later_start = Vec::with_capacity(order.len() + 1);
    later_start.push(0usize);
    for (p, &e) in order.iter().enumerate() {
        position[e] = p;
        let m = start[e + 1] - start[e];
        later_start.push(later_start[p] + m - 1);
    }
    // Each cover halfedge finds its partner among its soup edge's glues (a gather, in parallel).
    let corner_of = |h: usize| {
        let r = h % 6;
        3 * (h / 6) + if r < 3 { r } else { 2 - (r - 3) }
    };
    let glued: Vec<(usize, usize)> = (0..tail.len())
        .into_par_iter()
        .map(|h| {
            let p = position[edges.of_corner[corner_of(h)]];
            let (finals, later) = &chunks[p / CHUNK];
            let g = finals[p % CHUNK];
            if g.0 == h {
                return (g.1, p);
            }
            if g.1 == h {
                return (g.0, p);
            }
            let base = later_start[(p / CHUNK) * CHUNK];
            let own = &later[later_start[p] - base..later_start[p + 1] - base];
            let (j, g) = own
                .iter()
                .enumerate()
                .find(|(_, g)| g.0 == h || g.1 == h)
                .expect("every cover halfedge is glued once");
            let other = if g.0 == h { g.1 } else { g.0 };
            (other, order.len() + later_start[p] + j)
        })
        .collect();
    let (twin, edge): (Vec<usize>, Vec<usize>) = glued.into_par_iter().unzip();
    let glues: Vec<&[Glue]> = chunks
        .iter()
        .map(|(finals, _)| &finals[..])
        .chain(chunks.iter().map(|(_, later)| &later[..]))
        .collect();
    let edge_halfedge = concat_map(&glues, |g| g.0);
    let length = concat_map(&glues, |g| g.2);
    CoverMesh::from_parts(tail, twin, edge, edge_halfedge, length)
}

/// Two cover halfedges to make one edge, and its length.
type Glue = (usize, usize, f64);

/// The gluing around one soup edge with the given corners (ascending): the pair glued last goes
/// to `finals` (it keeps the edge's number in geometry-central), the others to `later`.
///
/// A soup corner (t, i) is the front halfedge 6t + i and the back halfedge 6t + 3 + (2 − i),
/// which runs the other way. geometry-central visits the faces around an edge as (first, last,
/// last − 1, ..., second) before a stable (insertion) sort by descending angle; the pair glued
/// last keeps the edge's number, the others get new numbers in order. We follow it so that ties
/// (repeated triangles, as in point clouds) are broken the same way.
fn glue_around_edge(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    corners: &[usize],
    length: f64,
    (around, cycle): &mut (Vec<(f64, usize)>, Vec<usize>),
    finals: &mut Vec<Glue>,
    later: &mut Vec<Glue>,
) {
    let front = |corner: usize| 6 * (corner / 3) + corner % 3;
    let back = |corner: usize| 6 * (corner / 3) + 3 + (2 - corner % 3);
    let first = corners[0];
    let tri = triangles[first / 3];
    let (tail, tip) = (tri[first % 3], tri[(first % 3 + 1) % 3]);
    let (bx, by) = tangent_basis(sub(positions[tip], positions[tail]));
    around.clear();
    let visit = std::iter::once(first).chain(corners[1..].iter().rev().copied());
    for corner in visit {
        let tri = triangles[corner / 3];
        let opposite = tri[(corner % 3 + 2) % 3];
        let out = sub(positions[opposite], positions[tail]);
        let len = norm(out);
        let out = [out[0] / len, out[1] / len, out[2] / len];
        let angle = crate::mesh::dot(by, out).atan2(crate::mesh::dot(bx, out));
        around.push((angle, corner));
    }
    around.sort_by(|x, y| y.0.total_cmp(&x.0));
    // The copy of a corner whose halfedge runs tail → tip ("positive"), and the other one.
    let runs_forward = |corner: usize| triangles[corner / 3][corner % 3] == tail;
    let positive = |c: usize| if runs_forward(c) { front(c) } else { back(c) };
    let negative = |c: usize| if runs_forward(c) { back(c) } else { front(c) };
    let m = around.len();
    // geometry-central's sibling cycle around the edge (each front followed by its back) and
    // the edge's representative halfedge, which each separation moves to the next survivor.
    cycle.clear();
    for corner in std::iter::once(first).chain(corners[1..].iter().rev().copied()) {
        cycle.push(front(corner));
        cycle.push(back(corner));
    }
    let mut representative = 0; // position in `cycle`
    let mut current = negative(around[0].1);
    for i in 0..m {
        let next = around[(i + 1) % m].1;
        let pair = (current, positive(next));
        if i + 1 == m {
            let keep = cycle[representative];
            let (a, b) = if keep == pair.1 {
                (pair.1, pair.0)
            } else {
                pair
            };
            finals.push((a, b, length));
        } else {
            later.push((pair.0, pair.1, length));
            let len = cycle.len();
            let survivor = (0..len)
                .map(|s| (representative + s) % len)
                .find(|&s| cycle[s] != pair.0 && cycle[s] != pair.1)
                .expect("four or more halfedges");
            let keep = cycle[survivor];
            cycle.retain(|&h| h != pair.0 && h != pair.1);
            representative = cycle.iter().position(|&h| h == keep).expect("kept");
        }
        current = negative(next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cotan::stiffness;
    use crate::mass::{Mass, MassKind};
    use crate::mesh::Mesh;

    /// The raw mesh keeps a non-manifold edge but drops repeated faces (the first of each stays).
    #[test]
    fn raw_meshes_drop_duplicate_faces_on_non_manifold_edges() {
        let mut soup = crate::io::PolygonSoup::new();
        soup.positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
        ];
        // Edge (0, 1) in three faces, and two more copies of the first (one reversed).
        for face in [[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 0], [0, 1, 2]] {
            soup.push_polygon(&face);
        }
        let (mesh, report) = RawMesh::from_soup(&soup, &CleanOptions::default()).unwrap();
        assert_eq!(report.duplicate_faces, 2);
        assert_eq!(mesh.triangles(), &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
    }

    #[test]
    fn equals_cotan_on_a_delaunay_manifold_mesh() {
        let mesh = crate::shapes::icosphere(2);
        let t = tufted_laplacian(mesh.positions(), mesh.triangles(), 0.0, 1.0).unwrap();
        assert_eq!(t.stats.flips, 0);
        let s = stiffness(&mesh).to_dense();
        let d = t.stiffness.to_dense();
        let Mass::Lumped(m) = Mass::assemble(&mesh, MassKind::Lumped) else {
            unreachable!()
        };
        for i in 0..mesh.vertex_count() {
            assert!((t.mass[i] - m[i]).abs() < 1e-14);
            for j in 0..mesh.vertex_count() {
                assert!((s[(i, j)] - d[(i, j)]).abs() < 1e-12, "{i} {j}");
            }
        }
    }

    #[test]
    fn three_sheets_on_one_edge_and_a_sliver() {
        // Three triangles on the edge 0-1, plus a zero-area triangle: non-manifold and degenerate.
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
            [2.0, 0.0, 0.0],
        ];
        let tris = [[0, 1, 2], [1, 0, 3], [0, 1, 4], [0, 1, 5]];
        let t = tufted_laplacian(&p, &tris, 1e-5, 1.0).unwrap();
        assert!(t.stats.mollification > 0.0);
        let total: f64 = t.mass.iter().sum();
        // The sliver gets area ≈ √ε·(long side)/2 from mollification, here about 0.003.
        assert!((total - 1.5).abs() < 1e-2, "area {total}");
        let d = t.stiffness.to_dense();
        for i in 0..6 {
            let row: f64 = (0..6).map(|j| d[(i, j)]).sum();
            assert!(row.abs() < 1e-9);
            assert!(d[(i, i)] >= 0.0);
        }
        let _ = Mesh::from_triangles(p, &tris[..2]).unwrap();
    }
}
