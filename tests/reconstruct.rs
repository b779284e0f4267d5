//! End-to-end tests of `specunion reconstruct`: the real binary on the bundled example (two
//! depth-camera views of a body no model trained on, and that body in the rest pose). They test the
//! contract; accuracy is in python_train/RESULTS_reconstruct.md.

mod common;

use common::{fails_with, json, numbers, ok, repo, scratch, specunion, stderr};

fn example(name: &str) -> String {
    repo()
        .join("examples/reconstruct")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn a_complete_body_comes_back_with_its_spectrum_and_size() {
    let dir = scratch("reconstruct-one");
    let body = dir.join("body.ply");
    let truth = example("truth_rest.ply");
    let out = specunion(&[
        "reconstruct",
        &truth,
        "-o",
        body.to_str().unwrap(),
        "--format",
        "json",
    ]);
    let r = json(ok(&out));
    assert_eq!(r["source"], "input");
    let (target, achieved) = (numbers(&r["target"]), numbers(&r["eigenvalues"]));
    assert_eq!((target.len(), achieved.len()), (20, 20));
    let (misfit, start) = (
        r["misfit"].as_f64().unwrap(),
        r["start_misfit"].as_f64().unwrap(),
    );
    assert!(misfit < start && misfit < 0.01, "{start} → {misfit}");
    let residual = numbers(&r["residual"]);
    assert!((residual[5] - (achieved[5] - target[5]) / target[5]).abs() < 1e-12);
    // The written body is the template's connectivity, and its own spectrum is what was reported.
    let again = json(ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        body.to_str().unwrap(),
    ])));
    assert_eq!(again["vertices"], 13348);
    for (x, y) in numbers(&again["eigenvalues"]).iter().zip(&achieved).skip(1) {
        assert!(
            (x - y).abs() < 1e-4 * y,
            "{x} vs {y} (f32 positions in the file)"
        );
    }
    // The true body's height (z extent) and area, against the reconstruction's.
    let truth_spectrum = json(ok(&specunion(&["spectrum", "--format", "json", &truth])));
    let area = truth_spectrum["area"].as_f64().unwrap();
    assert!((r["area"].as_f64().unwrap() - area).abs() < 0.05 * area);
    // Overwriting needs --force; refinement can be skipped.
    fails_with(
        &specunion(&["reconstruct", &truth, "-o", body.to_str().unwrap()]),
        "exists",
    );
    let plain = json(ok(&specunion(&[
        "reconstruct",
        &truth,
        "--no-refine",
        "--format",
        "json",
    ])));
    assert_eq!(plain["iterations"], 0);
    assert_eq!(plain["code"], plain["start_code"]);
    assert_eq!(plain["start_code"], r["start_code"]);
}

#[test]
fn parts_are_completed_first_and_every_format_is_written() {
    let dir = scratch("reconstruct-parts");
    let (front, back) = (example("front.ply"), example("back.ply"));
    for ext in ["ply", "obj", "glb"] {
        let body = dir.join(format!("body.{ext}"));
        let out = specunion(&[
            "reconstruct",
            &front,
            &back,
            "-q",
            "--iterations",
            "2",
            "-o",
            body.to_str().unwrap(),
            "--format",
            "json",
        ]);
        let r = json(ok(&out));
        assert_eq!(r["source"], "completion");
        assert_eq!(r["union_model"]["unions"], "whole-body");
        assert!(r["target_interval"]["lower"].is_array());
        assert!(r["iterations"].as_u64().unwrap() <= 2);
        let read = json(ok(&specunion(&[
            "spectrum",
            "--format",
            "json",
            body.to_str().unwrap(),
        ])));
        assert_eq!(read["vertices"], 13348, "{ext}");
    }
    let text =
        String::from_utf8_lossy(&ok(&specunion(&["reconstruct", "-q", &front, &back])).stdout)
            .into_owned();
    assert!(
        text.contains("m tall") && text.contains("completion model"),
        "{text}"
    );
}

#[test]
fn bad_requests_are_refused_clearly() {
    let truth = example("truth_rest.ply");
    let bad = specunion(&["reconstruct", &truth, "-o", "body.stl"]);
    assert_eq!(bad.status.code(), Some(2));
    fails_with(&bad, ".ply, .obj or .glb");
    let prior = specunion(&["reconstruct", &truth, "--prior", "-1"]);
    assert_eq!(prior.status.code(), Some(2));
    let dir = scratch("reconstruct-bad");
    let short = dir.join("short.json");
    std::fs::write(
        &short,
        r#"{"k": 5, "bc": "dirichlet", "mass": "lumped", "eigenvalues": [0, 1, 2, 3, 4]}"#,
    )
    .unwrap();
    let out = specunion(&["reconstruct", short.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("short.json") && stderr(&out).contains("k = 5"),
        "{}",
        stderr(&out)
    );
    let missing = specunion(&["reconstruct", "nowhere.ply"]);
    assert_eq!(missing.status.code(), Some(1));
    fails_with(&missing, "nowhere.ply");
}

#[test]
fn a_spectrum_no_body_has_is_warned_about() {
    let disk = repo()
        .join("tests/data/peer/disk.off")
        .display()
        .to_string();
    let out = specunion(&["reconstruct", &disk]);
    assert!(
        stderr(ok(&out)).contains("the body is a guess"),
        "{}",
        stderr(&out)
    );
    let body = specunion(&["reconstruct", &example("truth_rest.ply")]);
    assert!(!stderr(ok(&body)).contains("guess"), "{}", stderr(&body));
}
