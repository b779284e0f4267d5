//! Point clouds and their Laplacian: Sharp & Crane's (SGP 2020) `point_cloud_laplacian`.
//!
//! For each point p_i, with its k nearest neighbours N_i (a kd-tree, [`kiddo`]):
//! 1. Normal n_i: the eigenvector of the smallest eigenvalue of `Σ_{j∈N_i} (p_j − c)(p_j − c)ᵀ`,
//!    with the centroid `c = (p_i + Σ_{j∈N_i} p_j) / (k + 1)`.
//! 2. Tangent coordinates `x_j = ((p_j − p_i) − ((p_j − p_i)·n) n) · (b_1, b_2)`.
//! 3. The local Delaunay fan: the triangles (i, j, l) of the planar Delaunay triangulation of
//!    {0} ∪ {x_j} that touch the centre, found by an angular sweep (robust-laplacian's routine,
//!    including its tolerances). The fan is open when the neighbours leave an angular gap ≥ π.
//! 4. The union of all fans, a triangle soup that covers the surface about three times, goes through
//!    the tufted Laplacian ([`crate::tufted`]); `S` and `M` are then divided by 3.
//!
//! Cost O(n k log n) for the neighbours, O(n k²) for the fans (parallel over points with rayon when
//! allowed), O(n k) for the tufted Laplacian.
//!
//! **Where we differ from robust-laplacian 1.1.0** (its behaviour is kept under
//! [`PointCloudOptions::reference`], for the peer tests):
//! - Its centroid is `Σ_{j∈N_i} p_j / (k + 1)`: p_i is left out of the sum but counted. The
//!   centroid is then pulled towards the coordinate origin by about `p_i / (k + 1)`, which adds
//!   `k ((p_i·n)/(k+1))²` to the covariance along the normal. On an origin-centred sphere of radius R
//!   that is `k R² / (k+1)²`, independent of the density, while the tangential variance falls like
//!   `R² k / n`: past about 27k points (k = 30) the smallest direction is tangential, the fans are
//!   built in a plane that contains the normal, and the mass drops (0.834 × 4π at 40k). A cloud far
//!   from the origin fails at any density. We include p_i, which makes the normal
//!   translation-invariant.
//! - Its wrap-around angular gap is computed as `θ_first − θ_last − 2π` (always negative), so a
//!   boundary gap that straddles the tangent basis's −x direction is never seen and the fan wraps
//!   across the boundary. We use `θ_first + 2π − θ_last`.
//! - When more than three points lie on an empty circle (every square of an exact grid, flat or
//!   on a cylinder), any triangulation of them is Delaunay, and its sweep lets each point take the
//!   diagonals through itself: the union of the fans then covers those squares four times, not
//!   three (mass 4/3 of the area on a flat grid, 1.35× on a half cylinder sampled on a (θ, z)
//!   grid). Every point takes the same triangulation instead, the star from the polygon's vertex of
//!   smallest index (`cocircular_star`): the flat grid's mass is then its area, the cylinder's within
//!   1.5 %, and its Dirichlet eigenvalues within 1 % of the analytic ones (3–4 % low before).
//!   "On the circle" means within the sweep's own tolerance (10⁻⁴ of the neighbourhood's radius).
//!   Quadrilaterals that are nearly but not quite cocircular in every point's tangent plane, as a
//!   latitude–longitude grid's trapezoids, still get each fan's own diagonals: a 10k-point lat–long
//!   sphere has mass 1.28 × 4π (robust-laplacian 1.32) and its first Neumann eigenvalues 5–10 % off.
//!   A band of 10⁻³ fixed that case (1.00 × 4π, 1–2 %) but broke grids jittered by 0.1 % of their
//!   spacing (mass 0.988, λ1 1.9 % low: the points disagree on which neighbours are on the
//!   circle), so the band stays at the sweep's tolerance. Random and Fibonacci samples do not
//!   notice either way (mass and eigenvalues alike to 10⁻⁴).
//!
//! The sign of a normal is arbitrary but not harmless: it mirrors the tangent frame, which
//! reverses that point's fan triangles and their order, and around an edge shared by repeated
//! triangles the tufted cover's gluing and the flips then break ties differently (with the gap
//! above, a mirrored frame can also see a different gap). On the 2000-point peer cloud, where
//! 990 normals of a symmetric eigensolver have the other sign than robust-laplacian's, 4 % of
//! the L entries differ. Reference mode therefore takes the normal from [`crate::svd3`], Eigen's
//! JacobiSVD as the peer calls it, signs included; the default keeps a 3 × 3 Jacobi eigensolve.
//!
//! **Boundary** (for Dirichlet): a point is on the boundary when its fan does not close, which we
//! decide from the same tangent-plane angles, with hysteresis as in Canny's edge detector:
//! - seeds: the neighbours leave an empty angular sector wider than [`BOUNDARY_GAP`] (150°), the
//!   neighbourhood is nearly flat (surface variation `nᵀCn / tr C` at most
//!   [`BOUNDARY_MAX_VARIATION`], 0.05), and at least two of its [`CHAIN_NEIGHBORS`] nearest
//!   neighbours are seeds too (two passes): a boundary is a curve through the point, so isolated
//!   flags (an interior sampling gap, a fold seen by one point) are dropped;
//! - growth: a point with a gap above [`BOUNDARY_GAP_WEAK`] (80°) and variation at most
//!   [`BOUNDARY_MAX_VARIATION_WEAK`] (0.1) joins when it is among the [`CHAIN_NEIGHBORS`] nearest of
//!   a boundary point, repeatedly. This fills the rim between seeds: on a rim sampled at spacing h,
//!   a point one row inside at distance d sees a gap of about `2 atan(h / 2d)`, above 150° only for
//!   `d < 0.13 h`, so randomly sampled rims have few seeds.
//!
//! The variation limit is there because in neighbourhoods that span several sheets (the fingers of a
//! hand, lips, eyelids, ears) the normal is meaningless and the gaps are noise: on the training
//! bodies' parts, flags more than two edge lengths from the true rim had median variation 0.098,
//! flags on the rim 0.009. The constants were chosen on parts of the training bodies against the
//! mesh's exact Dirichlet spectrum (`python -m specunion_train.cloud_boundary` in `python_train`
//! reports the check); with the exact boundary the cloud Laplacian is within 4 %, so the labels are
//! what is left. With k = 30 neighbour directions uniformly random (the interior of a random cloud), a
//! gap above 80° has probability about `30 (1 − 80/360)²⁹ ≈ 2 %`, too rare for the growth to spread
//! from a rim into the interior. Failure modes:
//! interior points next to a hole or a sampling gap wider than the neighbourhood are (rightly or
//! not) boundary; a rim that lies in a curved or multi-sheet neighbourhood (a cut through the
//! fingers) is missed; strongly anisotropic sampling (scan lines) gives interior gaps and can let the
//! growth spread; concave rims sharper than 30° and very uneven sampling give wrong labels.

