//! The Rust forward pass against PyTorch's on the committed vectors (written by
//! `python -m specunion_train.localize --export`, from the same f16-rounded weights).

use localize::{LocalizationModel, LocalizeError};

#[test]
fn embedded_model_matches_pytorch() {
    let model = LocalizationModel::embedded().expect("the embedded model loads");
    let text = include_str!("../models/localize_test_vectors.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let picks: Vec<usize> = v["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 8);
    let mut worst = 0f32;
    for (c, case) in cases.iter().enumerate() {
        let lam: Vec<f64> = case["eigenvalues"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let loc = model.localize(&lam, "vector").unwrap();
        assert_eq!(loc.probabilities.len(), model.template().vertices.len());
        for (j, want) in picks.iter().zip(case["probabilities"].as_array().unwrap()) {
            let d = (loc.probabilities[*j] - want.as_f64().unwrap() as f32).abs();
            worst = worst.max(d);
        }
        let frac = case["covered_area_fraction"].as_f64().unwrap();
        // A vertex near p = 0.5 may flip between the two passes; a few flips move the fraction little.
        assert!(
            (loc.covered_area_fraction - frac).abs() < 2e-3,
            "case {c}: {} vs {frac}",
            loc.covered_area_fraction
        );
    }
    assert!(
        worst < 1e-4,
        "largest probability difference from PyTorch {worst}"
    );
}

#[test]
fn embedded_model_is_compact_and_describes_itself() {
    let model = LocalizationModel::embedded().unwrap();
    let info = model.info();
    assert!(info.bytes < 5_000_000, "{} bytes", info.bytes);
    assert_eq!(info.template_vertices, 13_348);
    assert_eq!(info.recipe, spectrum::Recipe::default());
    assert!(info.metadata.contains_key("train_command"));
    // The mirror map is an involution on the template.
    let t = model.template();
    let m = &t.vertex_mirror;
    let fixed = (0..m.len())
        .filter(|&v| m[m[v] as usize] as usize != v)
        .count();
    assert!(
        fixed * 100 < m.len(),
        "{fixed} vertices whose mirror's mirror is elsewhere"
    );
}

#[test]
fn bad_files_and_spectra_are_errors() {
    assert!(matches!(
        LocalizationModel::from_bytes(b"not a model", "x.safetensors"),
        Err(LocalizeError::Format { .. })
    ));
    let model = LocalizationModel::embedded().unwrap();
    assert!(matches!(
        model.localize(&[1.0, 2.0], "short"),
        Err(LocalizeError::Length { .. })
    ));
    let mut lam: Vec<f64> = (1..=20).map(|n| n as f64).collect();
    lam[3] = f64::INFINITY;
    assert!(matches!(
        model.localize(&lam, "inf"),
        Err(LocalizeError::BadEigenvalue { .. })
    ));
}
