//! Point-cloud text files: `.xyz`, `.pts`, `.txt` (and `.asc`).
//!
//! ```text
//! [n]                  optional first line holding one integer, the point count (Leica PTS)
//! [x y z ...]          or a header of column names (CSV exports): a first line none of whose
//!                      first three fields is a number
//! x y z [extra ...]    one point per line; extra columns (intensity, colour, normal) are ignored
//! ```
//!
//! Separators are whitespace, commas or semicolons; `#` and `//` start comments; blank lines are
//! skipped. The result is a soup with no polygons: a point cloud.

use super::TextLines;
use super::{parse_f64, parse_i64, show, LoadError, PolygonSoup};

/// The name used in error messages.
pub const FORMAT: &str = "XYZ";

fn err(message: impl Into<String>) -> LoadError {
    LoadError::parse(FORMAT, message)
}

/// Parses a point-cloud text file.
pub fn read(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    let mut soup = PolygonSoup::new();
    let mut first_record = true;
    for (number, line) in TextLines::new(bytes, 1) {
        let line = match line.iter().position(|&b| b == b'#') {
            Some(i) => &line[..i],
            None => line,
        };
        let line = match line.windows(2).position(|w| w == b"//") {
            Some(i) => &line[..i],
            None => line,
        };
        let mut fields = line
            .split(|&b| b.is_ascii_whitespace() || b == b',' || b == b';')
            .filter(|t| !t.is_empty());
        let Some(first) = fields.next() else { continue };
        let rest: Vec<&[u8]> = fields.collect();
        if first_record && rest.is_empty() && parse_i64(first).is_some_and(|c| c >= 0) {
            first_record = false;
            continue; // a PTS point count
        }
        let header = first_record
            && rest.len() >= 2
            && [first, rest[0], rest[1]]
                .iter()
                .all(|t| parse_f64(t).is_none());
        first_record = false;
        if header {
            continue;
        }
        if rest.len() < 2 {
            return Err(err(format!(
                "line {number}: expected `x y z`, got {} field(s)",
                1 + rest.len()
            )));
        }
        let mut p = [0.0; 3];
        for (c, token) in [first, rest[0], rest[1]].into_iter().enumerate() {
            p[c] = parse_f64(token)
                .ok_or_else(|| err(format!("line {number}: {} is not a number", show(token))))?;
        }
        soup.positions.push(p);
    }
    if soup.positions.is_empty() {
        return Err(err("the file holds no points"));
    }
    Ok(soup)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pts_count_extra_columns_and_comments() {
        let text = b"3\n0 0 0 17 255 0 0\n1,2,3\n# comment\n\n4;5;6 // trailing\n";
        let soup = read(text).unwrap();
        assert_eq!(
            soup.positions,
            vec![[0.0; 3], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
        );
        assert_eq!(soup.polygon_count(), 0);
        let nan = read(b"nan 0 0\n1 1 1\n").unwrap();
        assert!(nan.positions[0][0].is_nan());
    }

    #[test]
    fn a_header_of_column_names_is_skipped_and_only_it() {
        let soup = read(b"X,Y,Z,Intensity\n1,2,3,0.5\n4,5,6,0.7\n").unwrap();
        assert_eq!(soup.positions, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        // A first line with one number in it is data, and its bad field is reported.
        let e = read(b"1 y z\n1 2 3\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("\"y\""), "{e}");
        // Names after the first record are errors, not headers.
        let e = read(b"1 2 3\nx y z\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn bad_lines_are_refused_with_their_number() {
        let e = read(b"1 2 3\n1 2\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = read(b"1 2 x\n").unwrap_err().to_string();
        assert!(e.contains("\"x\""), "{e}");
        assert!(read(b"# nothing\n").is_err());
    }
}