use std::num::NonZero;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::intrinsic::tangent_basis;
use crate::mesh::{dot, sub, DisjointSets};
use crate::tufted::{tufted_laplacian, TuftedError};

/// The empty angular sector, in radians, beyond which a point may be on the boundary (5π/6, 150°).
pub const BOUNDARY_GAP: f64 = 5.0 * std::f64::consts::FRAC_PI_6;

/// The weaker gap that lets a point next to a boundary point join the boundary (80°).
pub const BOUNDARY_GAP_WEAK: f64 = 4.0 * std::f64::consts::PI / 9.0;

/// The largest surface variation (see the module documentation) at which a point may start a
/// boundary.
pub const BOUNDARY_MAX_VARIATION: f64 = 0.05;

/// The largest surface variation at which a point may join a boundary.
pub const BOUNDARY_MAX_VARIATION_WEAK: f64 = 0.1;

/// A boundary point keeps its label when at least two of this many nearest neighbours are boundary
/// points as well (see the module documentation).
pub const CHAIN_NEIGHBORS: usize = 8;

/// How the point-cloud Laplacian is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointCloudOptions {
    /// Neighbours per point, k (robust-laplacian's default 30); clamped to n − 1.
    pub neighbors: usize,
    /// Relative mollification factor (default 1e-5): δ = factor × mean edge length.
    pub mollify: f64,
    /// Reproduce robust-laplacian 1.1.0 bit for bit where it slips (see the module documentation).
    pub reference: bool,
    /// Build the fans in parallel on the current rayon pool.
    pub parallel: bool,
}

impl Default for PointCloudOptions {
    fn default() -> Self {
        Self {
            neighbors: 30,
            mollify: 1e-5,
            reference: false,
            parallel: true,
        }
    }
}

/// A cloud of distinct, finite points (file units).
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    positions: Vec<[f64; 3]>,
    /// `source[i]` is the index in the input of point i.
    source: Vec<usize>,
    /// Input point count.
    input_count: usize,
}

/// What [`PointCloud::new`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct CloudReport {
    /// Points with a NaN or infinite coordinate (scanners write them for missing returns), dropped.
    pub non_finite_points: usize,
    /// Points with bitwise the same coordinates as an earlier point, merged into it.
    pub duplicate_points: usize,
    /// Points dropped by thinning ([`PointCloud::thinned`]).
    pub thinned_points: usize,
}

/// Why a point cloud has no Laplacian.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PointCloudError {
    #[error("the file holds no points")]
    Empty,
    #[error("only {points} distinct finite point(s); a surface needs at least 3")]
    TooFew { points: usize },
    #[error("--neighbors must be at least 2, got {0}")]
    TooFewNeighbors(usize),
    #[error(
        "no local triangulation found any triangle: the {points} points are collinear or \
         otherwise do not sample a surface"
    )]
    NoSurface { points: usize },
    #[error("building the kd-tree failed: {0}")]
    KdTree(String),
    #[error(transparent)]
    Tufted(#[from] TuftedError),
}

impl PointCloud {
    /// Drops non-finite points and merges exact duplicates (keeping the first).
    pub fn new(points: &[[f64; 3]]) -> Result<(Self, CloudReport), PointCloudError> {
        if points.is_empty() {
            return Err(PointCloudError::Empty);
        }
        let mut report = CloudReport::default();
        let finite: Vec<usize> = (0..points.len())
            .into_par_iter()
            .filter(|&i| points[i].iter().all(|c| c.is_finite()))
            .collect();
        report.non_finite_points = points.len() - finite.len();
        // Equal coordinates (0 and −0 alike) sort next to each other, the first index first.
        let key = |p: &[f64; 3]| p.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
        let mut sorted: Vec<([u64; 3], usize)> =
            finite.par_iter().map(|&i| (key(&points[i]), i)).collect();
        sorted.par_sort_unstable();
        let mut keep = vec![true; points.len()];
        let repeats: Vec<usize> = (1..sorted.len())
            .into_par_iter()
            .filter(|&w| sorted[w].0 == sorted[w - 1].0)
            .map(|w| sorted[w].1)
            .collect();
        for i in repeats {
            keep[i] = false;
        }
        let source: Vec<usize> = finite.into_par_iter().filter(|&i| keep[i]).collect();
        report.duplicate_points = points.len() - report.non_finite_points - source.len();
        if source.len() < 3 {
            return Err(PointCloudError::TooFew {
                points: source.len(),
            });
        }
        Ok((
            Self {
                positions: source.par_iter().map(|&i| points[i]).collect(),
                source,
                input_count: points.len(),
            },
            report,
        ))
    }

