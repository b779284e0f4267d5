//! End-to-end tests of `specunion union` and `specunion chain`: the real binary on real meshes,
//! with the embedded model. They test the contract, not accuracy (python_train/RESULTS.md does).

mod common;

use std::path::Path;
use std::process::Output;

use common::{eigenvalues, fails_with, json, numbers, ok, repo, scratch, specunion, stderr};
use serde_json::Value;

fn mesh(name: &str) -> String {
    repo()
        .join("tests/data/peer")
        .join(name)
        .display()
        .to_string()
}

/// A part of `examples/localize` (a region of an anny body, metres).
fn example_part(name: &str) -> String {
    repo()
        .join("examples/localize")
        .join(name)
        .display()
        .to_string()
}

/// An OFF file with every coordinate multiplied by `s`.
fn scaled_off(src: &str, s: f64, dst: &Path) {
    let text = std::fs::read_to_string(src).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header = lines.next().unwrap();
    let counts = lines.next().unwrap();
    let nv: usize = counts.split_whitespace().next().unwrap().parse().unwrap();
    let mut out = format!("{header}\n{counts}\n");
    for _ in 0..nv {
        let xyz: Vec<String> = lines
            .next()
            .unwrap()
            .split_whitespace()
            .map(|x| format!("{:e}", x.parse::<f64>().unwrap() * s))
            .collect();
        out.push_str(&xyz.join(" "));
        out.push('\n');
    }
    for l in lines {
        out.push_str(l);
        out.push('\n');
    }
    std::fs::write(dst, out).unwrap();
}

#[test]
fn union_of_two_meshes_is_commutative_and_ascending() {
    let (a, b) = (mesh("bumpy_cap.off"), mesh("hemisphere.off"));
    let ab = specunion(&["union", "--format", "json", &a, &b]);
    let ba = specunion(&["union", "--format", "json", &b, &a]);
    let (ab, ba) = (json(&ab), json(&ba));
    assert_eq!(
        eigenvalues(&ab),
        eigenvalues(&ba),
        "U(A, B) != U(B, A) bitwise"
    );
    let l = eigenvalues(&ab);
    assert_eq!(l.len(), 20);
    assert!(l.windows(2).all(|w| w[0] <= w[1]), "{l:?}");
    assert_eq!(ab["inputs"][0]["path"], a.as_str());
    assert_eq!(ab["inputs"][0]["source"], "mesh");
    assert_eq!(ab["model"]["source"], "embedded");
    assert!(ab["model"]["placeholder"].is_null(), "{}", ab["model"]);
    let text = specunion(&["union", &a, &b]);
    let stdout = String::from_utf8_lossy(&ok(&text).stdout).into_owned();
    assert!(
        !stdout.contains("PLACEHOLDER") && stdout.contains("λ (k = 20"),
        "{stdout}"
    );
    assert!(!String::from_utf8_lossy(&text.stderr).contains("placeholder"));
}

#[test]
fn both_engines_give_the_same_union() {
    let (a, b) = (mesh("bumpy_cap.off"), mesh("hemisphere.off"));
    let native = json(&specunion(&["union", "--format", "json", &a, &b]));
    let tract = json(&specunion(&[
        "union", "--format", "json", "--engine", "tract", &a, &b,
    ]));
    assert_eq!(native["model"]["engine"], "native");
    assert_eq!(tract["model"]["engine"], "tract");
    for (x, y) in eigenvalues(&native).iter().zip(&eigenvalues(&tract)) {
        assert!((x - y).abs() <= 1e-5 * y.abs().max(1.0), "{x} vs {y}");
    }
    let bad = specunion(&["union", "--engine", "onnx", &a, &b]);
    assert!(!bad.status.success());
}

#[test]
fn meshes_scaled_by_1000_divide_the_union_by_a_million() {
    let dir = scratch("scale");
    let (a, b) = (mesh("bumpy_cap.off"), mesh("disk.off"));
    let (sa, sb) = (dir.join("a_mm.off"), dir.join("b_mm.off"));
    scaled_off(&a, 1000.0, &sa);
    scaled_off(&b, 1000.0, &sb);
    let u = eigenvalues(&json(&specunion(&["union", "--format", "json", &a, &b])));
    let us = eigenvalues(&json(&specunion(&[
        "union",
        "--format",
        "json",
        sa.to_str().unwrap(),
        sb.to_str().unwrap(),
    ])));
    for (x, y) in u.iter().zip(&us) {
        assert!((x / 1e6 - y).abs() <= 1e-5 * y.abs(), "{x} / 1e6 vs {y}");
    }
}

