//! The triangle mesh every later stage works on, and the one place where file data is cleaned.
//!
//! [`Mesh::from_soup`] turns a polygon soup (as read from any format) into a manifold triangle mesh:
//! coincident vertices welded (exact equality of coordinates), polygons triangulated, faces with a
//! repeated vertex or zero area dropped, duplicate faces dropped, non-manifold vertices split into one
//! copy per fan of faces, unreferenced vertices dropped. What cannot be repaired (non-manifold edges,
//! non-finite coordinates, indices out of range) is refused with a [`MeshError`]. On request
//! ([`CleanOptions`]) it also welds vertices within a tolerance (`weld.rs`), drops small components
//! and fills small holes (`repair.rs`), and decimates a large mesh (`simplify.rs`). Everything done
//! is counted in a [`CleanReport`].

pub mod boundary;
pub(crate) mod buckets;
pub mod edges;
pub(crate) mod repair;
pub mod shapes;
pub(crate) mod simplify;
pub(crate) mod weld;

use std::sync::OnceLock;

use crate::edges::EdgeTable;
use crate::io::PolygonSoup;

/// A triangle mesh: positions in file units (f64) and triangles as vertex indices.
///
/// Invariants (upheld by every constructor): at least one triangle, every index in range, every
/// position finite, every vertex used, no triangle with a repeated vertex or zero area, every edge
/// shared by at most two triangles.
#[derive(Debug, Clone)]
pub struct Mesh {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
    /// The edge table of `triangles`, built once: cleaning builds it anyway and hands it on, so
    /// the Laplacian's assembly does not build it again (measured: `benches/RESULTS.md`, *What
    /// changed on 2026-12-22 (02:00–03:00)*).
    edges: OnceLock<EdgeTable>,
}

/// Meshes are equal when their positions and triangles are (the cached edge table follows from
/// the triangles).
impl PartialEq for Mesh {
    fn eq(&self, other: &Self) -> bool {
        self.positions == other.positions && self.triangles == other.triangles
    }
}

/// What [`Mesh::from_soup`] may repair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanOptions {
    /// Weld vertices with bitwise-equal coordinates (STL and glTF store every corner separately).
    pub weld: bool,
    /// With `weld`, also weld vertices closer than this fraction of the bounding box's diagonal
    /// (cracks between scanned views, coordinates rounded apart; 0: equal coordinates only).
    pub weld_tolerance: f64,
    /// Split a vertex where several fans of faces meet (a "bowtie") into one vertex per fan.
    pub split_nonmanifold_vertices: bool,
    /// Drop every connected component whose area is below this fraction of the largest
    /// component's (scan debris; 1 keeps the largest alone, 0 keeps all).
    pub min_component_fraction: f64,
    /// Fill every boundary loop whose perimeter is at most this many times the square root of its
    /// component's area (0 fills none; a disk's rim is 3.5 √A, a hemisphere's 2.5 √A).
    pub fill_holes_below: f64,
    /// Decimate a cleaned mesh of more vertices than this to about this many (the boundary kept in
    /// place; `simplify.rs`); 0 never does.
    pub simplify_to: usize,
}

impl Default for CleanOptions {
    fn default() -> Self {
        Self {
            weld: true,
            weld_tolerance: 0.0,
            split_nonmanifold_vertices: true,
            min_component_fraction: 0.0,
            fill_holes_below: 0.0,
            simplify_to: 0,
        }
    }
}

/// Counts of what cleaning changed; all zero for a clean, triangulated, indexed mesh.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct CleanReport {
    /// Vertices merged into an earlier vertex with the same coordinates.
    pub welded_vertices: usize,
    /// Polygons with more than three corners, triangulated.
    pub triangulated_polygons: usize,
    /// Faces dropped because a vertex repeats (after welding) or the area is zero.
    pub degenerate_faces: usize,
    /// Faces dropped because another face has the same three vertices.
    pub duplicate_faces: usize,
    /// Non-manifold vertices split into one vertex per fan (count of vertices added).
    pub split_vertices: usize,
    /// Vertices that no face uses, dropped.
    pub unreferenced_vertices: usize,
    /// Connected components dropped as too small ([`CleanOptions::min_component_fraction`]).
    pub dropped_components: usize,
    /// Faces of the dropped components.
    pub dropped_component_faces: usize,
    /// Holes filled ([`CleanOptions::fill_holes_below`]).
    pub filled_holes: usize,
    /// Faces added to fill them.
    pub hole_faces: usize,
    /// Vertices removed by decimation ([`CleanOptions::simplify_to`]).
    pub simplified_vertices: usize,
    /// Decimation stopped short of [`CleanOptions::simplify_to`] (by more than 1 %): every further
    /// pass would have changed the topology (a new boundary, another number of components, a
    /// face dropped or a vertex split), or removed almost nothing.
    pub simplify_stopped: bool,
}

