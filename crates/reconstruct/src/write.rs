//! A body as a mesh file any viewer opens: binary PLY, Wavefront OBJ or GLB (glTF 2.0), by the
//! output's extension. Positions in metres as f32 (PLY, GLB) or with 9 significant digits (OBJ).

use spectrum::Mesh;

/// The formats [`write()`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyFormat {
    Ply,
    Obj,
    Glb,
}

impl BodyFormat {
    /// The format of a file extension (`ply`, `obj`, `glb`; any case).
    pub fn from_extension(extension: &str) -> Option<Self> {
        match extension.to_ascii_lowercase().as_str() {
            "ply" => Some(BodyFormat::Ply),
            "obj" => Some(BodyFormat::Obj),
            "glb" => Some(BodyFormat::Glb),
            _ => None,
        }
    }
}

/// The bytes of `mesh` in `format`.
pub fn write(mesh: &Mesh, format: BodyFormat) -> Vec<u8> {
    let (p, t) = (mesh.positions(), mesh.triangles());
    match format {
        BodyFormat::Ply => {
            let mut out = format!(
                "ply\nformat binary_little_endian 1.0\ncomment specunion reconstruct: metres, rest \
                 pose\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
                 element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
                p.len(),
                t.len()
            )
            .into_bytes();
            for v in p {
                for c in v {
                    out.extend_from_slice(&(*c as f32).to_le_bytes());
                }
            }
            for f in t {
                out.push(3);
                for &i in f {
                    out.extend_from_slice(&(i as u32).to_le_bytes());
                }
            }
            out
        }
        BodyFormat::Obj => {
            let mut out = String::from("# specunion reconstruct: metres, rest pose\n");
            for v in p {
                out.push_str(&format!("v {:.9} {:.9} {:.9}\n", v[0], v[1], v[2]));
            }
            for f in t {
                out.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
            }
            out.into_bytes()
        }
        BodyFormat::Glb => {
            let mut bin = Vec::with_capacity(12 * p.len() + 12 * t.len());
            let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for v in p {
                for i in 0..3 {
                    let x = v[i] as f32;
                    min[i] = min[i].min(x);
                    max[i] = max[i].max(x);
                    bin.extend_from_slice(&x.to_le_bytes());
                }
            }
            let index_at = bin.len();
            for f in t {
                for &i in f {
                    bin.extend_from_slice(&(i as u32).to_le_bytes());
                }
            }
            let json = serde_json::json!({
                "asset": {"version": "2.0", "generator": "specunion reconstruct"},
                "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
                "buffers": [{"byteLength": bin.len()}],
                "bufferViews": [
                    {"buffer": 0, "byteOffset": 0, "byteLength": index_at, "target": 34962},
                    {"buffer": 0, "byteOffset": index_at, "byteLength": bin.len() - index_at,
                     "target": 34963}
                ],
                "accessors": [
                    {"bufferView": 0, "componentType": 5126, "count": p.len(), "type": "VEC3",
                     "min": min, "max": max},
                    {"bufferView": 1, "componentType": 5125, "count": 3 * t.len(), "type": "SCALAR"}
                ]
            });
            spectrum::io::gltf::glb_container(json.to_string().as_bytes(), &bin)
        }
    }
}
