//! `specunion spectrum`: files in, eigenvalues out, many files in parallel.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;
use spectrum::{
    compute_spectrum, io, spectrum_of_laplacian, BoundaryCondition, CleanOptions, CleanReport,
    CloudReport, EigenOptions, Error, Holes, Laplacian, LaplacianKind, MassKind, Mesh, PointCloud,
    PointCloudOptions, RawMesh, Recipe, ShapeCounts, SolverStats,
};

use crate::common::{progress_bar, spinner, thread_pool, Common};
use crate::inputs;
use crate::output::{numbers, refuse_existing, significant, write_npy, Sink};

#[derive(Args)]
pub struct SpectrumArgs {
    /// Mesh files, point clouds, or directories searched recursively
    ///
    /// Mesh files (.obj .gltf .glb .ply .off .stl), point clouds (.xyz .pts .txt .asc, or any mesh
    /// file with vertices and no faces), or directories searched recursively.
    #[arg(required = true, verbatim_doc_comment)]
    inputs: Vec<PathBuf>,
    /// Number of eigenvalues.
    #[arg(short, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    k: u32,
    #[command(flatten)]
    recipe: RecipeArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Also write the eigenfunctions as a NumPy .npy file (one input only)
    ///
    /// Also write the eigenfunctions (vertices × k, M-orthonormal) as a NumPy .npy file; one input only.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    vectors: Option<PathBuf>,
    /// Eigensolver residual tolerance [default: 1e-7; 1e-8 with --vectors]
    ///
    /// Eigensolver residual tolerance (eigenvalue error ≈ tolerance², eigenvector error ≈
    /// tolerance) [default: 1e-7, 1e-8 with --vectors]
    #[arg(long, verbatim_doc_comment)]
    tolerance: Option<f64>,
    /// Certify every result with an inertia count
    ///
    /// Certify every result with an inertia count (Sylvester's law; one more factorization per mesh).
    #[arg(long, verbatim_doc_comment)]
    verify: bool,
    /// Seed of the eigensolver's random start
    ///
    /// Seed of the eigensolver's random start; results are deterministic given the seed.
    #[arg(long, default_value_t = 0x5eed_5eed, verbatim_doc_comment)]
    seed: u64,
    #[command(flatten)]
    common: Common,
}

/// The recipe flags that `spectrum` and `index add` share (k apart: their defaults differ).
#[derive(Args)]
pub(crate) struct RecipeArgs {
    /// Boundary condition on open boundaries.
    #[arg(long, value_enum, default_value_t = Bc::Dirichlet)]
    pub bc: Bc,
    /// Mass matrix.
    #[arg(long, value_enum, default_value_t = MassArg::Lumped)]
    pub mass: MassArg,
    /// Laplacian for meshes (tufted: non-manifold or badly shaped ones)
    ///
    /// Laplacian for meshes: cotan (linear FEM; needs a manifold mesh) or tufted (Sharp & Crane's
    /// robust Laplacian: non-manifold, degenerate or badly shaped meshes). Point clouds always use
    /// the point-cloud Laplacian.
    #[arg(long, value_enum, default_value_t = LaplacianArg::Cotan, verbatim_doc_comment)]
    pub laplacian: LaplacianArg,
    /// Treat every input as a point cloud: use a mesh file's vertices only.
    #[arg(long)]
    pub points: bool,
    /// Point clouds: neighbours per point for the local triangulations.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(2..=1000))]
    pub neighbors: u32,
    /// Tufted and point-cloud Laplacians: mollification (× the mean edge length)
    ///
    /// Tufted and point-cloud Laplacians: intrinsic mollification, relative to the mean edge length.
    #[arg(long, default_value_t = 1e-5, verbatim_doc_comment)]
    pub mollify: f64,
}

