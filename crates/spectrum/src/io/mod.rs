//! Reading mesh files into a polygon soup.
//!
//! Every reader returns a [`PolygonSoup`]: positions exactly as stored in the file (f64, file units,
//! glTF node transforms applied) and polygons as indices into them. Nothing is welded, triangulated or
//! cleaned here; `Mesh::from_soup` does that, once, for every format alike.
//!
//! Each reader takes the whole file as one byte slice and makes one pass over it; the cost is
//! O(file size), and no allocation is sized from a header count without first checking that the
//! file is long enough to hold it.

use std::path::Path;

pub mod gltf;
pub mod obj;
pub mod off;
pub mod ply;
pub mod stl;
pub mod xyz;

/// Vertex positions and polygons, as read from a file.
///
/// Polygon `f` has the vertex indices `indices[offsets[f]..offsets[f + 1]]`; `offsets` has one more
/// entry than there are polygons and starts at 0. Indices are *not* checked against `positions.len()`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolygonSoup {
    pub positions: Vec<[f64; 3]>,
    pub indices: Vec<usize>,
    pub offsets: Vec<usize>,
}

impl PolygonSoup {
    /// An empty soup (no positions, no polygons).
    pub fn new() -> Self {
        Self {
            positions: Vec::new(),
            indices: Vec::new(),
            offsets: vec![0],
        }
    }

    /// Number of polygons.
    pub fn polygon_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The vertex indices of polygon `f`.
    pub fn polygon(&self, f: usize) -> &[usize] {
        &self.indices[self.offsets[f]..self.offsets[f + 1]]
    }

    /// Appends one polygon.
    pub fn push_polygon(&mut self, vertices: &[usize]) {
        self.indices.extend_from_slice(vertices);
        self.offsets.push(self.indices.len());
    }
}

/// Why a file could not be read. The caller adds the path.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read the file: {0}")]
    Io(#[from] std::io::Error),
    #[error(
        "unrecognised extension {0:?}; expected .obj, .gltf, .glb, .ply, .off, .stl, or a point \
         cloud .xyz, .pts, .txt, .asc"
    )]
    UnknownFormat(String),
    #[error("not a valid {format} file: {message}")]
    Parse {
        format: &'static str,
        message: String,
    },
    /// A glTF buffer stored in a separate file that could not be read.
    #[error("cannot read the glTF buffer {uri:?} ({path}): {source}")]
    ExternalBuffer {
        uri: String,
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

impl LoadError {
    /// A [`LoadError::Parse`] for `format`.
    pub(crate) fn parse(format: &'static str, message: impl Into<String>) -> Self {
        LoadError::Parse {
            format,
            message: message.into(),
        }
    }
}

/// The file formats that [`read_bytes`] understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Wavefront `.obj`.
    Obj,
    /// glTF 2.0 JSON (`.gltf`), buffers embedded as data URIs or in files beside it.
    Gltf,
    /// Binary glTF 2.0 (`.glb`).
    Glb,
    /// Stanford `.ply`: ascii, binary little- or big-endian.
    Ply,
    /// Object File Format `.off` (ascii).
    Off,
    /// Stereolithography `.stl`: ascii or binary.
    Stl,
    /// Point-cloud text, `x y z` per line (`.xyz`, `.pts`, `.txt`, `.asc`).
    Xyz,
}

impl Format {
    /// The format named by a file extension (without the dot), case-insensitive.
    pub fn from_extension(extension: &str) -> Option<Format> {
        let e = extension.to_ascii_lowercase();
        Some(match e.as_str() {
            "obj" => Format::Obj,
            "gltf" => Format::Gltf,
            "glb" => Format::Glb,
            "ply" => Format::Ply,
            "off" => Format::Off,
            "stl" => Format::Stl,
            "xyz" | "pts" | "txt" | "asc" => Format::Xyz,
            _ => return None,
        })
    }

    /// The format of `path`, from its extension.
    pub fn from_path(path: &Path) -> Result<Format, LoadError> {
        let extension = path
            .extension()
            .map(|e| e.to_string_lossy())
            .unwrap_or_default();
        Format::from_extension(&extension).ok_or_else(|| LoadError::UnknownFormat(extension.into()))
    }

    /// The name used in error messages.
    pub fn name(self) -> &'static str {
        match self {
            Format::Obj => obj::FORMAT,
            Format::Gltf => gltf::FORMAT,
            Format::Glb => gltf::FORMAT_GLB,
            Format::Ply => ply::FORMAT,
            Format::Off => off::FORMAT,
            Format::Stl => stl::FORMAT,
            Format::Xyz => xyz::FORMAT,
        }
    }
}

