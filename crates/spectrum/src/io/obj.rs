//! Wavefront OBJ, parsed by `tobj`.
//!
//! Faces stay polygons (`triangulate: false`) and keep their position indices
//! (`single_index: false`); `l` and `p` elements are dropped. tobj gives each object or group its
//! own vertex list, holding only the vertices its faces use, in order of first use: we concatenate
//! them with offset indices, so a vertex shared by two groups appears twice (the weld stage merges
//! it). Negative (relative) indices are resolved by tobj. A file with `v` lines but no faces is a
//! point cloud: its positions are returned with zero polygons. Materials are not loaded.

use super::{parse_f64, show, tokens, LoadError, PolygonSoup, TextLines};

/// The name used in error messages.
pub const FORMAT: &str = "OBJ";

fn err(message: impl Into<String>) -> LoadError {
    LoadError::parse(FORMAT, message)
}

/// Parses an OBJ file.
pub fn read(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    if bytes.trim_ascii().is_empty() {
        return Err(err("the file is empty"));
    }
    // `..Default::default()` covers the fields that tobj's optional features add.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = bytes;
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| explain(bytes, e))?;

    let mut soup = PolygonSoup::new();
    for model in &models {
        let mesh = &model.mesh;
        let base = soup.positions.len();
        soup.positions.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|p| [p[0], p[1], p[2]].map(f64::from)),
        );
        let mut start = 0;
        let mut push = |n: usize| -> Result<(), LoadError> {
            let face = mesh.indices.get(start..start + n).ok_or_else(|| {
                err(format!(
                    "object {:?}: face arities exceed the index list",
                    model.name
                ))
            })?;
            soup.indices.extend(face.iter().map(|&i| base + i as usize));
            soup.offsets.push(soup.indices.len());
            start += n;
            Ok(())
        };
        if mesh.face_arities.is_empty() {
            // tobj leaves the arities empty when every face is a triangle.
            for _ in 0..mesh.indices.len() / 3 {
                push(3)?;
            }
        } else {
            for &n in &mesh.face_arities {
                push(n as usize)?;
            }
        }
    }
    if soup.polygon_count() == 0 {
        // tobj keeps only vertices that faces use; a point cloud has none, so read `v` lines here.
        soup.positions = point_cloud(bytes)?;
        if soup.positions.is_empty() {
            return Err(err("the file has no `v` (vertex) lines"));
        }
    }
    Ok(soup)
}

/// The positions of every `v` line (tobj has already checked that they parse).
fn point_cloud(bytes: &[u8]) -> Result<Vec<[f64; 3]>, LoadError> {
    let mut positions = Vec::new();
    for (number, line) in TextLines::new(bytes, 1) {
        let mut words = tokens(line);
        if words.next() != Some(b"v") {
            continue;
        }
        let values: Vec<f64> = words.take(4).map_while(parse_f64).collect();
        if values.len() < 3 {
            return Err(err(format!("line {number}: bad vertex {}", show(line))));
        }
        let w = if values.len() == 4 { values[3] } else { 1.0 };
        positions.push([values[0] / w, values[1] / w, values[2] / w]);
    }
    Ok(positions)
}