    /// The cloud thinned to about `target` points, one per cell of a voxel grid sized for that
    /// (`subsample.rs`); itself when it has at most `target`. Source indices follow the input.
    pub fn thinned(&self, target: usize) -> Self {
        let kept = crate::subsample::voxel_subsample(&self.positions, target.max(3));
        Self {
            positions: kept.iter().map(|&i| self.positions[i]).collect(),
            source: kept.iter().map(|&i| self.source[i]).collect(),
            input_count: self.input_count,
        }
    }

    /// Positions of the distinct finite points.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Number of (distinct, finite) points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Never true (a cloud has at least 3 points).
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Index in the input of each point.
    pub fn source_indices(&self) -> &[usize] {
        &self.source
    }

    /// Number of points in the input, before cleaning.
    pub fn input_count(&self) -> usize {
        self.input_count
    }

    /// The same cloud with every position mapped by `f` (which must keep them finite and distinct).
    pub fn map_positions(&self, f: impl Fn([f64; 3]) -> [f64; 3]) -> Self {
        Self {
            positions: self.positions.iter().map(|&p| f(p)).collect(),
            source: self.source.clone(),
            input_count: self.input_count,
        }
    }
}

/// The point-cloud Laplacian on every point of the cloud, before any boundary condition.
#[derive(Debug, Clone)]
pub struct CloudLaplacian {
    /// S (dimensionless), both triangles stored.
    pub stiffness: crate::sparse::Csc,
    /// Lumped mass (file units²); 0 for a point in no triangle.
    pub mass: Vec<f64>,
    /// Points whose fan does not close (see the module documentation).
    pub on_boundary: Vec<bool>,
    /// Neighbours used per point (the option, clamped to n − 1).
    pub neighbors: usize,
    /// Triangles in the union of the fans (with repeats).
    pub triangles: usize,
    /// Points that no triangle uses (no unknown is made for them).
    pub isolated_points: usize,
    /// Connected components of the union of the fans.
    pub components: usize,
    /// Intrinsic Delaunay flips.
    pub flips: usize,
}

impl crate::laplacian::Laplacian {
    /// The point-cloud Laplacian of `cloud` under `bc` (boundary: the points whose fan is open).
    pub fn point_cloud(
        cloud: &PointCloud,
        options: &PointCloudOptions,
        bc: crate::laplacian::BoundaryCondition,
    ) -> Result<(Self, CloudLaplacianStats), PointCloudError> {
        let l = point_cloud_laplacian(cloud, options)?;
        let stats = CloudLaplacianStats {
            neighbors: l.neighbors,
            triangles: l.triangles,
            isolated_points: l.isolated_points,
            components: l.components,
            flips: l.flips,
            area: l.mass.iter().sum(),
        };
        Ok((
            Self::from_lumped(l.stiffness, l.mass, &l.on_boundary, bc),
            stats,
        ))
    }
}

/// Counts from [`point_cloud_laplacian`], without the matrices.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CloudLaplacianStats {
    pub neighbors: usize,
    pub triangles: usize,
    pub isolated_points: usize,
    pub components: usize,
    pub flips: usize,
    /// Total mass, file units².
    pub area: f64,
}

/// Builds S and M of `cloud` (see the module documentation).
pub fn point_cloud_laplacian(
    cloud: &PointCloud,
    options: &PointCloudOptions,
) -> Result<CloudLaplacian, PointCloudError> {
    let points = cloud.positions();
    let n = points.len();
    let LocalFans {
        triangles,
        on_boundary,
        neighbors: k,
    } = local_fans(cloud, options)?;
    // The union–find is serial: it runs beside the (parallel) tufted Laplacian.
    let (tufted, mut forest) = rayon::join(
        || tufted_laplacian(points, &triangles, options.mollify, 1.0 / 3.0),
        || {
            let mut forest = DisjointSets::new(n);
            for t in &triangles {
                forest.union(t[0], t[1]);
                forest.union(t[1], t[2]);
            }
            forest
        },
    );
    let tufted = tufted?;
    let isolated_points = tufted.mass.iter().filter(|&&m| m <= 0.0).count();
    let components = (0..n)
        .filter(|&v| tufted.mass[v] > 0.0 && forest.find(v) == v)
        .count();
    Ok(CloudLaplacian {
        stiffness: tufted.stiffness,
        mass: tufted.mass,
        on_boundary,
        neighbors: k,
        triangles: triangles.len(),
        isolated_points,
        components,
        flips: tufted.stats.flips,
    })
}

