//! The template with its mask as a coloured mesh any viewer opens: binary PLY (vertex colours
//! `red green blue` plus a float `probability` per vertex) or GLB (glTF 2.0: `POSITION`,
//! `COLOR_0` as normalized RGBA bytes, and the probability as the custom attribute `_PROBABILITY`).

use crate::colormap::viridis;
use crate::template::Template;

/// Binary little-endian PLY of `template` coloured by `probabilities` (one per vertex).
pub fn ply(template: &Template, probabilities: &[f32]) -> Vec<u8> {
    assert_eq!(probabilities.len(), template.vertices.len());
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment specunion localize: vertex colour = viridis(probability)\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float probability\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        template.vertices.len(),
        template.faces.len()
    );
    let mut out = header.into_bytes();
    out.reserve(template.vertices.len() * 19 + template.faces.len() * 13);
    for (v, &p) in template.vertices.iter().zip(probabilities) {
        for c in v {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&viridis(p));
        out.extend_from_slice(&p.to_le_bytes());
    }
    for f in &template.faces {
        out.push(3);
        for i in f {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

/// A GLB (binary glTF 2.0) of `template` coloured by `probabilities`.
pub fn glb(template: &Template, probabilities: &[f32]) -> Vec<u8> {
    assert_eq!(probabilities.len(), template.vertices.len());
    let n = template.vertices.len();
    let mut bin: Vec<u8> = Vec::with_capacity(n * 20 + template.faces.len() * 12);
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for v in &template.vertices {
        for i in 0..3 {
            min[i] = min[i].min(v[i]);
            max[i] = max[i].max(v[i]);
            bin.extend_from_slice(&v[i].to_le_bytes());
        }
    }
    let colours_at = bin.len();
    for &p in probabilities {
        bin.extend_from_slice(&viridis(p));
        bin.push(255);
    }
    let prob_at = bin.len();
    for &p in probabilities {
        bin.extend_from_slice(&p.to_le_bytes());
    }
    let index_at = bin.len();
    for f in &template.faces {
        for i in f {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let total = bin.len();
    let view = |offset: usize, length: usize, target: u32| serde_json::json!({"buffer": 0, "byteOffset": offset, "byteLength": length, "target": target});
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "specunion localize"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "template"}],
        "meshes": [{"name": "localization", "primitives": [{
            "attributes": {"POSITION": 0, "COLOR_0": 1, "_PROBABILITY": 2},
            "indices": 3,
            "mode": 4
        }]}],
        "buffers": [{"byteLength": total}],
        "bufferViews": [
            view(0, colours_at, 34962),
            view(colours_at, prob_at - colours_at, 34962),
            view(prob_at, index_at - prob_at, 34962),
            view(index_at, total - index_at, 34963),
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": min, "max": max},
            {"bufferView": 1, "componentType": 5121, "normalized": true, "count": n, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5125, "count": template.faces.len() * 3, "type": "SCALAR"},
        ],
    });
    let json = serde_json::to_vec(&json).expect("JSON of plain values");
    spectrum::io::gltf::glb_container(&json, &bin)
}
