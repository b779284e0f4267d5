//! Stereolithography (`.stl`), ascii and binary.
//!
//! Binary: an 80-byte header, a little-endian u32 triangle count n, then n records of 50 bytes
//! (normal, three vertices as 3 × f32 each, a u16 attribute). Ascii: `solid NAME`, then
//! `facet normal nx ny nz / outer loop / vertex x y z (×3) / endloop / endfacet`, then
//! `endsolid NAME`; several solids may follow one another.
//!
//! A binary header may itself begin with "solid", so the file is binary when its size is 84 + 50 n;
//! otherwise it is ascii if it begins with "solid" and holds no NUL byte (binary data nearly always
//! does; text never), and a truncated or padded binary file if not.
//! Every facet gets fresh vertices (3 per triangle); welding them is the next stage's job.

use super::{parse_f64, show, LoadError, PolygonSoup};

/// The name used in error messages.
pub const FORMAT: &str = "STL";

const HEADER: usize = 80;
const RECORD: usize = 50;

fn err(message: impl Into<String>) -> LoadError {
    LoadError::parse(FORMAT, message)
}

/// Parses an STL file, ascii or binary.
pub fn read(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    if bytes.is_empty() {
        return Err(err("the file is empty"));
    }
    if let Some(count) = binary_count(bytes) {
        let expected = (HEADER as u64 + 4) + RECORD as u64 * u64::from(count);
        if expected == bytes.len() as u64 {
            return Ok(read_binary(bytes, count as usize));
        }
    }
    let text = bytes.trim_ascii_start();
    if text.len() >= 5 && text[..5].eq_ignore_ascii_case(b"solid") && !bytes.contains(&0) {
        return read_ascii(bytes);
    }
    match binary_count(bytes) {
        None => Err(err(format!(
            "the file has {} bytes: too short for a binary STL (84-byte header) and it is not \
             ascii STL (which begins with \"solid\")",
            bytes.len()
        ))),
        Some(count) => {
            let available = (bytes.len() - HEADER - 4) / RECORD;
            if available < count as usize {
                Err(err(format!(
                    "truncated: the binary header declares {count} triangles ({} bytes) but the \
                     file has {} bytes, room for {available}",
                    (HEADER + 4) as u64 + RECORD as u64 * u64::from(count),
                    bytes.len()
                )))
            } else {
                // Trailing bytes after the last record: some exporters pad; ignore them.
                Ok(read_binary(bytes, count as usize))
            }
        }
    }
}

/// The triangle count of a binary header, if the file is long enough to have one.
fn binary_count(bytes: &[u8]) -> Option<u32> {
    let raw = bytes.get(HEADER..HEADER + 4)?;
    Some(u32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]))
}

/// Decodes `count` records; the caller has checked that they fit.
fn read_binary(bytes: &[u8], count: usize) -> PolygonSoup {
    let mut soup = PolygonSoup::new();
    soup.positions.reserve(3 * count);
    soup.indices.reserve(3 * count);
    soup.offsets.reserve(count);
    let body = &bytes[HEADER + 4..HEADER + 4 + RECORD * count];
    let f32_at =
        |r: &[u8], at: usize| f32::from_le_bytes([r[at], r[at + 1], r[at + 2], r[at + 3]]) as f64;
    for record in body.chunks_exact(RECORD) {
        // Bytes 0..12 hold the facet normal, which we do not need.
        let base = soup.positions.len();
        for corner in 0..3 {
            let at = 12 + 12 * corner;
            soup.positions.push([
                f32_at(record, at),
                f32_at(record, at + 4),
                f32_at(record, at + 8),
            ]);
        }
        soup.push_polygon(&[base, base + 1, base + 2]);
    }
    soup
}

