//! `specunion._native`: the Rust side of the Python package. Thin: every function parses its
//! arguments, makes one call into the library crates with the GIL released, and turns the result
//! into NumPy arrays and plain dicts. The Python side (`specunion/__init__.py`) holds the
//! signatures, defaults, dtype conversions and docstrings.

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spectrum::{
    BoundaryCondition, CleanOptions, EigenOptions, LaplacianKind, MassKind, PointCloudOptions,
    Recipe, Source, SpectrumOptions, SpectrumRecord,
};

create_exception!(
    _native,
    SpecunionError,
    PyException,
    "A bad input or a failed computation; the message names the file (or label) and the problem."
);

/// The library's error as a Python exception, with its message (the context chain for anyhow's).
fn error(e: impl std::fmt::Display) -> PyErr {
    SpecunionError::new_err(e.to_string())
}

fn anyhow_error(e: anyhow::Error) -> PyErr {
    SpecunionError::new_err(format!("{e:#}"))
}

/// The options every spectrum call takes, as the Python side passes them (a dict with every key).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct Options {
    k: usize,
    bc: String,
    mass: String,
    laplacian: String,
    points: bool,
    neighbors: usize,
    mollify: f64,
    vectors: bool,
    tolerance: Option<f64>,
    seed: u64,
    verify: bool,
    weld: bool,
    weld_tolerance: f64,
    min_component: f64,
    fill_holes: f64,
    simplify: usize,
}

impl Options {
    fn spectrum_options(&self) -> PyResult<SpectrumOptions> {
        let bc = match self.bc.as_str() {
            "dirichlet" => BoundaryCondition::Dirichlet,
            "neumann" => BoundaryCondition::Neumann,
            other => {
                return Err(error(format!(
                    "bc must be 'dirichlet' or 'neumann', got {other:?}"
                )))
            }
        };
        let mass = match self.mass.as_str() {
            "lumped" => MassKind::Lumped,
            "consistent" => MassKind::Consistent,
            other => {
                return Err(error(format!(
                    "mass must be 'lumped' or 'consistent', got {other:?}"
                )))
            }
        };
        let laplacian = match self.laplacian.as_str() {
            "cotan" => LaplacianKind::Cotan,
            "tufted" => LaplacianKind::Tufted,
            other => {
                return Err(error(format!(
                "laplacian must be 'cotan' or 'tufted' (point clouds always get the point-cloud \
                     Laplacian), got {other:?}"
            )))
            }
        };
        if self.k == 0 {
            return Err(error("k must be at least 1"));
        }
        if !(0.0..1.0).contains(&self.mollify) {
            return Err(error(format!(
                "mollify must be in [0, 1), got {}",
                self.mollify
            )));
        }
        if let Some(t) = self.tolerance.filter(|t| !(*t > 0.0 && *t < 1e-2)) {
            return Err(error(format!("tolerance must be in (0, 0.01), got {t}")));
        }
        Ok(SpectrumOptions {
            recipe: Recipe {
                k: self.k,
                bc,
                mass,
                laplacian,
            },
            points: self.points,
            cloud: PointCloudOptions {
                neighbors: self.neighbors.max(2),
                mollify: self.mollify,
                ..PointCloudOptions::default()
            },
            clean: CleanOptions {
                weld: self.weld,
                weld_tolerance: self.weld_tolerance,
                min_component_fraction: self.min_component,
                fill_holes_below: self.fill_holes,
                simplify_to: self.simplify,
                ..CleanOptions::default()
            },
            eigen: EigenOptions {
                tolerance: self.tolerance,
                seed: self.seed,
                verify: self.verify,
                ..EigenOptions::default()
            },
            vectors: self.vectors,
        })
    }
}

