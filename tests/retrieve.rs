//! End-to-end tests of `specunion index` and `specunion retrieve`: the real binary on generated
//! meshes (ellipsoids: icospheres with stretched axes, so each has its own spectrum). They test
//! the index's promises (duplicates, a killed writer, a reader during a write, refused files) and
//! that a query finds its shape; accuracy on bodies is the evaluation's job.

mod common;

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{
    eigenvalues, fails_with, json, nonmanifold, ok, refuses_nonmanifold, repo, scratch, specunion,
    stderr, TUFTED_RECIPE,
};
use serde_json::Value;

fn write_off(mesh: &spectrum::Mesh, path: &Path) {
    let mut s = format!("OFF\n{} {} 0\n", mesh.vertex_count(), mesh.face_count());
    for p in mesh.positions() {
        writeln!(s, "{} {} {}", p[0], p[1], p[2]).unwrap();
    }
    for t in mesh.triangles() {
        writeln!(s, "3 {} {} {}", t[0], t[1], t[2]).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// An icosphere (10·4^level + 2 vertices) with axes `a`, as an OFF file.
fn ellipsoid(level: usize, a: [f64; 3], path: &Path) -> String {
    let mesh = spectrum::shapes::icosphere(level)
        .map_positions(|p| [a[0] * p[0], a[1] * p[1], a[2] * p[2]]);
    write_off(&mesh, path);
    path.display().to_string()
}

/// The axes of the i-th test ellipsoid: all distinct in shape, not only in size.
fn axes(i: usize) -> [f64; 3] {
    let t = i as f64;
    [1.0, 1.0 + 0.05 * t, 1.0 / (1.0 + 0.03 * t)]
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn rows(db: &str) -> Vec<Value> {
    json(ok(&specunion(&[
        "index", "list", "--db", db, "--format", "json",
    ])))
    .as_array()
    .unwrap()
    .clone()
}

fn lines_starting(output: &std::process::Output, word: &str) -> usize {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|l| l.starts_with(word))
        .count()
}

/// `specunion retrieve --db DB --format json ARGS...`, which must succeed.
fn retrieve_json(db: &str, args: &[&str]) -> Value {
    let mut all = vec!["retrieve", "--db", db, "--format", "json"];
    all.extend_from_slice(args);
    json(ok(&specunion(&all)))
}

/// A row is whole: k eigenvalues as asked, finite, ascending, with its sizes.
fn assert_whole(row: &Value, k: usize) {
    let l = eigenvalues(row);
    assert_eq!(l.len(), k, "{row}");
    assert!(l.iter().all(|x| x.is_finite()), "{row}");
    assert!(
        l.windows(2).all(|w| w[0] <= w[1] + 1e-9 * w[1].abs()),
        "{row}"
    );
    assert!(row["vertices"].as_u64().unwrap() > 0 && row["area"].as_f64().unwrap() > 0.0);
    assert_eq!(row["content_hash"].as_str().unwrap().len(), 64);
}

#[test]
fn add_list_retrieve_remove() {
    let dir = scratch("roundtrip");
    let shapes = dir.join("shapes");
    std::fs::create_dir_all(shapes.join("sub")).unwrap();
    for i in 0..6 {
        let folder = if i < 4 {
            shapes.clone()
        } else {
            shapes.join("sub")
        };
        ellipsoid(3, axes(i), &folder.join(format!("shape_{i}.off")));
    }
    std::fs::write(shapes.join("notes.txt"), "not a mesh, not listed").unwrap();
    std::fs::write(shapes.join("broken.off"), "OFF\n3 1 0\n0 0 0\n").unwrap();
    let db = s(&dir.join("index.db"));

    // The directory is walked; the broken file is reported with its path and skipped.
    let add = specunion(&[
        "index",
        "add",
        "--db",
        &db,
        "--label",
        "ellipsoid",
        "-k",
        "30",
        &s(&shapes),
    ]);
    assert_eq!(add.status.code(), Some(1), "{}", stderr(&add));
    assert!(stderr(&add).contains("broken.off"), "{}", stderr(&add));
    assert!(
        stderr(&add).contains("6 added") && stderr(&add).contains("1 failed"),
        "{}",
        stderr(&add)
    );
    assert_eq!(lines_starting(&add, "added"), 6);
    let listed = rows(&db);
    assert_eq!(listed.len(), 6);
    for row in &listed {
        assert_whole(row, 30);
        assert_eq!(row["label"], "ellipsoid");
        assert_eq!(row["k"], 30);
        assert_eq!(row["bc"], "dirichlet");
        assert!(Path::new(row["path"].as_str().unwrap()).is_absolute());
    }
    let id_of = |name: &str| {
        listed
            .iter()
            .find(|r| r["path"].as_str().unwrap().ends_with(name))
            .map(|r| r["id"].as_i64().unwrap())
            .unwrap()
    };
    // A closed shape's first eigenvalue is zero (no boundary: the Neumann problem).
    assert!(eigenvalues(&listed[0])[0].abs() < 1e-8);

    // Adding the same content again, under its own path or as a copy, changes nothing.
    let copy = dir.join("copy_of_2.off");
    std::fs::copy(shapes.join("shape_2.off"), &copy).unwrap();
    let again = specunion(&[
        "index",
        "add",
        "--db",
        &db,
        "-k",
        "30",
        &s(&shapes.join("shape_2.off")),
        &s(&copy),
    ]);
    ok(&again);
    assert_eq!(lines_starting(&again, "exists"), 2);
    assert_eq!(rows(&db), listed, "a duplicate add changed the index");

    // The query: shape 3 at twice the size, a file the index has never seen.
    let query = ellipsoid(3, axes(3).map(|a| 2.0 * a), &dir.join("query.off"));
    let auto = retrieve_json(&db, &["--top", "1", &query]);
    assert_eq!(auto["signature"], "relative", "auto is relative");
    let found = retrieve_json(&db, &["--top", "4", "--signature", "area", &query]);
    assert_eq!(found["signature"], "area");
    assert_eq!(found["query"]["source"], "shape");
    assert_eq!(found["compared"], 20);
    assert_eq!(found["searched"], 6);
    assert_eq!(eigenvalues(&found["query"]).len(), 20);
    let matches = found["matches"].as_array().unwrap();
    assert_eq!(matches.len(), 4);
    assert_eq!(matches[0]["id"].as_i64().unwrap(), id_of("shape_3.off"));
    assert_eq!(matches[0]["label"], "ellipsoid");
    let d: Vec<f64> = matches
        .iter()
        .map(|m| m["distance"].as_f64().unwrap())
        .collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]), "{d:?}");
    assert!(
        d[0] < 1e-6 * d[1],
        "the scaled copy is not much nearer: {d:?}"
    );
    // Log is scale-robust too; raw keeps the size, so the copy at twice the size is far.
    let log = retrieve_json(&db, &["--signature", "log", &query]);
    assert_eq!(
        log["matches"][0]["id"].as_i64().unwrap(),
        id_of("shape_3.off")
    );
    assert!(log["matches"][0]["distance"].as_f64().unwrap() < 1e-6);
    let raw = retrieve_json(&db, &["--signature", "raw", &query]);
    assert!(raw["matches"][0]["distance"].as_f64().unwrap() > 1.0);
    // Relative keeps the size too: the copy's every eigenvalue is ¼ of the original's, and the
    // distance to it is |ln ¼| (the closed ellipsoids' λ_1 = 0 left out).
    let relative = retrieve_json(&db, &["--signature", "relative", "--top", "6", &query]);
    let to_copy = relative["matches"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["id"].as_i64().unwrap() == id_of("shape_3.off"))
        .expect("the scaled copy is among the matches")["distance"]
        .as_f64()
        .unwrap();
    assert!((to_copy - 4f64.ln()).abs() < 1e-6, "{to_copy}");
    let text = ok(&specunion(&[
        "retrieve",
        "--db",
        &db,
        "--signature",
        "area",
        &query,
    ]))
    .stdout
    .clone();
    let text = String::from_utf8_lossy(&text);
    assert!(
        text.contains("rank") && text.contains("shape_3.off") && text.contains("signature area"),
        "{text}"
    );

    // Two parts: folded by the embedded whole-body model (the index holds whole shapes); auto is
    // relative for a union too.
    let (a, b) = (
        s(&repo().join("tests/data/peer/bumpy_cap.off")),
        s(&repo().join("tests/data/peer/hemisphere.off")),
    );
    let union = retrieve_json(&db, &["-q", &a, &b]);
    assert_eq!(union["query"]["source"], "union");
    assert_eq!(union["signature"], "relative");
    assert_eq!(union["query"]["parts"].as_array().unwrap().len(), 2);
    assert_eq!(union["query"]["model"]["source"], "embedded whole-body");
    let general = retrieve_json(&db, &["--route", "general", "-q", &a, &b]);
    assert_eq!(general["query"]["model"]["source"], "embedded");
    assert_ne!(
        general["query"]["eigenvalues"],
        union["query"]["eigenvalues"]
    );
    assert_eq!(union["matches"].as_array().unwrap().len(), 6);
    // The union's interval weighs each eigenvalue by its 1 / log-sd, unless --unweighted.
    assert_eq!(union["weighted"], true);
    assert!(union["query"]["spread"].as_f64().unwrap() > 0.0);
    let plain = retrieve_json(&db, &["--unweighted", "-q", &a, &b]);
    assert_eq!(plain["weighted"], false);
    assert_eq!(plain["query"]["eigenvalues"], union["query"]["eigenvalues"]);
    assert_ne!(
        plain["matches"][0]["distance"],
        union["matches"][0]["distance"]
    );
    let area = specunion(&["retrieve", "--db", &db, "--signature", "area", "-q", &a, &b]);
    assert_eq!(area.status.code(), Some(1));
    fails_with(&area, "--signature relative");
    // More eigenvalues than the index holds.
    let long = specunion(&["retrieve", "--db", &db, "--eigenvalues", "40", &query]);
    assert_eq!(long.status.code(), Some(1));
    fails_with(&long, "at least 40 eigenvalues");

    // Info, then remove by id and by directory.
    let info = ok(&specunion(&["index", "info", "--db", &db]))
        .stdout
        .clone();
    let info = String::from_utf8_lossy(&info);
    assert!(
        info.contains("6 shapes") && info.contains("integrity: ok"),
        "{info}"
    );
    let id0 = id_of("shape_0.off").to_string();
    let removed = specunion(&[
        "index",
        "remove",
        "--db",
        &db,
        &id0,
        &s(&shapes.join("sub")),
    ]);
    ok(&removed);
    assert_eq!(lines_starting(&removed, "removed"), 3);
    let left: Vec<i64> = rows(&db)
        .iter()
        .map(|r| r["id"].as_i64().unwrap())
        .collect();
    assert_eq!(left.len(), 3);
    assert!(!left.contains(&id_of("shape_0.off")) && !left.contains(&id_of("shape_5.off")));
    let nothing = specunion(&["index", "remove", "--db", &db, "9999"]);
    assert_eq!(nothing.status.code(), Some(1));
    // The removed shape is no longer found.
    let found = retrieve_json(&db, &[&s(&shapes.join("shape_0.off"))]);
    assert_eq!(found["searched"], 3);
    assert_ne!(
        found["matches"][0]["id"].as_i64().unwrap(),
        id_of("shape_0.off")
    );
}