impl CleanReport {
    /// True when nothing was changed.
    pub fn is_clean(&self) -> bool {
        *self == Self::default()
    }
}

/// Why a polygon soup is not a usable triangle mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("the file holds no vertices and no faces")]
    Empty,
    #[error("the file holds {points} points and no faces: this is a point cloud, not a mesh")]
    NoFaces { points: usize },
    #[error("face {face} refers to vertex {index}, but there are only {vertex_count} vertices")]
    IndexOutOfRange {
        face: usize,
        index: usize,
        vertex_count: usize,
    },
    #[error("vertex {vertex} has a non-finite coordinate {position:?}")]
    NonFinite { vertex: usize, position: [f64; 3] },
    #[error("all {faces} faces are degenerate (zero area or a repeated vertex)")]
    AllDegenerate { faces: usize },
    #[error(
        "{count} non-manifold edge(s), each shared by three or more faces; the first joins \
         vertices {a} and {b} and is shared by {faces} faces. A cotangent Laplacian needs every edge \
         in at most two faces: use --laplacian tufted (Sharp & Crane's Laplacian for non-manifold \
         meshes), or split the mesh at these edges"
    )]
    NonManifoldEdge {
        count: usize,
        a: usize,
        b: usize,
        faces: usize,
    },
    #[error(
        "non-manifold vertex {vertex} (several fans of faces meet there) and splitting is disabled"
    )]
    NonManifoldVertex { vertex: usize },
}

impl Mesh {
    /// Builds a mesh from positions and triangles, cleaning them with the default [`CleanOptions`].
    pub fn from_triangles(
        positions: Vec<[f64; 3]>,
        triangles: &[[usize; 3]],
    ) -> Result<Self, MeshError> {
        let mut soup = PolygonSoup::new();
        soup.positions = positions;
        for t in triangles {
            soup.push_polygon(t);
        }
        Ok(Self::from_soup(&soup, &CleanOptions::default())?.0)
    }

    /// Cleans a polygon soup into a mesh; see the module documentation for every step.
    ///
    /// Vertex and face numbers in errors are the soup's (the file's, counted from 0).
    pub fn from_soup(
        soup: &PolygonSoup,
        options: &CleanOptions,
    ) -> Result<(Self, CleanReport), MeshError> {
        Self::from_soup_mapped(soup, options).map(|(mesh, report, _)| (mesh, report))
    }

    /// [`Mesh::from_soup`], and which mesh vertex each of the soup's vertices became (none for a
    /// vertex no face used, one in a dropped component, or one decimated away; a welded vertex
    /// becomes the vertex it was welded into, a split one the copy that kept its first fan).
    pub fn from_soup_mapped(
        soup: &PolygonSoup,
        options: &CleanOptions,
    ) -> Result<(Self, CleanReport, VertexMap), MeshError> {
        let (mut mesh, mut report, mut map) = Self::clean(soup, options)?;
        // One pass to the target, cleaned again (nothing to weld or repair; a collapse that left a
        // degenerate or non-manifold face is caught there: cap_1m decimated to 250k vertices had
        // one non-manifold edge, to 300k none). A pass is refused when it changed the topology. If
        // it fails, passes of at most 4×, 3× or 2× fewer vertices; when all fail, the mesh of the
        // last pass that worked, and the report says decimation stopped.
        let again = CleanOptions {
            weld: false,
            simplify_to: 0,
            min_component_fraction: 0.0,
            fill_holes_below: 0.0,
            ..*options
        };
        let pass = |mesh: &Self, divisor: usize| {
            let target = match divisor {
                0 => options.simplify_to,
                d => options.simplify_to.max(mesh.vertex_count() / d),
            };
            let kept = simplify::decimate(&mesh.positions, &mesh.triangles, target)?;
            let mut decimated = PolygonSoup::new();
            decimated.positions.clone_from(&mesh.positions);
            for t in &kept {
                decimated.push_polygon(t);
            }
            let (coarse, extra, kept_map) = Self::clean(&decimated, &again).ok()?;
            // Never a new topology: no face dropped, no vertex split, the same boundary and
            // components (a closed mesh stays closed).
            let repaired = extra.degenerate_faces + extra.duplicate_faces + extra.split_vertices;
            let topology = |m: &Self| {
                let boundary = crate::boundary::boundary_vertices_of(m.vertex_count(), m.edges());
                (boundary.iter().filter(|&&b| b).count(), m.component_count())
            };
            if repaired > 0 || topology(&coarse) != topology(mesh) {
                return None;
            }
            // A pass that removes (almost) nothing would repeat forever.
            (coarse.vertex_count() + mesh.vertex_count() / 100 < mesh.vertex_count())
                .then_some((coarse, kept_map))
        };
        // Within 1 % of the target is there (a pass removing less is refused anyway).
        while options.simplify_to > 0
            && mesh.vertex_count() > options.simplify_to + options.simplify_to / 100
        {
            // Divisor 0 asks for the target itself.
            let Some((coarse, kept_map)) = [0, 4, 3, 2].into_iter().find_map(|d| pass(&mesh, d))
            else {
                report.simplify_stopped = true;
                break;
            };
            report.simplified_vertices += mesh.vertex_count() - coarse.vertex_count();
            mesh = coarse;
            map = map.then(&kept_map);
        }
        Ok((mesh, report, map))
    }