/// (n, 3) float64 positions and optional (m, 3) int64 triangles as the library's arrays; refuses
/// other shapes and negative indices.
fn shape_arrays(
    positions: &PyReadonlyArray2<'_, f64>,
    triangles: Option<&PyReadonlyArray2<'_, i64>>,
) -> PyResult<(Vec<[f64; 3]>, Option<Vec<[usize; 3]>>)> {
    let v = positions.as_array();
    if v.ncols() != 3 {
        return Err(error(format!("V must be (n, 3), got {:?}", v.shape())));
    }
    let points: Vec<[f64; 3]> = v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let faces = match triangles {
        None => None,
        Some(f) => {
            let f = f.as_array();
            if f.ncols() != 3 {
                return Err(error(format!(
                    "F must be (m, 3) triangles, got {:?}",
                    f.shape()
                )));
            }
            let mut out = Vec::with_capacity(f.nrows());
            for (i, r) in f.rows().into_iter().enumerate() {
                let mut t = [0usize; 3];
                for (c, &x) in r.iter().enumerate() {
                    t[c] = usize::try_from(x)
                        .map_err(|_| error(format!("F[{i}] has a negative index {x}")))?;
                }
                out.push(t);
            }
            Some(out)
        }
    };
    Ok((points, faces))
}

/// (eigenvalues, vectors or None, report dict) of a computed spectrum called `label`.
fn computed_to_python(
    py: Python<'_>,
    label: &str,
    computed: spectrum::Computed,
    seconds: f64,
) -> PyResult<Py<PyAny>> {
    let record = SpectrumRecord::new(label.to_string(), &computed, seconds);
    let report = json_to_python(py, &serde_json::to_string(&record).map_err(error)?)?;
    let notes: Vec<String> = computed.notes().iter().map(|n| n.line(label)).collect();
    report.cast_bound::<PyDict>(py)?.set_item("notes", notes)?;
    let eigenvalues = computed.spectrum.eigenvalues.into_pyarray(py);
    let vectors = computed
        .vectors
        .map(|v| {
            let (n, k) = (v.nrows(), v.ncols());
            let rows: Vec<f64> = (0..n)
                .flat_map(|i| (0..k).map(move |j| (i, j)))
                .map(|(i, j)| v[(i, j)])
                .collect();
            Array2::from_shape_vec((n, k), rows).map(|a| a.into_pyarray(py))
        })
        .transpose()
        .map_err(error)?;
    Ok((eigenvalues, vectors, report)
        .into_pyobject(py)?
        .into_any()
        .unbind())
}

fn json_to_python(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// The spectrum of arrays: (eigenvalues, vectors, report).
#[pyfunction]
#[pyo3(signature = (positions, triangles, options, label))]
fn spectrum_arrays(
    py: Python<'_>,
    positions: PyReadonlyArray2<'_, f64>,
    triangles: Option<PyReadonlyArray2<'_, i64>>,
    options: Options,
    label: String,
) -> PyResult<Py<PyAny>> {
    let options = options.spectrum_options()?;
    let (points, faces) = shape_arrays(&positions, triangles.as_ref())?;
    let started = std::time::Instant::now();
    let computed = py
        .detach(|| spectrum::compute(&Source::arrays(&label, &points, faces.as_deref()), &options))
        .map_err(error)?;
    computed_to_python(py, &label, computed, started.elapsed().as_secs_f64())
}

/// The spectrum of each file, in parallel on `jobs` threads (None: all cores): a list of
/// (eigenvalues, vectors, report) or SpecunionError instances, in order.
#[pyfunction]
#[pyo3(signature = (paths, options, jobs))]
fn spectrum_files(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    options: Options,
    jobs: Option<usize>,
) -> PyResult<Py<PyList>> {
    let options = options.spectrum_options()?;
    let pool = pool(jobs)?;
    let results = py.detach(|| {
        pipeline::batch::each(
            &pool,
            &paths,
            |p| {
                let started = std::time::Instant::now();
                spectrum::compute(&Source::File(p), &options)
                    .map(|c| (c, started.elapsed().as_secs_f64()))
            },
            |_, _| {},
        )
    });
    let out = PyList::empty(py);
    for (path, result) in paths.iter().zip(results) {
        match result {
            Ok((c, seconds)) => out.append(computed_to_python(
                py,
                &path.display().to_string(),
                c,
                seconds,
            )?)?,
            Err(e) => out.append(error(e).into_value(py))?,
        }
    }
    Ok(out.unbind())
}

/// The spectra of many shapes given as arrays, in parallel on `jobs` threads: a list of
/// (eigenvalues, vectors, report) or SpecunionError instances, in order. Each shape is
/// (positions, triangles or None); shape i is labelled `shape i` in errors.
#[pyfunction]
#[pyo3(signature = (shapes, options, jobs))]
fn spectrum_batch(
    py: Python<'_>,
    shapes: Vec<(PyReadonlyArray2<'_, f64>, Option<PyReadonlyArray2<'_, i64>>)>,
    options: Options,
    jobs: Option<usize>,
) -> PyResult<Py<PyList>> {
    let options = options.spectrum_options()?;
    let arrays = shapes
        .iter()
        .map(|(v, f)| shape_arrays(v, f.as_ref()))
        .collect::<PyResult<Vec<_>>>()?;
    let labels: Vec<String> = (0..arrays.len()).map(|i| format!("shape {i}")).collect();
    let items: Vec<usize> = (0..arrays.len()).collect();
    let pool = pool(jobs)?;
    let results = py.detach(|| {
        pipeline::batch::each(
            &pool,
            &items,
            |&i| {
                let started = std::time::Instant::now();
                let (points, faces) = &arrays[i];
                spectrum::compute(
                    &Source::arrays(&labels[i], points, faces.as_deref()),
                    &options,
                )
                .map(|c| (c, started.elapsed().as_secs_f64()))
            },
            |_, _| {},
        )
    });
    let out = PyList::empty(py);
    for (label, result) in labels.iter().zip(results) {
        match result {
            Ok((c, seconds)) => out.append(computed_to_python(py, label, c, seconds)?)?,
            Err(e) => out.append(error(e).into_value(py))?,
        }
    }
    Ok(out.unbind())
}

fn pool(jobs: Option<usize>) -> PyResult<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(error)
}

