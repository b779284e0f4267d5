//! Object File Format (`.off`), ascii.
//!
//! ```text
//! OFF                 (also COFF, NOFF, CNOFF, STOFF, ...; counts may follow on this line)
//! nv nf ne
//! x y z [extra columns: colour, normal, texture coordinates]     nv lines
//! k i1 ... ik [colour columns]                                  nf lines
//! ```
//!
//! `#` starts a comment; blank lines are skipped. Extra columns are ignored. One line per record.

use super::TextLines;
use super::{count_of, parse_f64, parse_i64, show, strip_comment, tokens, LoadError, PolygonSoup};

/// The name used in error messages.
pub const FORMAT: &str = "OFF";

fn err(message: impl Into<String>) -> LoadError {
    LoadError::parse(FORMAT, message)
}

/// Parses an OFF file.
pub fn read(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    if bytes.is_empty() {
        return Err(err("the file is empty"));
    }
    let mut lines = TextLines::new(bytes, 1)
        .map(|(number, line)| (number, strip_comment(line)))
        .filter(|(_, line)| !line.trim_ascii().is_empty());

    // Header keyword, and the counts that may follow it on the same line.
    let Some((number, line)) = lines.next() else {
        return Err(err(
            "the file has no `OFF` header (it is blank or only comments)",
        ));
    };
    let mut words = tokens(line);
    let keyword = words.next().unwrap_or_default();
    // ModelNet writes "OFF490 518 0": the counts run into the keyword.
    let (keyword, glued) = match keyword.iter().position(|b| b.is_ascii_digit()) {
        Some(i) if keyword[..i].ends_with(b"OFF") => (&keyword[..i], Some(&keyword[i..])),
        _ => (keyword, None),
    };
    check_keyword(keyword, number)?;
    let mut counts: Vec<&[u8]> = glued.into_iter().chain(words).collect();
    if counts
        .first()
        .is_some_and(|w| w.eq_ignore_ascii_case(b"BINARY"))
    {
        return Err(err(format!("line {number}: binary OFF is not supported")));
    }
    let mut counts_line = number;
    if counts.is_empty() {
        let Some((number, line)) = lines.next() else {
            return Err(err("the file ends before the vertex and face counts"));
        };
        counts = tokens(line).collect();
        counts_line = number;
    }
    let count = |i: usize, what: &str| -> Result<u64, LoadError> {
        let token = counts.get(i).copied().ok_or_else(|| {
            err(format!(
                "line {counts_line}: expected `vertices faces edges` counts, found no {what} count"
            ))
        })?;
        parse_i64(token)
            .and_then(|n| u64::try_from(n).ok())
            .ok_or_else(|| {
                err(format!(
                    "line {counts_line}: the {what} count {} is not a non-negative integer",
                    show(token)
                ))
            })
    };
    let vertex_count = count(0, "vertex")?;
    let face_count = count(1, "face")?;

    // A record needs at least 6 bytes ("0 0 0\n"), so the file bounds what we reserve.
    let mut soup = PolygonSoup::new();
    let bound = bytes.len() / 6;
    soup.positions.reserve(
        usize::try_from(vertex_count)
            .unwrap_or(usize::MAX)
            .min(bound),
    );
    for v in 0..vertex_count {
        let Some((number, line)) = lines.next() else {
            return Err(err(format!(
                "truncated: header declares {} but the file ends after {v}",
                count_of(vertex_count, "vertex")
            )));
        };
        let mut words = tokens(line);
        let mut xyz = [0.0; 3];
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            let Some(token) = words.next() else {
                return Err(err(format!(
                    "line {number}: vertex {v} has no {axis} coordinate"
                )));
            };
            xyz[k] = parse_f64(token).ok_or_else(|| {
                err(format!(
                    "line {number}: vertex {v}: {axis} = {} is not a number",
                    show(token)
                ))
            })?;
        }
        soup.positions.push(xyz);
    }

    soup.offsets
        .reserve(usize::try_from(face_count).unwrap_or(usize::MAX).min(bound));
    let mut polygon = Vec::new();
    for f in 0..face_count {
        let Some((number, line)) = lines.next() else {
            return Err(err(format!(
                "truncated: header declares {} but the file ends after {f}",
                count_of(face_count, "face")
            )));
        };
        let mut words = tokens(line);
        let token = words.next().unwrap_or_default();
        let k = parse_i64(token)
            .and_then(|k| usize::try_from(k).ok())
            .ok_or_else(|| {
                err(format!(
                    "line {number}: face {f}: the vertex count {} is not a non-negative integer",
                    show(token)
                ))
            })?;
        polygon.clear();
        for i in 0..k {
            let Some(token) = words.next() else {
                return Err(err(format!(
                    "line {number}: face {f} declares {k} vertices but lists {i}"
                )));
            };
            let index = parse_i64(token).ok_or_else(|| {
                err(format!(
                    "line {number}: face {f}: {} is not an integer vertex index",
                    show(token)
                ))
            })?;
            let index = usize::try_from(index).map_err(|_| {
                err(format!(
                    "line {number}: face {f}: negative vertex index {index}"
                ))
            })?;
            polygon.push(index);
        }
        soup.push_polygon(&polygon);
    }
    Ok(soup)
}

