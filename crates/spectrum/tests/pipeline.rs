//! The one entry point from a shape to its spectrum ([`spectrum::compute`]): files and arrays give
//! the same numbers, eigenvectors come back in the input's vertex order whatever cleaning did, and
//! the spectrum record reads back what it wrote.

use std::path::{Path, PathBuf};

use spectrum::{
    compute, io, CleanOptions, LaplacianKind, Recipe, Source, SpectrumOptions, SpectrumRecord,
};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

fn with_vectors(recipe: Recipe) -> SpectrumOptions {
    SpectrumOptions {
        recipe,
        vectors: true,
        ..SpectrumOptions::default()
    }
}

#[test]
fn a_file_and_its_arrays_give_the_same_spectrum_bitwise() {
    let path = data("peer/hemisphere.off");
    let soup = io::read_path(&path).unwrap();
    let triangles: Vec<[usize; 3]> = (0..soup.polygon_count())
        .map(|f| <[usize; 3]>::try_from(soup.polygon(f)).expect("a triangle mesh"))
        .collect();
    let options = SpectrumOptions::default();
    let file = compute(&Source::File(&path), &options).unwrap();
    let arrays = compute(
        &Source::arrays("shape", &soup.positions, Some(&triangles)),
        &options,
    )
    .unwrap();
    assert_eq!(file.spectrum, arrays.spectrum);
    // The same points as a cloud: another operator, recorded as such.
    let cloud = compute(&Source::arrays("shape", &soup.positions, None), &options).unwrap();
    assert_eq!(cloud.spectrum.recipe.laplacian, LaplacianKind::PointCloud);
    assert_ne!(cloud.spectrum.eigenvalues, file.spectrum.eigenvalues);
}

#[test]
fn eigenvectors_follow_the_files_vertices_through_welding() {
    // Binary STL stores three corners per facet: 1,440 corners welded into 257 vertices.
    let path = data("formats/shape_binary.stl");
    let soup = io::read_path(&path).unwrap();
    let stl = compute(&Source::File(&path), &with_vectors(Recipe::default())).unwrap();
    let v = stl.vectors.as_ref().unwrap();
    assert_eq!(v.nrows(), soup.positions.len());
    assert!(stl.spectrum.vertices < soup.positions.len());
    // Corners at one position are one vertex: identical rows.
    for i in 0..soup.positions.len() {
        let twin = (0..i).find(|&j| soup.positions[j] == soup.positions[i]);
        if let Some(j) = twin {
            for c in 0..v.ncols() {
                assert_eq!(v[(i, c)], v[(j, c)], "corner {i} and {j}, column {c}");
            }
        }
    }
    // The OBJ of the same shape (its vertices once each, in f64 where the STL has f32): the same
    // eigenfunctions at the same positions, up to sign, for the simple eigenvalues.
    let obj_path = data("formats/shape.obj");
    let obj_soup = io::read_path(&obj_path).unwrap();
    let obj = compute(&Source::File(&obj_path), &with_vectors(Recipe::default())).unwrap();
    let w = obj.vectors.as_ref().unwrap();
    let ev = &obj.spectrum.eigenvalues;
    let row_of = |p: &[f64; 3]| {
        let near = |q: &[f64; 3]| (0..3).all(|i| (p[i] - q[i]).abs() < 1e-6);
        obj_soup.positions.iter().position(near).unwrap()
    };
    for c in 0..ev.len().min(6) {
        let simple = (c == 0 || ev[c] - ev[c - 1] > 1e-6 * ev[c])
            && (c + 1 == ev.len() || ev[c + 1] - ev[c] > 1e-6 * ev[c]);
        if !simple {
            continue;
        }
        let (mut same, mut flipped) = (0.0f64, 0.0f64);
        for (i, p) in soup.positions.iter().enumerate() {
            let r = row_of(p);
            same = same.max((v[(i, c)] - w[(r, c)]).abs());
            flipped = flipped.max((v[(i, c)] + w[(r, c)]).abs());
        }
        // f32 positions and the solver's eigenvector tolerance (1e-8) leave ~1e-4 of values ~1.5.
        assert!(same.min(flipped) < 1e-3, "column {c}: {same} / {flipped}");
    }
}

#[test]
fn decimation_and_boundary_rows_are_zero_and_the_rest_are_the_meshs() {
    let path = data("peer/disk.off");
    let soup = io::read_path(&path).unwrap();
    let options = SpectrumOptions {
        clean: CleanOptions {
            simplify_to: 400,
            ..CleanOptions::default()
        },
        ..with_vectors(Recipe::default())
    };
    let c = compute(&Source::File(&path), &options).unwrap();
    let v = c.vectors.as_ref().unwrap();
    assert_eq!(
        v.nrows(),
        soup.positions.len(),
        "one row per vertex of the file"
    );
    assert!(c.report.cleaning.simplified_vertices > 0);
    let nonzero = (0..v.nrows())
        .filter(|&i| (0..v.ncols()).any(|j| v[(i, j)] != 0.0))
        .count();
    // The kept interior vertices carry values; boundary and decimated ones are 0.
    assert_eq!(
        nonzero,
        c.spectrum.vertices - c.spectrum.boundary_vertices,
        "{nonzero} rows with values"
    );
}

#[test]
fn the_spectrum_record_reads_back_what_it_wrote() {
    let path = data("peer/hemisphere.off");
    let computed = compute(&Source::File(&path), &SpectrumOptions::default()).unwrap();
    let record = SpectrumRecord::new(path.display().to_string(), &computed, 0.25);
    let text = serde_json::to_string(&record).unwrap();
    let back: SpectrumRecord = serde_json::from_str(&text).unwrap();
    assert_eq!(back, record);
    assert_eq!(back.recipe(), computed.spectrum.recipe);
    // A minimal hand-written record: the four fields a spectrum needs.
    let minimal: SpectrumRecord = serde_json::from_str(
        r#"{"k": 3, "bc": "dirichlet", "mass": "lumped", "eigenvalues": [1.0, 2.0, 3.0]}"#,
    )
    .unwrap();
    assert_eq!(minimal.recipe().laplacian, LaplacianKind::Cotan);
    assert_eq!(minimal.vertices, None);
    assert!(serde_json::from_str::<SpectrumRecord>(r#"{"k": 3, "eigenvalues": []}"#).is_err());
}
