//! From a shape (a file, or arrays) to its spectrum: the one dispatcher every caller goes through.
//!
//! [`compute`] reads the source, decides what it is (a mesh, or a point cloud: no faces, or
//! [`SpectrumOptions::points`]), cleans it, builds the operator the recipe names (cotan linear FEM,
//! tufted, or the point-cloud Laplacian), solves for the k smallest eigenvalues, and, on request,
//! gives the eigenfunctions with one row per vertex **of the input** (a welded vertex gets the
//! row of the vertex it was welded into; vertices left out, such as boundary vertices under
//! Dirichlet or points dropped as repeated, get zeros). What cleaning did is in the [`Report`];
//! [`Computed::notes`] says it in words.
//!
//! ```
//! use spectrum::{compute, shapes, Source, SpectrumOptions};
//!
//! // Arrays: a flat disk of radius 1 (faces), and its vertices alone (a point cloud).
//! let disk = shapes::disk(16);
//! let options = SpectrumOptions { vectors: true, ..Default::default() };
//! let mesh = compute(&Source::arrays("disk", disk.positions(), Some(disk.triangles())), &options)?;
//! assert_eq!(mesh.spectrum.eigenvalues.len(), 20);
//! // λ1 of the unit disk under Dirichlet is j₀,₁² = 5.783…; linear FEM approaches it from above.
//! assert!((mesh.spectrum.eigenvalues[0] / 5.783185962946784 - 1.0).abs() < 0.01);
//! // One eigenvector row per input vertex.
//! assert_eq!(mesh.vectors.as_ref().unwrap().nrows(), disk.vertex_count());
//!
//! let cloud = compute(&Source::arrays("disk points", disk.positions(), None), &options)?;
//! assert_eq!(cloud.spectrum.recipe.laplacian, spectrum::LaplacianKind::PointCloud);
//! assert!((cloud.spectrum.eigenvalues[0] / 5.783185962946784 - 1.0).abs() < 0.05);
//! # Ok::<(), spectrum::Error>(())
//! ```
//!
//! A file (any format [`crate::io::read_path`] reads):
//!
//! ```
//! use spectrum::{compute, Source, SpectrumOptions};
//! # let dir = std::env::temp_dir().join(format!("pipeline-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir).unwrap();
//! # let path = dir.join("tetra.off");
//! # std::fs::write(&path, "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n").unwrap();
//! // A closed surface: λ1 = 0 (to rounding) under any boundary condition.
//! let computed = compute(&Source::File(&path), &SpectrumOptions::default())?;
//! assert!(computed.spectrum.eigenvalues[0].abs() < 1e-9);
//! assert!(computed.spectrum.is_truncated(), "4 vertices: 4 of the 20 eigenvalues exist");
//! # Ok::<(), spectrum::Error>(())
//! ```

use std::path::{Path, PathBuf};

use faer::Mat;

use crate::eigen::EigenOptions;
use crate::io::{self, PolygonSoup};
use crate::laplacian::{Laplacian, LaplacianKind};
use crate::mass::MassKind;
use crate::mesh::{CleanOptions, CleanReport, Holes, Mesh, VertexMap};
use crate::pointcloud::{CloudReport, PointCloud, PointCloudOptions};
use crate::spectrum::{spectrum_in_order, Recipe, ShapeCounts, Spectrum, SpectrumError};
use crate::tufted::RawMesh;
use crate::Error;

/// Where a shape comes from.
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    /// A mesh or point-cloud file, read by its extension ([`crate::io::read_path`]).
    File(&'a Path),
    /// Vertices (file units) and, for a mesh, triangles indexing them; `label` names the shape in
    /// errors and notes.
    Arrays {
        label: &'a str,
        positions: &'a [[f64; 3]],
        triangles: Option<&'a [[usize; 3]]>,
    },
}

impl<'a> Source<'a> {
    /// Arrays called `label`: a mesh when `triangles` is given, a point cloud otherwise.
    pub fn arrays(
        label: &'a str,
        positions: &'a [[f64; 3]],
        triangles: Option<&'a [[usize; 3]]>,
    ) -> Self {
        Source::Arrays {
            label,
            positions,
            triangles,
        }
    }

    /// The path errors name: the file's, or the label.
    pub fn path(&self) -> PathBuf {
        match self {
            Source::File(p) => p.to_path_buf(),
            Source::Arrays { label, .. } => PathBuf::from(label),
        }
    }

    fn soup(&self) -> Result<PolygonSoup, Error> {
        match *self {
            Source::File(path) => io::read_path(path).map_err(|source| Error::Load {
                path: path.to_owned(),
                source,
            }),
            Source::Arrays {
                positions,
                triangles,
                ..
            } => {
                let mut soup = PolygonSoup::new();
                soup.positions = positions.to_vec();
                for t in triangles.unwrap_or_default() {
                    soup.push_polygon(t);
                }
                Ok(soup)
            }
        }
    }
}