/// Whitespace-separated tokens of a whole file, with their line numbers.
struct Tokens<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Tokens<'a> {
    fn next(&mut self) -> Option<(&'a [u8], usize)> {
        loop {
            let (&b, rest) = self.rest.split_first()?;
            if !b.is_ascii_whitespace() {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.rest = rest;
        }
        let end = self
            .rest
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(self.rest.len());
        let (token, rest) = self.rest.split_at(end);
        self.rest = rest;
        Some((token, self.line))
    }

    /// Skips the rest of the current line (a solid's name).
    fn skip_line(&mut self) {
        match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => self.rest = &self.rest[i..],
            None => self.rest = &self.rest[self.rest.len()..],
        }
    }

    /// The next token, which must be `keyword` (any case).
    fn expect(&mut self, keyword: &str) -> Result<usize, LoadError> {
        match self.next() {
            Some((token, line)) if token.eq_ignore_ascii_case(keyword.as_bytes()) => Ok(line),
            Some((token, line)) => Err(err(format!(
                "line {line}: expected `{keyword}`, found {}",
                show(token)
            ))),
            None => Err(err(format!(
                "truncated: the file ends where `{keyword}` was expected"
            ))),
        }
    }

    /// The next token as a number; `what` describes it for error messages.
    fn number(&mut self, what: impl Fn() -> String) -> Result<f64, LoadError> {
        match self.next() {
            Some((token, line)) => parse_f64(token).ok_or_else(|| {
                err(format!(
                    "line {line}: {}: {} is not a number",
                    what(),
                    show(token)
                ))
            }),
            None => Err(err(format!("truncated: the file ends inside {}", what()))),
        }
    }
}