/// Reads the mesh file at `path`, choosing the reader by its extension (case-insensitive).
///
/// The file is read into memory once. External glTF buffers are looked up beside the file.
pub fn read_path(path: &Path) -> Result<PolygonSoup, LoadError> {
    let format = Format::from_path(path)?;
    let bytes = std::fs::read(path)?;
    read_bytes(&bytes, format, path.parent())
}

/// Parses the contents of a mesh file of the given format.
///
/// `base_dir` is where a glTF file's external buffers are looked up; with `None`, only embedded
/// (data URI) buffers can be read. The other formats ignore it.
pub fn read_bytes(
    bytes: &[u8],
    format: Format,
    base_dir: Option<&Path>,
) -> Result<PolygonSoup, LoadError> {
    match format {
        Format::Obj => obj::read(bytes),
        Format::Gltf => gltf::read(bytes, base_dir),
        Format::Glb => gltf::read_glb(bytes, base_dir),
        Format::Ply => ply::read(bytes),
        Format::Off => off::read(bytes),
        Format::Stl => stl::read(bytes),
        Format::Xyz => xyz::read(bytes),
    }
}

/// Lines of a text file with 1-based line numbers; `\n` and `\r\n` endings are removed.
#[derive(Clone)]
struct TextLines<'a> {
    rest: &'a [u8],
    number: usize,
}

impl<'a> TextLines<'a> {
    /// Lines of `text`, the first numbered `first_number`.
    fn new(text: &'a [u8], first_number: usize) -> Self {
        Self {
            rest: text,
            number: first_number.saturating_sub(1),
        }
    }
}

impl<'a> Iterator for TextLines<'a> {
    type Item = (usize, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let (line, rest) = match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&self.rest[..i], &self.rest[i + 1..]),
            None => (self.rest, &self.rest[self.rest.len()..]),
        };
        self.rest = rest;
        self.number += 1;
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        Some((self.number, line))
    }
}

/// Whitespace-separated tokens of one line.
fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

/// `line` without a `#` comment.
fn strip_comment(line: &[u8]) -> &[u8] {
    match line.iter().position(|&b| b == b'#') {
        Some(i) => &line[..i],
        None => line,
    }
}

/// A decimal number; `nan`, `inf` and `infinity` (any case, signed) are accepted.
fn parse_f64(token: &[u8]) -> Option<f64> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// A decimal integer, optionally signed.
fn parse_i64(token: &[u8]) -> Option<i64> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// A token as it should appear in an error message: quoted, at most 40 characters.
fn show(token: &[u8]) -> String {
    let text = String::from_utf8_lossy(token);
    if text.chars().count() > 40 {
        let short: String = text.chars().take(40).collect();
        format!("{short:?}...")
    } else {
        format!("{text:?}")
    }
}

