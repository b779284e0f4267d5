//! Discrete spectra against LaPy 1.7's FEM matrices solved densely by scipy (`eigh`), stored in
//! `tests/data/peer/lapy_vectors.json` by `tests/peers/make_lapy_vectors.py`: the same matrices must
//! give the same eigenvalues to 1e-8 relative, for both masses and both boundary conditions.

use std::path::PathBuf;

use spectrum::{
    compute_spectrum, load_mesh, BoundaryCondition, CleanOptions, EigenOptions, MassKind, Recipe,
};

fn peer_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/peer")
}

#[test]
fn lapy_spectra_agree_to_1e8() {
    let text = std::fs::read_to_string(peer_dir().join("lapy_vectors.json")).unwrap();
    let vectors: serde_json::Value = serde_json::from_str(&text).unwrap();
    let meshes = vectors["meshes"].as_array().unwrap();
    assert!(meshes.len() >= 5);
    let mut compared = 0;
    for entry in meshes {
        let file = entry["file"].as_str().unwrap();
        let (mesh, _) = load_mesh(&peer_dir().join(file), &CleanOptions::default()).unwrap();
        assert_eq!(
            mesh.vertex_count() as u64,
            entry["vertices"].as_u64().unwrap(),
            "{file}"
        );
        assert_eq!(
            mesh.face_count() as u64,
            entry["faces"].as_u64().unwrap(),
            "{file}"
        );
        assert!(
            (mesh.area() / entry["area"].as_f64().unwrap() - 1.0).abs() < 1e-12,
            "{file}"
        );
        for (key, expected) in entry["spectra"].as_object().unwrap() {
            let (bc, mass) = key.split_once('/').unwrap();
            let recipe = Recipe {
                k: expected.as_array().unwrap().len(),
                bc: if bc == "dirichlet" {
                    BoundaryCondition::Dirichlet
                } else {
                    BoundaryCondition::Neumann
                },
                mass: if mass == "lumped" {
                    MassKind::Lumped
                } else {
                    MassKind::Consistent
                },
                ..Default::default()
            };
            let (spectrum, _) =
                compute_spectrum(&mesh, &recipe, &EigenOptions::default(), false).unwrap();
            assert_eq!(
                spectrum.boundary_vertices as u64,
                entry["boundary_vertices"].as_u64().unwrap()
            );
            for (i, (got, want)) in spectrum
                .eigenvalues
                .iter()
                .zip(expected.as_array().unwrap())
                .enumerate()
            {
                let want = want.as_f64().unwrap();
                let error = (got - want).abs() / want.abs().max(1.0);
                assert!(
                    error < 1e-8,
                    "{file} {key} λ{}: {got} vs LaPy {want} (error {error:.1e})",
                    i + 1
                );
            }
            assert_eq!(spectrum.eigenvalues.len(), recipe.k, "{file} {key}");
            compared += 1;
        }
    }
    assert!(compared >= 20, "compared {compared} spectra");
}