/// The union of the local Delaunay fans (steps 1–3 of the module documentation).
#[derive(Debug, Clone)]
pub struct LocalFans {
    /// Triangles (i, j, l) of point i's fan, by point and then in fan order (with repeats).
    pub triangles: Vec<[usize; 3]>,
    /// Points whose fan does not close.
    pub on_boundary: Vec<bool>,
    /// Neighbours used per point (the option, clamped to n − 1).
    pub neighbors: usize,
}

/// The local Delaunay fan of every point and their union as a triangle soup.
pub fn local_fans(
    cloud: &PointCloud,
    options: &PointCloudOptions,
) -> Result<LocalFans, PointCloudError> {
    let points = cloud.positions();
    let n = points.len();
    if options.neighbors < 2 {
        return Err(PointCloudError::TooFewNeighbors(options.neighbors));
    }
    let k = options.neighbors.min(n - 1);
    let (neighbors, fans) = nearest_neighbors(points, k, options.parallel, |i, row| {
        local_fan(points, i, row, options.reference)
    })?;
    let triangles: Vec<[usize; 3]> = fans
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, f)| f.pairs.iter().map(move |&[a, b]| [i, a, b]))
        .collect();
    // A neighbourhood far from flat (several sheets, fingers) gives no reliable gap: such points can
    // only join a boundary (up to the weak limit), never start one.
    let gaps: Vec<f64> = fans
        .iter()
        .map(|f| {
            if f.variation <= BOUNDARY_MAX_VARIATION {
                f.gap
            } else if f.variation <= BOUNDARY_MAX_VARIATION_WEAK {
                f.gap.min(BOUNDARY_GAP)
            } else {
                0.0
            }
        })
        .collect();
    if triangles.is_empty() {
        return Err(PointCloudError::NoSurface { points: n });
    }
    let on_boundary = boundary_from_gaps(&gaps, &neighbors, k);
    Ok(LocalFans {
        triangles,
        on_boundary,
        neighbors: k,
    })
}

/// The boundary labels from the fans' gaps (see the module documentation): the points with a gap
/// above [`BOUNDARY_GAP`] that pass [`boundary_chains`] are seeds; then every point with a gap above
/// [`BOUNDARY_GAP_WEAK`] that is linked to a seed through such points, among each other's
/// [`CHAIN_NEIGHBORS`] nearest, joins them (hysteresis, as in Canny's edge detector).
fn boundary_from_gaps(gaps: &[f64], neighbors: &[usize], k: usize) -> Vec<bool> {
    let strong = gaps.iter().map(|&g| g > BOUNDARY_GAP).collect();
    let mut flags = boundary_chains(strong, neighbors, k);
    let near = CHAIN_NEIGHBORS.min(k);
    let mut stack: Vec<usize> = (0..flags.len()).filter(|&i| flags[i]).collect();
    while let Some(i) = stack.pop() {
        for &j in &neighbors[i * k..i * k + near] {
            if !flags[j] && gaps[j] > BOUNDARY_GAP_WEAK {
                flags[j] = true;
                stack.push(j);
            }
        }
    }
    flags
}

/// Keeps the flags of points with at least two flagged points among their [`CHAIN_NEIGHBORS`]
/// nearest (`neighbors`: n × k, nearest first), twice.
fn boundary_chains(mut flags: Vec<bool>, neighbors: &[usize], k: usize) -> Vec<bool> {
    let near = CHAIN_NEIGHBORS.min(k);
    for _ in 0..2 {
        flags = (0..flags.len())
            .map(|i| {
                flags[i]
                    && neighbors[i * k..i * k + near]
                        .iter()
                        .filter(|&&j| flags[j])
                        .count()
                        >= 2
            })
            .collect();
    }
    flags
}

/// The k nearest other points of every point, nearest first (ties by index), flattened n × k,
/// and `then(i, row)` of each point i and its row, called as soon as the row is known (so that
/// the per-point work after the query shares its pass and its cache).
fn nearest_neighbors<R: Send>(
    points: &[[f64; 3]],
    k: usize,
    parallel: bool,
    then: impl Fn(usize, &[usize]) -> R + Sync,
) -> Result<(Vec<usize>, Vec<R>), PointCloudError> {
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(points)
        .map_err(|e| PointCloudError::KdTree(format!("{e:?}")))?;
    let wanted = NonZero::new(k + 1).expect("k + 1 > 0");
    let query = |(i, row): (usize, &mut [usize])| {
        let mut found: Vec<(f64, usize)> = tree
            .query(&points[i])
            .nearest_n::<SquaredEuclidean<f64>>(wanted)
            .execute()
            .into_iter()
            .map(|r| (r.distance, r.item as usize))
            .collect();
        found.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        match found.iter().position(|&(_, j)| j == i) {
            Some(at) => {
                found.remove(at);
            }
            None => {
                found.pop();
            }
        }
        for (r, (_, j)) in row.iter_mut().zip(found) {
            *r = j;
        }
        then(i, row)
    };
    let mut lists = vec![0usize; points.len() * k];
    let results = if parallel {
        lists.par_chunks_mut(k).enumerate().map(query).collect()
    } else {
        lists.chunks_mut(k).enumerate().map(query).collect()
    };
    Ok((lists, results))
}

/// One point's fan: pairs (j, l) of global indices forming triangles (i, j, l), and the widest
/// empty angular sector its neighbours leave in the tangent plane (radians; 0 when undefined).
struct Fan {
    pairs: Vec<[usize; 2]>,
    gap: f64,
    /// Surface variation `nᵀCn / tr C` of the neighbourhood (C: the covariance about the centroid,
    /// n: the normal): 0 on a plane, 1/3 for an isotropic blob.
    variation: f64,
}