    /// [`Mesh::from_soup_mapped`] up to decimation.
    fn clean(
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

        let mut triangles = triangulate_welded(soup, &representative, &mut report);
        if triangles.is_empty() {
            return Err(MeshError::AllDegenerate {
                faces: polygon_count,
            });
        }
        let mut edges = EdgeTable::new(n, &triangles);
        report.duplicate_faces = drop_duplicate_faces(&mut triangles, &edges);
        if report.duplicate_faces > 0 {
            edges = EdgeTable::new(n, &triangles);
        }
        refuse_nonmanifold_edges(&edges)?;

        let mut positions = soup.positions.clone();
        let split = split_nonmanifold_vertices(&mut positions, &mut triangles, &edges);
        if split.added > 0 && !options.split_nonmanifold_vertices {
            return Err(MeshError::NonManifoldVertex {
                vertex: split.first_vertex,
            });
        }
        report.split_vertices = split.added;
        (report.dropped_components, report.dropped_component_faces) = repair::drop_small_components(
            &positions,
            &mut triangles,
            options.min_component_fraction,
        );
        if options.fill_holes_below > 0.0 {
            (report.filled_holes, report.hole_faces) =
                repair::fill_holes(&mut positions, &mut triangles, options.fill_holes_below);
        }
        let repaired = report.dropped_component_faces + report.hole_faces > 0;

        // Drop unreferenced vertices (never used, or welded into another) and renumber in order.
        let (kept, new_index) = drop_unused(&positions, &mut triangles);
        report.unreferenced_vertices = (0..n).filter(|&v| !referenced[v]).count();
        // The renumbering is increasing, so it keeps every edge's `a < b` and the table's order:
        // the table stays that of the triangles. A split or a repair changed the triangles after it
        // was built.
        let cached = OnceLock::new();
        if split.added == 0 && !repaired {
            for pair in &mut edges.vertices {
                *pair = pair.map(|v| new_index[v]);
            }
            let _ = cached.set(edges);
        }
        // Indices below n are the soup's own vertices (split copies and fill centres come after).
        let map = VertexMap::new(
            (0..n)
                .map(|v| referenced[v].then(|| new_index[representative[v]]))
                .collect(),
        );
        Ok((
            Self {
                positions: kept,
                triangles,
                edges: cached,
            },
            report,
            map,
        ))
    }

    /// Vertex positions, file units.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Triangles as indices into [`Mesh::positions`].
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The undirected edges of [`Mesh::triangles`] and the corners that use each (built on first
    /// use when cleaning did not leave it).
    pub fn edges(&self) -> &EdgeTable {
        self.edges
            .get_or_init(|| EdgeTable::new(self.positions.len(), &self.triangles))
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    /// Surface area, file units squared.
    pub fn area(&self) -> f64 {
        surface_area(&self.positions, &self.triangles)
    }

    /// The boundary loops that look like holes rather than cuts ([`Holes`]).
    pub fn holes(&self) -> Holes {
        let ratios = repair::loop_ratios(&self.positions, &self.triangles);
        let small: Vec<f64> = ratios
            .iter()
            .copied()
            .filter(|&r| r <= Holes::SMALL)
            .collect();
        Holes {
            loops: ratios.len(),
            small: small.len(),
            largest_small: small.iter().copied().fold(0.0, f64::max),
        }
    }

    /// Number of connected components (vertices joined by triangle edges).
    pub fn component_count(&self) -> usize {
        component_count(self.vertex_count(), &self.triangles)
    }

    /// The same connectivity with other positions, one per vertex (a deformation: the body
    /// decoder's refinement moves every vertex at each step and keeps the triangles and the edge
    /// table). Refuses a non-finite position; the caller keeps triangles non-degenerate.
    pub fn with_positions(&self, positions: Vec<[f64; 3]>) -> Result<Self, MeshError> {
        assert_eq!(
            positions.len(),
            self.positions.len(),
            "one position per vertex"
        );
        if let Some((vertex, &position)) = positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|x| x.is_finite()))
        {
            return Err(MeshError::NonFinite { vertex, position });
        }
        Ok(Self {
            positions,
            triangles: self.triangles.clone(),
            edges: self.edges.clone(),
        })
    }

    /// The same mesh with every position mapped by `f` (a motion, a scaling, ...).
    ///
    /// The caller must keep positions finite and triangles non-degenerate (any similarity does).
    pub fn map_positions(&self, f: impl Fn([f64; 3]) -> [f64; 3]) -> Self {
        Self {
            positions: self.positions.iter().map(|&p| f(p)).collect(),
            triangles: self.triangles.clone(),
            edges: self.edges.clone(),
        }
    }
}

