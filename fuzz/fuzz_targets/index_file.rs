#![no_main]
use libfuzzer_sys::fuzz_target;

// An index file (SQLite, as `specunion index add` writes it) opened, listed, checked and searched
// as `index list`, `index info` and `retrieve` do: a damaged file is an error, never a panic.
fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("specunion-fuzz-index-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("shapes.db");
    let _ = std::fs::remove_file(dir.join("shapes.db-journal"));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let Ok(mut index) = retrieve::ShapeIndex::open(&path) else {
        return;
    };
    let _ = index.list();
    let _ = index.info(true);
    let eigenvalues: Vec<f64> = (1..=20).map(|i| i as f64).collect();
    for signature in [retrieve::Signature::Relative, retrieve::Signature::Area] {
        let _ = index.search(
            &retrieve::Query {
                eigenvalues: &eigenvalues,
                recipe: spectrum::Recipe::default(),
                area: Some(1.0),
                signature,
                weights: None,
            },
            5,
        );
    }
});