/// What to compute and how to treat the shape on the way.
#[derive(Debug, Clone)]
pub struct SpectrumOptions {
    /// k, boundary condition, mass and Laplacian. A point cloud gets the point-cloud Laplacian
    /// whatever `recipe.laplacian` says (the spectrum's recipe records it).
    pub recipe: Recipe,
    /// Treat a mesh as a point cloud: its vertices only.
    pub points: bool,
    /// The point-cloud Laplacian's options; its `mollify` is the tufted Laplacian's too.
    pub cloud: PointCloudOptions,
    /// Mesh cleaning; `simplify_to` also thins a point cloud (voxel subsampling).
    pub clean: CleanOptions,
    pub eigen: EigenOptions,
    /// Also compute the eigenfunctions (M-orthonormal; one row per input vertex).
    pub vectors: bool,
}

impl Default for SpectrumOptions {
    /// The paper's recipe (k = 20, Dirichlet, lumped mass, cotan), default cleaning and solver.
    fn default() -> Self {
        Self {
            recipe: Recipe::default(),
            points: false,
            cloud: PointCloudOptions::default(),
            clean: CleanOptions::default(),
            eigen: EigenOptions::default(),
            vectors: false,
        }
    }
}

/// What was done to the shape on the way to its spectrum.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Meshes: what cleaning repaired, dropped or decimated.
    pub cleaning: CleanReport,
    /// Point clouds: neighbours used per point.
    pub neighbors: Option<usize>,
    /// Tufted and point-cloud Laplacians: the relative mollification factor.
    pub mollify: Option<f64>,
    /// Point clouds: what cleaning the points removed.
    pub points: Option<CloudReport>,
    /// Point clouds: points in no local triangle (no unknown).
    pub isolated_points: Option<usize>,
    /// Meshes under the cotangent Laplacian with a boundary: their boundary loops, measured.
    pub holes: Option<Holes>,
}

/// A shape's spectrum, its eigenfunctions if asked for, and what was done on the way.
#[derive(Debug, Clone)]
pub struct Computed {
    pub spectrum: Spectrum,
    /// (input vertices × eigenvalues), M-orthonormal; see the module documentation.
    pub vectors: Option<Mat<f64>>,
    pub report: Report,
}

/// The spectrum of `source` by `options` (see the module documentation). Errors name the file (or
/// the arrays' label) and the problem.
pub fn compute(source: &Source, options: &SpectrumOptions) -> Result<Computed, Error> {
    let op = operator(source, options)?;
    let (spectrum, vectors) = spectrum_in_order(
        &op.laplacian,
        &op.recipe,
        &options.eigen,
        options.vectors,
        op.shape,
        Some(&op.input),
    )
    .map_err(|e| error(&source.path(), e))?;
    Ok(Computed {
        spectrum,
        vectors,
        report: op.report,
    })
}

/// A shape's operator, as [`compute`] builds it before solving: for callers that bring their own
/// solver (the Python package's `laplacian`).
#[derive(Debug, Clone)]
pub struct Operator {
    /// S and M on the unknowns of the boundary condition; `laplacian.unknowns[r]` is the cleaned
    /// shape's vertex of row r.
    pub laplacian: Laplacian,
    /// The recipe the spectrum records (a point cloud's names the point-cloud Laplacian).
    pub recipe: Recipe,
    pub shape: ShapeCounts,
    /// Each input vertex's vertex in the cleaned shape.
    pub input: VertexMap,
    pub report: Report,
}

