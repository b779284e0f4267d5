//! Expanding the command line's files and directories into a list of mesh files.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Extensions read as meshes or point clouds, lower case (`.txt` only when named explicitly).
pub const MESH_EXTENSIONS: [&str; 9] = [
    "obj", "gltf", "glb", "ply", "off", "stl", "xyz", "pts", "asc",
];

/// Files as given (any extension: the reader reports an unknown one), directories searched
/// recursively for files with a mesh extension, each directory's files in sorted order.
pub fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let before = files.len();
            collect_dir(input, &mut files)?;
            if files.len() == before {
                bail!(
                    "{}: no mesh files (.{}) in this directory",
                    input.display(),
                    MESH_EXTENSIONS.join(", .")
                );
            }
        } else {
            files.push(input.clone());
        }
    }
    Ok(files)
}

fn collect_dir(dir: &Path, files: &mut Vec<PathBuf>) -> Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot list the directory", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            collect_dir(&path, files)?;
        } else if has_mesh_extension(&path) {
            files.push(path);
        }
    }
    Ok(())
}

fn has_mesh_extension(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| MESH_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}
