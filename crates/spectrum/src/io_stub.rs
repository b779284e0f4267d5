//! Reading mesh files into a polygon soup.
//!
//! Every reader returns a [`PolygonSoup`]: positions exactly as stored in the file (f64, file units,
//! glTF node transforms applied) and polygons as indices into them. Nothing is welded, triangulated or
//! cleaned here; `Mesh::from_soup` does that, once, for every format alike.

use std::path::Path;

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
    #[error("unrecognised extension {0:?}; expected .obj, .gltf, .glb, .ply, .off or .stl")]
    UnknownFormat(String),
    #[error("not a valid {format} file: {message}")]
    Parse {
        format: &'static str,
        message: String,
    },
}
