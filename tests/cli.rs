//! End-to-end tests: the real `specunion` binary on real files.

mod common;

use std::path::{Path, PathBuf};

use common::{
    eigenvalues, fails_with, json, nonmanifold, refuses_nonmanifold, repo, scratch, specunion,
    stderr, TUFTED_RECIPE,
};
use serde_json::Value;

fn fixture(path: &str) -> String {
    repo().join("tests/data").join(path).display().to_string()
}

fn max_relative_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(1e-9))
        .fold(0.0, f64::max)
}

#[test]
fn one_mesh_in_every_format_gives_one_spectrum() {
    let files = [
        "shape.obj",
        "shape.off",
        "shape_ascii.ply",
        "shape_le.ply",
        "shape_be.ply",
        "shape_ascii.stl",
        "shape_binary.stl",
        "shape.gltf",
        "shape.glb",
    ];
    let paths: Vec<String> = files
        .iter()
        .map(|f| fixture(&format!("formats/{f}")))
        .collect();
    let mut args = vec!["spectrum", "--format", "json", "-k", "12"];
    args.extend(paths.iter().map(String::as_str));
    let output = specunion(&args);
    assert!(output.status.success(), "{}", stderr(&output));
    let records = json(&output);
    let records = records.as_array().expect("several inputs give an array");
    assert_eq!(records.len(), files.len());
    let reference = eigenvalues(&records[0]);
    assert_eq!(reference.len(), 12);
    for (file, record) in files.iter().zip(records) {
        assert_eq!(record["vertices"], records[0]["vertices"], "{file}");
        assert_eq!(record["faces"], records[0]["faces"], "{file}");
        assert_eq!(record["k"], 12);
        assert_eq!(record["bc"], "dirichlet");
        assert_eq!(record["mass"], "lumped");
        // STL and glTF store f32 coordinates: their spectra differ from the f64 formats by ~1e-7.
        let difference = max_relative_difference(&reference, &eigenvalues(record));
        assert!(difference < 1e-5, "{file}: differs by {difference:.1e}");
    }
}

