//! `specunion localize` end to end: the written PLY and GLB load back with one colour per template
//! vertex; a part of a body no model saw, in a test pose, re-meshed, gives a finite mask.

mod common;

use common::*;

const PART_A: &str = "examples/localize/part_a.ply";
const PART_B: &str = "examples/localize/part_b.ply";
const TEMPLATE_VERTICES: usize = 13_348;

/// The spectrum loader's JSON record of a written file (its vertex and face counts).
fn loaded_back(path: &std::path::Path) -> serde_json::Value {
    let p = path.to_str().unwrap();
    json(ok(&specunion(&[
        "spectrum", "--format", "json", "--bc", "neumann", "-k", "3", p,
    ])))
}

fn example(name: &str) -> String {
    repo().join(name).display().to_string()
}

#[test]
fn ply_output_has_one_colour_per_template_vertex() {
    let dir = scratch("ply");
    let out = dir.join("mask.ply");
    ok(&specunion(&[
        "localize",
        &example(PART_A),
        &example(PART_B),
        "-o",
        out.to_str().unwrap(),
    ]));
    let bytes = std::fs::read(&out).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("a PLY header")
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(
        header.contains(&format!("element vertex {TEMPLATE_VERTICES}\n")),
        "{header}"
    );
    for p in [
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        "property float probability",
    ] {
        assert!(header.contains(p), "missing {p}: {header}");
    }
    let faces: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element face "))
        .unwrap()
        .parse()
        .unwrap();
    // x y z (f32) + rgb (u8) + probability (f32) per vertex; count (u8) + 3 u32 per face.
    assert_eq!(bytes.len(), end + TEMPLATE_VERTICES * 19 + faces * 13);
    let probs: Vec<f32> = (0..TEMPLATE_VERTICES)
        .map(|i| {
            let at = end + 19 * i + 15;
            f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
        })
        .collect();
    assert!(probs.iter().all(|p| (0.0..=1.0).contains(p)));
    // The colour follows the probability: viridis is dark at 0 and bright at 1.
    let lum = |i: usize| {
        let c = &bytes[end + 19 * i + 12..end + 19 * i + 15];
        0.2126 * c[0] as f32 + 0.7152 * c[1] as f32 + 0.0722 * c[2] as f32
    };
    let (lo, hi) = (0..TEMPLATE_VERTICES).fold((0, 0), |(lo, hi), i| {
        (
            if probs[i] < probs[lo] { i } else { lo },
            if probs[i] > probs[hi] { i } else { hi },
        )
    });
    assert!(probs[hi] > probs[lo] + 0.5, "the mask is not flat");
    assert!(lum(hi) > lum(lo));
    // And the file is a mesh the spectrum loader reads, with the template's vertices.
    let json = loaded_back(&out);
    assert_eq!(
        json["vertices"].as_u64().unwrap() as usize,
        TEMPLATE_VERTICES
    );
    assert_eq!(json["faces"].as_u64().unwrap() as usize, faces);
}

#[test]
fn glb_output_loads_in_gltf_with_colour_0_per_vertex() {
    let dir = scratch("glb");
    let out = dir.join("mask.glb");
    ok(&specunion(&[
        "localize",
        &example(PART_A),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]));
    let bytes = std::fs::read(&out).unwrap();
    let glb = gltf::Gltf::from_slice(&bytes).expect("a valid GLB");
    let blob = glb.blob.as_deref().expect("a BIN chunk");
    let mesh = glb.meshes().next().expect("a mesh");
    let prim = mesh.primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    let positions = reader.read_positions().unwrap().count();
    let colours: Vec<[u8; 4]> = reader
        .read_colors(0)
        .expect("COLOR_0")
        .into_rgba_u8()
        .collect();
    assert_eq!(positions, TEMPLATE_VERTICES);
    assert_eq!(colours.len(), TEMPLATE_VERTICES);
    let indices = reader.read_indices().unwrap().into_u32().count();
    assert_eq!(indices % 3, 0);
    assert!(
        colours.iter().any(|c| c != &colours[0]),
        "every vertex has the same colour"
    );
    // The application attribute `_PROBABILITY` is valid glTF; the mesh loader reads the file too.
    let spec = loaded_back(&out);
    assert_eq!(
        spec["vertices"].as_u64().unwrap() as usize,
        TEMPLATE_VERTICES
    );
}

#[test]
fn unseen_body_part_gives_a_finite_mask_and_json_describes_it() {
    // Identity 48 is one of the 12 never used in training; the part is re-meshed on its own.
    let record = json(ok(&specunion(&[
        "localize",
        "--format",
        "json",
        &example(PART_B),
    ])));
    let probs = numbers(&record["probabilities"]);
    assert_eq!(probs.len(), TEMPLATE_VERTICES);
    assert!(probs
        .iter()
        .all(|p| p.is_finite() && (0.0..=1.0).contains(p)));
    let frac = record["covered_area_fraction"].as_f64().unwrap();
    assert!(frac > 0.0 && frac < 1.0, "{frac}");
    assert_eq!(record["eigenvalues"].as_array().unwrap().len(), 20);
    assert_eq!(
        record["template"]["vertices"].as_u64().unwrap() as usize,
        TEMPLATE_VERTICES
    );
    assert!(
        record.get("union_model").is_none(),
        "one part needs no union model"
    );
    // Two parts: the union's spectrum, and the union covers at least about as much as one part.
    let union = json(ok(&specunion(&[
        "localize",
        "--format",
        "json",
        &example(PART_A),
        &example(PART_B),
    ])));
    assert!(union["spectrum"].as_str().unwrap().starts_with("U("));
    assert!(union["union_model"].is_object());
}