/// The soup's polygons on their welded vertices (`representative`), as triangles: repeated
/// corners collapsed, polygons triangulated, triangles with a repeated vertex or no area dropped
/// (counted in `report`).
fn triangulate_welded(
    soup: &PolygonSoup,
    representative: &[usize],
    report: &mut CleanReport,
) -> Vec<[usize; 3]> {
    let mut triangles: Vec<[usize; 3]> = Vec::with_capacity(soup.polygon_count());
    let mut corners: Vec<usize> = Vec::new();
    for f in 0..soup.polygon_count() {
        corners.clear();
        for &v in soup.polygon(f) {
            let v = representative[v];
            if corners.last() != Some(&v) {
                corners.push(v);
            }
        }
        while corners.len() > 1 && corners.first() == corners.last() {
            corners.pop();
        }
        if corners.len() > 3 {
            report.triangulated_polygons += 1;
        }
        triangulate(&corners, &mut triangles, &mut report.degenerate_faces);
    }
    let before = triangles.len();
    triangles.retain(|t| !is_degenerate(&soup.positions, t));
    report.degenerate_faces += before - triangles.len();
    triangles
}

/// Refuses an edge shared by more than two triangles (no repair keeps such a surface a manifold),
/// naming the first and counting them all.
fn refuse_nonmanifold_edges(edges: &EdgeTable) -> Result<(), MeshError> {
    let nonmanifold: Vec<usize> = (0..edges.len())
        .filter(|&e| edges.use_count(e) > 2)
        .collect();
    match nonmanifold.first() {
        Some(&first) => Err(MeshError::NonManifoldEdge {
            count: nonmanifold.len(),
            a: edges.vertices[first][0],
            b: edges.vertices[first][1],
            faces: edges.use_count(first),
        }),
        None => Ok(()),
    }
}

/// Which of the soup's vertices a polygon uses. Refuses an empty soup, one without polygons, an
/// index out of range and a used vertex with a non-finite coordinate (numbers are the soup's).
pub(crate) fn referenced_vertices(soup: &PolygonSoup) -> Result<Vec<bool>, MeshError> {
    let n = soup.positions.len();
    let polygon_count = soup.polygon_count();
    if polygon_count == 0 {
        return Err(if n == 0 {
            MeshError::Empty
        } else {
            MeshError::NoFaces { points: n }
        });
    }
    let mut referenced = vec![false; n];
    for f in 0..polygon_count {
        for &index in soup.polygon(f) {
            if index >= n {
                return Err(MeshError::IndexOutOfRange {
                    face: f,
                    index,
                    vertex_count: n,
                });
            }
            referenced[index] = true;
        }
    }
    for (v, p) in soup.positions.iter().enumerate() {
        if referenced[v] && !p.iter().all(|c| c.is_finite()) {
            return Err(MeshError::NonFinite {
                vertex: v,
                position: *p,
            });
        }
    }
    Ok(referenced)
}

/// Drops the vertices no triangle uses and renumbers the rest in order (so every edge keeps
/// `a < b`): the kept positions, and each old vertex's new index (`usize::MAX` where dropped).
pub(crate) fn drop_unused(
    positions: &[[f64; 3]],
    triangles: &mut [[usize; 3]],
) -> (Vec<[f64; 3]>, Vec<usize>) {
    let mut new_index = vec![usize::MAX; positions.len()];
    for t in triangles.iter() {
        for &v in t {
            new_index[v] = 0;
        }
    }
    let mut kept = Vec::with_capacity(positions.len());
    for (v, slot) in new_index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = kept.len();
            kept.push(positions[v]);
        }
    }
    for t in triangles.iter_mut() {
        for v in t.iter_mut() {
            *v = new_index[*v];
        }
    }
    (kept, new_index)
}

/// Which computed vertex (row) each input vertex became: a mesh's cleaning, a point cloud's, or
/// both in turn. Eigenvectors go back to the input's order through it
/// ([`VertexMap::to_input_order`]), so row i of what a user gets is vertex i of their file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexMap {
    /// Per input vertex, its computed vertex, or `NONE`.
    target: Vec<usize>,
}

impl VertexMap {
    const NONE: usize = usize::MAX;

    /// The map sending input vertex i to `targets[i]` (None: left out).
    pub fn new(targets: Vec<Option<usize>>) -> Self {
        Self {
            target: targets
                .into_iter()
                .map(|t| t.filter(|&t| t != Self::NONE).unwrap_or(Self::NONE))
                .collect(),
        }
    }

    /// The map of a subset kept in order: computed vertex r is input vertex `sources[r]` of
    /// `input_count`.
    pub fn from_sources(sources: &[usize], input_count: usize) -> Self {
        let mut target = vec![Self::NONE; input_count];
        for (row, &input) in sources.iter().enumerate() {
            target[input] = row;
        }
        Self { target }
    }