fn read_ascii(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    let mut soup = PolygonSoup::new();
    // A facet takes well over 100 bytes of text.
    soup.positions.reserve(bytes.len() / 40);
    let mut tokens = Tokens {
        rest: bytes,
        line: 1,
    };
    let mut polygon = Vec::new();
    loop {
        // Between solids: `solid NAME` or the end of the file.
        match tokens.next() {
            None => return Ok(soup),
            Some((token, _)) if token.eq_ignore_ascii_case(b"solid") => tokens.skip_line(),
            Some((token, line)) => {
                return Err(err(format!(
                    "line {line}: expected `solid`, found {}",
                    show(token)
                )));
            }
        }
        loop {
            let facet = soup.polygon_count();
            match tokens.next() {
                Some((token, _)) if token.eq_ignore_ascii_case(b"facet") => {}
                Some((token, _)) if token.eq_ignore_ascii_case(b"endsolid") => {
                    tokens.skip_line();
                    break;
                }
                Some((token, line)) => {
                    return Err(err(format!(
                        "line {line}: expected `facet` or `endsolid`, found {}",
                        show(token)
                    )));
                }
                // Tolerated: a file that ends after a complete facet without `endsolid`.
                None => return Ok(soup),
            }
            tokens.expect("normal")?;
            for axis in ["x", "y", "z"] {
                tokens.number(|| format!("facet {facet}, normal {axis}"))?;
            }
            tokens.expect("outer")?;
            tokens.expect("loop")?;
            polygon.clear();
            loop {
                match tokens.next() {
                    Some((token, _)) if token.eq_ignore_ascii_case(b"vertex") => {}
                    Some((token, line)) if token.eq_ignore_ascii_case(b"endloop") => {
                        if polygon.len() < 3 {
                            return Err(err(format!(
                                "line {line}: facet {facet} has {} vertices, expected 3",
                                polygon.len()
                            )));
                        }
                        break;
                    }
                    Some((token, line)) => {
                        return Err(err(format!(
                            "line {line}: expected `vertex` or `endloop` in facet {facet}, \
                             found {}",
                            show(token)
                        )));
                    }
                    None => {
                        return Err(err(format!(
                            "truncated: the file ends inside facet {facet}"
                        )))
                    }
                }
                let corner = polygon.len();
                let mut xyz = [0.0; 3];
                for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
                    xyz[k] = tokens.number(|| format!("facet {facet}, vertex {corner} {axis}"))?;
                }
                polygon.push(soup.positions.len());
                soup.positions.push(xyz);
            }
            tokens.expect("endfacet")?;
            soup.push_polygon(&polygon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(bytes: &[u8]) -> String {
        read(bytes).unwrap_err().to_string()
    }

    const ASCII: &[u8] = b"solid two triangles\n\
  facet normal 0 0 1\n\
    outer loop\n\
      vertex 0 0 0\n\
      vertex 1 0 0\n\
      vertex 1 1 0\n\
    endloop\n\
  endfacet\n\
  FACET NORMAL 0 0 1\n\
    OUTER LOOP\n\
      VERTEX 0 0 0\n\
      VERTEX 1 1 0\n\
      VERTEX 0 1 -2.5E-1\n\
    ENDLOOP\n\
  ENDFACET\n\
endsolid two triangles\n";

    fn binary(header: &[u8], triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut bytes = vec![b' '; 80];
        bytes[..header.len()].copy_from_slice(header);
        bytes.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
        for t in triangles {
            bytes.extend_from_slice(&[0u8; 12]);
            for v in t {
                for c in v {
                    bytes.extend_from_slice(&c.to_le_bytes());
                }
            }
            bytes.extend_from_slice(&[0u8; 2]);
        }
        bytes
    }

    const TRIANGLES: [[[f32; 3]; 3]; 2] = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, -0.25]],
    ];

    fn expected() -> PolygonSoup {
        let mut soup = PolygonSoup::new();
        for t in TRIANGLES {
            let base = soup.positions.len();
            soup.positions.extend(t.map(|v| v.map(f64::from)));
            soup.push_polygon(&[base, base + 1, base + 2]);
        }
        soup
    }

    #[test]
    fn ascii_any_case_with_fresh_vertices() {
        assert_eq!(read(ASCII).unwrap(), expected());
    }

    #[test]
    fn ascii_several_solids_and_crlf() {
        let text = String::from_utf8(ASCII.to_vec()).unwrap();
        let two = format!("{text}{text}").replace('\n', "\r\n");
        let soup = read(two.as_bytes()).unwrap();
        assert_eq!(soup.polygon_count(), 4);
        assert_eq!(soup.positions.len(), 12);
        assert_eq!(soup.polygon(3), &[9, 10, 11]);
    }

    #[test]
    fn binary_starting_with_solid() {
        let bytes = binary(b"solid but actually binary", &TRIANGLES);
        assert_eq!(read(&bytes).unwrap(), expected());
        assert_eq!(read(&binary(b"", &TRIANGLES)).unwrap(), expected());
        assert_eq!(read(&binary(b"solid", &[])).unwrap().polygon_count(), 0);
    }

    #[test]
    fn binary_with_trailing_padding() {
        let mut bytes = binary(b"exported", &TRIANGLES);
        bytes.extend_from_slice(&[0u8; 7]);
        assert_eq!(read(&bytes).unwrap(), expected());
    }

    #[test]
    fn nan_is_returned_as_stored() {
        let soup = read(&binary(
            b"",
            &[[[f32::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]],
        ))
        .unwrap();
        assert!(soup.positions[0][0].is_nan());
    }

    #[test]
    fn truncated_binary() {
        let mut bytes = binary(b"binary", &TRIANGLES);
        bytes.truncate(bytes.len() - 10);
        let m = message(&bytes);
        assert!(
            m.contains("truncated: the binary header declares 2 triangles (184 bytes)"),
            "{m}"
        );
        assert!(m.contains("room for 1"), "{m}");
        let mut lying = binary(b"binary", &TRIANGLES);
        lying[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(message(&lying).contains("declares 4294967295 triangles"));
        assert!(message(b"short binary file").contains("too short for a binary STL"));
    }

    #[test]
    fn truncated_binary_starting_with_solid() {
        let mut bytes = binary(b"solid", &TRIANGLES);
        bytes.truncate(bytes.len() - 10);
        let m = message(&bytes);
        assert!(
            m.contains("truncated: the binary header declares 2 triangles"),
            "{m}"
        );
    }

    #[test]
    fn ascii_errors() {
        let text = String::from_utf8(ASCII.to_vec()).unwrap();
        let m = message(text.replace("vertex 1 0 0", "vertex 1 zero 0").as_bytes());
        assert!(
            m.contains("line 5: facet 0, vertex 1 y: \"zero\" is not a number"),
            "{m}"
        );
        let m = message(text.replace("outer loop", "outer lop").as_bytes());
        assert!(m.contains("line 3: expected `loop`, found \"lop\""), "{m}");
        let m = message(text.replace("vertex 1 1 0\nendloop", "endloop").as_bytes());
        assert!(
            m.contains("line 6: facet 0 has 2 vertices, expected 3"),
            "{m}"
        );
        let m = message(&ASCII[..text.find("vertex 1 1 0").unwrap()]);
        assert!(m.contains("truncated: the file ends inside facet 0"), "{m}");
        let m = message(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex");
        assert!(
            m.contains("truncated: the file ends inside facet 0, vertex 1 x"),
            "{m}"
        );
        assert!(message(b"solid\nendsolid\njunk\n").contains("line 3: expected `solid`"));
    }

    #[test]
    fn ascii_without_endsolid_is_tolerated() {
        let text = String::from_utf8(ASCII.to_vec()).unwrap();
        let cut = text.replace("endsolid two triangles\n", "");
        assert_eq!(read(cut.as_bytes()).unwrap(), expected());
        assert_eq!(
            read(b"solid empty\nendsolid empty\n")
                .unwrap()
                .polygon_count(),
            0
        );
    }
}