/// A compressed sparse matrix as (data, indices, indptr): the CSC of a symmetric matrix is its
/// CSR.
fn csr(py: Python<'_>, m: &spectrum::sparse::Csc) -> PyResult<Py<PyAny>> {
    let data = m.val().to_vec().into_pyarray(py);
    let indices: Vec<i64> = m.row_idx().iter().map(|&i| i as i64).collect();
    let indptr: Vec<i64> = m.col_ptr().iter().map(|&i| i as i64).collect();
    Ok((data, indices.into_pyarray(py), indptr.into_pyarray(py))
        .into_pyobject(py)?
        .into_any()
        .unbind())
}

/// The operator of arrays (a file when `path` is given): (stiffness CSR parts, mass CSR parts, n,
/// rows' input vertices, report).
#[pyfunction]
#[pyo3(signature = (positions, triangles, path, options, label))]
fn laplacian_parts(
    py: Python<'_>,
    positions: Option<PyReadonlyArray2<'_, f64>>,
    triangles: Option<PyReadonlyArray2<'_, i64>>,
    path: Option<PathBuf>,
    options: Options,
    label: String,
) -> PyResult<Py<PyAny>> {
    let options = options.spectrum_options()?;
    let op = match (&path, positions) {
        (Some(p), _) => py.detach(|| spectrum::operator(&Source::File(p), &options)),
        (None, Some(v)) => {
            let (points, faces) = shape_arrays(&v, triangles.as_ref())?;
            py.detach(|| {
                spectrum::operator(&Source::arrays(&label, &points, faces.as_deref()), &options)
            })
        }
        (None, None) => return Err(error("give V (and F) or a path")),
    }
    .map_err(error)?;
    let l = &op.laplacian;
    let n = l.dim();
    let stiffness = csr(py, &l.stiffness)?;
    let mass = match &l.mass {
        spectrum::Mass::Consistent(m) => csr(py, m)?,
        spectrum::Mass::Lumped(d) => {
            let indices: Vec<i64> = (0..n as i64).collect();
            let indptr: Vec<i64> = (0..=n as i64).collect();
            (
                d.clone().into_pyarray(py),
                indices.into_pyarray(py),
                indptr.into_pyarray(py),
            )
                .into_pyobject(py)?
                .into_any()
                .unbind()
        }
    };
    // Each row's vertex of the input: the first input vertex that became it.
    let mut first = vec![-1i64; op.shape.vertices.max(l.vertex_count)];
    for i in (0..op.input.input_count()).rev() {
        if let Some(v) = op.input.get(i) {
            first[v] = i as i64;
        }
    }
    let rows: Vec<i64> = l.unknowns.iter().map(|&v| first[v]).collect();
    let recipe = serde_json::to_string(&op.recipe).map_err(error)?;
    Ok((
        stiffness,
        mass,
        n,
        rows.into_pyarray(py),
        json_to_python(py, &recipe)?,
    )
        .into_pyobject(py)?
        .into_any()
        .unbind())
}