#[test]
fn spectrum_json_inputs_match_meshes_and_other_recipes_are_refused() {
    let dir = scratch("json");
    let (a, b) = (mesh("bumpy_cap.off"), mesh("hemisphere.off"));
    let ja = dir.join("a.json");
    ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        "-o",
        ja.to_str().unwrap(),
        &a,
    ]));
    let from_mesh = eigenvalues(&json(&specunion(&["union", "--format", "json", &a, &b])));
    let mixed = json(&specunion(&[
        "union",
        "--format",
        "json",
        ja.to_str().unwrap(),
        &b,
    ]));
    assert_eq!(eigenvalues(&mixed), from_mesh);
    assert_eq!(mixed["inputs"][0]["source"], "spectrum-json");

    // Issue 34: a spectrum of more eigenvalues is taken by its first 20 (what a k = 20 solve
    // gives); one of fewer is refused, naming the flag.
    let k30 = dir.join("k30.json");
    ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        "-k",
        "30",
        "-o",
        k30.to_str().unwrap(),
        &a,
    ]));
    let longer = json(ok(&specunion(&[
        "union",
        "--format",
        "json",
        k30.to_str().unwrap(),
        &b,
    ])));
    assert!(
        eigenvalues(&longer)
            .iter()
            .zip(&from_mesh)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs()),
        "{longer}"
    );
    let k10 = dir.join("k10.json");
    ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        "-k",
        "10",
        "-o",
        k10.to_str().unwrap(),
        &a,
    ]));
    let refused = specunion(&["union", k10.to_str().unwrap(), &b]);
    assert!(!refused.status.success());
    let message = stderr(&refused);
    assert!(
        message.contains("k = 10") && message.contains("-k 20"),
        "{message}"
    );

    let consistent = dir.join("consistent.json");
    ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        "--mass",
        "consistent",
        "-o",
        consistent.to_str().unwrap(),
        &a,
    ]));
    let refused = specunion(&["union", &b, consistent.to_str().unwrap()]);
    assert!(!refused.status.success());
    let message = stderr(&refused);
    assert!(
        message.contains("consistent mass") && message.contains("--mass lumped"),
        "{message}"
    );
}