    /// Every one of `n` vertices is its own.
    pub fn identity(n: usize) -> Self {
        Self {
            target: (0..n).collect(),
        }
    }

    /// Number of input vertices.
    pub fn input_count(&self) -> usize {
        self.target.len()
    }

    /// The computed vertex input vertex `i` became, if any.
    pub fn get(&self, i: usize) -> Option<usize> {
        self.target.get(i).copied().filter(|&t| t != Self::NONE)
    }

    /// This map followed by `next` (which maps this map's computed vertices on).
    pub fn then(&self, next: &VertexMap) -> Self {
        Self {
            target: self
                .target
                .iter()
                .map(|&t| next.get(t).unwrap_or(Self::NONE))
                .collect(),
        }
    }

    /// `rows` (one row per computed vertex) in the input's order: input vertex i gets the row of
    /// the vertex it became, zeros where it became none.
    pub fn to_input_order(&self, rows: &faer::Mat<f64>) -> faer::Mat<f64> {
        let mut out = faer::Mat::<f64>::zeros(self.target.len(), rows.ncols());
        for (i, &t) in self.target.iter().enumerate() {
            if t != Self::NONE {
                for j in 0..rows.ncols() {
                    out[(i, j)] = rows[(t, j)];
                }
            }
        }
        out
    }
}

/// A mesh's boundary loops, measured as [`CleanOptions::fill_holes_below`] measures them: perimeter
/// over √(area of the loop's component). Loops of at most [`Holes::SMALL`] are small against the
/// shape, holes where a scanner saw nothing (a 5 cm hole in a 0.5 m² scan is 0.2) rather than the
/// cut of a partial view (about 1 around a limb, 3.5 a disk's rim); under Dirichlet each lifts the
/// whole spectrum (13 faces cut from a closed body: λ1 0.72 instead of 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Holes {
    /// Boundary loops.
    pub loops: usize,
    /// Loops of ratio at most [`Holes::SMALL`].
    pub small: usize,
    /// The largest ratio among them (0 when there are none).
    pub largest_small: f64,
}

impl Holes {
    /// The ratio up to which a loop is a hole rather than a cut.
    pub const SMALL: f64 = 0.5;

    /// A [`CleanOptions::fill_holes_below`] ratio that fills every small loop: 1.2 × the largest
    /// one's, rounded up to 0.01 (`--fill-holes` as a user types it); `None` without small loops.
    pub fn fill_ratio(&self) -> Option<f64> {
        (self.small > 0).then(|| ((self.largest_small * 1.2 * 100.0).ceil() / 100.0).max(0.01))
    }
}

/// Total area of `triangles`, positions' units squared.
pub(crate) fn surface_area(positions: &[[f64; 3]], triangles: &[[usize; 3]]) -> f64 {
    triangles.iter().map(|t| triangle_area(positions, t)).sum()
}

/// Connected components of `vertices` vertices joined by the edges of `triangles` (a vertex in
/// no triangle is a component of its own).
pub(crate) fn component_count(vertices: usize, triangles: &[[usize; 3]]) -> usize {
    let mut forest = DisjointSets::new(vertices);
    for t in triangles {
        forest.union(t[0], t[1]);
        forest.union(t[1], t[2]);
    }
    (0..vertices).filter(|&v| forest.find(v) == v).count()
}

/// Area of triangle `t`, `|(p1 - p0) × (p2 - p0)| / 2`.
pub fn triangle_area(positions: &[[f64; 3]], t: &[usize; 3]) -> f64 {
    0.5 * norm(cross(
        sub(positions[t[1]], positions[t[0]]),
        sub(positions[t[2]], positions[t[0]]),
    ))
}

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// A triangle is degenerate when a vertex repeats or its area is zero to rounding:
/// `|e1 × e2| ≤ 1e-12 · (longest edge)²`.
pub(crate) fn is_degenerate(positions: &[[f64; 3]], t: &[usize; 3]) -> bool {
    t[0] == t[1]
        || t[1] == t[2]
        || t[0] == t[2]
        || is_flat(positions[t[0]], positions[t[1]], positions[t[2]])
}

/// The triangle p0 p1 p2 has zero area to rounding: `|e1 × e2| ≤ 1e-12 · (longest edge)²`.
pub(crate) fn is_flat(p0: [f64; 3], p1: [f64; 3], p2: [f64; 3]) -> bool {
    let (e0, e1, e2) = (sub(p1, p0), sub(p2, p1), sub(p0, p2));
    let longest = dot(e0, e0).max(dot(e1, e1)).max(dot(e2, e2));
    norm(cross(e0, sub(p2, p0))) <= 1e-12 * longest
}

/// The smallest and largest coordinates of `points` per axis (infinite, lo > hi, for none).
pub(crate) fn bounding_box<'a>(
    points: impl IntoIterator<Item = &'a [f64; 3]>,
) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    (lo, hi)
}

