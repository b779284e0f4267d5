//! Helpers shared by the end-to-end tests (`mod common;` in each): run the real binary, give each
//! test a scratch folder, read JSON output.

#![allow(dead_code)] // each test crate uses some of them

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

/// Runs `specunion` with `args` to completion.
pub fn specunion(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_specunion"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The workspace root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh, empty directory for one test of this test crate.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "specunion-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// `output`, after asserting that the command succeeded.
pub fn ok(output: &Output) -> &Output {
    assert!(output.status.success(), "failed: {}", stderr(output));
    output
}

/// Asserts that the command failed and that its stderr names `needle` (printed when it does not).
pub fn fails_with(output: &Output, needle: &str) {
    assert!(!output.status.success(), "succeeded: {}", stderr(output));
    let message = stderr(output);
    assert!(message.contains(needle), "{needle:?} not in: {message}");
}

/// Stdout as JSON (panics with stdout and stderr when it is not).
pub fn json(output: &Output) -> Value {
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&output.stdout),
            stderr(output)
        )
    })
}

/// A JSON array of numbers.
pub fn numbers(array: &Value) -> Vec<f64> {
    array
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// A record's `eigenvalues` array.
pub fn eigenvalues(record: &Value) -> Vec<f64> {
    numbers(&record["eigenvalues"])
}

/// `tests/data/peer/robust_nonmanifold.off`: a mesh with non-manifold edges, which the cotangent
/// Laplacian refuses and [`TUFTED_RECIPE`] takes.
pub fn nonmanifold() -> String {
    repo()
        .join("tests/data/peer/robust_nonmanifold.off")
        .display()
        .to_string()
}

/// The recipe flags that take [`nonmanifold`]: the tufted Laplacian, Neumann, k = 4.
pub const TUFTED_RECIPE: [&str; 6] = ["--laplacian", "tufted", "--bc", "neumann", "-k", "4"];

/// Asserts that a command refused [`nonmanifold`] as an input failure (exit 1), naming the flag
/// that takes it.
pub fn refuses_nonmanifold(output: &Output) {
    assert_eq!(output.status.code(), Some(1), "{}", stderr(output));
    fails_with(output, "--laplacian tufted");
}