/// Turns tobj's error into a message that names the offending line, found by a second pass.
fn explain(bytes: &[u8], error: tobj::LoadError) -> LoadError {
    use tobj::LoadError as E;
    let mut vertices = 0i64;
    let total = TextLines::new(bytes, 1)
        .filter(|(_, line)| tokens(line).next() == Some(b"v"))
        .count() as i64;
    for (number, raw) in TextLines::new(bytes, 1) {
        let Ok(text) = std::str::from_utf8(raw) else {
            if matches!(error, E::ReadError) {
                return err(format!("line {number} is not valid UTF-8 text"));
            }
            continue;
        };
        let mut words = text.split_ascii_whitespace();
        let keyword = words.next();
        let values: Vec<&str> = words.collect();
        let numbers =
            |n: usize| values.len() >= n && values[..n].iter().all(|v| v.parse::<f64>().is_ok());
        let found = match (keyword, &error) {
            (Some("v"), E::PositionParseError) if !numbers(3) => {
                Some("expected `v x y z` with three numbers")
            }
            (Some("v"), E::ScalingByZeroError)
                if values.len() == 4 && values[3].parse() == Ok(0.0) =>
            {
                Some("the weight w is zero")
            }
            (Some("v"), E::ColorParseError) if !matches!(values.len(), 3 | 4 | 6) => {
                Some("expected `v x y z`, `v x y z w` or `v x y z r g b`")
            }
            (Some("vn"), E::NormalParseError) if !numbers(3) => {
                Some("expected `vn x y z` with three numbers")
            }
            (Some("vt"), E::TexcoordParseError) if !numbers(2) => {
                Some("expected `vt u v` with at least two numbers")
            }
            (Some("f" | "l"), E::FaceParseError)
                if !values.iter().all(|v| face_vertex(v).is_some()) =>
            {
                Some("expected vertex references `v`, `v/vt`, `v//vn` or `v/vt/vn` (integers)")
            }
            (Some("f"), E::InvalidPolygon) if values.is_empty() => Some("a face with no vertices"),
            (Some("f"), E::FaceVertexOutOfBounds) => {
                let out = values
                    .iter()
                    .filter_map(|v| face_vertex(v))
                    .find(|&i| i == 0 || (i > 0 && i > total) || (i < 0 && -i > vertices));
                out.map(|i| {
                    if i == 0 {
                        "vertex index 0 (OBJ indices start at 1)"
                    } else {
                        "a vertex index beyond the vertices defined"
                    }
                })
            }
            (Some("usemtl"), E::MaterialParseError) if values.is_empty() => {
                Some("`usemtl` without a material name")
            }
            _ => None,
        };
        if keyword == Some("v") {
            vertices += 1;
        }
        if let Some(what) = found {
            return err(format!("line {number}: {what}: {}", show(raw.trim_ascii())));
        }
    }
    err(format!("tobj: {error}"))
}