/// A cube of side 2 with every face split into n × n squares, each into two triangles.
fn cube_triangles(n: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut id = |p: [i64; 3], positions: &mut Vec<[f64; 3]>| {
        *index.entry(p).or_insert_with(|| {
            positions.push(p.map(|c| 2.0 * c as f64 / n as f64 - 1.0));
            positions.len() - 1
        })
    };
    let n_i = n as i64;
    let mut triangles = Vec::new();
    for axis in 0..3 {
        for side in [0, n_i] {
            for i in 0..n_i {
                for j in 0..n_i {
                    let corner = |a: i64, b: i64| {
                        let mut p = [0i64; 3];
                        p[axis] = side;
                        p[(axis + 1) % 3] = a;
                        p[(axis + 2) % 3] = b;
                        p
                    };
                    let q = [
                        corner(i, j),
                        corner(i + 1, j),
                        corner(i + 1, j + 1),
                        corner(i, j + 1),
                    ];
                    let q = q.map(|p| id(p, &mut positions));
                    triangles.push([q[0], q[1], q[2]]);
                    triangles.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    (positions, triangles)
}

#[test]
fn welded_stl_cube_matches_obj_cube() {
    let dir = scratch("cube");
    let (positions, triangles) = cube_triangles(10);
    // Both files hold the same f32-representable coordinates, so the welded STL is the OBJ exactly.
    let positions: Vec<[f64; 3]> = positions
        .iter()
        .map(|p| p.map(|c| c as f32 as f64))
        .collect();
    let mut obj = String::new();
    for p in &positions {
        obj.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    for t in &triangles {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    std::fs::write(dir.join("cube.obj"), obj).unwrap();
    // Binary STL: every triangle carries its own three corners, as STL always does.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in &triangles {
        stl.extend_from_slice(&[0u8; 12]);
        for &v in t {
            for c in positions[v] {
                stl.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        stl.extend_from_slice(&[0u8; 2]);
    }
    std::fs::write(dir.join("cube.stl"), stl).unwrap();
    let output = specunion(&["spectrum", "--format", "json", dir.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let records = json(&output);
    let (obj, stl) = (&records[0], &records[1]);
    assert!(obj["path"].as_str().unwrap().ends_with("cube.obj"));
    assert_eq!(obj["vertices"], stl["vertices"]);
    assert_eq!(
        stl["cleaning"]["welded_vertices"].as_u64().unwrap(),
        3 * triangles.len() as u64 - positions.len() as u64
    );
    assert_eq!(obj["components"], 1);
    assert_eq!(stl["components"], 1);
    let (a, b) = (eigenvalues(obj), eigenvalues(stl));
    assert!(
        a[0].abs() < 1e-9 && b[0].abs() < 1e-9,
        "a closed cube has λ1 = 0: {a:?}"
    );
    assert!(max_relative_difference(&a[1..], &b[1..]) < 1e-9);
    // Unwelded, the same STL is 1200 separate triangles: a different, wrong shape (all boundary, so
    // only Neumann has anything to solve).
    let stl_path = dir.join("cube.stl");
    let unwelded = specunion(&[
        "spectrum",
        "--format",
        "json",
        "--no-weld",
        "--bc",
        "neumann",
        stl_path.to_str().unwrap(),
    ]);
    assert_eq!(json(&unwelded)["components"], triangles.len());
}

/// Each broken input gives exit code 1, a message naming the file and the problem, and no panic.
#[test]
fn bad_inputs_are_refused_clearly() {
    let dir = scratch("bad");
    let square = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    ply.extend_from_slice(&[0u8; 20]); // 20 of the 48 vertex bytes, then nothing
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&10u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 120]); // 2.4 of 10 triangles
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.obj", vec![], "empty"),
        ("empty.stl", vec![], "stl"),
        ("truncated.ply", ply, "truncated"),
        ("truncated.stl", stl, "truncated"),
        ("nan.obj", format!("{square}v nan 0 1\nf 1 2 5\n").into_bytes(), "non-finite"),
        ("range.obj", format!("{square}f 1 2 9\n").into_bytes(), "beyond the vertices"),
        ("range.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n".to_vec(), "only 3 vertices"),
        ("degenerate.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n".to_vec(), "degenerate"),
        ("points.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n".to_vec(), "on the boundary"),
        ("one.xyz", b"0 0 0\n".to_vec(), "at least 3"),
        ("unknown.abc", b"0 0 0\n".to_vec(), "extension"),
    ];
    for (name, bytes, expected) in &cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let output = specunion(&["spectrum", path.to_str().unwrap()]);
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(1), "{name}: {message}");
        assert!(
            message.contains(path.to_str().unwrap()),
            "{name}: the message names the file: {message}"
        );
        assert!(
            message.to_lowercase().contains(expected),
            "{name}: expected {expected:?} in {message}"
        );
        assert!(!message.contains("panicked"), "{name}: {message}");
    }
    assert!(
        specunion(&["spectrum", dir.join("missing.obj").to_str().unwrap()])
            .status
            .code()
            == Some(1)
    );
}

#[test]
fn a_bad_file_in_a_batch_costs_only_itself() {
    let dir = scratch("batch");
    std::fs::write(dir.join("a_bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    for name in ["b.off", "c.off"] {
        std::fs::copy(fixture("peer/disk.off"), dir.join(name)).unwrap();
    }
    let out = dir.join("out.jsonl");
    let output = specunion(&[
        "spectrum",
        "--format",
        "jsonl",
        "-j",
        "2",
        "-o",
        out.to_str().unwrap(),
        dir.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("a_bad.obj"));
    let lines: Vec<Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert!(lines[0]["error"].as_str().unwrap().contains("vertex"));
    assert_eq!(eigenvalues(&lines[1]), eigenvalues(&lines[2]));
    assert_eq!(eigenvalues(&lines[1]).len(), 20);
    // The output exists now: it is not overwritten unless asked.
    let again = specunion(&[
        "spectrum",
        "-o",
        out.to_str().unwrap(),
        dir.join("b.off").to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("--force"));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 3);
    let forced = specunion(&[
        "spectrum",
        "--force",
        "-o",
        out.to_str().unwrap(),
        dir.join("b.off").to_str().unwrap(),
    ]);
    assert!(forced.status.success());
}

#[test]
fn csv_text_and_vectors() {
    let dir = scratch("formats");
    let disk = fixture("peer/disk.off");
    let csv = specunion(&[
        "spectrum",
        "--format",
        "csv",
        "-k",
        "5",
        "--bc",
        "neumann",
        "--mass",
        "consistent",
        &disk,
    ]);
    assert!(csv.status.success());
    let text = String::from_utf8(csv.stdout).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "path,vertices,faces,area,boundary_vertices,error,lambda_1,lambda_2,lambda_3,lambda_4,lambda_5");
    let first: f64 = rows[1].split(',').nth(6).unwrap().parse().unwrap();
    assert!(first.abs() < 1e-9, "Neumann λ1 = 0, got {first}");

    let plain = json(&specunion(&["spectrum", "--format", "json", &disk]));
    let verified = json(&specunion(&[
        "spectrum", "--format", "json", "--verify", &disk,
    ]));
    assert_eq!(verified["solver"]["verified"], true, "{verified}");
    assert_eq!(plain["solver"]["verified"], false);
    assert_eq!(eigenvalues(&plain), eigenvalues(&verified));

    let text = specunion(&["spectrum", "-k", "3", &disk]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("1321 vertices") && text.contains("dirichlet"),
        "{text}"
    );

    let npy = dir.join("phi.npy");
    let output = specunion(&[
        "spectrum",
        "-k",
        "4",
        "--vectors",
        npy.to_str().unwrap(),
        &disk,
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let bytes = std::fs::read(&npy).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'shape': (1321, 4)"), "{header}");
    assert_eq!(bytes.len(), 10 + header_len + 8 * 1321 * 4);
    assert_eq!((10 + header_len) % 64, 0);
}

#[test]
fn tiny_meshes_return_what_exists() {
    let dir = scratch("tiny");
    // A hexagonal fan: one interior vertex, so one Dirichlet eigenvalue.
    let mut obj = String::from("v 0 0 0\n");
    for i in 0..6 {
        let a = std::f64::consts::PI * i as f64 / 3.0;
        obj.push_str(&format!("v {} {} 0\n", a.cos(), a.sin()));
    }
    for i in 0..6 {
        obj.push_str(&format!("f 1 {} {}\n", 2 + i, 2 + (i + 1) % 6));
    }
    let path = dir.join("fan.obj");
    std::fs::write(&path, obj).unwrap();
    let output = specunion(&["spectrum", "--format", "json", path.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let record = json(&output);
    assert_eq!(eigenvalues(&record).len(), 1);
    assert_eq!(record["truncated"], true);
    assert!(
        stderr(&output).contains("1 of the 20"),
        "{}",
        stderr(&output)
    );
    // Only boundary vertices: Dirichlet has nothing to solve, and says what to do instead.
    let tri = dir.join("tri.obj");
    std::fs::write(&tri, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let output = specunion(&["spectrum", tri.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("--bc neumann"));
    let neumann = specunion(&[
        "spectrum",
        "--bc",
        "neumann",
        "--format",
        "json",
        tri.to_str().unwrap(),
    ]);
    assert_eq!(eigenvalues(&json(&neumann)).len(), 3);
}

#[test]
fn help_and_usage_errors() {
    let help = specunion(&["spectrum", "--help"]);
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).contains("--bc"));
    assert_eq!(specunion(&["spectrum"]).status.code(), Some(2));
    assert_eq!(
        specunion(&["spectrum", "-k", "0", "x.obj"]).status.code(),
        Some(2)
    );
    let _ = Path::new(".");
}

#[test]
fn point_clouds_and_non_manifold_meshes() {
    let dir = scratch("robust");
    // The same points as XYZ, as a vertex-only OBJ and as the vertices of a mesh (--points).
    let cloud = fixture("peer/robust_cloud.xyz");
    let text = std::fs::read_to_string(&cloud).unwrap();
    let obj = dir.join("cloud.obj");
    let mut body = String::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        body.push_str(&format!("v {line}\n"));
    }
    std::fs::write(&obj, body).unwrap();
    let xyz = json(&specunion(&[
        "spectrum", &cloud, "-k", "8", "--bc", "neumann", "--format", "json",
    ]));
    let from_obj = json(&specunion(&[
        "spectrum",
        obj.to_str().unwrap(),
        "-k",
        "8",
        "--bc",
        "neumann",
        "--format",
        "json",
    ]));
    assert_eq!(xyz["laplacian"], "point-cloud");
    assert_eq!(xyz["neighbors"], 30);
    assert_eq!(eigenvalues(&xyz), eigenvalues(&from_obj));
    assert!((eigenvalues(&xyz)[1] - 1.7149).abs() < 1e-3);

    // A mesh and its own vertices as a point cloud (-j 2: the fans run on two threads).
    let hemi = fixture("peer/hemisphere.off");
    let mesh = json(&specunion(&[
        "spectrum", &hemi, "-k", "6", "--format", "json",
    ]));
    let points = json(&specunion(&[
        "spectrum", &hemi, "-k", "6", "--points", "-j", "2", "--format", "json",
    ]));
    assert_eq!(mesh["laplacian"], "cotan");
    assert_eq!(points["laplacian"], "point-cloud");
    assert!(max_relative_difference(&eigenvalues(&mesh), &eigenvalues(&points)) < 0.02);

    // Cotan refuses a non-manifold mesh and names the way out; tufted takes it.
    let nm = nonmanifold();
    refuses_nonmanifold(&specunion(&["spectrum", &nm]));
    let tufted = json(&specunion(
        &[
            &["spectrum", &nm][..],
            &TUFTED_RECIPE,
            &["--format", "json"],
        ]
        .concat(),
    ));
    assert_eq!(tufted["laplacian"], "tufted");
    assert!((eigenvalues(&tufted)[1] - 2.2884).abs() < 1e-3);

    // Degenerate clouds are refused with a reason, never a panic.
    for (name, body, reason) in [
        ("two.xyz", "1 2 3\n1 2 3\n4 5 6\n", "at least 3"),
        (
            "line.xyz",
            "0 0 0\n1 1 1\n2 2 2\n3 3 3\n4 4 4\n",
            "collinear",
        ),
        ("nan.pts", "2\nnan 0 0\n1 2 x\n", "not a number"),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        let out = specunion(&["spectrum", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}");
        assert!(stderr(&out).contains(reason), "{name}: {}", stderr(&out));
    }
    let out = specunion(&[
        "spectrum",
        &nm,
        "--laplacian",
        "tufted",
        "--mass",
        "consistent",
    ]);
    assert!(stderr(&out).contains("lumped mass only"));
}

/// An OBJ file of `positions` and `triangles`.
fn write_obj(path: &Path, positions: &[[f64; 3]], triangles: &[[usize; 3]]) {
    let mut obj = String::new();
    for p in positions {
        obj.push_str(&format!("v {:e} {:e} {:e}\n", p[0], p[1], p[2]));
    }
    for t in triangles {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    std::fs::write(path, obj).unwrap();
}

/// `specunion spectrum --format json ARGS PATH`, which must succeed: its record.
fn spectrum_json(args: &[&str], path: &Path) -> Value {
    let mut all = vec!["spectrum", "--format", "json"];
    all.extend_from_slice(args);
    all.push(path.to_str().unwrap());
    let output = specunion(&all);
    assert!(output.status.success(), "{}", stderr(&output));
    json(&output)
}

/// `dir/hole.obj`: the sphere `icosphere(3)` (2,562 vertices) with the faces around one vertex
/// removed, a pentagonal hole; and the closed sphere's positions and triangles.
fn holed_sphere(dir: &Path) -> (PathBuf, Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let sphere = spectrum::shapes::icosphere(3);
    let (positions, triangles) = (sphere.positions().to_vec(), sphere.triangles().to_vec());
    let holey: Vec<[usize; 3]> = triangles
        .iter()
        .copied()
        .filter(|t| !t.contains(&0))
        .collect();
    let hole = dir.join("hole.obj");
    write_obj(&hole, &positions, &holey);
    (hole, positions, triangles)
}

/// Scan repairs: a hole filled gives back the closed sphere's spectrum (to discretization), and
/// closed specks of debris dropped give exactly the sphere's.
#[test]
fn scan_repairs_fill_holes_and_drop_debris() {
    let dir = scratch("repairs");
    let (hole, positions, triangles) = holed_sphere(&dir);
    let closed = dir.join("sphere.obj");
    write_obj(&closed, &positions, &triangles);
    // Two closed specks (tetrahedra of edge ~1e-2) after the sphere's vertices.
    let (mut with_debris, mut debris_triangles) = (positions.clone(), triangles.clone());
    for x in [3.0, 4.0] {
        let n = with_debris.len();
        with_debris.extend([
            [x, 0.0, 0.0],
            [x + 0.01, 0.0, 0.0],
            [x, 0.01, 0.0],
            [x, 0.0, 0.01],
        ]);
        for t in [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]] {
            debris_triangles.push(t.map(|v| v + n));
        }
    }
    let debris = dir.join("debris.obj");
    write_obj(&debris, &with_debris, &debris_triangles);
    let run = |extra: &[&str], path: &Path| spectrum_json(&[&["-k", "10"], extra].concat(), path);
    let reference = eigenvalues(&run(&[], &closed));

    let open = run(&[], &hole);
    assert!(open["boundary_vertices"].as_u64().unwrap() == 5);
    assert!(
        eigenvalues(&open)[0] > 0.1,
        "a Dirichlet hole lifts λ1 off 0 (0.217 here)"
    );
    let filled = run(&["--fill-holes", "0.5"], &hole);
    assert_eq!(filled["boundary_vertices"], 0);
    assert_eq!(filled["cleaning"]["filled_holes"], 1);
    assert_eq!(filled["cleaning"]["hole_faces"], 3);
    let got = eigenvalues(&filled);
    assert!(got[0].abs() < 1e-9);
    assert!(
        max_relative_difference(&got[1..], &reference[1..]) < 0.02,
        "{got:?}"
    );
    // Below the hole's perimeter (≈ 0.08 √A here) nothing is filled.
    let left = run(&["--fill-holes", "0.01"], &hole);
    assert_eq!(left["cleaning"]["filled_holes"], 0);

    let dirty = eigenvalues(&run(&[], &debris));
    assert!(
        dirty[..3].iter().all(|l| l.abs() < 1e-9),
        "three closed components: {dirty:?}"
    );
    let cleaned = run(&["--min-component", "0.01"], &debris);
    assert_eq!(cleaned["components"], 1);
    assert_eq!(cleaned["cleaning"]["dropped_components"], 2);
    assert_eq!(cleaned["cleaning"]["dropped_component_faces"], 8);
    assert!(max_relative_difference(&eigenvalues(&cleaned)[1..], &reference[1..]) < 1e-12);

    // Bad values are usage errors; hole filling is for the cotangent Laplacian only.
    let negative = specunion(&["spectrum", "--fill-holes=-1", hole.to_str().unwrap()]);
    assert_eq!(negative.status.code(), Some(2), "{}", stderr(&negative));
    let tufted = specunion(&[
        "spectrum",
        "--fill-holes",
        "0.5",
        "--laplacian",
        "tufted",
        hole.to_str().unwrap(),
    ]);
    fails_with(&tufted, "--fill-holes");
}

/// A cube stored as a soup whose corners were rounded apart (each copy moved by up to 1e-9): exact
/// welding leaves separate triangles, welding within 1e-6 of the diagonal gives the cube back.
#[test]
fn welding_within_a_tolerance_closes_cracks() {
    let dir = scratch("weld_tolerance");
    let (positions, triangles) = cube_triangles(6);
    let cube = dir.join("cube.obj");
    write_obj(&cube, &positions, &triangles);
    let mut soup = Vec::new();
    for (i, t) in triangles.iter().enumerate() {
        for (j, &v) in t.iter().enumerate() {
            let wobble = 1e-9 * (((i * 3 + j) * 2654435761 % 1000) as f64 / 500.0 - 1.0);
            soup.push(positions[v].map(|c| c + wobble));
        }
    }
    let soup_triangles: Vec<[usize; 3]> = (0..triangles.len())
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let cracked = dir.join("cracked.obj");
    write_obj(&cracked, &soup, &soup_triangles);
    let run =
        |extra: &[&str], path: &Path| spectrum_json(&[&["--bc", "neumann"], extra].concat(), path);
    let reference = run(&[], &cube);
    assert_eq!(run(&[], &cracked)["components"], triangles.len());
    let welded = run(&["--weld-tolerance", "1e-6"], &cracked);
    assert_eq!(welded["components"], 1);
    assert_eq!(welded["boundary_vertices"], 0);
    assert_eq!(welded["vertices"], reference["vertices"]);
    let (a, b) = (eigenvalues(&welded), eigenvalues(&reference));
    assert!(
        max_relative_difference(&a[1..], &b[1..]) < 1e-6,
        "{a:?} vs {b:?}"
    );
    let conflict = specunion(&[
        "spectrum",
        "--no-weld",
        "--weld-tolerance",
        "1e-6",
        cube.to_str().unwrap(),
    ]);
    assert_eq!(conflict.status.code(), Some(2));
}

/// `--simplify N` decimates a mesh of more than N vertices to about N with its rim in place, and
/// keeps the low spectrum: a 7k-vertex hemisphere decimated to 2,000 vertices stays within 1 % of
/// its own spectrum (the undecimated mesh is within 0.5 % of the analytic one, DESIGN.md §1).
#[test]
fn simplify_keeps_the_rim_and_the_low_spectrum() {
    let dir = scratch("simplify");
    let mesh = spectrum::shapes::hemisphere(48);
    let path = dir.join("hemisphere.obj");
    write_obj(&path, mesh.positions(), mesh.triangles());
    let run = |extra: &[&str]| spectrum_json(extra, &path);
    let full = run(&[]);
    let coarse = run(&["--simplify", "2000"]);
    let vertices = coarse["vertices"].as_u64().unwrap();
    assert!((1900..=2100).contains(&vertices), "{vertices} vertices");
    assert_eq!(coarse["boundary_vertices"], full["boundary_vertices"]);
    assert_eq!(
        coarse["cleaning"]["simplified_vertices"].as_u64().unwrap(),
        full["vertices"].as_u64().unwrap() - vertices
    );
    let (a, b) = (eigenvalues(&coarse), eigenvalues(&full));
    assert!(max_relative_difference(&a, &b) < 0.01, "{a:?} vs {b:?}");
    // A mesh already below the target is left alone.
    let same = run(&["--simplify", "100000"]);
    assert_eq!(same["vertices"], full["vertices"]);
    assert_eq!(eigenvalues(&same), b);
}

/// `--simplify N` thins a point cloud of more than N points to about N, one per voxel, and keeps
/// the low spectrum close to the full cloud's.
#[test]
fn simplify_thins_point_clouds() {
    let dir = scratch("thin");
    let points = spectrum::shapes::fibonacci_hemisphere(20_000, 400);
    let path = dir.join("cap.xyz");
    let text: String = points
        .iter()
        .map(|p| format!("{:e} {:e} {:e}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(&path, text).unwrap();
    let run = |extra: &[&str]| spectrum_json(&[&["-k", "10"], extra].concat(), &path);
    let full = run(&[]);
    let thin = run(&["--simplify", "5000"]);
    let n = thin["vertices"].as_u64().unwrap();
    assert!((4750..=5250).contains(&n), "{n} points kept");
    assert_eq!(
        thin["points"]["thinned_points"].as_u64().unwrap(),
        points.len() as u64 - n
    );
    let (a, b) = (eigenvalues(&thin), eigenvalues(&full));
    let worst = max_relative_difference(&a, &b);
    assert!(worst < 0.03, "{worst}: {a:?} vs {b:?}");
}

/// Issue 34, items 4, 7 and 9: bad usage exits 2; a failed input is said once; eigenvalues come in
/// rows, with a closed surface's rounding-level λ1 printed as 0 (JSON keeps the value).
#[test]
fn text_output_for_people_and_usage_errors_exit_2() {
    let (ico, disk) = (fixture("peer/icosphere.off"), fixture("peer/disk.off"));
    let dir = scratch("for-people");
    let npy = dir.join("v.npy");
    let two = specunion(&["spectrum", "--vectors", npy.to_str().unwrap(), &ico, &disk]);
    assert_eq!(two.status.code(), Some(2), "{}", stderr(&two));
    fails_with(&two, "exactly one input");
    for args in [
        vec!["spectrum", "--tolerance", "0.5", &ico],
        vec!["spectrum", "--mollify", "2", &ico],
        vec![
            "spectrum",
            "--laplacian",
            "tufted",
            "--mass",
            "consistent",
            &ico,
        ],
    ] {
        let out = specunion(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    }

    let text = specunion(&["spectrum", &ico, "no/such/mesh.off"]);
    assert_eq!(text.status.code(), Some(1));
    let (out, err) = (String::from_utf8_lossy(&text.stdout), stderr(&text));
    assert!(!out.contains("no/such/mesh.off"), "stdout: {out}");
    assert_eq!(err.matches("no/such/mesh.off").count(), 1, "{err}");
    // Four rows of five for k = 20, none of them long; λ1 = 0 within the solver's accuracy.
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with('λ') && !l.contains("k = "))
        .collect();
    assert_eq!(rows.len(), 4, "{out}");
    assert!(rows.iter().all(|l| l.chars().count() < 80), "{out}");
    assert_eq!(rows[0].split_whitespace().nth(1), Some("0"), "{out}");
    let exact = json(&specunion(&["spectrum", "--format", "json", &ico]));
    let first = eigenvalues(&exact)[0];
    assert!(
        first != 0.0 && first.abs() < 1e-9,
        "JSON keeps λ1 = {first}"
    );
    // CSV keeps the exact value too, in a short form.
    let csv = specunion(&["spectrum", "--format", "csv", "-k", "3", &ico]);
    let csv = String::from_utf8_lossy(&csv.stdout).into_owned();
    let field = csv.lines().nth(1).unwrap().split(',').nth(6).unwrap();
    let exact3 = json(&specunion(&[
        "spectrum", "--format", "json", "-k", "3", &ico,
    ]));
    assert_eq!(
        field.parse::<f64>().unwrap(),
        eigenvalues(&exact3)[0],
        "{csv}"
    );
    assert!(field.len() < 25, "{csv}");
}

/// Issue 34, items 3 and 8: a small hole under Dirichlet gets a note naming --fill-holes (with a
/// ratio that closes it); a repair asked for is a note, not a warning; a rim is not a hole.
#[test]
fn a_small_dirichlet_hole_gets_a_note_naming_fill_holes() {
    let dir = scratch("hole-note");
    let (hole, _, _) = holed_sphere(&dir);
    let hole = hole.to_str().unwrap();
    let out = specunion(&["spectrum", "-k", "5", hole]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let note = err
        .lines()
        .find(|l| l.starts_with("note:") && l.contains("--fill-holes"))
        .unwrap_or_else(|| panic!("no note naming --fill-holes: {err}"));
    assert!(
        note.contains("λ1 = ") && note.contains("a closed surface has λ1 = 0"),
        "{note}"
    );
    assert!(!err.contains("warning:"), "{err}");
    // The ratio it names closes the hole, and the repair is reported as a note.
    let ratio = note
        .split("--fill-holes ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap();
    let filled = specunion(&["spectrum", "-k", "5", "--fill-holes", ratio, hole]);
    let err = stderr(&filled);
    assert!(filled.status.success(), "{err}");
    assert!(
        err.contains("note:") && err.contains("filled 1 holes") && !err.contains("warning:"),
        "{err}"
    );
    assert!(
        String::from_utf8_lossy(&filled.stdout).contains("0 boundary vertices"),
        "--fill-holes {ratio}"
    );
    // Neumann puts no condition on the hole; a hemisphere's rim is a cut, not a hole.
    let neumann = specunion(&["spectrum", "-k", "5", "--bc", "neumann", hole]);
    assert!(stderr(&neumann).is_empty(), "{}", stderr(&neumann));
    let rim = specunion(&["spectrum", "-k", "5", &fixture("peer/hemisphere.off")]);
    assert!(stderr(&rim).is_empty(), "{}", stderr(&rim));
    // A bowtie vertex split: a note that says what it means and names the alternative.
    let bowtie = dir.join("bowtie.obj");
    write_obj(
        &bowtie,
        &[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ],
        &[[0, 1, 2], [0, 3, 4]],
    );
    let split = specunion(&[
        "spectrum",
        "--bc",
        "neumann",
        "-k",
        "2",
        bowtie.to_str().unwrap(),
    ]);
    let err = stderr(&split);
    assert!(
        err.starts_with("note:") && err.contains("--laplacian tufted") && !err.contains("warning"),
        "{err}"
    );
}

/// Every triangle cut into four at its edges' midpoints, `levels` times, without smoothing: every
/// original triangle stays a plane of many (a body "subdivided three times").
fn flat_subdivision(mesh: &spectrum::Mesh, levels: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let (mut positions, mut triangles) = (mesh.positions().to_vec(), mesh.triangles().to_vec());
    for _ in 0..levels {
        let mut midpoint = std::collections::HashMap::new();
        let mut finer = Vec::with_capacity(4 * triangles.len());
        for t in &triangles {
            let mut m = |a: usize, b: usize| {
                *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (positions[a], positions[b]);
                    positions.push([0, 1, 2].map(|i| 0.5 * (p[i] + q[i])));
                    positions.len() - 1
                })
            };
            let (ab, bc, ca) = (m(t[0], t[1]), m(t[1], t[2]), m(t[2], t[0]));
            finer.extend([[t[0], ab, ca], [ab, t[1], bc], [ca, bc, t[2]], [ab, bc, ca]]);
        }
        triangles = finer;
    }
    (positions, triangles)
}

/// Issue 34, item 1: `--simplify` on a flat-subdivided mesh (whose collapses leave collinear
/// triangles) never opens a closed mesh or changes its components, reaches the target, and keeps
/// the low spectrum; an open mesh keeps its rim.
#[test]
fn simplify_keeps_the_topology_of_subdivided_meshes_and_reaches_the_target() {
    let dir = scratch("simplify-topology");
    let closed = dir.join("closed.obj");
    let (p, t) = flat_subdivision(&spectrum::shapes::icosphere(2), 3);
    write_obj(&closed, &p, &t);
    let open = dir.join("open.obj");
    let (p, t) = flat_subdivision(&spectrum::shapes::hemisphere(6), 3);
    write_obj(&open, &p, &t);
    for (path, targets) in [(&closed, [2500, 5000]), (&open, [2000, 6000])] {
        let full = spectrum_json(&[], path);
        let l = eigenvalues(&full);
        for target in targets {
            let n = target.to_string();
            let out = specunion(&[
                "spectrum",
                "--format",
                "json",
                "--simplify",
                &n,
                path.to_str().unwrap(),
            ]);
            let err = stderr(&out);
            let coarse = json(&out);
            let name = format!("{} to {target}", path.display());
            assert_eq!(
                coarse["boundary_vertices"], full["boundary_vertices"],
                "{name}: {err}"
            );
            assert_eq!(coarse["components"], full["components"], "{name}");
            assert_eq!(coarse["cleaning"]["degenerate_faces"], 0, "{name}");
            assert_eq!(coarse["cleaning"]["simplify_stopped"], false, "{name}");
            let v = coarse["vertices"].as_u64().unwrap() as f64;
            assert!(
                (v / target as f64 - 1.0).abs() < 0.03,
                "{name}: {v} vertices"
            );
            assert!(!err.contains("warning"), "{name}: {err}");
            // λ2..λ20 (λ1 too, on the open mesh) within 2 % of the full mesh's (these meshes are
            // small: at 2,000 vertices λ20 is 1.1-1.3 % off; the broken decimation gave λ1 0.73
            // for 0 on a closed body).
            let c = eigenvalues(&coarse);
            let skip = if l[0].abs() < 1e-9 { 1 } else { 0 };
            assert!(
                max_relative_difference(&c[skip..], &l[skip..]) < 0.02,
                "{name}: {c:?} against {l:?}"
            );
            if skip == 1 {
                assert!(c[0].abs() < 1e-9, "{name}: closed, λ1 = {}", c[0]);
            }
        }
    }
}

/// Issue 34, item 10: `-h` gives one line per flag, `--help` the details, and every command's help
/// ends with examples; every flag has a description.
#[test]
fn help_is_one_line_per_flag_with_examples() {
    for command in [
        &["spectrum"][..],
        &["union"],
        &["chain"],
        &["index", "add"],
        &["index", "list"],
        &["index", "info"],
        &["index", "remove"],
        &["retrieve"],
        &["localize"],
        &["reconstruct"],
    ] {
        let text = |flag: &str| {
            let out = specunion(&[command, &[flag]].concat());
            assert!(out.status.success(), "{command:?} {flag}");
            String::from_utf8(out.stdout).unwrap()
        };
        let (short, long) = (text("-h"), text("--help"));
        // The long form wraps its paragraphs as the source does.
        for line in long.lines() {
            assert!(
                line.chars().count() <= 160,
                "{command:?} --help: a line of {} characters: {line}",
                line.chars().count()
            );
        }
        for line in short.lines() {
            assert!(
                line.chars().count() <= 160,
                "{command:?} -h: a line of {} characters: {line}",
                line.chars().count()
            );
            // A flag line without a description ends right after its value name.
            let t = line.trim_start();
            if t.starts_with("--") || (t.starts_with('-') && t.len() > 2) {
                let described = t.split("  ").filter(|s| !s.trim().is_empty()).count() > 1;
                assert!(described, "{command:?}: no description: {line}");
            }
        }
        let examples = short
            .lines()
            .skip_while(|l| !l.starts_with("Examples:"))
            .filter(|l| l.trim_start().starts_with("specunion "))
            .count();
        assert!(examples >= 2, "{command:?}: {examples} examples\n{short}");
        let detailed = !matches!(command, ["index", "list" | "info" | "remove"]);
        assert!(
            !detailed || long.len() > short.len() + 500,
            "{command:?}: no long help"
        );
    }
}