/// A part for a union: eigenvalues (with the recipe as a dict, or the model's) or a file path.
fn parts_of(
    py: Python<'_>,
    parts: &Bound<'_, PyList>,
    recipe: &Recipe,
    options: &pipeline::PartOptions,
) -> PyResult<(Vec<union::TracedSpectrum>, Vec<pipeline::InputRecord>)> {
    let mut spectra = Vec::new();
    let mut records = Vec::new();
    for (i, item) in parts.iter().enumerate() {
        if let Ok(path) = item.extract::<PathBuf>() {
            let loaded = py
                .detach(|| pipeline::parts::load_each(&path, recipe, options))
                .map_err(anyhow_error)?;
            for (s, r) in loaded {
                spectra.push(s);
                records.push(r);
            }
            continue;
        }
        let eigenvalues: Vec<f64> = item.extract().map_err(|_| {
            error(format!(
                "part {i}: give eigenvalues (a sequence of floats) or a path to a mesh or spectrum JSON"
            ))
        })?;
        let label = format!("part {i}");
        let mut part_recipe = *recipe;
        part_recipe.k = eigenvalues.len();
        records.push(pipeline::InputRecord {
            path: label.clone(),
            source: "array",
            vertices: None,
            faces: None,
            area: None,
            eigenvalues: eigenvalues.clone(),
        });
        spectra.push(union::TracedSpectrum::new(eigenvalues, part_recipe, label));
    }
    Ok((spectra, records))
}

/// The union model a call asks for.
fn model(model: Option<PathBuf>, route: &str, engine: &str) -> PyResult<union::UnionModel> {
    let route = match route {
        "gate" => pipeline::Route::Gate,
        "general" => pipeline::Route::General,
        "whole-body" => pipeline::Route::WholeBody,
        other => {
            return Err(error(format!(
                "route must be 'gate', 'general' or 'whole-body', got {other:?}"
            )))
        }
    };
    let engine = match engine {
        "native" => union::Engine::Native,
        "tract" => union::Engine::Tract,
        other => {
            return Err(error(format!(
                "engine must be 'native' or 'tract', got {other:?}"
            )))
        }
    };
    let choice = pipeline::ModelChoice {
        model,
        route: Some(route),
        whole_body_model: None,
        engine,
    };
    pipeline::models::model(&choice, route).map_err(anyhow_error)
}

/// A union (or a chain's) as a dict: eigenvalues, the model that gave it, its interval, the
/// parts' records and, for a chain, every step's eigenvalues.
fn union_to_python(
    py: Python<'_>,
    u: &union::TracedSpectrum,
    model: &union::UnionModel,
    records: &[pipeline::InputRecord],
    steps: &[union::TracedSpectrum],
    order: &[usize],
) -> PyResult<Py<PyAny>> {
    let info = pipeline::method::model_of(u, model);
    let mut value = serde_json::json!({
        "label": u.label(),
        "model": info,
        "inputs": records,
        "order": order,
        "steps": steps.iter().map(|s| &s.eigenvalues).collect::<Vec<_>>(),
    });
    if let Some(x) = &u.interval {
        value["interval"] = serde_json::to_value(x.record(&u.eigenvalues)).map_err(error)?;
    }
    let out = json_to_python(py, &value.to_string())?;
    out.cast_bound::<PyDict>(py)?
        .set_item("eigenvalues", u.eigenvalues.clone().into_pyarray(py))?;
    Ok(out)
}

/// The union of `parts` folded left (two parts: their union), by the model `route` picks.
#[pyfunction]
#[pyo3(signature = (parts, route, model_path, engine, order, options))]
fn chain(
    py: Python<'_>,
    parts: Bound<'_, PyList>,
    route: String,
    model_path: Option<PathBuf>,
    engine: String,
    order: String,
    options: Options,
) -> PyResult<Py<PyAny>> {
    let m = model(model_path, &route, &engine)?;
    let recipe = m.contract().recipe;
    let opts = part_options(&options)?;
    let (spectra, records) = parts_of(py, &parts, &recipe, &opts)?;
    if spectra.len() < 2 {
        return Err(error(format!(
            "a union takes two or more parts, got {}",
            spectra.len()
        )));
    }
    let order = match order.as_str() {
        "given" => union::Order::Given,
        "area" => union::Order::Area,
        other => {
            return Err(error(format!(
                "order must be 'given' or 'area', got {other:?}"
            )))
        }
    };
    let spectra: Vec<union::TracedSpectrum> = spectra.into_iter().map(|s| m.conform(s)).collect();
    let c = py
        .detach(|| union::chain(&m, &spectra, order))
        .map_err(error)?;
    union_to_python(py, &c.union, &m, &records, &c.steps, &c.order)
}