impl RecipeArgs {
    /// The recipe of `k` eigenvalues these flags ask for, and how point clouds and tufted meshes
    /// are handled; flags that contradict each other (or `--fill-holes` with `--laplacian tufted`,
    /// when `fill_holes`) are a usage error.
    pub(crate) fn plan(&self, k: usize, fill_holes: bool) -> Result<(Recipe, Robust)> {
        if !(self.mollify >= 0.0 && self.mollify < 1.0) {
            crate::usage!("--mollify must be in [0, 1), got {}", self.mollify);
        }
        let recipe = Recipe {
            k,
            bc: match self.bc {
                Bc::Dirichlet => BoundaryCondition::Dirichlet,
                Bc::Neumann => BoundaryCondition::Neumann,
            },
            mass: match self.mass {
                MassArg::Lumped => MassKind::Lumped,
                MassArg::Consistent => MassKind::Consistent,
            },
            laplacian: match self.laplacian {
                LaplacianArg::Cotan => LaplacianKind::Cotan,
                LaplacianArg::Tufted => LaplacianKind::Tufted,
            },
        };
        if recipe.mass == MassKind::Consistent
            && (self.points || recipe.laplacian == LaplacianKind::Tufted)
        {
            crate::usage!(
                "the tufted and point-cloud Laplacians have lumped mass only; drop --mass consistent"
            );
        }
        if fill_holes && recipe.laplacian == LaplacianKind::Tufted {
            crate::usage!(
                "--fill-holes needs a manifold boundary and fills for the cotangent Laplacian only; \
                 drop it or --laplacian tufted"
            );
        }
        let robust = Robust {
            force_points: self.points,
            cloud: PointCloudOptions {
                neighbors: self.neighbors as usize,
                mollify: self.mollify,
                ..Default::default()
            },
        };
        Ok((recipe, robust))
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Bc {
    Dirichlet,
    Neumann,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MassArg {
    Lumped,
    Consistent,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum LaplacianArg {
    Cotan,
    Tufted,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Format {
    Text,
    Json,
    Jsonl,
    Csv,
}

/// One input's result, as written in JSON.
#[derive(Serialize)]
struct Record {
    path: String,
    k: usize,
    bc: BoundaryCondition,
    mass: MassKind,
    laplacian: LaplacianKind,
    /// Point clouds: neighbours used per point.
    #[serde(skip_serializing_if = "Option::is_none")]
    neighbors: Option<usize>,
    /// Tufted and point-cloud Laplacians: the relative mollification factor.
    #[serde(skip_serializing_if = "Option::is_none")]
    mollify: Option<f64>,
    /// Point clouds: what cleaning the points removed.
    #[serde(skip_serializing_if = "Option::is_none")]
    points: Option<CloudReport>,
    /// Point clouds: points in no local triangle (no unknown).
    #[serde(skip_serializing_if = "Option::is_none")]
    isolated_points: Option<usize>,
    vertices: usize,
    faces: usize,
    area: f64,
    boundary_vertices: usize,
    components: usize,
    eigenvalues: Vec<f64>,
    /// Fewer unknowns than k: every eigenvalue that exists is given.
    truncated: bool,
    cleaning: CleanReport,
    solver: SolverStats,
    seconds: f64,
    /// Warnings and notes for stderr.
    #[serde(skip)]
    messages: Vec<Message>,
}

/// One input's failure, as written in JSON.
#[derive(Serialize)]
struct Failure {
    path: String,
    error: String,
}

#[derive(Serialize)]
#[serde(untagged)]
enum Outcome {
    Ok(Record),
    Failed(Failure),
}

pub fn run(args: SpectrumArgs) -> Result<ExitCode> {
    let files = inputs::expand(&args.inputs)?;
    if args.vectors.is_some() && files.len() != 1 {
        crate::usage!(
            "--vectors takes exactly one input mesh, got {}",
            files.len()
        );
    }
    if let Some(v) = &args.vectors {
        refuse_existing(v, args.common.force)?;
    }
    if let Some(t) = args.tolerance.filter(|t| !(*t > 0.0 && *t < 1e-2)) {
        crate::usage!("--tolerance must be in (0, 0.01), got {t}");
    }
    let (recipe, robust) = args
        .recipe
        .plan(args.k as usize, args.common.fill_holes.is_some())?;
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let clean = args.common.clean_options();
    let eigen = EigenOptions {
        tolerance: args.tolerance,
        seed: args.seed,
        verify: args.verify,
        ..Default::default()
    };

    let progress = match files.as_slice() {
        [one] => spinner(&one.display().to_string(), args.common.quiet),
        _ => progress_bar(files.len(), "meshes", args.common.quiet),
    };

    let pool = thread_pool(args.common.jobs)?;
    let vectors_path = args.vectors.as_deref();
    let outcomes: Vec<Outcome> = pool.install(|| {
        files
            .par_iter()
            .map(|path| {
                let outcome = match process(path, &recipe, &robust, &clean, &eigen, vectors_path) {
                    Ok(record) => {
                        if !args.common.quiet {
                            for m in &record.messages {
                                progress.suspend(|| eprintln!("{}", m.line(&record.path)));
                            }
                        }
                        Outcome::Ok(record)
                    }
                    Err(error) => {
                        progress.suspend(|| eprintln!("error: {}", crate::describe(&error)));
                        Outcome::Failed(Failure {
                            path: path.display().to_string(),
                            error: root_message(&error),
                        })
                    }
                };
                progress.inc(1);
                outcome
            })
            .collect()
    });
    progress.finish_and_clear();

    sink.write(&render(&outcomes, args.format, recipe.k)?)?;
    sink.finish()?;
    let failed = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::Failed(_)))
        .count();
    if failed > 0 {
        eprintln!("{failed} of {} inputs failed", outcomes.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// How point clouds and tufted meshes are handled (default: by the file, default options).
#[derive(Default)]
pub(crate) struct Robust {
    /// `--points`: every input is a point cloud.
    pub force_points: bool,
    pub cloud: PointCloudOptions,
}

/// What was computed for one input, before it becomes a [`Record`].
pub(crate) struct Computed {
    pub spectrum: spectrum::Spectrum,
    vectors: Option<faer::Mat<f64>>,
    cleaning: CleanReport,
    neighbors: Option<usize>,
    mollify: Option<f64>,
    points: Option<CloudReport>,
    isolated_points: Option<usize>,
    /// Meshes under the cotangent Laplacian: their boundary loops, measured.
    holes: Option<Holes>,
}

/// One file's spectrum by `recipe` (a point cloud when the file has no faces or `--points`).
pub(crate) fn compute(
    path: &Path,
    recipe: &Recipe,
    robust: &Robust,
    clean: &CleanOptions,
    eigen: &EigenOptions,
    want_vectors: bool,
) -> Result<Computed> {
    let soup = io::read_path(path).map_err(|source| Error::Load {
        path: path.to_owned(),
        source,
    })?;
    let spectrum_error = |source| Error::Spectrum {
        path: path.to_owned(),
        source,
    };
    if robust.force_points || soup.polygon_count() == 0 {
        let cloud_error = |source| Error::PointCloud {
            path: path.to_owned(),
            source,
        };
        let (mut cloud, mut report) = PointCloud::new(&soup.positions).map_err(cloud_error)?;
        if clean.simplify_to > 0 && cloud.len() > clean.simplify_to {
            let thinned = cloud.thinned(clean.simplify_to);
            report.thinned_points = cloud.len() - thinned.len();
            cloud = thinned;
        }
        let (laplacian, stats) =
            Laplacian::point_cloud(&cloud, &robust.cloud, recipe.bc).map_err(cloud_error)?;
        let recipe = Recipe {
            laplacian: LaplacianKind::PointCloud,
            ..*recipe
        };
        let shape = ShapeCounts {
            vertices: cloud.len(),
            faces: 0,
            area: stats.area,
            components: stats.components,
        };
        let (spectrum, vectors) =
            spectrum_of_laplacian(&laplacian, &recipe, eigen, want_vectors, shape)
                .map_err(spectrum_error)?;
        // Eigenvector rows follow the input's points; dropped (non-finite, repeated) points get 0.
        let vectors = vectors.map(|v| {
            let mut full = faer::Mat::<f64>::zeros(cloud.input_count(), v.ncols());
            for (row, &source) in cloud.source_indices().iter().enumerate() {
                for j in 0..v.ncols() {
                    full[(source, j)] = v[(row, j)];
                }
            }
            full
        });
        return Ok(Computed {
            spectrum,
            vectors,
            cleaning: CleanReport::default(),
            neighbors: Some(stats.neighbors),
            mollify: Some(robust.cloud.mollify),
            points: Some(report),
            isolated_points: Some(stats.isolated_points),
            holes: None,
        });
    }
    let mesh_error = |source| Error::Mesh {
        path: path.to_owned(),
        source,
    };
    match recipe.laplacian {
        LaplacianKind::Tufted => {
            let (mesh, cleaning) = RawMesh::from_soup(&soup, clean).map_err(mesh_error)?;
            let (laplacian, _) = Laplacian::tufted(&mesh, robust.cloud.mollify, recipe.bc)
                .map_err(|source| Error::Tufted {
                    path: path.to_owned(),
                    source,
                })?;
            let shape = ShapeCounts {
                vertices: mesh.vertex_count(),
                faces: mesh.face_count(),
                area: mesh.area(),
                components: mesh.component_count(),
            };
            let (spectrum, vectors) =
                spectrum_of_laplacian(&laplacian, recipe, eigen, want_vectors, shape)
                    .map_err(spectrum_error)?;
            Ok(Computed {
                spectrum,
                vectors,
                cleaning,
                neighbors: None,
                mollify: Some(robust.cloud.mollify),
                points: None,
                isolated_points: None,
                holes: None,
            })
        }
        _ => {
            let (mesh, cleaning) = Mesh::from_soup(&soup, clean).map_err(mesh_error)?;
            let (spectrum, vectors) =
                compute_spectrum(&mesh, recipe, eigen, want_vectors).map_err(spectrum_error)?;
            let holes = (spectrum.boundary_vertices > 0).then(|| mesh.holes());
            Ok(Computed {
                spectrum,
                vectors,
                cleaning,
                neighbors: None,
                mollify: None,
                points: None,
                isolated_points: None,
                holes,
            })
        }
    }
}

fn process(
    path: &Path,
    recipe: &Recipe,
    robust: &Robust,
    clean: &CleanOptions,
    eigen: &EigenOptions,
    vectors_path: Option<&Path>,
) -> Result<Record> {
    let started = Instant::now();
    let c = compute(path, recipe, robust, clean, eigen, vectors_path.is_some())?;
    let mut messages = c.notes();
    if c.spectrum.is_truncated() {
        messages.push(Message::warning(format!(
            "only {} unknowns, so {} of the {} requested eigenvalues exist",
            c.spectrum.eigenvalues.len(),
            c.spectrum.eigenvalues.len(),
            c.spectrum.recipe.k
        )));
    }
    if let (Some(target), Some(v)) = (vectors_path, c.vectors) {
        let (rows, cols) = (v.nrows(), v.ncols());
        write_npy(
            target,
            rows,
            cols,
            (0..rows)
                .flat_map(|i| (0..cols).map(move |j| (i, j)))
                .map(|(i, j)| v[(i, j)]),
        )?;
    }
    let spectrum = c.spectrum;
    Ok(Record {
        path: path.display().to_string(),
        k: spectrum.recipe.k,
        bc: spectrum.recipe.bc,
        mass: spectrum.recipe.mass,
        laplacian: spectrum.recipe.laplacian,
        neighbors: c.neighbors,
        mollify: c.mollify,
        points: c.points,
        isolated_points: c.isolated_points,
        vertices: spectrum.vertices,
        faces: spectrum.faces,
        area: spectrum.area,
        boundary_vertices: spectrum.boundary_vertices,
        components: spectrum.components,
        truncated: spectrum.is_truncated(),
        eigenvalues: spectrum.eigenvalues,
        cleaning: c.cleaning,
        solver: spectrum.solver,
        seconds: started.elapsed().as_secs_f64(),
        messages,
    })
}

/// The error's message without the path prefix, for the JSON `error` field (the path is its own
/// field there).
fn root_message(error: &anyhow::Error) -> String {
    match error.downcast_ref::<Error>() {
        Some(Error::Load { source, .. }) => source.to_string(),
        Some(Error::Mesh { source, .. }) => source.to_string(),
        Some(Error::Spectrum { source, .. }) => source.to_string(),
        Some(Error::PointCloud { source, .. }) => source.to_string(),
        Some(Error::Tufted { source, .. }) => source.to_string(),
        None => format!("{error:#}"),
    }
}

/// A message on stderr about one input: a `warning` where the result may not be what was asked
/// for (points left out, eigenvalues missing, decimation stopped short), a `note` for repairs
/// (asked for or routine: dropped faces, split vertices) and advice (holes under Dirichlet).
pub(crate) struct Message {
    pub warning: bool,
    pub text: String,
}

impl Message {
    fn warning(text: String) -> Self {
        Message {
            warning: true,
            text,
        }
    }

    fn note(text: String) -> Self {
        Message {
            warning: false,
            text,
        }
    }

    /// `warning: PATH: text` or `note: PATH: text`.
    pub(crate) fn line(&self, path: &str) -> String {
        let level = if self.warning { "warning" } else { "note" };
        format!("{level}: {path}: {}", self.text)
    }
}

impl Computed {
    /// What cleaning repaired, decimated or left out, and small holes or few boundary points that
    /// carry a Dirichlet condition, one message each.
    pub(crate) fn notes(&self) -> Vec<Message> {
        let mut out = cleaning_notes(&self.cleaning, self.points.as_ref(), self.isolated_points);
        let s = &self.spectrum;
        if s.recipe.bc != BoundaryCondition::Dirichlet || s.eigenvalues.len() < 2 {
            return out;
        }
        let (l1, l2) = (s.eigenvalues[0], s.eigenvalues[1]);
        let lift = format!("λ1 = {} ({:.0} % of λ2)", significant(l1), 100.0 * l1 / l2);
        if let Some((h, ratio)) = self.holes.and_then(|h| Some((h, h.fill_ratio()?))) {
            let closed = if h.small == h.loops {
                "; a closed surface has λ1 = 0"
            } else {
                ""
            };
            let which = match (h.small, h.loops) {
                (1, 1) => "its boundary loop is small against the shape (a hole, not a cut: \
                           perimeter"
                    .to_string(),
                (1, n) => format!(
                    "1 of its {n} boundary loops is small against the shape (a hole, not a cut: \
                     perimeter"
                ),
                (m, n) => format!(
                    "{m} of its {n} boundary loops are small against the shape (holes, not \
                     cuts: perimeters up to"
                ),
            };
            out.push(Message::note(format!(
                "{which} {} √area) and the Dirichlet condition on it lifts the spectrum: \
                 {lift}{closed}. If it is a hole in the surface, --fill-holes {ratio} closes it",
                significant_short(h.largest_small),
            )));
        }
        if self.points.is_some() {
            let n = s.vertices as f64;
            let b = s.boundary_vertices;
            // A cut's rim has several √n points (a disk's: 3.5 √n); far fewer are sampling gaps.
            if b > 0 && (b as f64) < 0.5 * n.sqrt() {
                out.push(Message::note(format!(
                    "{b} of its {} points were detected as boundary and carry the Dirichlet \
                     condition: {lift}. If the surface is closed they are gaps in the sampling: \
                     --bc neumann leaves them free, or give the mesh",
                    s.vertices
                )));
            }
        }
        out
    }
}

/// `x` to two significant digits, for ratios in messages.
fn significant_short(x: f64) -> String {
    format!("{:.2}", x)
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

/// The messages on a mesh's cleaning or a cloud's, for stderr. Triangulating polygons, welding
/// split corners (STL, glTF) and dropping unused vertices are routine and not noted.
fn cleaning_notes(
    c: &CleanReport,
    points: Option<&CloudReport>,
    isolated_points: Option<usize>,
) -> Vec<Message> {
    let mut out = Vec::new();
    // Repairs no one asked for that change no area: a note each, with what they mean.
    if c.degenerate_faces + c.duplicate_faces > 0 {
        out.push(Message::note(format!(
            "{} faces with a repeated vertex or no area and {} duplicate faces dropped (no area \
             is lost; where a dropped face joined others, its edges are now boundary, counted \
             with the boundary vertices)",
            c.degenerate_faces, c.duplicate_faces
        )));
    }
    if c.split_vertices > 0 {
        out.push(Message::note(format!(
            "{} non-manifold vertices split (one copy per fan of faces: surfaces that touched \
             at a point only are apart there, which can make two components of one; \
             --laplacian tufted keeps them joined)",
            c.split_vertices
        )));
    }
    // Repairs asked for: notes.
    if c.dropped_components > 0 {
        out.push(Message::note(format!(
            "--min-component dropped {} small components ({} faces)",
            c.dropped_components, c.dropped_component_faces
        )));
    }
    if c.filled_holes > 0 {
        out.push(Message::note(format!(
            "--fill-holes filled {} holes ({} faces added)",
            c.filled_holes, c.hole_faces
        )));
    }
    if c.simplified_vertices > 0 {
        out.push(Message::note(format!(
            "decimated by --simplify: {} vertices removed",
            c.simplified_vertices
        )));
    }
    if c.simplify_stopped {
        out.push(Message::warning(
            "--simplify stopped short of its target: every further decimation pass would have \
             changed the topology (opened the surface, split or joined components) or removed \
             almost nothing, so the mesh is decimated only this far"
                .to_string(),
        ));
    }
    if let Some(p) = points {
        if p.non_finite_points > 0 {
            out.push(Message::warning(format!(
                "{} points with a non-finite coordinate dropped: the spectrum is that of the \
                 others",
                p.non_finite_points
            )));
        }
        if p.duplicate_points > 0 {
            out.push(Message::note(format!(
                "{} repeated points merged (no change to the surface)",
                p.duplicate_points
            )));
        }
        if p.thinned_points > 0 {
            out.push(Message::note(format!(
                "{} points dropped by --simplify",
                p.thinned_points
            )));
        }
    }
    if let Some(n) = isolated_points.filter(|&n| n > 0) {
        out.push(Message::warning(format!(
            "{n} points are in no local triangle and were left out (a sparse or flat \
             neighbourhood: more --neighbors may take them in)"
        )));
    }
    out
}

fn render(outcomes: &[Outcome], format: Format, k: usize) -> Result<String> {
    let mut out = String::new();
    match format {
        Format::Json => {
            out = if let [single] = outcomes {
                serde_json::to_string_pretty(single)?
            } else {
                serde_json::to_string_pretty(outcomes)?
            };
            out.push('\n');
        }
        Format::Jsonl => {
            for o in outcomes {
                out.push_str(&serde_json::to_string(o)?);
                out.push('\n');
            }
        }
        Format::Csv => {
            out.push_str("path,vertices,faces,area,boundary_vertices,error");
            for i in 1..=k {
                out.push_str(&format!(",lambda_{i}"));
            }
            out.push('\n');
            for o in outcomes {
                match o {
                    Outcome::Ok(r) => {
                        out.push_str(&format!(
                            "{},{},{},{},{},",
                            csv_field(&r.path),
                            r.vertices,
                            r.faces,
                            r.area,
                            r.boundary_vertices
                        ));
                        for i in 0..k {
                            out.push(',');
                            // Exact and short: `-1.2767564783189e-14`, not 30 digits.
                            if let Some(v) = r.eigenvalues.get(i) {
                                out.push_str(&format!("{v:?}"));
                            }
                        }
                    }
                    Outcome::Failed(f) => {
                        out.push_str(&format!(
                            "{},,,,,{}",
                            csv_field(&f.path),
                            csv_field(&f.error)
                        ));
                        out.push_str(&",".repeat(k));
                    }
                }
                out.push('\n');
            }
        }
        Format::Text => {
            for o in outcomes {
                match o {
                    Outcome::Ok(r) => {
                        out.push_str(&format!(
                            "{}: {} vertices, {} faces, area {}, {} component(s), {} boundary vertices\n  \
                             λ (k = {}, {}, {}, {}):{}\n",
                            r.path,
                            r.vertices,
                            r.faces,
                            significant(r.area),
                            r.components,
                            r.boundary_vertices,
                            r.k,
                            r.bc.name(),
                            r.mass.name(),
                            r.laplacian.name(),
                            numbers(&r.eigenvalues, Some(r.area))
                        ));
                    }
                    // Said once, on stderr, as it happened.
                    Outcome::Failed(_) => {}
                }
            }
        }
    }
    Ok(out)
}

/// Quotes a CSV field when it needs it (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A computed point cloud's result: `boundary` of `points` points detected as boundary.
    fn cloud(points: usize, boundary: usize, bc: BoundaryCondition) -> Computed {
        Computed {
            spectrum: spectrum::Spectrum {
                eigenvalues: vec![0.93, 2.9, 2.95],
                recipe: Recipe {
                    bc,
                    laplacian: LaplacianKind::PointCloud,
                    ..Recipe::default()
                },
                vertices: points,
                faces: 0,
                area: 1.8,
                boundary_vertices: boundary,
                components: 1,
                solver: SolverStats::default(),
            },
            vectors: None,
            cleaning: CleanReport::default(),
            neighbors: Some(30),
            mollify: Some(1e-5),
            points: Some(CloudReport::default()),
            isolated_points: Some(0),
            holes: None,
        }
    }

    #[test]
    fn a_cloud_with_a_few_boundary_points_gets_a_note() {
        // A closed body's 6,890 vertices as a cloud, 23 of them detected as boundary.
        let notes = cloud(6890, 23, BoundaryCondition::Dirichlet).notes();
        assert_eq!(notes.len(), 1);
        let n = &notes[0];
        assert!(!n.warning, "a note");
        assert!(
            n.text.contains("23 of its 6890 points")
                && n.text.contains("λ1 = 0.9300000")
                && n.text.contains("--bc neumann"),
            "{}",
            n.text
        );
        // A partial view's rim (several √n points), or Neumann: nothing to say.
        assert!(cloud(6890, 300, BoundaryCondition::Dirichlet)
            .notes()
            .is_empty());
        assert!(cloud(6890, 23, BoundaryCondition::Neumann)
            .notes()
            .is_empty());
    }
}