/// Appends the triangles of one polygon: a fan from its first corner, `(c0, c_i, c_{i+1})`, the
/// convention of trimesh and most exporters (so a quad file and its triangulated export agree).
/// Polygons with fewer than three distinct corners count as degenerate.
pub(crate) fn triangulate(corners: &[usize], out: &mut Vec<[usize; 3]>, degenerate: &mut usize) {
    if corners.len() < 3 {
        *degenerate += 1;
        return;
    }
    for i in 1..corners.len() - 1 {
        out.push([corners[0], corners[i], corners[i + 1]]);
    }
}

/// Faces on one edge up to which [`duplicate_faces`] compares every pair; a (non-manifold) edge
/// with more is sorted by third vertex instead, so a soup with one edge in 10⁵ faces stays
/// O(F log F).
const PAIRWISE_CORNERS: usize = 8;

/// `true` for each face whose vertex set repeats an earlier face's, found through `edges` (the
/// table of `triangles`): two such faces share every edge and, on each, the third vertex. O(F) for
/// a mesh (two faces per edge); no sort of all the faces.
fn duplicate_faces(triangles: &[[usize; 3]], edges: &EdgeTable) -> Vec<bool> {
    let third = |c: usize| triangles[c / 3][(c % 3 + 2) % 3];
    let mut duplicate = vec![false; triangles.len()];
    let mut by_third = Vec::new();
    for e in 0..edges.len() {
        let corners = edges.corners_of(e);
        if corners.len() <= PAIRWISE_CORNERS {
            for (i, &c) in corners.iter().enumerate() {
                for &d in &corners[i + 1..] {
                    // Corners ascend, so d's face is the later one.
                    if third(c) == third(d) {
                        duplicate[d / 3] = true;
                    }
                }
            }
        } else {
            by_third.clear();
            by_third.extend(corners.iter().map(|&c| (third(c), c)));
            by_third.sort_unstable();
            for pair in by_third.windows(2) {
                if pair[0].0 == pair[1].0 {
                    duplicate[pair[1].1 / 3] = true;
                }
            }
        }
    }
    duplicate
}

/// Removes faces whose vertex set repeats an earlier face's ([`duplicate_faces`], with `edges` the
/// table of `triangles`, which is stale afterwards when any was removed); returns how many.
pub(crate) fn drop_duplicate_faces(triangles: &mut Vec<[usize; 3]>, edges: &EdgeTable) -> usize {
    let duplicate = duplicate_faces(triangles, edges);
    let before = triangles.len();
    let mut face = 0;
    triangles.retain(|_| {
        face += 1;
        !duplicate[face - 1]
    });
    before - triangles.len()
}

struct Split {
    added: usize,
    first_vertex: usize,
}

/// Splits every vertex whose incident faces form several edge-connected fans into one vertex per fan.
///
/// Two faces at vertex v are in one fan when they share an edge (v, w). Requires every edge in at most
/// two faces (`edges`: the table of `triangles`). New vertices copy the position and are appended.
fn split_nonmanifold_vertices(
    positions: &mut Vec<[f64; 3]>,
    triangles: &mut [[usize; 3]],
    edges: &EdgeTable,
) -> Split {
    // Corner c = 3 f + i is vertex triangles[f][i] as seen from face f; as an edge corner it runs
    // from there to corner 3 f + (i + 1) % 3.
    let mut fans = DisjointSets::new(3 * triangles.len());
    let next = |c: usize| c - c % 3 + (c % 3 + 1) % 3;
    let vertex = |c: usize, triangles: &[[usize; 3]]| triangles[c / 3][c % 3];
    for e in 0..edges.len() {
        if let &[c, d] = edges.corners_of(e) {
            if vertex(c, triangles) == vertex(d, triangles) {
                fans.union(c, d);
                fans.union(next(c), next(d));
            } else {
                fans.union(c, next(d));
                fans.union(next(c), d);
            }
        }
    }
    // The first fan seen at each vertex keeps the vertex; later fans get new vertices.
    let mut fan_vertex: Vec<usize> = vec![usize::MAX; 3 * triangles.len()];
    let mut owner: Vec<usize> = vec![usize::MAX; positions.len()];
    let mut split = Split {
        added: 0,
        first_vertex: 0,
    };
    for f in 0..triangles.len() {
        for i in 0..3 {
            let v = triangles[f][i];
            let root = fans.find(3 * f + i);
            if fan_vertex[root] == usize::MAX {
                if owner[v] == usize::MAX {
                    owner[v] = root;
                    fan_vertex[root] = v;
                } else {
                    if split.added == 0 {
                        split.first_vertex = v;
                    }
                    split.added += 1;
                    fan_vertex[root] = positions.len();
                    positions.push(positions[v]);
                }
            }
            triangles[f][i] = fan_vertex[root];
        }
    }
    split
}