/// Accepts `OFF` with the optional prefixes ST (texture), C (colour), N (normal); rejects the
/// 4-dimensional and n-dimensional variants.
fn check_keyword(keyword: &[u8], line: usize) -> Result<(), LoadError> {
    let Some(prefix) = keyword.strip_suffix(b"OFF") else {
        return Err(err(format!(
            "line {line}: expected the `OFF` header, found {}",
            show(keyword)
        )));
    };
    let prefix = prefix.strip_prefix(b"ST").unwrap_or(prefix);
    let prefix = prefix.strip_prefix(b"C").unwrap_or(prefix);
    let prefix = prefix.strip_prefix(b"N").unwrap_or(prefix);
    match prefix {
        b"" => Ok(()),
        b"4" | b"n" => Err(err(format!(
            "line {line}: {} (4- or n-dimensional OFF) is not supported",
            show(keyword)
        ))),
        _ => Err(err(format!(
            "line {line}: expected the `OFF` header, found {}",
            show(keyword)
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(bytes: &[u8]) -> String {
        read(bytes).unwrap_err().to_string()
    }

    const SQUARE: &[u8] = b"OFF\n\
# a unit square and a triangle\n\
5 2 0\n\
\n\
0 0 0\n\
1 0 0   # comment after a vertex\n\
1 1 0\n\
0 1 0\n\
0.5 0.5 1e0\n\
4 0 1 2 3\n\
3 1 2 4 255 0 0\n";

    #[test]
    fn reads_quads_triangles_and_ignores_colours() {
        let soup = read(SQUARE).unwrap();
        assert_eq!(soup.positions.len(), 5);
        assert_eq!(soup.positions[4], [0.5, 0.5, 1.0]);
        assert_eq!(soup.polygon_count(), 2);
        assert_eq!(soup.polygon(0), &[0, 1, 2, 3]);
        assert_eq!(soup.polygon(1), &[1, 2, 4]);
    }

    #[test]
    fn header_variants() {
        let coff =
            b"COFF 3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2\n";
        let soup = read(coff).unwrap();
        assert_eq!(
            soup.positions,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert_eq!(soup.polygon(0), &[0, 1, 2]);
        let noff =
            b"# leading comment\nNOFF\n3 1\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n";
        assert_eq!(read(noff).unwrap(), soup);
        let modelnet = b"OFF3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert_eq!(read(modelnet).unwrap(), soup);
        let crlf = b"STOFF\r\n3 1 0\r\n0 0 0 0 0\r\n1 0 0 1 0\r\n0 1 0 0 1\r\n3 0 1 2\r\n";
        assert_eq!(read(crlf).unwrap(), soup);
    }

    #[test]
    fn vertex_only_file_is_a_soup_without_polygons() {
        let soup = read(b"OFF\n2 0 0\n1 2 3\n4 5 6\n").unwrap();
        assert_eq!(soup.positions, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(soup.polygon_count(), 0);
    }

    #[test]
    fn nan_and_large_indices_are_returned_as_stored() {
        let soup = read(b"OFF\n1 1 0\nNaN inf 0\n3 0 5 99999999999\n").unwrap();
        assert!(soup.positions[0][0].is_nan());
        assert_eq!(soup.polygon(0), &[0, 5, 99_999_999_999]);
    }

    #[test]
    fn errors() {
        assert!(message(b"").contains("empty"));
        assert!(message(b"# nothing\n\n").contains("no `OFF` header"));
        assert!(message(b"PLY\n").contains("line 1: expected the `OFF` header, found \"PLY\""));
        assert!(message(b"4OFF\n").contains("4- or n-dimensional"));
        assert!(message(b"OFF BINARY\n").contains("binary OFF"));
        assert!(message(b"OFF\n").contains("ends before the vertex and face counts"));
        assert!(message(b"OFF\n3\n").contains("line 2: expected `vertices faces edges` counts"));
        assert!(message(b"OFF\n-3 1 0\n").contains("the vertex count \"-3\" is not"));
        let m = message(b"OFF\n2147483648 1 0\n0 0 0\n");
        assert!(
            m.contains("truncated: header declares 2147483648 vertices but the file ends after 1"),
            "{m}"
        );
        let m = message(b"OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert!(
            m.contains("truncated: header declares 2 faces but the file ends after 1"),
            "{m}"
        );
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0,5 0\n0 1 0\n3 0 1 2\n");
        assert!(
            m.contains("line 4: vertex 1: y = \"0,5\" is not a number"),
            "{m}"
        );
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n");
        assert!(m.contains("line 4: vertex 1 has no z coordinate"), "{m}");
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
        assert!(
            m.contains("line 6: face 0: negative vertex index -1"),
            "{m}"
        );
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
        assert!(
            m.contains("line 6: face 0 declares 4 vertices but lists 3"),
            "{m}"
        );
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 x\n");
        assert!(
            m.contains("line 6: face 0: \"x\" is not an integer vertex index"),
            "{m}"
        );
        let m = message(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n");
        assert!(
            m.contains("line 6: face 0: the vertex count \"three\""),
            "{m}"
        );
    }
}