/// `Σ ((p_j − c)·n)² / Σ |p_j − c|²` over the neighbours, with the centroid c of [`normal`]
/// (default mode) and the unit normal n; 0 when the neighbours coincide.
fn surface_variation(points: &[[f64; 3]], i: usize, neighbors: &[usize], n: [f64; 3]) -> f64 {
    let c = centroid(points, i, neighbors, false);
    let (mut along, mut total) = (0.0, 0.0);
    for &j in neighbors {
        let v = sub(points[j], c);
        along += dot(v, n).powi(2);
        total += dot(v, v);
    }
    if total > 0.0 {
        along / total
    } else {
        0.0
    }
}

/// `(p_i + Σ_j p_j) / (k + 1)`, or in reference mode robust-laplacian's `Σ_j p_j / (k + 1)`.
fn centroid(points: &[[f64; 3]], i: usize, neighbors: &[usize], reference: bool) -> [f64; 3] {
    let mut c = if reference { [0.0; 3] } else { points[i] };
    for &j in neighbors {
        for d in 0..3 {
            c[d] += points[j][d];
        }
    }
    c.map(|x| x / (neighbors.len() as f64 + 1.0))
}

/// The normal at `points[i]` by PCA over its neighbours (see the module documentation): the
/// smallest eigenvector of the covariance, or in reference mode the last left singular vector of
/// the centred neighbours as Eigen's JacobiSVD gives it.
fn normal(points: &[[f64; 3]], i: usize, neighbors: &[usize], reference: bool) -> [f64; 3] {
    let c = centroid(points, i, neighbors, reference);
    if reference {
        let columns: Vec<[f64; 3]> = neighbors.iter().map(|&j| sub(points[j], c)).collect();
        if let Some(u) = crate::svd3::left_singular_vectors(&columns) {
            let e = [u[0][2], u[1][2], u[2][2]];
            let len = dot(e, e).sqrt();
            return e.map(|x| x / len);
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for &j in neighbors {
        let v = sub(points[j], c);
        for r in 0..3 {
            for s in 0..3 {
                cov[r][s] += v[r] * v[s];
            }
        }
    }
    smallest_eigenvector(cov)
}

/// The unit eigenvector of the smallest eigenvalue of a symmetric 3 × 3 matrix (cyclic Jacobi).
fn smallest_eigenvector(mut a: [[f64; 3]; 3]) -> [f64; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..64 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-34 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J with the rotation J in the (p, q) plane.
            for r in 0..3 {
                let (arp, arq) = (a[r][p], a[r][q]);
                a[r][p] = c * arp - s * arq;
                a[r][q] = s * arp + c * arq;
            }
            for r in 0..3 {
                let (apr, aqr) = (a[p][r], a[q][r]);
                a[p][r] = c * apr - s * aqr;
                a[q][r] = s * apr + c * aqr;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let m = (0..3)
        .min_by(|&x, &y| a[x][x].total_cmp(&a[y][y]))
        .expect("three eigenvalues");
    let e = [v[0][m], v[1][m], v[2][m]];
    let len = dot(e, e).sqrt();
    e.map(|x| x / len)
}

/// The local Delaunay fan of point `i` (robust-laplacian's `build_delaunay_triangulations`).
fn local_fan(points: &[[f64; 3]], i: usize, neighbors: &[usize], reference: bool) -> Fan {
    const PERTURB_THRESH: f64 = 1e-7;
    const ANGLE_COLLINEAR_THRESH: f64 = 1e-5;
    const OUTSIDE_EPS: f64 = 1e-4;
    use std::f64::consts::PI;
    let k = neighbors.len();
    let n = normal(points, i, neighbors, reference);
    let variation = surface_variation(points, i, neighbors, n);
    let (bx, by) = tangent_basis(n);
    let mut xy: Vec<[f64; 2]> = neighbors
        .iter()
        .map(|&j| {
            let v = sub(points[j], points[i]);
            let h = dot(v, n);
            let v = [v[0] - h * n[0], v[1] - h * n[1], v[2] - h * n[2]];
            [dot(bx, v), dot(by, v)]
        })
        .collect();
    let mut fan = Fan {
        pairs: Vec::new(),
        gap: 0.0,
        variation,
    };
    let norm2 = |p: [f64; 2]| (p[0] * p[0] + p[1] * p[1]).sqrt();
    let len_scale = norm2(xy[k - 1]);
    if !len_scale.is_finite() || len_scale <= 0.0 {
        return fan;
    }
    for (j, p) in xy.iter_mut().enumerate() {
        let dist = norm2(*p);
        if dist < len_scale * PERTURB_THRESH {
            let mut dir = [p[0] / dist, p[1] / dist];
            if !(dir[0].is_finite() && dir[1].is_finite()) {
                let theta = 2.0 * PI * j as f64 / k as f64;
                dir = [theta.cos(), theta.sin()];
            }
            let len = (1.0 + j as f64 / k as f64) * len_scale * PERTURB_THRESH * 10.0;
            *p = [len * dir[0], len * dir[1]];
        }
    }
    let mut closest = 0;
    let mut closest_dist = f64::INFINITY;
    for (j, p) in xy.iter().enumerate() {
        let d = norm2(*p);
        if d < closest_dist {
            closest_dist = d;
            closest = j;
        }
    }
    let angles: Vec<f64> = xy.iter().map(|p| p[1].atan2(p[0])).collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| angles[a].total_cmp(&angles[b]).then(a.cmp(&b)));
    let mut largest_gap = -1.0;
    let mut largest_gap_end = 0;
    let mut true_largest_gap = 0.0f64;
    for s in 0..k {
        let t = (s + 1) % k;
        let (ai, aj) = (angles[order[s]], angles[order[t]]);
        let wrapped = s + 1 == k;
        let true_gap = if wrapped { aj + 2.0 * PI - ai } else { aj - ai };
        let gap = if wrapped && reference {
            aj - (ai + 2.0 * PI)
        } else {
            true_gap
        };
        true_largest_gap = true_largest_gap.max(true_gap);
        if gap > largest_gap {
            largest_gap = gap;
            largest_gap_end = t;
        }
    }
    fan.gap = true_largest_gap;
    let has_boundary = largest_gap > PI - ANGLE_COLLINEAR_THRESH;
    let first = if has_boundary {
        largest_gap_end
    } else {
        order
            .iter()
            .position(|&j| j == closest)
            .expect("closest is a neighbour")
    };
    order.rotate_left(first);

    let unit = |p: [f64; 2]| {
        let l = norm2(p);
        [p[0] / l, p[1] / l]
    };
    let rot90 = |p: [f64; 2]| [-p[1], p[0]];
    let cross2 = |a: [f64; 2], b: [f64; 2]| a[0] * b[1] - a[1] * b[0];
    let search_end = k + usize::from(!has_boundary);
    let mut edge_start = 0;
    while edge_start < k {
        let i_start = order[edge_start];
        let start = xy[i_start];
        let mut found = false;
        for edge_end in edge_start + 1..search_end {
            let i_end = order[edge_end % k];
            let end = xy[i_end];
            let sdir = unit(start);
            let edir = unit(end);
            if cross2(sdir, edir).abs() < ANGLE_COLLINEAR_THRESH {
                continue;
            }
            // Circumcentre: intersect the perpendicular bisectors of the two legs.
            let r1s = [0.5 * start[0], 0.5 * start[1]];
            let r1d = rot90(sdir);
            let r2s = [0.5 * end[0], 0.5 * end[1]];
            let r2d = rot90(edir).map(|x| -x);
            let v1 = [r1s[0] - r2s[0], r1s[1] - r2s[1]];
            let v3 = [-r1d[1], r1d[0]];
            let t1 = cross2(r2d, v1) / (r2d[0] * v3[0] + r2d[1] * v3[1]);
            let cc = [r1s[0] + t1 * r1d[0], r1s[1] + t1 * r1d[1]];
            let radius = norm2(cc);
            let conservative = (radius - len_scale * OUTSIDE_EPS).powi(2);
            let beyond = (radius + len_scale * OUTSIDE_EPS).powi(2);
            let mut nearest_sq = f64::INFINITY;
            let mut on_circle = false;
            for (t, p) in xy.iter().enumerate() {
                if t == i_start || t == i_end {
                    continue;
                }
                let d = (cc[0] - p[0]).powi(2) + (cc[1] - p[1]).powi(2);
                nearest_sq = nearest_sq.min(d);
                on_circle |= d <= beyond;
                if nearest_sq < conservative {
                    break;
                }
            }
            if nearest_sq.sqrt() + len_scale * OUTSIDE_EPS > radius {
                let tie = if reference || !on_circle {
                    None
                } else {
                    cocircular_star(CocircularCase {
                        centre: i,
                        xy: &xy,
                        angles: &angles,
                        neighbors,
                        order: &order,
                        start: edge_start,
                        search_end,
                        circle: (cc, radius),
                        tolerance: len_scale * OUTSIDE_EPS,
                    })
                };
                match tie {
                    Some((pairs, last)) => {
                        fan.pairs.extend(pairs);
                        edge_start = last;
                    }
                    None => {
                        fan.pairs.push([neighbors[i_start], neighbors[i_end]]);
                        edge_start = edge_end;
                    }
                }
                found = true;
                break;
            }
        }
        if !found {
            edge_start += 1;
        }
    }
    fan
}

/// An empty circle of a fan's sweep, through the centre and `order[start]`, and what is needed
/// to find the other neighbours on it ([`cocircular_star`]).
struct CocircularCase<'a> {
    /// The fan's point (global index).
    centre: usize,
    xy: &'a [[f64; 2]],
    /// Angle of each neighbour in the tangent plane.
    angles: &'a [f64],
    neighbors: &'a [usize],
    order: &'a [usize],
    start: usize,
    search_end: usize,
    /// Centre and radius in tangent coordinates.
    circle: ([f64; 2], f64),
    /// Distances within this of the radius count as on the circle.
    tolerance: f64,
}

/// The fan's triangles inside a cocircular polygon, when more than three points lie on the empty
/// circle (a regular grid's squares, say): any triangulation of such a polygon is Delaunay, and if
/// every point picked its own (the sweep takes the diagonals through the centre) the union of the
/// fans would cover each square four times instead of three (mass 4/3 of the area on a flat grid).
/// All points take the same one instead, the star from the polygon's vertex of smallest global
/// index v*: the centre's triangles in it are (j, v*) and (v*, m), j and m its polygon neighbours
/// (the first and last on the circle in angular order), or all of them when v* is the centre.
/// Returns the pairs and the position of m to go on from; `None` when only three points lie on
/// the circle or v* is the centre (the sweep's own choice is the star then).
fn cocircular_star(case: CocircularCase) -> Option<(Vec<[usize; 2]>, usize)> {
    let CocircularCase {
        centre,
        xy,
        angles,
        neighbors,
        order,
        start,
        search_end,
        circle: (cc, radius),
        tolerance,
    } = case;
    let k = order.len();
    // Members after `start` in the sweep, as (offset from start, local index): on the circle and
    // less than π ahead of order[start] (a circle through the centre spans less than π there).
    let first = order[start];
    let ahead = |t: usize| {
        let d = (angles[t] - angles[first]).rem_euclid(2.0 * std::f64::consts::PI);
        d > 0.0 && d < std::f64::consts::PI
    };
    let mut members: Vec<(usize, usize)> = xy
        .iter()
        .enumerate()
        .filter(|&(t, p)| {
            let d = ((cc[0] - p[0]).powi(2) + (cc[1] - p[1]).powi(2)).sqrt();
            t != first && (d - radius).abs() <= tolerance && ahead(t)
        })
        .map(|(t, _)| {
            let position = order.iter().position(|&o| o == t).expect("a neighbour");
            ((position + k - start) % k, t)
        })
        .map(|(offset, t)| (if offset == 0 { k } else { offset }, t))
        .filter(|&(offset, _)| start + offset < search_end)
        .collect();
    if members.len() < 2 {
        return None;
    }
    members.sort_unstable();
    let j = neighbors[first];
    let (last_offset, last) = *members.last().expect("two members");
    let m = neighbors[last];
    let star = members
        .iter()
        .map(|&(_, t)| neighbors[t])
        .chain([j])
        .min()
        .expect("members");
    if star > centre {
        return None;
    }
    let pairs = if star == j || star == m {
        vec![[j, m]]
    } else {
        vec![[j, star], [star, m]]
    };
    Some((pairs, start + last_offset))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_the_smallest_axis() {
        let e = smallest_eigenvector([[4.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 0.5]]);
        assert!((e[2].abs() - 1.0).abs() < 1e-12);
        let e = smallest_eigenvector([[0.0; 3]; 3]);
        assert!(e.iter().all(|x| x.is_finite()));
    }

    /// The k nearest of each of n points on a line, nearest first (ties: the later point first).
    fn line_neighbors(n: usize, k: usize) -> Vec<usize> {
        let mut neighbors = Vec::new();
        for i in 0..n {
            let mut others: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            others.sort_by_key(|&j| (i as i64 - j as i64).abs() * 2 + i64::from(j < i));
            neighbors.extend_from_slice(&others[..k]);
        }
        neighbors
    }

    #[test]
    fn boundary_flags_survive_on_curves_and_not_alone() {
        // Points 0..10 on a line (neighbours: the nearest along the line); flags on 0..6 (a curve)
        // and on 8 and 10, each of which has only one flagged point among its nearest.
        let n = 11;
        let k = 4;
        let neighbors = line_neighbors(n, k);
        let mut flags = vec![false; n];
        (0..6).for_each(|i| flags[i] = true);
        flags[8] = true;
        flags[10] = true;
        let kept = super::boundary_chains(flags, &neighbors, k);
        assert_eq!(&kept[..6], &[true; 6]);
        assert!(!kept[8] && !kept[10] && !kept[6] && !kept[7] && !kept[9]);
    }

    #[test]
    fn the_rim_grows_from_seeds_through_weak_gaps_only() {
        // Points 0..12 on a line, neighbours the nearest along it. Seeds (strong gaps) at 0..3,
        // weak gaps at 3..8 and at 10..12 (not linked to a seed: 8 and 9 have no gap).
        let n = 12;
        let k = 4;
        let neighbors = line_neighbors(n, k);
        let mut gaps = vec![0.0; n];
        (0..3).for_each(|i| gaps[i] = BOUNDARY_GAP + 0.1);
        (3..8).for_each(|i| gaps[i] = BOUNDARY_GAP_WEAK + 0.1);
        (10..12).for_each(|i| gaps[i] = BOUNDARY_GAP_WEAK + 0.1);
        let flags = super::boundary_from_gaps(&gaps, &neighbors, k);
        assert_eq!(&flags[..8], &[true; 8]);
        assert_eq!(&flags[8..], &[false; 4]);
    }

    #[test]
    fn surface_variation_is_zero_on_a_plane_and_large_on_a_blob() {
        let plane: Vec<[f64; 3]> = (0..25)
            .map(|i| [(i % 5) as f64, (i / 5) as f64, 0.0])
            .collect();
        let others: Vec<usize> = (1..25).collect();
        assert!(surface_variation(&plane, 0, &others, [0.0, 0.0, 1.0]).abs() < 1e-15);
        let cube: Vec<[f64; 3]> = (0..27)
            .map(|i| [(i % 3) as f64, ((i / 3) % 3) as f64, (i / 9) as f64])
            .collect();
        let others: Vec<usize> = (0..27).filter(|&j| j != 13).collect();
        let v = surface_variation(&cube, 13, &others, [0.0, 0.0, 1.0]);
        assert!((v - 1.0 / 3.0).abs() < 1e-12, "{v}");
        assert!(v > BOUNDARY_MAX_VARIATION_WEAK);
    }

    #[test]
    fn a_jittered_flat_grid_has_its_area_and_its_rim() {
        // Jittered (exact grids: `exact_grids_are_covered_three_times_not_four`).
        let mut pts = Vec::new();
        let mut state = 12345u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02
        };
        for i in 0..20 {
            for j in 0..20 {
                pts.push([i as f64 * 0.1 + jitter(), j as f64 * 0.1 + jitter(), 0.0]);
            }
        }
        let (cloud, report) = PointCloud::new(&pts).unwrap();
        assert_eq!(report, CloudReport::default());
        let l = point_cloud_laplacian(&cloud, &PointCloudOptions::default()).unwrap();
        let area: f64 = l.mass.iter().sum();
        assert!((area - 1.9 * 1.9).abs() < 0.1, "area {area}");
        let rim = (0..400)
            .filter(|&v| {
                let (i, j) = (v / 20, v % 20);
                i == 0 || j == 0 || i == 19 || j == 19
            })
            .collect::<Vec<_>>();
        for v in 0..400 {
            assert_eq!(l.on_boundary[v], rim.contains(&v), "point {v}");
        }
        assert_eq!(l.components, 1);
    }

    #[test]
    fn exact_grids_are_covered_three_times_not_four() {
        // Every square of an exact grid is cocircular: if each fan took its own diagonals (the
        // sweep's choice, and robust-laplacian's), the fans would cover the plane 4 times, not 3.
        let flat: Vec<[f64; 3]> = (0..400)
            .map(|v| [(v / 20) as f64 * 0.1, (v % 20) as f64 * 0.1, 0.0])
            .collect();
        let (cloud, _) = PointCloud::new(&flat).unwrap();
        let area = |options: &PointCloudOptions| -> f64 {
            point_cloud_laplacian(&cloud, options)
                .unwrap()
                .mass
                .iter()
                .sum()
        };
        let ours = area(&PointCloudOptions::default());
        assert!((ours - 1.9 * 1.9).abs() < 1e-9, "area {ours}");
        let peer = area(&PointCloudOptions {
            reference: true,
            ..Default::default()
        });
        assert!(peer > 1.25 * 1.9 * 1.9, "reference mode area {peer}");
        // A half cylinder (radius 1, height 2, area 2π) sampled on a (θ, z) grid: its squares are
        // cocircular in the tangent plane too.
        let cylinder: Vec<[f64; 3]> = (0..60 * 40)
            .map(|v| {
                let (t, z) = (
                    std::f64::consts::PI * (v % 60) as f64 / 59.0,
                    (v / 60) as f64 / 19.5,
                );
                [t.cos(), t.sin(), z]
            })
            .collect();
        let (cloud, _) = PointCloud::new(&cylinder).unwrap();
        let l = point_cloud_laplacian(&cloud, &PointCloudOptions::default()).unwrap();
        let area: f64 = l.mass.iter().sum();
        let exact = 2.0 * std::f64::consts::PI;
        assert!(
            (area / exact - 1.0).abs() < 0.025,
            "area {area} for {exact}"
        );
    }

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() {
        // A jittered sphere (irregular, so the flips and the repeated-triangle ties are exercised).
        let mut state = 99u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<[f64; 3]> = (0..6000)
            .map(|_| {
                let z = 2.0 * uniform() - 1.0;
                let phi = 2.0 * std::f64::consts::PI * uniform();
                let r = (1.0 - z * z).sqrt();
                [r * phi.cos(), r * phi.sin(), z]
            })
            .collect();
        let (cloud, _) = PointCloud::new(&pts).unwrap();
        let run = |threads: usize, reference: bool| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let options = PointCloudOptions {
                reference,
                parallel: threads > 1,
                ..Default::default()
            };
            let l = pool
                .install(|| point_cloud_laplacian(&cloud, &options))
                .unwrap();
            let s = l.stiffness.as_ref();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (
                s.col_ptr().to_vec(),
                s.row_idx().to_vec(),
                bits(s.val()),
                bits(&l.mass),
                l.flips,
            )
        };
        for reference in [false, true] {
            let one = run(1, reference);
            assert!(one.4 > 0, "no flips to test");
            for threads in [2, 3] {
                assert!(
                    one == run(threads, reference),
                    "{threads} threads, {reference}"
                );
            }
        }
    }

    #[test]
    fn degenerate_clouds_are_refused_or_cleaned() {
        assert_eq!(PointCloud::new(&[]).unwrap_err(), PointCloudError::Empty);
        let two = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        assert_eq!(
            PointCloud::new(&two).unwrap_err(),
            PointCloudError::TooFew { points: 2 }
        );
        let line: Vec<[f64; 3]> = (0..50).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
        let (cloud, _) = PointCloud::new(&line).unwrap();
        assert!(matches!(
            point_cloud_laplacian(&cloud, &PointCloudOptions::default()),
            Err(PointCloudError::NoSurface { .. })
        ));
        let mut pts = vec![[f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        pts.extend((0..5).map(|i| [(i as f64).cos(), (i as f64).sin(), 0.1 * i as f64]));
        let (cloud, report) = PointCloud::new(&pts).unwrap();
        assert_eq!(report.non_finite_points, 1);
        assert_eq!(report.duplicate_points, 1);
        assert_eq!(cloud.len(), 6);
        // Fewer points than neighbours: k is clamped.
        let l = point_cloud_laplacian(&cloud, &PointCloudOptions::default()).unwrap();
        assert_eq!(l.neighbors, 5);
    }
}