/// `n` followed by the noun, pluralised: "1 vertex", "3 vertices", "2 faces".
fn count_of(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else if noun == "vertex" {
        format!("{n} vertices")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn fixture(name: &str) -> PathBuf {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/formats/"
        ))
        .join(name)
    }

    fn read_fixture(name: &str) -> PolygonSoup {
        match read_path(&fixture(name)) {
            Ok(soup) => soup,
            Err(e) => panic!("{name}: {e}"),
        }
    }

    /// Corner positions of the fan triangulation (0, i, i + 1) of every polygon.
    fn triangle_corners(soup: &PolygonSoup) -> Vec<[f64; 3]> {
        let mut corners = Vec::new();
        for f in 0..soup.polygon_count() {
            let p = soup.polygon(f);
            for i in 1..p.len().saturating_sub(1) {
                for v in [p[0], p[i], p[i + 1]] {
                    corners.push(soup.positions[v]);
                }
            }
        }
        corners
    }

    /// Sorts positions by their coordinates rounded to 1e-4. The fixture's coordinates lie on a
    /// 1e-3 grid (see make_formats.py), so f32 rounding and transforms cannot change the order.
    fn sorted(mut points: Vec<[f64; 3]>) -> Vec<[f64; 3]> {
        let key = |p: &[f64; 3]| p.map(|c| (c * 1e4).round() as i64);
        points.sort_by_key(key);
        points
    }

    fn diagonal(points: &[[f64; 3]]) -> f64 {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
    }

    fn assert_close(name: &str, a: &[[f64; 3]], b: &[[f64; 3]], tolerance: f64) {
        assert_eq!(a.len(), b.len(), "{name}: different number of points");
        for (i, (p, q)) in a.iter().zip(b).enumerate() {
            for k in 0..3 {
                assert!(
                    (p[k] - q[k]).abs() <= tolerance,
                    "{name}: point {i} differs: {p:?} vs {q:?}"
                );
            }
        }
    }

    #[test]
    fn all_fixtures_agree() {
        let reference = read_fixture("shape.obj");
        assert!(reference.polygon_count() > 200);
        assert!(
            (0..reference.polygon_count()).any(|f| reference.polygon(f).len() == 4),
            "the OBJ fixture should contain quads"
        );
        let tolerance = 1e-6 * diagonal(&reference.positions);

        // Indexed formats: the same polygons, in the same order, with the same corner positions.
        let corners = |soup: &PolygonSoup| -> Vec<Vec<[f64; 3]>> {
            (0..soup.polygon_count())
                .map(|f| soup.polygon(f).iter().map(|&v| soup.positions[v]).collect())
                .collect()
        };
        let expected = corners(&reference);
        for name in [
            "shape.off",
            "shape_ascii.ply",
            "shape_le.ply",
            "shape_be.ply",
        ] {
            let soup = read_fixture(name);
            assert_eq!(soup.polygon_count(), reference.polygon_count(), "{name}");
            assert_eq!(soup.positions.len(), reference.positions.len(), "{name}");
            let got = corners(&soup);
            for (f, (p, q)) in got.iter().zip(&expected).enumerate() {
                assert_close(&format!("{name} polygon {f}"), p, q, tolerance);
            }
        }

        // Triangle formats: the same multiset of triangle corners as the OBJ's fan triangulation.
        let expected = sorted(triangle_corners(&reference));
        for name in [
            "shape_ascii.stl",
            "shape_binary.stl",
            "shape.gltf",
            "shape.glb",
        ] {
            let soup = read_fixture(name);
            assert!(
                (0..soup.polygon_count()).all(|f| soup.polygon(f).len() == 3),
                "{name}"
            );
            assert_close(name, &sorted(triangle_corners(&soup)), &expected, tolerance);
        }
    }

    #[test]
    fn stl_fixtures_have_fresh_vertices() {
        for name in ["shape_ascii.stl", "shape_binary.stl"] {
            let soup = read_fixture(name);
            assert_eq!(soup.positions.len(), 3 * soup.polygon_count(), "{name}");
        }
    }

    #[test]
    fn extension_is_case_insensitive() {
        assert_eq!(
            Format::from_path(Path::new("a/b.OBJ")).unwrap(),
            Format::Obj
        );
        assert_eq!(
            Format::from_path(Path::new("b.Gltf")).unwrap(),
            Format::Gltf
        );
        assert_eq!(Format::from_path(Path::new("b.GLB")).unwrap(), Format::Glb);
        assert_eq!(Format::from_path(Path::new("b.Ply")).unwrap(), Format::Ply);
        assert_eq!(Format::from_path(Path::new("b.off")).unwrap(), Format::Off);
        assert_eq!(Format::from_path(Path::new("b.sTl")).unwrap(), Format::Stl);
        let err = Format::from_path(Path::new("mesh.vtk")).unwrap_err();
        assert!(
            matches!(err, LoadError::UnknownFormat(ref e) if e == "vtk"),
            "{err}"
        );
        assert!(matches!(
            Format::from_path(Path::new("mesh")),
            Err(LoadError::UnknownFormat(_))
        ));
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let err = read_path(Path::new("/nonexistent/dir/mesh.obj")).unwrap_err();
        assert!(matches!(err, LoadError::Io(_)), "{err}");
    }

    #[test]
    fn empty_input_is_an_error_for_every_format() {
        for format in [
            Format::Obj,
            Format::Gltf,
            Format::Glb,
            Format::Ply,
            Format::Off,
            Format::Stl,
        ] {
            let err = read_bytes(b"", format, None).unwrap_err();
            assert!(err.to_string().contains("empty"), "{format:?}: {err}");
            let err = read_bytes(b"  \n\t\r\n", format, None).unwrap_err();
            assert!(matches!(err, LoadError::Parse { .. }), "{format:?}: {err}");
        }
    }

    #[test]
    fn text_lines_strip_line_endings() {
        let lines: Vec<_> = TextLines::new(b"a\r\nb\n\nc", 1).collect();
        assert_eq!(
            lines,
            vec![
                (1, &b"a"[..]),
                (2, &b"b"[..]),
                (3, &b""[..]),
                (4, &b"c"[..])
            ]
        );
        assert_eq!(
            tokens(b"  1 \t 2  ").collect::<Vec<_>>(),
            vec![&b"1"[..], &b"2"[..]]
        );
        assert_eq!(strip_comment(b"1 2 # three"), b"1 2 ");
        assert_eq!(count_of(1, "vertex"), "1 vertex");
        assert_eq!(count_of(2, "vertex"), "2 vertices");
        assert_eq!(count_of(0, "face"), "0 faces");
    }
}