/// Union–find with path halving and union by size.
pub(crate) struct DisjointSets {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl DisjointSets {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }

    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a;
        self.size[a] += self.size[b];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn soup(positions: Vec<[f64; 3]>, faces: &[&[usize]]) -> PolygonSoup {
        let mut s = PolygonSoup::new();
        s.positions = positions;
        for f in faces {
            s.push_polygon(f);
        }
        s
    }

    /// Two triangles touching at vertex 0 only.
    fn bowtie() -> PolygonSoup {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-1.0, -1.0, 0.0],
        ];
        soup(p, &[&[0, 1, 2], &[0, 3, 4]])
    }

    fn unit_square_corners() -> Vec<[f64; 3]> {
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ]
    }

    #[test]
    fn a_small_hole_is_told_from_a_rim() {
        let closed = crate::shapes::icosphere(3);
        assert_eq!(closed.holes(), Holes::default());
        // One vertex's fan cut out of the sphere: a pentagon of perimeter 0.23 √A.
        let mut soup = PolygonSoup::new();
        soup.positions = closed.positions().to_vec();
        for t in closed.triangles().iter().filter(|t| !t.contains(&0)) {
            soup.push_polygon(t);
        }
        let (holed, _) = Mesh::from_soup(&soup, &CleanOptions::default()).unwrap();
        let h = holed.holes();
        assert_eq!((h.loops, h.small), (1, 1), "{h:?}");
        assert!(h.largest_small > 0.2 && h.largest_small < 0.3, "{h:?}");
        let ratio = h.fill_ratio().unwrap();
        assert!(
            ratio > h.largest_small && ratio <= 1.2 * h.largest_small + 0.01,
            "{ratio}"
        );
        assert_eq!(closed.holes().fill_ratio(), None);
        // A hemisphere's rim is a cut, not a hole.
        let rim = crate::shapes::hemisphere(10).holes();
        assert_eq!((rim.loops, rim.small), (1, 0), "{rim:?}");
    }

    #[test]
    fn split_corners_are_welded() {
        // Two triangles of a square stored STL-style, every corner separate.
        let p = unit_square_corners();
        let s = soup(
            vec![p[0], p[1], p[2], p[0], p[2], p[3]],
            &[&[0, 1, 2], &[3, 4, 5]],
        );
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(mesh.vertex_count(), 4);
        assert_eq!(report.welded_vertices, 2);
        assert!((mesh.area() - 1.0).abs() < 1e-15);
        let (unwelded, _) = Mesh::from_soup(
            &s,
            &CleanOptions {
                weld: false,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(unwelded.vertex_count(), 6);
        assert_eq!(unwelded.component_count(), 2);
    }

    #[test]
    fn quads_are_triangulated_and_degenerates_dropped() {
        let mut p = unit_square_corners();
        p.push([2.0, 0.0, 0.0]); // collinear with 0 and 1
        p.push([9.0, 9.0, 9.0]); // unreferenced
        let s = soup(p, &[&[0, 1, 2, 3], &[0, 1, 4], &[1, 1, 2]]);
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(mesh.face_count(), 2);
        assert_eq!(report.triangulated_polygons, 1);
        assert_eq!(report.degenerate_faces, 2);
        assert_eq!(report.unreferenced_vertices, 1);
        assert_eq!(mesh.vertex_count(), 4);
    }

    #[test]
    fn refusals_are_specific() {
        let p = unit_square_corners();
        assert_eq!(
            Mesh::from_soup(&soup(vec![], &[]), &Default::default()),
            Err(MeshError::Empty)
        );
        assert_eq!(
            Mesh::from_soup(&soup(p.clone(), &[]), &Default::default()),
            Err(MeshError::NoFaces { points: 4 })
        );
        assert!(matches!(
            Mesh::from_soup(&soup(p.clone(), &[&[0, 1, 7]]), &Default::default()),
            Err(MeshError::IndexOutOfRange {
                face: 0,
                index: 7,
                vertex_count: 4
            })
        ));
        let mut nan = p.clone();
        nan[2][1] = f64::NAN;
        assert!(matches!(
            Mesh::from_soup(&soup(nan, &[&[0, 1, 2]]), &Default::default()),
            Err(MeshError::NonFinite { vertex: 2, .. })
        ));
        let mut line = p.clone();
        line[2] = [0.5, 0.0, 0.0];
        assert!(matches!(
            Mesh::from_soup(&soup(line, &[&[0, 1, 2]]), &Default::default()),
            Err(MeshError::AllDegenerate { faces: 1 })
        ));
        // Three triangles on one edge.
        let mut fin = p.clone();
        fin.push([0.5, 0.5, 1.0]);
        assert!(matches!(
            Mesh::from_soup(
                &soup(fin, &[&[0, 1, 2], &[1, 0, 3], &[0, 1, 4]]),
                &Default::default()
            ),
            Err(MeshError::NonManifoldEdge {
                count: 1,
                a: 0,
                b: 1,
                faces: 3
            })
        ));
    }

    #[test]
    fn bowtie_vertex_is_split() {
        let s = bowtie();
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(report.split_vertices, 1);
        assert_eq!(mesh.vertex_count(), 6);
        assert_eq!(mesh.component_count(), 2);
        let refuse = CleanOptions {
            split_nonmanifold_vertices: false,
            ..Default::default()
        };
        assert!(matches!(
            Mesh::from_soup(&s, &refuse),
            Err(MeshError::NonManifoldVertex { vertex: 0 })
        ));
    }

    #[test]
    fn duplicate_faces_are_dropped() {
        let p = unit_square_corners();
        let s = soup(p, &[&[0, 1, 2], &[2, 1, 0], &[0, 2, 3]]);
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(report.duplicate_faces, 1);
        assert_eq!(mesh.face_count(), 2);
        // Three copies of one face (one reversed) and a twin of the other: the first of each stays.
        let s = soup(
            unit_square_corners(),
            &[&[0, 2, 3], &[0, 1, 2], &[3, 2, 0], &[1, 2, 0], &[0, 3, 2]],
        );
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(report.duplicate_faces, 3);
        assert_eq!(mesh.triangles(), &[[0, 2, 3], [0, 1, 2]]);
    }

    /// The reference: faces keyed by their sorted vertices, all sorted; the first of each key stays.
    fn drop_duplicate_faces_by_sorting(triangles: &mut Vec<[usize; 3]>) -> usize {
        let mut keyed: Vec<([usize; 3], usize)> = triangles
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let mut k = *t;
                k.sort_unstable();
                (k, i)
            })
            .collect();
        keyed.sort_unstable();
        let mut keep = vec![true; triangles.len()];
        for w in keyed.windows(2) {
            if w[0].0 == w[1].0 {
                keep[w[1].1] = false;
            }
        }
        let before = triangles.len();
        let mut i = 0;
        triangles.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        before - triangles.len()
    }

    /// On an edge with more faces than [`PAIRWISE_CORNERS`] (sorted, not compared pairwise) the
    /// same faces are found as by sorting all faces.
    #[test]
    fn duplicates_on_a_crowded_edge_are_the_sorted_ones() {
        // Twenty faces on edge (0, 1), three of them repeated (one reversed), and one elsewhere.
        let mut triangles: Vec<[usize; 3]> = (2..22).map(|k| [0, 1, k]).collect();
        triangles.extend([[1, 0, 5], [0, 1, 9], [0, 1, 21], [2, 3, 4], [4, 3, 2]]);
        let edges = EdgeTable::new(22, &triangles);
        assert!(edges.corners_of(0).len() > PAIRWISE_CORNERS);
        let found = duplicate_faces(&triangles, &edges);
        let mut kept: Vec<[usize; 3]> = triangles
            .iter()
            .zip(&found)
            .filter(|(_, &d)| !d)
            .map(|(t, _)| *t)
            .collect();
        assert_eq!(found.iter().filter(|&&d| d).count(), 4);
        let mut sorted = triangles.clone();
        assert_eq!(drop_duplicate_faces_by_sorting(&mut sorted), 4);
        kept.sort_unstable();
        sorted.sort_unstable();
        assert_eq!(kept, sorted);
    }

    /// The edge table a mesh carries out of cleaning is the one its triangles give.
    #[test]
    fn the_cached_edge_table_is_the_triangles_table() {
        let fresh = |mesh: &Mesh| EdgeTable::new(mesh.vertex_count(), mesh.triangles());
        // Welded (a split corner), an unreferenced vertex first, a duplicate face.
        let mut p = vec![[5.0, 5.0, 5.0]];
        p.extend(unit_square_corners());
        p.push([0.0, 0.0, 0.0]);
        p.push([2.0, 0.5, 0.0]);
        let s = soup(p, &[&[1, 2, 3], &[3, 2, 1], &[5, 3, 4], &[2, 6, 3]]);
        let (mesh, report) = Mesh::from_soup(&s, &CleanOptions::default()).unwrap();
        assert_eq!(report.welded_vertices, 1);
        assert_eq!(report.unreferenced_vertices, 1);
        assert_eq!(report.duplicate_faces, 1);
        assert!(
            mesh.edges.get().is_some(),
            "no split: cleaning's table is kept"
        );
        assert_eq!(mesh.edges(), &fresh(&mesh));
        // A bowtie is split after the table was built: the mesh builds its own on first use.
        let mesh = Mesh::from_soup(&bowtie(), &CleanOptions::default())
            .unwrap()
            .0;
        assert!(mesh.edges.get().is_none());
        assert_eq!(mesh.edges(), &fresh(&mesh));
        let moved = mesh.map_positions(|q| [q[0] + 1.0, q[1], q[2]]);
        assert_eq!(moved.edges(), &fresh(&mesh));
    }
}