/// The cleaning options of a spectrum call, for parts read from files.
fn part_options(options: &Options) -> PyResult<pipeline::PartOptions> {
    let o = options.spectrum_options()?;
    Ok(pipeline::PartOptions {
        clean: o.clean,
        eigen: o.eigen,
        say: None,
    })
}

/// The mask of `parts` (their union's, for several) on the template body.
#[pyfunction]
#[pyo3(signature = (parts, engine, options))]
fn localize_parts(
    py: Python<'_>,
    parts: Bound<'_, PyList>,
    engine: String,
    options: Options,
) -> PyResult<Py<PyAny>> {
    let template = ::localize::LocalizationModel::embedded().map_err(error)?;
    let recipe = template.info().recipe;
    let opts = part_options(&options)?;
    let (spectra, _) = parts_of(py, &parts, &recipe, &opts)?;
    let spectra: Vec<union::TracedSpectrum> = spectra
        .into_iter()
        .map(|s| s.leading(&recipe).unwrap_or(s))
        .collect();
    let query = match spectra.len() {
        0 => return Err(error("localize takes one or more parts")),
        1 => spectra[0].clone(),
        _ => {
            let m = model(None, "general", &engine)?;
            py.detach(|| union::chain(&m, &spectra, union::Order::Given))
                .map_err(error)?
                .union
        }
    };
    let loc = py
        .detach(|| template.localize(&query.eigenvalues, &query.label()))
        .map_err(error)?;
    let t = template.template();
    let out = PyDict::new(py);
    let probabilities: Vec<f64> = loc.probabilities.iter().map(|&p| p as f64).collect();
    out.set_item("probabilities", probabilities.into_pyarray(py))?;
    out.set_item("confidence", loc.confidence)?;
    out.set_item("covered_area_fraction", loc.covered_area_fraction)?;
    let vertices: Vec<f64> = t.vertices.iter().flatten().map(|&x| x as f64).collect();
    out.set_item(
        "template_vertices",
        Array2::from_shape_vec((t.vertices.len(), 3), vertices)
            .map_err(error)?
            .into_pyarray(py),
    )?;
    let faces: Vec<i64> = t.faces.iter().flatten().map(|&i| i as i64).collect();
    out.set_item(
        "template_faces",
        Array2::from_shape_vec((t.faces.len(), 3), faces)
            .map_err(error)?
            .into_pyarray(py),
    )?;
    out.set_item("eigenvalues", query.eigenvalues.clone().into_pyarray(py))?;
    Ok(out.into_any().unbind())
}

/// A shape index (one SQLite file of complete shapes' spectra).
#[pyclass(unsendable)]
struct Index {
    index: retrieve::ShapeIndex,
    path: PathBuf,
}