#[test]
fn pairs_from_csv_and_jsonl_match_single_unions() {
    let dir = scratch("pairs");
    let (a, b, c) = (
        mesh("bumpy_cap.off"),
        mesh("hemisphere.off"),
        mesh("disk.off"),
    );
    let csv = dir.join("pairs.csv");
    std::fs::write(&csv, format!("a,b\n{a},{b}\n{b},{c}\nmissing.off,{a}\n")).unwrap();
    let jsonl = dir.join("pairs.jsonl");
    std::fs::write(
        &jsonl,
        format!("{{\"a\": \"{a}\", \"b\": \"{b}\"}}\n{{\"a\": \"{b}\", \"b\": \"{c}\"}}\n"),
    )
    .unwrap();
    let out = specunion(&["union", "--pairs", csv.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "one pair has a missing file");
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert!(lines[2]["error"].as_str().unwrap().contains("missing.off"));
    let single = eigenvalues(&json(&specunion(&["union", "--format", "json", &b, &c])));
    assert_eq!(eigenvalues(&lines[1]), single);
    let out = json_lines(&specunion(&["union", "--pairs", jsonl.to_str().unwrap()]));
    assert_eq!(eigenvalues(&out[0]), eigenvalues(&lines[0]));
    assert_eq!(eigenvalues(&out[1]), single);
}

fn json_lines(output: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&ok(output).stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn chain_folds_left_and_reports_its_order() {
    let (a, b, c) = (
        mesh("disk.off"),
        mesh("bumpy_cap.off"),
        mesh("hemisphere.off"),
    );
    let chain = json(&specunion(&["chain", "--format", "json", &a, &b, &c]));
    assert_eq!(chain["folded"], serde_json::json!([a, b, c]));
    assert_eq!(chain["steps"].as_array().unwrap().len(), 2);
    // The first step is U(a, b); the chain's result is the last step.
    let ab = eigenvalues(&json(&specunion(&["union", "--format", "json", &a, &b])));
    assert_eq!(eigenvalues(&chain["steps"][0]), ab);
    assert_eq!(eigenvalues(&chain["steps"][1]), eigenvalues(&chain));
    let by_area = json(&specunion(&[
        "chain", "--format", "json", "--order", "area", &a, &b, &c,
    ]));
    let areas = numbers(&by_area["weyl_areas"]);
    let folded: Vec<&str> = by_area["folded"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    let area_of = |p: &str| areas[[&a, &b, &c].iter().position(|q| q.as_str() == p).unwrap()];
    assert!(
        folded.windows(2).all(|w| area_of(w[0]) >= area_of(w[1])),
        "{folded:?} {areas:?}"
    );
    let verbose = specunion(&["chain", "--verbose", &a, &b, &c]);
    let text = String::from_utf8_lossy(&ok(&verbose).stdout).into_owned();
    assert!(text.contains("step 1") && text.contains("step 2"), "{text}");
    let one = specunion(&["chain", &a]);
    assert_eq!(
        one.status.code(),
        Some(2),
        "a chain of one part is a usage error"
    );
}

/// `dir/hemisphere.xyz`: the vertices of `hemisphere.off` as a point cloud.
fn hemisphere_cloud(dir: &Path) -> String {
    let text = std::fs::read_to_string(mesh("hemisphere.off")).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    lines.next(); // OFF
    let nv: usize = lines
        .next()
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let points: String = lines.take(nv).map(|l| format!("{l}\n")).collect();
    let cloud = dir.join("hemisphere.xyz");
    std::fs::write(&cloud, points).unwrap();
    cloud.display().to_string()
}

#[test]
fn a_point_cloud_part_is_taken_with_a_note() {
    // The hemisphere's vertices as a point cloud: its spectrum is the point-cloud Laplacian's,
    // another discretization of the operator the model was trained on.
    let cloud = hemisphere_cloud(&scratch("cloud"));
    let cloud = cloud.as_str();
    let cap = mesh("bumpy_cap.off");

    let with_note = specunion(&["union", "--format", "json", cloud, &cap]);
    let record = json(ok(&with_note));
    let l = eigenvalues(&record);
    assert!(l.len() == 20 && l.windows(2).all(|w| w[0] <= w[1]), "{l:?}");
    // Behind the gate like meshes: a hemisphere and a cap make an open union, the general model's.
    assert!(record["gate"].is_object(), "{record}");
    assert_eq!(record["model"]["unions"], "any", "{record}");
    let warning = String::from_utf8_lossy(&with_note.stderr).into_owned();
    assert!(
        warning.contains("hemisphere.xyz") && warning.contains("point-cloud Laplacian"),
        "{warning}"
    );
    let quiet = specunion(&["union", "-q", "--format", "json", cloud, &cap]);
    assert_eq!(eigenvalues(&json(ok(&quiet))), l);
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    // A mesh pair gives no such note.
    let meshes = specunion(&["union", &mesh("hemisphere.off"), &cap]);
    assert!(!String::from_utf8_lossy(&ok(&meshes).stderr).contains("Laplacian"));
}

/// `specunion union --method METHOD --format json a b`, parsed.
fn union_by(method: &str, a: &str, b: &str) -> Value {
    json(&specunion(&[
        "union", "--method", method, "--format", "json", a, b,
    ]))
}

#[test]
fn the_template_and_hybrid_methods_report_what_gave_the_union() {
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let run = |method: &str| union_by(method, &a, &b);
    let (model, template, hybrid) = (run("model"), run("template"), run("hybrid"));
    let default = json(&specunion(&["union", "--format", "json", &a, &b]));
    assert_eq!(eigenvalues(&model), eigenvalues(&default));
    assert_eq!(model["method"], "model");
    assert_eq!(template["method"], "template");
    let (m, t) = (eigenvalues(&model), eigenvalues(&template));
    assert_eq!(t.len(), 20);
    assert!(t.iter().all(|l| l.is_finite() && *l > 0.0));
    assert!(t.windows(2).all(|w| w[0] <= w[1]), "{t:?}");
    assert_ne!(t, m);
    // These parts' union is open (the model's λ1 is not near 0): the hybrid takes the template's.
    assert!(m[0] > 0.1 * m[1]);
    assert_eq!(hybrid["method"], "template");
    assert_eq!(eigenvalues(&hybrid), t);
    // In a pairs list every line says its method; a missing part fails its line only.
    let dir = scratch("template_pairs");
    let csv = dir.join("pairs.csv");
    std::fs::write(&csv, format!("{a},{b}\nmissing.ply,{a}\n")).unwrap();
    let out = specunion(&[
        "union",
        "--method",
        "template",
        "--pairs",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["method"], "template");
    assert_eq!(eigenvalues(&lines[0]), t);
    assert!(lines[1]["error"].as_str().unwrap().contains("missing.ply"));
}

/// The parts of the first closed row of the template route's test vectors (two parts of a whole
/// body), as spectrum JSON files in a scratch folder named `name`.
fn whole_body_parts(name: &str) -> (String, String, Value) {
    let vectors: Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("crates/localize/models/template_union_vectors.json"))
            .unwrap(),
    )
    .unwrap();
    let row = vectors["closed"][0].clone();
    let dir = scratch(name);
    let part = |name: &str| {
        let path = dir.join(format!("{name}.json"));
        let record = serde_json::json!({
            "path": name, "k": 20, "bc": "dirichlet", "mass": "lumped", "eigenvalues": row[name],
        });
        std::fs::write(&path, record.to_string()).unwrap();
        path.to_str().unwrap().to_string()
    };
    (part("a"), part("b"), row)
}

/// The gate by default: two parts of a whole body get the whole-body model's union, which
/// `--route whole-body` gives too and `--route general` does not; parts of an open union get
/// the general model's. The JSON names the model that gave the union and the gate's two models.
#[test]
fn the_gate_sends_whole_body_pairs_to_the_whole_body_model() {
    let (a, b, _) = whole_body_parts("gate_closed");
    let by = |route: Option<&str>, a: &str, b: &str| {
        let mut args = vec!["union", "--format", "json"];
        if let Some(r) = route {
            args.extend(["--route", r]);
        }
        json(&specunion(&[args, vec![a, b]].concat()))
    };
    let (gated, whole, general) = (
        by(None, &a, &b),
        by(Some("whole-body"), &a, &b),
        by(Some("general"), &a, &b),
    );
    let g = eigenvalues(&general);
    assert!(
        g[0] < 0.1 * g[1],
        "the general model's union is closed: {g:?}"
    );
    assert_eq!(eigenvalues(&gated), eigenvalues(&whole));
    assert_ne!(eigenvalues(&gated), g);
    assert_eq!(gated["model"]["source"], "embedded whole-body");
    assert_eq!(gated["model"]["unions"], "whole-body");
    assert_eq!(gated["gate"]["general"]["source"], "embedded");
    assert_eq!(gated["gate"]["whole_body"]["unions"], "whole-body");
    assert!(general["gate"].is_null() && whole["gate"].is_null());
    assert_eq!(general["model"]["unions"], "any");
    let text = String::from_utf8_lossy(&ok(&specunion(&["union", &a, &b])).stdout).into_owned();
    assert!(
        text.contains("predicts the whole body") && text.contains("gate: embedded whole-body"),
        "{text}"
    );

    // An open union: the gate keeps the general model's.
    let (c, d) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let (open, open_general) = (by(None, &c, &d), by(Some("general"), &c, &d));
    let o = eigenvalues(&open_general);
    assert!(o[0] >= 0.1 * o[1], "these parts' union is open: {o:?}");
    assert_eq!(eigenvalues(&open), o);
    assert_eq!(open["model"]["source"], "embedded");
}

/// `--model` alone means no gate; `--whole-body-model` must be a whole-body model.
#[test]
fn another_model_has_no_gate_unless_asked_and_the_gate_needs_a_whole_body_model() {
    let (a, b, _) = whole_body_parts("gate_flags");
    let general_file = repo().join("crates/union/models/union.onnx");
    let general_file = general_file.to_str().unwrap();
    let with_file = json(&specunion(&[
        "union",
        "--format",
        "json",
        "--model",
        general_file,
        &a,
        &b,
    ]));
    assert!(with_file["gate"].is_null());
    assert_eq!(with_file["model"]["source"], general_file);
    let gated = json(&specunion(&[
        "union",
        "--format",
        "json",
        "--model",
        general_file,
        "--route",
        "gate",
        &a,
        &b,
    ]));
    assert_eq!(gated["gate"]["general"]["source"], general_file);
    assert_eq!(gated["model"]["source"], "embedded whole-body");
    let refused = specunion(&["union", "--whole-body-model", general_file, &a, &b]);
    fails_with(&refused, "not a whole-body model");
}

/// Two parts of a whole body (the first closed row of the template route's test vectors, as
/// spectrum JSON): the model's union is closed, so `hybrid` blends it with the whole template.
#[test]
fn hybrid_blends_a_closed_union_with_the_whole_template() {
    let (a, b, row) = whole_body_parts("hybrid_closed");
    let run = |method: &str| union_by(method, &a, &b);
    // The hybrid takes the general model's union (no gate), as its report measured it.
    let model = json(&specunion(&[
        "union", "--route", "general", "--format", "json", &a, &b,
    ]));
    let hybrid = run("hybrid");
    let m = eigenvalues(&model);
    assert!(m[0] < 0.1 * m[1], "the model's union is closed: {m:?}");
    assert_eq!(hybrid["method"], "hybrid");
    let (h, whole) = (eigenvalues(&hybrid), numbers(&row["whole"]));
    for i in 1..20 {
        let want = (m[i] * whole[i]).sqrt();
        assert!(
            (h[i] / want - 1.0).abs() < 1e-4,
            "λ{}: {} vs {want}",
            i + 1,
            h[i]
        );
    }
    // Python's blend came from onnxruntime's model union; the embedded engine agrees closely.
    for (got, want) in h.iter().zip(numbers(&row["hybrid"])).skip(1) {
        assert!((got / want - 1.0).abs() < 1e-3, "{got} vs {want}");
    }
    // A pairs list gives the same line.
    let csv = Path::new(&a).parent().unwrap().join("pairs.csv");
    std::fs::write(&csv, format!("{a},{b}\n")).unwrap();
    let out = specunion(&[
        "union",
        "--method",
        "hybrid",
        "--pairs",
        csv.to_str().unwrap(),
    ]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1);
    let line = &lines[0];
    assert_eq!(line["method"], "hybrid");
    assert_eq!(eigenvalues(line), h);
}

/// A binary PLY of double x, y, z vertices with every coordinate multiplied by `s`.
fn scaled_ply(src: &str, s: f64, dst: &Path) {
    let bytes = std::fs::read(src).unwrap();
    let end = b"end_header\n";
    let at = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&bytes[..at]).unwrap();
    assert!(header.contains("property double x"), "{header}");
    let nv: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let mut out = bytes.clone();
    for c in out[at..at + 24 * nv].chunks_exact_mut(8) {
        let x = f64::from_le_bytes(c.try_into().unwrap()) * s;
        c.copy_from_slice(&x.to_le_bytes());
    }
    std::fs::write(dst, out).unwrap();
}

#[test]
fn the_template_method_is_unit_free_too() {
    let dir = scratch("template_mm");
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let (am, bm) = (dir.join("a_mm.ply"), dir.join("b_mm.ply"));
    scaled_ply(&a, 1000.0, &am);
    scaled_ply(&b, 1000.0, &bm);
    let metres = eigenvalues(&json(&specunion(&[
        "union", "--method", "template", "--format", "json", &a, &b,
    ])));
    let mm = eigenvalues(&json(&specunion(&[
        "union",
        "--method",
        "template",
        "--format",
        "json",
        am.to_str().unwrap(),
        bm.to_str().unwrap(),
    ])));
    for (x, y) in metres.iter().zip(&mm) {
        assert!((y * 1e6 / x - 1.0).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn chain_takes_the_template_method_too() {
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let run = |cmd: &str| {
        json(&specunion(&[
            cmd, "--method", "template", "--format", "json", &a, &b,
        ]))
    };
    let (chain, union) = (run("chain"), run("union"));
    assert_eq!(chain["method"], "template");
    assert_eq!(eigenvalues(&chain), eigenvalues(&union));
    // The steps are the model's folds; the answer is not.
    let model = json(&specunion(&["chain", "--format", "json", &a, &b]));
    assert_eq!(model["method"], "model");
    assert_eq!(
        numbers(&chain["steps"][0]["eigenvalues"]),
        eigenvalues(&model)
    );
    assert_ne!(eigenvalues(&chain), eigenvalues(&model));
}

/// The cleaning flags reach the union's parts, and what they did is noted on stderr (silenced by
/// `-q`): decimated parts give a union close to the full parts' one, moved no more than twice as
/// much as the parts' own spectra moved.
#[test]
fn cleaning_flags_reach_the_parts_with_a_note() {
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let full = ok(&specunion(&["union", "--format", "json", &a, &b])).clone();
    let coarse = specunion(&["union", "--format", "json", "--simplify", "3000", &a, &b]);
    let noted = String::from_utf8_lossy(&coarse.stderr).to_string();
    for part in ["part_a.ply", "part_b.ply"] {
        assert!(
            noted
                .lines()
                .any(|l| l.contains(part) && l.contains("decimated by --simplify")),
            "{noted}"
        );
    }
    let worst_change = |u: &[f64], v: &[f64]| {
        u.iter()
            .zip(v)
            .map(|(x, y)| (x - y).abs() / x)
            .fold(0.0, f64::max)
    };
    let (u, v) = (eigenvalues(&json(&full)), eigenvalues(&json(ok(&coarse))));
    let worst = worst_change(&u, &v);
    let parts = [&a, &b].map(|part| {
        let spectrum = |extra: &[&str]| {
            let args = [
                &["spectrum", "-q", "--format", "json"],
                extra,
                &[part.as_str()],
            ]
            .concat();
            eigenvalues(&json(ok(&specunion(&args))))
        };
        worst_change(&spectrum(&[]), &spectrum(&["--simplify", "3000"]))
    });
    let parts = parts[0].max(parts[1]);
    assert!(
        parts > 0.0 && worst < 0.1,
        "{worst}, parts {parts}: {u:?} vs {v:?}"
    );
    assert!(worst < 2.0 * parts, "{worst} against the parts' {parts}");
    let quiet = specunion(&["union", "-q", "--simplify", "3000", &a, &b]);
    assert!(
        ok(&quiet).stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
}

/// Issue 34, item 5: `union` takes what `spectrum` and `index` write, and says what to use instead
/// of what it refuses.
#[test]
fn union_takes_longer_spectra_and_arrays_and_points_to_chain() {
    let dir = scratch("lenient");
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let spectrum_json = |k: &str, parts: &[&str], name: &str| {
        let out = ok(&specunion(
            &[&["spectrum", "--format", "json", "-k", k][..], parts].concat(),
        ))
        .stdout
        .clone();
        let path = dir.join(name);
        std::fs::write(&path, out).unwrap();
        path.display().to_string()
    };
    let union_of = |inputs: &[&str]| {
        eigenvalues(&json(ok(&specunion(
            &[&["union", "--format", "json"][..], inputs].concat(),
        ))))
    };
    let want = union_of(&[&a, &b]);
    // k = 30 spectra: their first 20 eigenvalues are the k = 20 spectra.
    let (a30, b30) = (
        spectrum_json("30", &[&a], "a30.json"),
        spectrum_json("30", &[&b], "b30.json"),
    );
    let close = |got: &[f64]| {
        assert_eq!(got.len(), 20);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-9 * w.abs(), "{got:?} against {want:?}");
        }
    };
    close(&union_of(&[&a30, &b30]));
    // Another operator is still refused, with the flags that match.
    let neumann = dir.join("neumann.json");
    let n = ok(&specunion(&[
        "spectrum", "--format", "json", "--bc", "neumann", "-k", "30", &a,
    ]))
    .stdout
    .clone();
    std::fs::write(&neumann, n).unwrap();
    fails_with(
        &specunion(&["union", neumann.to_str().unwrap(), &b30]),
        "--bc dirichlet",
    );
    // One JSON array of the two spectra, as `spectrum A B --format json` writes it.
    let both = spectrum_json("20", &[&a, &b], "ab.json");
    close(&union_of(&[&both]));
    // Three inputs: bad usage, pointing to chain.
    let three = specunion(&["union", &a, &b, &a]);
    assert_eq!(three.status.code(), Some(2), "{}", stderr(&three));
    fails_with(&three, "specunion chain");
    let one = specunion(&["union", &a]);
    assert_eq!(one.status.code(), Some(2), "{}", stderr(&one));
    fails_with(&one, "two spectra");
    // --route where the method does not use it: refused, not ignored.
    for (method, route) in [("template", "general"), ("hybrid", "gate")] {
        let out = specunion(&["union", "--method", method, "--route", route, &a, &b]);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{method} {route}: {}",
            stderr(&out)
        );
        fails_with(&out, "--route");
    }
    ok(&specunion(&[
        "union", "--method", "hybrid", "--route", "general", &a, &b,
    ]));
}

/// Issue 34, item 9: text output for people: eigenvalues in rows, the answering model named.
#[test]
fn union_text_names_the_model_that_answered_and_wraps_the_eigenvalues() {
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let text = String::from_utf8_lossy(&ok(&specunion(&["union", &a, &b])).stdout).into_owned();
    assert!(
        text.contains("gate: embedded (the general model) answered"),
        "{text}"
    );
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with('λ') && !l.contains("k = "))
        .collect();
    assert_eq!(rows.len(), 4, "{text}");
    assert!(
        rows.iter().all(|r| r.split_whitespace().count() == 6),
        "{text}"
    );
}

/// Issue 34, item 8: the note on a point-cloud part says how large the effect is and what to do,
/// with no path into the source tree.
#[test]
fn the_point_cloud_note_says_the_size_of_the_effect() {
    let cloud = hemisphere_cloud(&scratch("cloud-note"));
    let out = specunion(&["union", &cloud, &mesh("bumpy_cap.off")]);
    let err = stderr(ok(&out));
    assert!(
        err.contains("point-cloud Laplacian") && err.contains('%') && err.contains("as meshes"),
        "{err}"
    );
    assert!(
        !err.contains("python_train") && !err.contains(".md"),
        "{err}"
    );
}

/// The interval a union's JSON carries: (lower, upper, log-sd, spread, novelty).
fn interval(v: &Value) -> (Vec<f64>, Vec<f64>, Vec<f64>, f64, f64) {
    (
        numbers(&v["lower"]),
        numbers(&v["upper"]),
        numbers(&v["log_sd"]),
        v["spread"].as_f64().unwrap(),
        v["novelty"].as_f64().unwrap(),
    )
}

#[test]
fn unions_carry_their_90_percent_interval_through_every_output() {
    let (a, b) = (example_part("part_a.ply"), example_part("part_b.ply"));
    let ab = json(&specunion(&["union", "--format", "json", &a, &b]));
    let ba = json(&specunion(&["union", "--format", "json", &b, &a]));
    let l = eigenvalues(&ab);
    let (lo, hi, sd, spread, novelty) = interval(&ab);
    assert_eq!(ab["coverage"], 0.9);
    assert_eq!((lo.len(), hi.len(), sd.len()), (20, 20, 20));
    for i in 0..20 {
        assert!(
            lo[i] < l[i] && l[i] < hi[i],
            "λ{}: {} {} {}",
            i + 1,
            lo[i],
            l[i],
            hi[i]
        );
        // Multiplicative: the centre is the geometric mean, the half-width 1.645 log-sd.
        assert!((lo[i] * hi[i] / (l[i] * l[i]) - 1.0).abs() < 1e-9);
        assert!(((hi[i] / l[i]).ln() - 1.6448536269514722 * sd[i]).abs() < 1e-9);
    }
    let mean_tail: f64 = (1..20).map(|i| (hi[i] / l[i]).ln()).sum::<f64>() / 19.0;
    assert!((spread - mean_tail).abs() < 1e-9, "{spread} {mean_tail}");
    assert!(novelty > 0.0 && novelty.is_finite());
    assert_eq!(
        interval(&ab),
        interval(&ba),
        "the interval of U(a, b) is U(b, a)'s"
    );
    // Text: the central values and, below them, each eigenvalue's half-width.
    let text = String::from_utf8_lossy(&ok(&specunion(&["union", &a, &b])).stdout).into_owned();
    assert!(
        text.contains("90 % interval") && text.contains("novelty"),
        "{text}"
    );
    // Only the model's own eigenvalues have an interval.
    let template = union_by("template", &a, &b);
    assert!(template.get("lower").is_none() && template.get("spread").is_none());
    // A chain's result and each of its steps.
    let c = mesh("hemisphere.off");
    let chain = json(&specunion(&["chain", "--format", "json", &a, &b, &c]));
    let (clo, chi, _, chain_spread, _) = interval(&chain);
    let cl = eigenvalues(&chain);
    assert!((0..20).all(|i| clo[i] < cl[i] && cl[i] < chi[i]));
    assert_eq!(chain["steps"][0]["spread"].as_f64().unwrap(), spread);
    assert_eq!(chain["steps"][1]["spread"].as_f64().unwrap(), chain_spread);
    // Pairs lists too.
    let dir = scratch("interval_pairs");
    let csv = dir.join("pairs.csv");
    std::fs::write(&csv, format!("{a},{b}\n")).unwrap();
    let out = specunion(&["union", "--pairs", csv.to_str().unwrap()]);
    let line: Value =
        serde_json::from_str(String::from_utf8_lossy(&ok(&out).stdout).trim()).unwrap();
    assert_eq!(interval(&line), interval(&ab));
}

#[test]
fn a_union_beyond_the_training_world_is_warned_about() {
    // Two copies of one part put far apart in spectrum: the disk's spectrum against a copy 10⁴×
    // smaller, a pair no training world holds (the union of a shape and one 100× its size).
    let dir = scratch("novel");
    let (disk, big) = (mesh("disk.off"), dir.join("big.off"));
    scaled_off(&disk, 100.0, &big);
    let out = specunion(&["union", "--format", "json", &disk, big.to_str().unwrap()]);
    let v = json(&out);
    let (lo, hi, _, _, novelty) = interval(&v);
    assert!(novelty > 1.0, "novelty {novelty}");
    assert!(
        stderr(&out).contains("look like nothing it was trained on"),
        "{}",
        stderr(&out)
    );
    // Far outside, the head's σ grows without bound; the bounds stay finite numbers.
    assert!(
        lo.iter().chain(&hi).all(|x| x.is_finite() && *x > 0.0),
        "{lo:?} {hi:?}"
    );
    let body = specunion(&[
        "union",
        &example_part("part_a.ply"),
        &example_part("part_b.ply"),
    ]);
    assert!(!stderr(&body).contains("trained on"), "{}", stderr(&body));
    let quiet = specunion(&["union", "-q", &disk, big.to_str().unwrap()]);
    assert!(!stderr(&quiet).contains("trained on"));
}

/// `--plot`: the inputs, the union with its interval and the true spectrum drawn as SVG or PNG; a
/// plot path of another kind, an existing file, or --truth without --plot is bad usage.
#[test]
fn plots_are_drawn_and_bad_plot_flags_are_usage_errors() {
    let dir = scratch("plots");
    let (a, b) = (
        repo().join("examples/reconstruct/front.ply"),
        repo().join("examples/reconstruct/back.ply"),
    );
    let truth = repo().join("examples/reconstruct/truth_rest.ply");
    let (a, b, truth) = (
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        truth.to_str().unwrap(),
    );
    let svg = dir.join("u.svg");
    let png = dir.join("u.png");
    let _ = std::fs::remove_file(&svg);
    let _ = std::fs::remove_file(&png);
    let out = specunion(&[
        "union",
        "-q",
        "--route",
        "whole-body",
        "--plot",
        svg.to_str().unwrap(),
        "--truth",
        truth,
        a,
        b,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..100.min(text.len())]);
    assert!(
        text.contains("90 % interval") && text.contains("truth_rest.ply") && text.contains("% off"),
        "the legend names the interval and the truth"
    );
    let chain = specunion(&["chain", "-q", "--plot", png.to_str().unwrap(), a, b, a]);
    assert!(chain.status.success(), "{}", stderr(&chain));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let spectra = dir.join("s.svg");
    let _ = std::fs::remove_file(&spectra);
    let out = specunion(&[
        "spectrum",
        "-q",
        "--plot-scale",
        "raw",
        "--plot",
        spectra.to_str().unwrap(),
        a,
        b,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&spectra).unwrap();
    assert!(
        text.contains("front.ply") && text.contains("back.ply"),
        "one curve per input"
    );

    // The existing file is kept; other extensions and --truth alone are refused before any work.
    let again = specunion(&["union", "-q", "--plot", svg.to_str().unwrap(), a, b]);
    assert_eq!(again.status.code(), Some(1), "{}", stderr(&again));
    fails_with(&again, "--force");
    let pdf = dir.join("u.pdf");
    let bad = specunion(&["union", "-q", "--plot", pdf.to_str().unwrap(), a, b]);
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    fails_with(&bad, ".svg or .png");
    let alone = specunion(&["union", "-q", "--truth", truth, a, b]);
    assert_eq!(alone.status.code(), Some(2), "{}", stderr(&alone));
    assert!(!pdf.exists());
}