/// Rows in the index, read directly (a second connection, as any reader).
fn count(db: &str) -> i64 {
    let c = rusqlite::Connection::open_with_flags(db, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
        .unwrap();
    c.query_row("SELECT count(*) FROM shapes", [], |r| r.get(0))
        .unwrap_or(0)
}

#[test]
fn a_killed_writer_loses_nothing_committed_and_leaves_no_half_row() {
    let dir = scratch("killed");
    let shapes = dir.join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    let n = 24;
    for i in 0..n {
        // 10,242 vertices each: slow enough that the kill lands mid-batch.
        ellipsoid(5, axes(i), &shapes.join(format!("shape_{i:02}.off")));
    }
    let db = s(&dir.join("index.db"));
    let mut writer = Command::new(env!("CARGO_BIN_EXE_specunion"))
        .args(["index", "add", "--db", &db, "-j", "1", "-q", &s(&shapes)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !Path::new(&db).exists() || count(&db) < 3 {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the writer made no progress"
        );
        assert!(
            writer.try_wait().unwrap().is_none(),
            "the writer ended before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // A reader while the writer works: a consistent list of whole rows.
    let during = rows(&db);
    assert!(during.len() >= 3);
    during.iter().for_each(|r| assert_whole(r, 50));
    writer.kill().unwrap(); // SIGKILL: no chance to clean up
    writer.wait().unwrap();

    let info = specunion(&["index", "info", "--db", &db]);
    assert!(
        String::from_utf8_lossy(&info.stdout).contains("integrity: ok"),
        "{}",
        stderr(&info)
    );
    ok(&info);
    let after = rows(&db);
    assert!(
        after.len() >= during.len() && after.len() < n,
        "{} rows",
        after.len()
    );
    assert_eq!(after[..during.len()], during[..], "a committed row changed");
    for row in &after {
        assert_whole(row, 50);
    }
    // A committed spectrum is the one the engine computes.
    let first = after[0]["path"].as_str().unwrap();
    let fresh = json(ok(&specunion(&[
        "spectrum", "-k", "50", "--format", "json", first,
    ])));
    let (stored, computed) = (eigenvalues(&after[0]), eigenvalues(&fresh));
    for (a, b) in stored.iter().zip(&computed) {
        assert!(
            (a - b).abs() <= 1e-12 * b.abs().max(1.0),
            "{stored:?} vs {computed:?}"
        );
    }
    // The killed writer never refreshed the cached signatures: a query rebuilds them.
    let found = retrieve_json(&db, &["--top", "1", first]);
    assert_eq!(found["matches"][0]["id"], after[0]["id"]);
    // Adding the batch again completes it: the committed rows are reported, not recomputed.
    let resumed = specunion(&["index", "add", "--db", &db, "-q", &s(&shapes)]);
    ok(&resumed);
    assert_eq!(lines_starting(&resumed, "exists"), after.len());
    assert_eq!(lines_starting(&resumed, "added"), n - after.len());
    assert_eq!(rows(&db).len(), n);
}

/// An index of `n` small ellipsoids in `dir`.
fn small_index(dir: &Path, n: usize) -> String {
    index_of_ellipsoids(dir, 2, (0..n).map(axes))
}

/// An index of icosphere(`level`) ellipsoids with the given axes, `shapes/e000.off`, ... in `dir`.
fn index_of_ellipsoids(
    dir: &Path,
    level: usize,
    all_axes: impl Iterator<Item = [f64; 3]>,
) -> String {
    let shapes = dir.join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    for (i, a) in all_axes.enumerate() {
        ellipsoid(level, a, &shapes.join(format!("e{i:03}.off")));
    }
    let db = s(&dir.join("index.db"));
    ok(&specunion(&[
        "index",
        "add",
        "--db",
        &db,
        "-q",
        &s(&shapes),
    ]));
    db
}

#[test]
fn damaged_foreign_missing_and_newer_files_are_refused() {
    let dir = scratch("refused");
    let mesh = ellipsoid(2, axes(1), &dir.join("mesh.off"));
    let refused = |db: &str, needle: &str| {
        for args in [
            vec!["index", "list", "--db", db],
            vec!["index", "info", "--db", db],
            vec!["index", "add", "--db", db, &mesh],
            vec!["retrieve", "--db", db, &mesh],
        ] {
            let out = specunion(&args);
            assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
            assert!(
                stderr(&out).contains(needle) && stderr(&out).contains(db),
                "{args:?}: {}",
                stderr(&out)
            );
        }
    };
    // Random bytes.
    let junk = s(&dir.join("junk.db"));
    let bytes: Vec<u8> = (0..16384u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 11) as u8)
        .collect();
    std::fs::write(&junk, &bytes).unwrap();
    refused(&junk, "not an SQLite database");
    assert_eq!(
        std::fs::read(&junk).unwrap(),
        bytes,
        "a refused file was modified"
    );

    // A truncated index.
    let db = small_index(&dir.join("good"), 80);
    let whole = std::fs::read(&db).unwrap();
    let truncated = s(&dir.join("truncated.db"));
    std::fs::write(&truncated, &whole[..whole.len() / 2]).unwrap();
    for args in [
        ["index", "list", "--db", &truncated],
        ["index", "info", "--db", &truncated],
    ] {
        let out = specunion(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("damaged")
                || String::from_utf8_lossy(&out.stdout).contains("integrity: ***"),
            "{args:?}: {}",
            stderr(&out)
        );
    }

    // Another program's SQLite file.
    let other = s(&dir.join("other.db"));
    rusqlite::Connection::open(&other)
        .unwrap()
        .execute_batch("CREATE TABLE t (x)")
        .unwrap();
    refused(&other, "not a specunion index");

    // A newer schema: refused, and left as it was.
    let newer = s(&dir.join("newer.db"));
    std::fs::copy(&db, &newer).unwrap();
    rusqlite::Connection::open(&newer)
        .unwrap()
        .pragma_update(None, "user_version", 99)
        .unwrap();
    refused(&newer, "schema version 99");
    assert_eq!(
        rusqlite::Connection::open(&newer)
            .unwrap()
            .query_row("SELECT count(*) FROM shapes", [], |r| r.get::<_, i64>(0))
            .unwrap(),
        80
    );

    // No file: only `index add` creates one.
    let missing = s(&dir.join("missing.db"));
    for args in [
        vec!["index", "list", "--db", &missing],
        vec!["index", "remove", "--db", &missing, "1"],
        vec!["retrieve", "--db", &missing, &mesh],
    ] {
        let out = specunion(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(stderr(&out).contains("no such index"), "{}", stderr(&out));
    }
    assert!(!Path::new(&missing).exists());
}

#[test]
fn a_query_list_answers_every_query_in_order_and_reports_the_bad_one() {
    let dir = scratch("retrieve-queries");
    let db = small_index(&dir, 5);
    let one = s(&dir.join("shapes/e002.off"));
    let (a, b) = (
        s(&repo().join("tests/data/peer/bumpy_cap.off")),
        s(&repo().join("tests/data/peer/hemisphere.off")),
    );
    let list = dir.join("queries.csv");
    std::fs::write(
        &list,
        format!("parts\n{one}\n{a}, {b}\nmissing.off\n{b},{a}\n"),
    )
    .unwrap();
    let out = specunion(&[
        "retrieve",
        "--db",
        &db,
        "--top",
        "3",
        "-q",
        "--queries",
        &s(&list),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("missing.off"), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("1 of 4 queries failed"),
        "{}",
        stderr(&out)
    );
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    // One part: plain ShapeDNA finds the shape itself.
    assert_eq!(lines[0]["query"]["source"], "shape");
    assert!(lines[0]["matches"][0]["path"]
        .as_str()
        .unwrap()
        .ends_with("e002.off"));
    assert!(lines[0]["matches"][0]["distance"].as_f64().unwrap() < 1e-9);
    assert_eq!(lines[0]["matches"].as_array().unwrap().len(), 3);
    // Two parts: the same answer as the one-query command.
    let single = retrieve_json(&db, &["--top", "3", "-q", &a, &b]);
    assert_eq!(lines[1]["query"]["source"], "union");
    assert_eq!(
        lines[1]["query"]["eigenvalues"],
        single["query"]["eigenvalues"]
    );
    assert_eq!(lines[1]["matches"], single["matches"]);
    // The bad query: its parts and why, in its place.
    assert!(lines[2]["parts"][0]
        .as_str()
        .unwrap()
        .ends_with("missing.off"));
    assert!(lines[2]["error"].as_str().unwrap().contains("missing.off"));
    assert!(lines[2].get("matches").is_none());
    // The union model is commutative: the reversed pair gives the same union.
    let (x, y) = (
        eigenvalues(&lines[1]["query"]),
        eigenvalues(&lines[3]["query"]),
    );
    assert!(
        x.iter()
            .zip(&y)
            .all(|(p, q)| (p - q).abs() <= 1e-9 * p.abs()),
        "{x:?} {y:?}"
    );
    // A list without queries is an error, not an empty success.
    std::fs::write(&list, "# nothing\n").unwrap();
    let empty = specunion(&["retrieve", "--db", &db, "--queries", &s(&list)]);
    assert_eq!(empty.status.code(), Some(1));
    fails_with(&empty, "nothing in the query list");
}

#[test]
fn a_point_cloud_query_searches_the_meshes() {
    let dir = scratch("cloud-query");
    let db = index_of_ellipsoids(&dir, 3, (0..6).map(|i| axes(2 * i)));
    // Ellipsoid 3 given as its vertices only: another discretization of the same shape.
    let mesh = spectrum::shapes::icosphere(3).map_positions(|p| {
        let a = axes(6);
        [a[0] * p[0], a[1] * p[1], a[2] * p[2]]
    });
    let mut xyz = String::new();
    for p in mesh.positions() {
        writeln!(xyz, "{} {} {}", p[0], p[1], p[2]).unwrap();
    }
    let cloud = dir.join("e003_points.xyz");
    std::fs::write(&cloud, xyz).unwrap();
    let out = specunion(&["retrieve", "--db", &db, "--format", "json", &s(&cloud)]);
    let answer = json(ok(&out));
    assert_eq!(answer["query"]["laplacian"], "point-cloud");
    let top = answer["matches"][0]["path"].as_str().unwrap();
    assert!(top.ends_with("e003.off"), "{answer}");
    let warning = stderr(&out);
    assert!(warning.contains("point-cloud Laplacian"), "{warning}");
}

#[test]
fn a_query_in_other_units_is_warned_about() {
    let dir = scratch("units");
    let db = small_index(&dir, 4);
    let same = ellipsoid(2, axes(1), &dir.join("same.off"));
    let a = axes(1);
    let millimetres = ellipsoid(2, a.map(|x| 1000.0 * x), &dir.join("mm.off"));
    let quiet = specunion(&["retrieve", "--db", &db, &same]);
    assert!(!stderr(ok(&quiet)).contains("units"), "{}", stderr(&quiet));
    let warned = specunion(&["retrieve", "--db", &db, &millimetres]);
    let message = stderr(ok(&warned));
    assert!(
        message.contains("mm.off") && message.contains("other units"),
        "{message}"
    );
    // The area signature removes the scale: no warning, and the shape is found.
    let area = retrieve_json(&db, &["--signature", "area", &millimetres]);
    assert!(
        area["matches"][0]["path"]
            .as_str()
            .unwrap()
            .ends_with("e001.off"),
        "{area}"
    );
}

/// Scan repairs are part of a row's identity: the same file added with them replaces its row (as
/// an edited file does) with the repaired spectrum, and added with them again is a no-op.
#[test]
fn repairs_are_part_of_a_rows_identity() {
    let dir = scratch("repairs");
    let db = small_index(&dir, 2);
    let file = s(&dir.join("shapes/e000.off"));
    let add = |extra: &[&str]| {
        let mut args = vec!["index", "add", "--db", &db];
        args.extend_from_slice(extra);
        args.push(&file);
        let out = specunion(&args);
        ok(&out);
        ["added", "replaced", "exists"].map(|word| lines_starting(&out, word))
    };
    assert_eq!(add(&[]), [0, 0, 1]);
    assert_eq!(add(&["--min-component", "0.5"]), [0, 1, 0]);
    assert_eq!(add(&["--min-component", "0.5"]), [0, 0, 1]);
    let listed = rows(&db);
    assert_eq!(listed.len(), 2);
    let hashes: Vec<&str> = listed
        .iter()
        .map(|r| r["content_hash"].as_str().unwrap())
        .collect();
    assert!(
        hashes.iter().any(|h| h.ends_with("+min-component=0.5")),
        "{hashes:?}"
    );
}

/// Issue 34, items 2, 7 and 9: `index add` takes the recipe flags `spectrum` takes (the way out it
/// names for a non-manifold mesh works); a query list's first row of unresolved paths is a query,
/// not a header, and each failure is said once; an empty index says so.
#[test]
fn index_add_takes_the_recipe_flags_and_query_lists_keep_every_row() {
    let dir = scratch("first-hour");
    let db = s(&dir.join("index.db"));
    let nm = nonmanifold();
    refuses_nonmanifold(&specunion(&["index", "add", "--db", &db, &nm]));
    let empty = ok(&specunion(&["index", "list", "--db", &db])).clone();
    assert!(
        String::from_utf8_lossy(&empty.stdout).contains("empty index"),
        "{}",
        String::from_utf8_lossy(&empty.stdout)
    );
    let added = specunion(&[&["index", "add", "--db", &db][..], &TUFTED_RECIPE, &[&nm]].concat());
    assert!(added.status.success(), "{}", stderr(&added));
    let listed = rows(&db);
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0]["laplacian"], "tufted");
    assert_eq!(listed[0]["bc"], "neumann");
    // The same eigenvalues as `spectrum` with the same flags.
    let spectrum = json(ok(&specunion(
        &[
            &["spectrum", "--format", "json"][..],
            &TUFTED_RECIPE,
            &[&nm],
        ]
        .concat(),
    )));
    assert_eq!(listed[0]["eigenvalues"], spectrum["eigenvalues"]);
    let usage = specunion(&[
        "index",
        "add",
        "--db",
        &db,
        "--laplacian",
        "tufted",
        "--mass",
        "consistent",
        &nm,
    ]);
    assert_eq!(usage.status.code(), Some(2), "{}", stderr(&usage));

    // Forty rows, the first with paths that do not resolve: forty queries, forty answers.
    let small = small_index(&dir.join("small"), 3);
    let one = s(&dir.join("small/shapes/e001.off"));
    let mut list = String::from("missing/first.off\n");
    for _ in 0..38 {
        list.push_str(&format!("{one}\n"));
    }
    list.push_str("missing/last.off\n");
    let path = dir.join("queries.csv");
    std::fs::write(&path, &list).unwrap();
    let out = specunion(&["retrieve", "--db", &small, "--queries", &s(&path)]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(err.contains("2 of 40 queries failed"), "{err}");
    assert_eq!(err.matches("missing/first.off").count(), 1, "{err}");
    assert_eq!(err.matches("missing/last.off").count(), 1, "{err}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 40);
}

/// Issue 34, item 6: under `--signature auto` a query in millimetres against an index in metres
/// (10⁶× apart) is compared without the scale, and the command says so; an explicit
/// `--signature relative` keeps the scale, with the warning.
#[test]
fn auto_compares_a_query_in_other_units_without_the_scale() {
    let dir = scratch("auto-units");
    let db = small_index(&dir, 4);
    let millimetres = ellipsoid(2, axes(1).map(|x| 1000.0 * x), &dir.join("mm.off"));
    let out = specunion(&["retrieve", "--db", &db, "--format", "json", &millimetres]);
    let found = json(ok(&out));
    assert_eq!(found["signature"], "log", "{found}");
    assert!(
        found["matches"][0]["path"]
            .as_str()
            .unwrap()
            .ends_with("e001.off"),
        "{found}"
    );
    let err = stderr(&out);
    assert!(
        err.contains("note:") && err.contains("--signature auto compares without the scale"),
        "{err}"
    );
    let kept = specunion(&[
        "retrieve",
        "--db",
        &db,
        "--format",
        "json",
        "--signature",
        "relative",
        &millimetres,
    ]);
    assert_eq!(json(ok(&kept))["signature"], "relative");
    assert!(stderr(&kept).contains("warning:"), "{}", stderr(&kept));
    // The same shape in the same units stays relative.
    let same = ellipsoid(2, axes(1), &dir.join("same.off"));
    let plain = retrieve_json(&db, &[&same]);
    assert_eq!(plain["signature"], "relative");
}

/// Issue 34, item 5: a JSON array of two spectra (`spectrum --format json A B`) is the union query
/// of its two parts, as the two files are.
#[test]
fn a_json_array_of_parts_is_a_union_query() {
    let dir = scratch("array-query");
    let db = small_index(&dir, 3);
    let (a, b) = (
        s(&repo().join("tests/data/peer/bumpy_cap.off")),
        s(&repo().join("tests/data/peer/hemisphere.off")),
    );
    let both = dir.join("ab.json");
    let written = ok(&specunion(&["spectrum", "--format", "json", &a, &b]))
        .stdout
        .clone();
    std::fs::write(&both, written).unwrap();
    let from_array = retrieve_json(&db, &[&s(&both)]);
    let from_files = retrieve_json(&db, &[&a, &b]);
    assert_eq!(from_array["query"]["source"], "union");
    assert_eq!(
        from_array["query"]["eigenvalues"],
        from_files["query"]["eigenvalues"]
    );
    assert_eq!(from_array["matches"], from_files["matches"]);
}

/// Each match's margin over the next other label: 1 − d / d_next, 1 for an exact match, absent
/// where no other label follows among the matches returned.
#[test]
fn matches_report_their_margin_over_the_next_label() {
    let dir = scratch("margins");
    let shapes = dir.join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    let db = s(&dir.join("index.db"));
    for (i, label) in ["p", "p", "q"].iter().enumerate() {
        let path = s(&shapes.join(format!("e{i}.off")));
        ellipsoid(2, axes(i), shapes.join(format!("e{i}.off")).as_path());
        ok(&specunion(&[
            "index", "add", "--db", &db, "-q", "--label", label, &path,
        ]));
    }
    let query = s(&shapes.join("e0.off"));
    let found = retrieve_json(&db, &["--top", "3", &query]);
    let m = found["matches"].as_array().unwrap();
    assert_eq!(m[0]["label"], "p");
    assert_eq!(
        m[0]["margin"].as_f64().unwrap(),
        1.0,
        "an exact match: {}",
        m[0]
    );
    let q = m.iter().position(|x| x["label"] == "q").unwrap();
    for (i, x) in m.iter().enumerate() {
        let d = x["distance"].as_f64().unwrap();
        match (x["label"] == "p", i < q) {
            (true, true) => {
                let next = m[q]["distance"].as_f64().unwrap();
                assert!((x["margin"].as_f64().unwrap() - (1.0 - d / next)).abs() < 1e-12);
            }
            _ if m[i + 1..].iter().all(|y| y["label"] == x["label"]) => {
                assert!(x.get("margin").is_none(), "{x}")
            }
            _ => assert!(x["margin"].as_f64().is_some()),
        }
    }
    let text = String::from_utf8_lossy(&ok(&specunion(&["retrieve", "--db", &db, &query])).stdout)
        .into_owned();
    assert!(
        text.contains("margin") && text.contains("100.0 %"),
        "{text}"
    );
}