#[pymethods]
impl Index {
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let index = retrieve::ShapeIndex::create(&path).map_err(error)?;
        Ok(Self { index, path })
    }

    /// Adds each file's spectrum (computed by `options`); returns one (id, status) per file, where
    /// status is 'added', 'replaced' or 'exists'; a failed file raises after the others are in.
    #[pyo3(signature = (paths, label, options, jobs))]
    fn add(
        &mut self,
        py: Python<'_>,
        paths: Vec<PathBuf>,
        label: Option<String>,
        options: Options,
        jobs: Option<usize>,
    ) -> PyResult<Vec<(i64, String)>> {
        let options = options.spectrum_options()?;
        let pool = pool(jobs)?;
        let computed = py.detach(|| {
            pipeline::batch::each(
                &pool,
                &paths,
                |p| -> anyhow::Result<(String, String, spectrum::Spectrum)> {
                    let bytes = std::fs::read(p)
                        .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", p.display()))?;
                    let hash = retrieve::content_identity(&bytes, &options.clean);
                    let path = std::fs::canonicalize(p)?.display().to_string();
                    Ok((
                        path,
                        hash,
                        spectrum::compute(&Source::File(p), &options)?.spectrum,
                    ))
                },
                |_, _| {},
            )
        });
        let mut out = Vec::new();
        let mut failures = Vec::new();
        for result in computed {
            let (path, hash, s) = match result {
                Ok(x) => x,
                Err(e) => {
                    failures.push(format!("{e:#}"));
                    continue;
                }
            };
            let data =
                retrieve::ShapeData::of_spectrum(s, path, label.clone(), hash, options.clean.weld);
            match self.index.add(&data) {
                Ok(retrieve::Added::New { id }) => out.push((id, "added".into())),
                Ok(retrieve::Added::Replaced { id, .. }) => out.push((id, "replaced".into())),
                Ok(retrieve::Added::Exists { id, .. }) => out.push((id, "exists".into())),
                Err(e) => failures.push(e.to_string()),
            }
        }
        if !out.is_empty() {
            self.index
                .refresh_packs(&retrieve::PackKey::defaults(&options.recipe))
                .map_err(error)?;
        }
        if !failures.is_empty() {
            return Err(error(format!(
                "{} of {} files failed (the others are in {}): {}",
                failures.len(),
                paths.len(),
                self.path.display(),
                failures.join("; ")
            )));
        }
        Ok(out)
    }

    /// The nearest shapes to one part, or to the completion of several.
    #[pyo3(signature = (parts, top, signature, weighted, options))]
    fn query(
        &mut self,
        py: Python<'_>,
        parts: Bound<'_, PyList>,
        top: usize,
        signature: String,
        weighted: bool,
        options: Options,
    ) -> PyResult<Py<PyAny>> {
        let (sig, auto) = match signature.as_str() {
            "auto" => (retrieve::Signature::Relative, true),
            "relative" => (retrieve::Signature::Relative, false),
            "log" => (retrieve::Signature::Log, false),
            "area" => (retrieve::Signature::Area, false),
            "raw" => (retrieve::Signature::Raw, false),
            other => return Err(error(format!("unknown signature {other:?}"))),
        };
        let several = parts.len() > 1;
        let m = several
            .then(|| model(None, "whole-body", "native"))
            .transpose()?;
        let recipe = match &m {
            Some(m) => m.contract().recipe,
            None => pipeline::query::single_recipe(None),
        };
        let opts = part_options(&options)?;
        let (spectra, records) = parts_of(py, &parts, &recipe, &opts)?;
        let ask = pipeline::query::Ask {
            wanted: None,
            signature: sig,
            auto,
            top,
            weighted,
        };
        let answer = pipeline::query::answer(&mut self.index, m.as_ref(), &spectra, &records, &ask)
            .map_err(anyhow_error)?;
        let value = serde_json::json!({
            "query": answer.query.label(),
            "eigenvalues": answer.query.eigenvalues,
            "signature": answer.found.signature,
            "compared": answer.compared,
            "searched": answer.found.searched,
            "weighted": answer.weighted,
            "matches": answer.found.matches,
            "notes": answer.notes,
        });
        json_to_python(py, &value.to_string())
    }

    /// Removes rows by id, path, or every path under a directory; returns the removed (id, path).
    fn remove(&mut self, targets: Vec<String>) -> PyResult<Vec<(i64, String)>> {
        let mut removed = Vec::new();
        for t in &targets {
            let target = match t.parse::<i64>() {
                Ok(id) => retrieve::Target::Id(id),
                Err(_) => retrieve::Target::Path(t),
            };
            removed.extend(self.index.remove(target).map_err(error)?);
        }
        Ok(removed)
    }

    /// Number of shapes held.
    fn __len__(&self) -> PyResult<usize> {
        self.index.len().map_err(error)
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SpecunionError", m.py().get_type::<SpecunionError>())?;
    m.add_function(wrap_pyfunction!(spectrum_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(spectrum_files, m)?)?;
    m.add_function(wrap_pyfunction!(spectrum_batch, m)?)?;
    m.add_function(wrap_pyfunction!(laplacian_parts, m)?)?;
    m.add_function(wrap_pyfunction!(chain, m)?)?;
    m.add_function(wrap_pyfunction!(localize_parts, m)?)?;
    m.add_class::<Index>()?;
    Ok(())
}
