//! Shared by the fuzz targets: a file's bytes through the reader of its format, the cleaning, and,
//! for small meshes, the spectrum, as `specunion spectrum` takes a file.

use spectrum::io::{read_bytes, Format};
use spectrum::{compute_spectrum, CleanOptions, EigenOptions, Mesh, Recipe};

/// Meshes up to this many vertices also go through the eigensolver (larger ones only through the
/// reader and the cleaning, so that an input costs milliseconds).
pub const SOLVE_UP_TO: usize = 400;

/// Reads `data` as `format`, cleans it, and solves small meshes; every error is an answer, a panic
/// is a bug.
pub fn mesh(data: &[u8], format: Format) {
    let Ok(soup) = read_bytes(data, format, None) else {
        return;
    };
    let Ok((mesh, _)) = Mesh::from_soup(&soup, &CleanOptions::default()) else {
        return;
    };
    if mesh.vertex_count() <= SOLVE_UP_TO {
        let recipe = Recipe {
            k: 6,
            ..Recipe::default()
        };
        let _ = compute_spectrum(&mesh, &recipe, &EigenOptions::default(), false);
    }
}
