//! The template route in Rust against the same route in Python (`python -m
//! specunion_train.template_union --vectors`, which computes the template regions' spectra with the
//! binary from the template in f64; here the template is the model file's f32 copy).

use localize::{union_through_template, LocalizationModel};

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The rows under `key` of the committed vectors: eight `rows`; of the eight `closed` rows drawn,
/// those whose union by the embedded model is closed (`template_union --refresh-vectors` keeps
/// them when the model changes: 7 for the wide world's), at least six.
fn vector_rows(key: &str) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(include_str!("../models/template_union_vectors.json")).unwrap();
    let rows = v[key].as_array().unwrap().clone();
    assert!(rows.len() >= if key == "closed" { 6 } else { 8 });
    rows
}

#[test]
fn the_template_route_matches_python_on_test_rows() {
    let model = LocalizationModel::embedded().unwrap();
    let rows = vector_rows("rows");
    let mut worst = 0f64;
    for (r, row) in rows.iter().enumerate() {
        let (a, b) = (numbers(&row["a"]), numbers(&row["b"]));
        let u = union_through_template(&model, &[&a, &b], &["A", "B"]).unwrap();
        let scale = row["scale"].as_f64().unwrap();
        assert!(
            (u.scale / scale - 1.0).abs() < 1e-4,
            "row {r}: scale {} vs {scale}",
            u.scale
        );
        for (got, want) in u.eigenvalues.iter().zip(numbers(&row["template"])) {
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(u.eigenvalues.windows(2).all(|w| w[0] <= w[1]));
        assert!(u.covered_area_fraction > 0.0 && u.covered_area_fraction <= 1.0);
    }
    assert!(
        worst < 1e-4,
        "largest relative difference from Python {worst}"
    );
}

#[test]
fn an_empty_part_list_entry_is_an_error_not_a_panic() {
    let model = LocalizationModel::embedded().unwrap();
    let short = vec![1.0; 5];
    let good: Vec<f64> = (1..=20).map(|i| i as f64 * 3.0).collect();
    let err = union_through_template(&model, &[&good, &short], &["A", "B"]).unwrap_err();
    assert!(err.to_string().contains("B"), "{err}");
}

#[test]
fn the_hybrid_blend_matches_python_on_closed_unions() {
    let model = LocalizationModel::embedded().unwrap();
    let rows = vector_rows("closed");
    let mut worst = 0f64;
    for (r, row) in rows.iter().enumerate() {
        let (a, b) = (numbers(&row["a"]), numbers(&row["b"]));
        let placed = [
            localize::place_part(&model, &a, "A").unwrap(),
            localize::place_part(&model, &b, "B").unwrap(),
        ];
        let whole = localize::whole_of_placed(&model, &[&placed[0], &placed[1]]).unwrap();
        let scale = row["scale"].as_f64().unwrap();
        assert!((whole.scale / scale - 1.0).abs() < 1e-4, "row {r}");
        // The model's union as Python had it (onnxruntime), blended here.
        let blend = localize::blend_closed(&numbers(&row["model"]), &whole.eigenvalues);
        // λ1 of a closed surface is 0 up to rounding: compare from λ2.
        for (got, want) in whole.eigenvalues.iter().zip(numbers(&row["whole"])).skip(1) {
            worst = worst.max((got / want - 1.0).abs());
        }
        for (got, want) in blend.iter().zip(numbers(&row["hybrid"])).skip(1) {
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(blend[0].abs() < 1e-3 * blend[1], "row {r}: λ1 {}", blend[0]);
    }
    assert!(
        worst < 1e-4,
        "largest relative difference from Python {worst}"
    );
}