/// The position index of a face vertex reference `v[/vt[/vn]]`.
fn face_vertex(reference: &str) -> Option<i64> {
    let mut parts = reference.split('/');
    let v = parts.next()?.parse().ok()?;
    for part in parts.by_ref().take(2) {
        if !part.is_empty() {
            part.parse::<i64>().ok()?;
        }
    }
    parts.next().is_none().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(bytes: &[u8]) -> String {
        read(bytes).unwrap_err().to_string()
    }

    #[test]
    fn polygons_stay_polygons() {
        let obj = b"# a quad and a triangle\n\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1.25\n\
vt 0 0\nvn 0 0 1\n\
f 1/1/1 2/1/1 3/1/1 4/1/1\n\
f 2//1 3//1 5//1\n";
        let soup = read(obj).unwrap();
        assert_eq!(soup.polygon_count(), 2);
        let corners: Vec<Vec<[f64; 3]>> = (0..2)
            .map(|f| soup.polygon(f).iter().map(|&v| soup.positions[v]).collect())
            .collect();
        assert_eq!(
            corners,
            vec![
                vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [1.0, 1.0, 0.0],
                    [0.0, 1.0, 0.0]
                ],
                vec![[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.5, 0.5, 1.25]],
            ]
        );
        assert_eq!(soup.positions.len(), 5);
    }

    /// Fails unless tobj is built with its `use_f64` feature (it parses into f32 otherwise).
    #[test]
    fn positions_are_exact_f64() {
        let soup = read(b"v 0.1 0.2 0.3\nv 1e-9 2 3\nv 1 1 1\nf 1 2 3\n").unwrap();
        assert!(
            soup.positions.contains(&[0.1, 0.2, 0.3]),
            "{:?}",
            soup.positions
        );
        assert!(
            soup.positions.contains(&[1e-9, 2.0, 3.0]),
            "{:?}",
            soup.positions
        );
        assert_eq!(
            read(b"v 0.1 0.2 0.3\n").unwrap().positions,
            vec![[0.1, 0.2, 0.3]]
        );
    }

    #[test]
    fn all_triangles() {
        let soup = read(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n").unwrap();
        assert_eq!(soup.offsets, vec![0, 3, 6]);
        assert_eq!(
            soup.polygon(1)
                .iter()
                .map(|&v| soup.positions[v])
                .collect::<Vec<_>>(),
            vec![[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
        );
    }

    #[test]
    fn several_objects_and_groups_are_concatenated() {
        let obj = b"o first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\
g second\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\nf 4 5 7 6\n\
o third\nf -3 -2 -1\nl 1 2\n";
        let soup = read(obj).unwrap();
        assert_eq!(soup.polygon_count(), 3);
        let z: Vec<Vec<f64>> = (0..3)
            .map(|f| {
                soup.polygon(f)
                    .iter()
                    .map(|&v| soup.positions[v][2])
                    .collect()
            })
            .collect();
        assert_eq!(z, vec![vec![0.0; 3], vec![1.0; 4], vec![1.0; 3]]);
        // Relative indices -3 -2 -1 refer to vertices 5, 6, 7.
        let third: Vec<[f64; 3]> = soup.polygon(2).iter().map(|&v| soup.positions[v]).collect();
        assert_eq!(
            third,
            vec![[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
        );
        assert!(soup.indices.iter().all(|&i| i < soup.positions.len()));
    }

    #[test]
    fn vertices_without_faces_are_a_point_cloud() {
        let soup = read(b"# points\nv 1 2 3\nv 4 5 6 2\nvn 0 0 1\n").unwrap();
        assert_eq!(soup.positions, vec![[1.0, 2.0, 3.0], [2.0, 2.5, 3.0]]);
        assert_eq!(soup.polygon_count(), 0);
    }

    #[test]
    fn nan_is_returned_as_stored() {
        let soup = read(b"v nan 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n").unwrap();
        assert!(soup.positions.iter().any(|p| p[0].is_nan()));
        assert!(soup.positions.iter().any(|p| p[1].is_infinite()));
    }

    #[test]
    fn errors_name_the_line() {
        assert!(message(b"").contains("empty"));
        assert!(message(b"\n  \n").contains("empty"));
        assert!(message(b"# only a comment\n").contains("no `v` (vertex) lines"));
        let m = message(b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n");
        assert!(
            m.contains("line 2: expected `v x y z` with three numbers: \"v 1 zero 0\""),
            "{m}"
        );
        let m = message(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n");
        assert!(m.contains("line 4: expected vertex references"), "{m}");
        let m = message(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
        assert!(
            m.contains("line 4: a vertex index beyond the vertices defined"),
            "{m}"
        );
        let m = message(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
        assert!(m.contains("line 4: vertex index 0"), "{m}");
        let m = message(b"v 0 0 0\nv 1 0 0\nf -1 -2 -3\n");
        assert!(m.contains("line 3: a vertex index beyond"), "{m}");
        let m = message(b"v 0 0 0 0\n");
        assert!(m.contains("line 1: the weight w is zero"), "{m}");
        let m = message(b"v 0 0 0\nvn 0 1\n");
        assert!(m.contains("line 2: expected `vn x y z`"), "{m}");
        let m = message(b"v 0 0 0\nv 1 0 0\xff\n");
        assert!(m.contains("line 2 is not valid UTF-8"), "{m}");
    }

    #[test]
    fn face_vertex_references() {
        assert_eq!(face_vertex("3"), Some(3));
        assert_eq!(face_vertex("-3/1"), Some(-3));
        assert_eq!(face_vertex("3//2"), Some(3));
        assert_eq!(face_vertex("3/4/2"), Some(3));
        assert_eq!(face_vertex("3/4/2/1"), None);
        assert_eq!(face_vertex("x"), None);
        assert_eq!(face_vertex("3/y"), None);
    }
}