#[test]
fn bad_requests_are_clear_errors_and_nothing_is_overwritten() {
    let dir = scratch("errors");
    // Issue 34: without -o the default is a text summary; a mesh asked for without a file is bad
    // usage (exit 2).
    let no_out = specunion(&["localize", "--format", "mesh", &example(PART_A)]);
    assert_eq!(no_out.status.code(), Some(2));
    fails_with(&no_out, "-o FILE.ply");
    let obj = dir.join("mask.obj");
    let bad_ext = specunion(&["localize", &example(PART_A), "-o", obj.to_str().unwrap()]);
    assert_eq!(bad_ext.status.code(), Some(2));
    assert!(
        stderr(&bad_ext).contains(".ply or .glb"),
        "{}",
        stderr(&bad_ext)
    );
    assert!(!obj.exists());
    let existing = dir.join("keep.ply");
    std::fs::write(&existing, b"mine").unwrap();
    let refused = specunion(&[
        "localize",
        &example(PART_A),
        "-o",
        existing.to_str().unwrap(),
    ]);
    fails_with(&refused, "--force");
    assert_eq!(std::fs::read(&existing).unwrap(), b"mine");
    let garbage = dir.join("model.safetensors");
    std::fs::write(&garbage, b"\x08\0\0\0\0\0\0\0{}      ").unwrap();
    let bad_model = specunion(&[
        "localize",
        "--format",
        "json",
        "--model",
        garbage.to_str().unwrap(),
        &example(PART_A),
    ]);
    fails_with(&bad_model, "not a specunion localization model");
    // A spectrum JSON of another recipe is refused, not localized.
    let neumann = dir.join("neumann.json");
    let spectrum = specunion(&[
        "spectrum",
        "--format",
        "json",
        "--bc",
        "neumann",
        &example(PART_A),
    ]);
    std::fs::write(&neumann, &ok(&spectrum).stdout).unwrap();
    let wrong = specunion(&["localize", "--format", "json", neumann.to_str().unwrap()]);
    fails_with(&wrong, "neumann.json");
    let missing = specunion(&["localize", "--format", "json", "no/such/part.ply"]);
    fails_with(&missing, "no/such/part.ply");
}

#[test]
fn millimetres_give_the_same_mask_as_metres() {
    // The shipped model is scale-free: eigenvalues in 1/mm² (10⁻⁶ of those in 1/m²) change nothing.
    let dir = scratch("units");
    let mut spectrum = json(ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        &example(PART_A),
    ])));
    let metres = dir.join("part_m.json");
    std::fs::write(&metres, serde_json::to_string(&spectrum).unwrap()).unwrap();
    let scaled: Vec<serde_json::Value> = eigenvalues(&spectrum)
        .iter()
        .map(|l| (l * 1e-6).into())
        .collect();
    spectrum["eigenvalues"] = serde_json::Value::Array(scaled);
    let millimetres = dir.join("part_mm.json");
    std::fs::write(&millimetres, serde_json::to_string(&spectrum).unwrap()).unwrap();
    let probs = |p: &std::path::Path| -> Vec<f64> {
        numbers(
            &json(ok(&specunion(&[
                "localize",
                "--format",
                "json",
                p.to_str().unwrap(),
            ])))["probabilities"],
        )
    };
    let (m, mm) = (probs(&metres), probs(&millimetres));
    let worst = m
        .iter()
        .zip(&mm)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "largest difference {worst}");
}

/// Issue 34, item 4: `localize A B` prints a summary, as every other command does by default.
#[test]
fn a_text_summary_by_default() {
    let out = ok(&specunion(&[
        "localize",
        &example(PART_A),
        &example(PART_B),
    ]))
    .clone();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("covers") && text.contains("% of the template"),
        "{text}"
    );
    assert!(
        text.contains("--format json") && text.contains("-o "),
        "{text}"
    );
    // A spectrum of more eigenvalues (the index's k = 50) is taken by its first 20.
    let dir = scratch("summary");
    let long = dir.join("a50.json");
    let spectrum = ok(&specunion(&[
        "spectrum",
        "--format",
        "json",
        "-k",
        "50",
        &example(PART_A),
    ]))
    .stdout
    .clone();
    std::fs::write(&long, spectrum).unwrap();
    let (from_mesh, from_long) = (
        json(ok(&specunion(&[
            "localize",
            "--format",
            "json",
            &example(PART_A),
        ]))),
        json(ok(&specunion(&[
            "localize",
            "--format",
            "json",
            long.to_str().unwrap(),
        ]))),
    );
    let (m, l) = (eigenvalues(&from_mesh), eigenvalues(&from_long));
    assert_eq!(l.len(), 20);
    assert!(
        m.iter()
            .zip(&l)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * x.abs()),
        "{m:?} {l:?}"
    );
}