/// The operator of `source` by `options`: the same reading, cleaning and assembly as [`compute`].
pub fn operator(source: &Source, options: &SpectrumOptions) -> Result<Operator, Error> {
    let path = source.path();
    let soup = source.soup()?;
    let recipe = &options.recipe;
    let is_cloud = options.points || soup.polygon_count() == 0;
    if recipe.mass != MassKind::Lumped && (is_cloud || recipe.laplacian == LaplacianKind::Tufted) {
        return Err(Error::Spectrum {
            path,
            source: SpectrumError::LumpedOnly,
        });
    }
    if is_cloud {
        let (mut cloud, mut points) =
            PointCloud::new(&soup.positions).map_err(|source| Error::PointCloud {
                path: path.clone(),
                source,
            })?;
        let thin_to = options.clean.simplify_to;
        if thin_to > 0 && cloud.len() > thin_to {
            let thinned = cloud.thinned(thin_to);
            points.thinned_points = cloud.len() - thinned.len();
            cloud = thinned;
        }
        let input = VertexMap::from_sources(cloud.source_indices(), cloud.input_count());
        let a = assemble(Operand::Cloud(&cloud), options).map_err(|e| error(&path, e))?;
        return Ok(Operator {
            laplacian: a.laplacian,
            recipe: a.recipe,
            shape: a.shape,
            input,
            report: Report {
                neighbors: a.neighbors,
                mollify: Some(options.cloud.mollify),
                points: Some(points),
                isolated_points: a.isolated_points,
                ..Report::default()
            },
        });
    }
    let mesh_error = |source| Error::Mesh {
        path: path.clone(),
        source,
    };
    if recipe.laplacian == LaplacianKind::Tufted {
        let (mesh, cleaning, input) =
            RawMesh::from_soup_mapped(&soup, &options.clean).map_err(mesh_error)?;
        let a = assemble(Operand::Tufted(&mesh), options).map_err(|e| error(&path, e))?;
        return Ok(Operator {
            laplacian: a.laplacian,
            recipe: a.recipe,
            shape: a.shape,
            input,
            report: Report {
                cleaning,
                mollify: Some(options.cloud.mollify),
                ..Report::default()
            },
        });
    }
    let (mesh, cleaning, input) =
        Mesh::from_soup_mapped(&soup, &options.clean).map_err(mesh_error)?;
    let a = assemble(Operand::Cotan(&mesh), options).map_err(|e| error(&path, e))?;
    let holes = (a.laplacian.boundary_vertex_count > 0).then(|| mesh.holes());
    Ok(Operator {
        laplacian: a.laplacian,
        recipe: a.recipe,
        shape: a.shape,
        input,
        report: Report {
            cleaning,
            holes,
            ..Report::default()
        },
    })
}

/// A solve's failure as the file's error: the point-cloud and tufted builders' own kinds kept.
fn error(path: &Path, e: SpectrumError) -> Error {
    let path = path.to_owned();
    match e {
        SpectrumError::PointCloud(source) => Error::PointCloud { path, source },
        SpectrumError::Tufted(source) => Error::Tufted { path, source },
        source => Error::Spectrum { path, source },
    }
}

/// The cleaned shape an operator is built on.
#[derive(Clone, Copy)]
pub(crate) enum Operand<'a> {
    Cloud(&'a PointCloud),
    Tufted(&'a RawMesh),
    Cotan(&'a Mesh),
}

/// An operand's operator and the counts its spectrum records.
pub(crate) struct Assembled {
    pub laplacian: Laplacian,
    pub shape: ShapeCounts,
    pub recipe: Recipe,
    pub neighbors: Option<usize>,
    pub isolated_points: Option<usize>,
}

/// The operator of `operand` by `options.recipe` (the point-cloud Laplacian's recipe says so).
pub(crate) fn assemble(
    operand: Operand,
    options: &SpectrumOptions,
) -> Result<Assembled, SpectrumError> {
    let recipe = &options.recipe;
    let bc = recipe.bc;
    Ok(match operand {
        Operand::Cloud(cloud) => {
            let (laplacian, stats) = Laplacian::point_cloud(cloud, &options.cloud, bc)?;
            Assembled {
                laplacian,
                shape: ShapeCounts {
                    vertices: cloud.len(),
                    faces: 0,
                    area: stats.area,
                    components: stats.components,
                },
                recipe: Recipe {
                    laplacian: LaplacianKind::PointCloud,
                    ..*recipe
                },
                neighbors: Some(stats.neighbors),
                isolated_points: Some(stats.isolated_points),
            }
        }
        Operand::Tufted(mesh) => Assembled {
            laplacian: Laplacian::tufted(mesh, options.cloud.mollify, bc)?.0,
            shape: ShapeCounts::of_triangles(mesh.positions(), mesh.triangles()),
            recipe: *recipe,
            neighbors: None,
            isolated_points: None,
        },
        Operand::Cotan(mesh) => Assembled {
            laplacian: Laplacian::assemble(mesh, recipe.mass, bc),
            shape: ShapeCounts::of_triangles(mesh.positions(), mesh.triangles()),
            recipe: *recipe,
            neighbors: None,
            isolated_points: None,
        },
    })
}

/// The operator of `operand`, solved; eigenvector rows go back through `input` (each input vertex
/// → the operand's vertex).
pub(crate) fn solve(
    operand: Operand,
    options: &SpectrumOptions,
    input: &VertexMap,
) -> Result<(Spectrum, Option<Mat<f64>>), SpectrumError> {
    let a = assemble(operand, options)?;
    spectrum_in_order(
        &a.laplacian,
        &a.recipe,
        &options.eigen,
        options.vectors,
        a.shape,
        Some(input),
    )
}
