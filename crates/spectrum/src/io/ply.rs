//! Stanford PLY: `ascii`, `binary_little_endian` and `binary_big_endian`.
//!
//! The header declares elements in file order, each with a count and typed properties; the body
//! holds the elements' records in that order. From the `vertex` element we take the `x`, `y`, `z`
//! properties (any scalar type, converted to f64); from the `face` element the list property
//! `vertex_indices` (or `vertex_index`, or its only list). Every other element and property is
//! skipped. Cost: one pass over the body.

use super::{count_of, parse_f64, parse_i64, show, tokens, LoadError, PolygonSoup, TextLines};

/// The name used in error messages.
pub const FORMAT: &str = "PLY";

fn err(message: impl Into<String>) -> LoadError {
    LoadError::parse(FORMAT, message)
}

/// A scalar property type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    fn from_name(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "int64" => Scalar::I64,
            "uint64" => Scalar::U64,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// Size in bytes in the binary encodings.
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes `bytes[..self.size()]` as a number.
    fn read_f64(self, bytes: &[u8], big_endian: bool) -> f64 {
        match self {
            Scalar::F32 => f32::from_bits(self.read_bits(bytes, big_endian) as u32) as f64,
            Scalar::F64 => f64::from_bits(self.read_bits(bytes, big_endian)),
            Scalar::U64 => self.read_bits(bytes, big_endian) as f64,
            _ => self.read_integer(bytes, big_endian) as f64,
        }
    }

    /// Decodes `bytes[..self.size()]` as an integer; `None` for float types and for u64 values
    /// above `i64::MAX`.
    fn read_i64(self, bytes: &[u8], big_endian: bool) -> Option<i64> {
        match self {
            Scalar::F32 | Scalar::F64 => None,
            Scalar::U64 => i64::try_from(self.read_bits(bytes, big_endian)).ok(),
            _ => Some(self.read_integer(bytes, big_endian)),
        }
    }

    /// Sign- or zero-extends an integer of at most 8 bytes.
    fn read_integer(self, bytes: &[u8], big_endian: bool) -> i64 {
        let bits = self.read_bits(bytes, big_endian);
        match self {
            Scalar::I8 => bits as u8 as i8 as i64,
            Scalar::I16 => bits as u16 as i16 as i64,
            Scalar::I32 => bits as u32 as i32 as i64,
            _ => bits as i64,
        }
    }

    /// The raw bits of `bytes[..self.size()]`, zero-extended to u64.
    fn read_bits(self, bytes: &[u8], big_endian: bool) -> u64 {
        let n = self.size();
        let mut raw = [0u8; 8];
        if big_endian {
            raw[8 - n..].copy_from_slice(&bytes[..n]);
            u64::from_be_bytes(raw)
        } else {
            raw[..n].copy_from_slice(&bytes[..n]);
            u64::from_le_bytes(raw)
        }
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar {
        name: String,
        ty: Scalar,
    },
    List {
        name: String,
        count: Scalar,
        item: Scalar,
    },
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar { name, .. } | Property::List { name, .. } => name,
        }
    }
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    properties: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    LittleEndian,
    BigEndian,
}

#[derive(Debug)]
struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
    /// Byte offset of the body.
    body_start: usize,
    /// Number of header lines, so ascii body lines can be numbered as in the file.
    lines: usize,
}

/// What to extract from one element's records.
#[derive(Debug, Clone, Copy)]
enum Role {
    /// `x`, `y`, `z` at these property positions.
    Vertex([usize; 3]),
    /// The index list at this property position.
    Face(usize),
    Skip,
}

/// Parses a PLY file.
pub fn read(bytes: &[u8]) -> Result<PolygonSoup, LoadError> {
    if bytes.is_empty() {
        return Err(err("the file is empty"));
    }
    let header = parse_header(bytes)?;
    let mut roles = Vec::with_capacity(header.elements.len());
    let mut has_vertex = false;
    for element in &header.elements {
        let role = role_of(element)?;
        has_vertex |= matches!(role, Role::Vertex(_));
        roles.push(role);
    }
    if !has_vertex {
        return Err(err("the header declares no `element vertex`"));
    }
    let has_face = roles.iter().any(|r| matches!(r, Role::Face(_)));
    if !has_face
        && header
            .elements
            .iter()
            .any(|e| e.name == "tristrips" && e.count > 0)
    {
        return Err(err(
            "`element tristrips` (triangle strips) is not supported; use `element face`",
        ));
    }
    let body = &bytes[header.body_start..];
    let mut soup = PolygonSoup::new();
    match header.encoding {
        Encoding::Ascii => read_ascii(body, &header, &roles, &mut soup)?,
        Encoding::LittleEndian => read_binary(body, &header, &roles, false, &mut soup)?,
        Encoding::BigEndian => read_binary(body, &header, &roles, true, &mut soup)?,
    }
    Ok(soup)
}

fn parse_header(bytes: &[u8]) -> Result<Header, LoadError> {
    let mut lines = TextLines::new(bytes, 1);
    match lines.next() {
        Some((_, line)) if line.trim_ascii_end() == b"ply" => {}
        Some((_, line)) => {
            return Err(err(format!(
                "line 1 should be \"ply\", found {}",
                show(line)
            )));
        }
        None => return Err(err("the file is empty")),
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let consumed = bytes.len() - lines.rest.len();
        let Some((number, line)) = lines.next() else {
            return Err(err(format!(
                "the header has no `end_header` line (read {consumed} bytes)"
            )));
        };
        let mut words = tokens(line);
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            b"comment" | b"obj_info" => continue,
            b"end_header" => {
                let encoding = encoding
                    .ok_or_else(|| err("the header has no `format` line before `end_header`"))?;
                let body_start = bytes.len() - lines.rest.len();
                return Ok(Header {
                    encoding,
                    elements,
                    body_start,
                    lines: number,
                });
            }
            _ => {}
        }
        let text = std::str::from_utf8(line)
            .map_err(|_| err(format!("header line {number} is not text: {}", show(line))))?;
        let words: Vec<&str> = text.split_ascii_whitespace().collect();
        let bad = |what: &str| err(format!("header line {number}: {what}: {}", show(line)));
        match words[0] {
            "format" => {
                encoding =
                    Some(match words.get(1).copied() {
                        Some("ascii") => Encoding::Ascii,
                        Some("binary_little_endian") => Encoding::LittleEndian,
                        Some("binary_big_endian") => Encoding::BigEndian,
                        _ => return Err(bad(
                            "expected `format ascii|binary_little_endian|binary_big_endian 1.0`",
                        )),
                    });
            }
            "element" => {
                let (Some(name), Some(count), None) = (words.get(1), words.get(2), words.get(3))
                else {
                    return Err(bad("expected `element NAME COUNT`"));
                };
                let count = count
                    .parse::<u64>()
                    .map_err(|_| bad("the element count is not a non-negative integer"))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(bad("`property` before any `element`"));
                };
                let property = match words[1..] {
                    ["list", count, item, name] => {
                        let count = Scalar::from_name(count)
                            .ok_or_else(|| bad("unknown list count type"))?;
                        let item =
                            Scalar::from_name(item).ok_or_else(|| bad("unknown list item type"))?;
                        if !count.is_integer() {
                            return Err(bad("a list count type must be an integer type"));
                        }
                        Property::List {
                            name: name.to_string(),
                            count,
                            item,
                        }
                    }
                    [ty, name] if ty != "list" => {
                        let ty =
                            Scalar::from_name(ty).ok_or_else(|| bad("unknown property type"))?;
                        Property::Scalar {
                            name: name.to_string(),
                            ty,
                        }
                    }
                    _ => {
                        return Err(bad("expected `property TYPE NAME` or \
                             `property list COUNT_TYPE ITEM_TYPE NAME`"))
                    }
                };
                element.properties.push(property);
            }
            _ => return Err(bad("unknown header keyword")),
        }
    }
}

fn role_of(element: &Element) -> Result<Role, LoadError> {
    let find = |wanted: &str| element.properties.iter().position(|p| p.name() == wanted);
    match element.name.as_str() {
        "vertex" => {
            let mut xyz = [0; 3];
            for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
                let i = find(axis).ok_or_else(|| {
                    err(format!("`element vertex` has no scalar property `{axis}`"))
                })?;
                if !matches!(element.properties[i], Property::Scalar { .. }) {
                    return Err(err(format!(
                        "vertex property `{axis}` is a list, not a scalar"
                    )));
                }
                xyz[k] = i;
            }
            Ok(Role::Vertex(xyz))
        }
        "face" => {
            let lists: Vec<usize> = (0..element.properties.len())
                .filter(|&i| matches!(element.properties[i], Property::List { .. }))
                .collect();
            let named = lists.iter().copied().find(|&i| {
                matches!(
                    element.properties[i].name(),
                    "vertex_indices" | "vertex_index"
                )
            });
            let i =
                match (named, lists.as_slice()) {
                    (Some(i), _) => i,
                    (None, [only]) => *only,
                    _ => return Err(err(
                        "`element face` has no list property `vertex_indices` or `vertex_index`",
                    )),
                };
            if let Property::List { item, name, .. } = &element.properties[i] {
                if !item.is_integer() {
                    return Err(err(format!("face list `{name}` has non-integer items")));
                }
            }
            Ok(Role::Face(i))
        }
        _ => Ok(Role::Skip),
    }
}

fn truncated(element: &Element, read: u64) -> LoadError {
    err(format!(
        "truncated: header declares {} but the file ends after {read}",
        count_of(element.count, &element.name)
    ))
}

/// A vertex index as stored; negative ones are errors.
fn vertex_index(value: i64, face: u64) -> Result<usize, LoadError> {
    usize::try_from(value).map_err(|_| err(format!("face {face}: negative vertex index {value}")))
}

/// Reserves room for at most `count` items, and no more than `available` (which the file can
/// actually hold).
fn reserve<T>(vec: &mut Vec<T>, count: u64, available: usize) {
    vec.reserve(usize::try_from(count).unwrap_or(usize::MAX).min(available));
}

fn read_ascii(
    body: &[u8],
    header: &Header,
    roles: &[Role],
    soup: &mut PolygonSoup,
) -> Result<(), LoadError> {
    let mut lines = TextLines::new(body, header.lines + 1);
    for (element, &role) in header.elements.iter().zip(roles) {
        // An ascii record takes at least two bytes per property ("0 ").
        let available = body.len() / (2 * element.properties.len().max(1));
        match role {
            Role::Vertex(_) => reserve(&mut soup.positions, element.count, available),
            Role::Face(_) => reserve(&mut soup.offsets, element.count, available),
            Role::Skip => {}
        }
        let mut polygon: Vec<usize> = Vec::new();
        for record in 0..element.count {
            let (number, line) = loop {
                match lines.next() {
                    Some((_, line)) if line.trim_ascii().is_empty() => continue,
                    Some(found) => break found,
                    None => return Err(truncated(element, record)),
                }
            };
            let mut words = tokens(line);
            let mut at = 0;
            let missing = |at: usize, what: String| {
                err(format!(
                    "line {number}: {} {record} ends after {at} values, expected {what}",
                    element.name
                ))
            };
            let bad = |value: &[u8], what: &str| {
                err(format!(
                    "line {number}: {} {record}: {} is not {what}",
                    element.name,
                    show(value)
                ))
            };
            let mut xyz = [0.0; 3];
            for (p, property) in element.properties.iter().enumerate() {
                match property {
                    Property::Scalar { name, .. } => {
                        let Some(value) = words.next() else {
                            return Err(missing(at, format!("property `{name}`")));
                        };
                        at += 1;
                        if let Role::Vertex(axes) = role {
                            if let Some(k) = axes.iter().position(|&a| a == p) {
                                xyz[k] = parse_f64(value).ok_or_else(|| bad(value, "a number"))?;
                            }
                        }
                    }
                    Property::List { name, .. } => {
                        let Some(value) = words.next() else {
                            return Err(missing(at, format!("the length of list `{name}`")));
                        };
                        at += 1;
                        let n = parse_i64(value)
                            .and_then(|n| usize::try_from(n).ok())
                            .ok_or_else(|| bad(value, "a list length"))?;
                        let is_face_list = matches!(role, Role::Face(i) if i == p);
                        if is_face_list {
                            polygon.clear();
                        }
                        for _ in 0..n {
                            let Some(value) = words.next() else {
                                return Err(missing(at, format!("{n} items of list `{name}`")));
                            };
                            at += 1;
                            if is_face_list {
                                let index = parse_i64(value)
                                    .ok_or_else(|| bad(value, "an integer vertex index"))?;
                                polygon.push(vertex_index(index, record)?);
                            }
                        }
                        if is_face_list {
                            soup.push_polygon(&polygon);
                        }
                    }
                }
            }
            // One record per line: a value past the declared properties is a record run into
            // this one (two lines joined), which would shift every record after it.
            if let Some(extra) = words.next() {
                return Err(err(format!(
                    "line {number}: {} {record} has more values than its {} declared properties \
                     (from {}): records joined on one line?",
                    element.name,
                    element.properties.len(),
                    show(extra)
                )));
            }
            if let Role::Vertex(_) = role {
                soup.positions.push(xyz);
            }
        }
    }
    Ok(())
}

fn read_binary(
    body: &[u8],
    header: &Header,
    roles: &[Role],
    big_endian: bool,
    soup: &mut PolygonSoup,
) -> Result<(), LoadError> {
    let mut rest = body;
    let mut polygon: Vec<usize> = Vec::new();
    for (element, &role) in header.elements.iter().zip(roles) {
        let fixed = element
            .properties
            .iter()
            .all(|p| matches!(p, Property::Scalar { .. }));
        if fixed {
            // Every record has the same size: check the length once, then decode in place.
            let size: usize = element
                .properties
                .iter()
                .map(|p| match p {
                    Property::Scalar { ty, .. } => ty.size(),
                    Property::List { .. } => 0,
                })
                .sum();
            let available = rest.len().checked_div(size).unwrap_or(usize::MAX);
            let count = usize::try_from(element.count)
                .ok()
                .filter(|&n| n <= available);
            let Some(count) = count else {
                return Err(truncated(element, available as u64));
            };
            if let Role::Vertex(axes) = role {
                let mut offsets = [0; 3];
                let mut types = [Scalar::F32; 3];
                for (k, &a) in axes.iter().enumerate() {
                    offsets[k] = element.properties[..a]
                        .iter()
                        .map(|p| match p {
                            Property::Scalar { ty, .. } => ty.size(),
                            Property::List { .. } => 0,
                        })
                        .sum();
                    if let Property::Scalar { ty, .. } = element.properties[a] {
                        types[k] = ty;
                    }
                }
                soup.positions.reserve(count);
                for record in rest[..count * size].chunks_exact(size) {
                    soup.positions.push(
                        [0, 1, 2].map(|k| types[k].read_f64(&record[offsets[k]..], big_endian)),
                    );
                }
            }
            rest = &rest[count * size..];
            continue;
        }

        // Records with lists: walk them one by one. The smallest record is one count per list.
        let min_size: usize = element
            .properties
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => ty.size(),
                Property::List { count, .. } => count.size(),
            })
            .sum();
        match role {
            Role::Vertex(_) => reserve(&mut soup.positions, element.count, rest.len() / min_size),
            Role::Face(_) => reserve(&mut soup.offsets, element.count, rest.len() / min_size),
            Role::Skip => {}
        }
        for record in 0..element.count {
            let mut xyz = [0.0; 3];
            for (p, property) in element.properties.iter().enumerate() {
                match *property {
                    Property::Scalar { ty, .. } => {
                        if rest.len() < ty.size() {
                            return Err(truncated(element, record));
                        }
                        if let Role::Vertex(axes) = role {
                            if let Some(k) = axes.iter().position(|&a| a == p) {
                                xyz[k] = ty.read_f64(rest, big_endian);
                            }
                        }
                        rest = &rest[ty.size()..];
                    }
                    Property::List {
                        count,
                        item,
                        ref name,
                    } => {
                        if rest.len() < count.size() {
                            return Err(truncated(element, record));
                        }
                        let n = count.read_i64(rest, big_endian).unwrap_or(-1);
                        let n = usize::try_from(n).map_err(|_| {
                            err(format!(
                                "{} {record}: list `{name}` has invalid length {n}",
                                element.name
                            ))
                        })?;
                        rest = &rest[count.size()..];
                        let bytes = n.checked_mul(item.size()).filter(|&b| b <= rest.len());
                        let Some(bytes) = bytes else {
                            return Err(truncated(element, record));
                        };
                        if matches!(role, Role::Face(i) if i == p) {
                            polygon.clear();
                            for value in rest[..bytes].chunks_exact(item.size()) {
                                let index = item.read_i64(value, big_endian).ok_or_else(|| {
                                    err(format!("face {record}: vertex index out of range"))
                                })?;
                                polygon.push(vertex_index(index, record)?);
                            }
                            soup.push_polygon(&polygon);
                        }
                        rest = &rest[bytes..];
                    }
                }
            }
            if let Role::Vertex(_) = role {
                soup.positions.push(xyz);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(bytes: &[u8]) -> String {
        read(bytes).unwrap_err().to_string()
    }

    const ASCII: &[u8] = b"ply\n\
format ascii 1.0\n\
comment made by hand\n\
obj_info nothing to see\n\
element vertex 4\n\
property float x\n\
property float y\n\
property float z\n\
property uchar red\n\
element face 2\n\
property list uchar int vertex_indices\n\
property int flags\n\
element edge 1\n\
property int vertex1\n\
property int vertex2\n\
end_header\n\
0 0 0 255\n\
1 0 0 255\n\
1 1 0.5 255\n\
\n\
0 1 -2.25e1 7\n\
4 0 1 2 3 9\n\
3 0 2 3 9\n\
0 1\n";

    #[test]
    fn ascii_with_extra_properties_and_elements() {
        let soup = read(ASCII).unwrap();
        assert_eq!(
            soup.positions,
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.5],
                [0.0, 1.0, -22.5]
            ]
        );
        assert_eq!(soup.polygon_count(), 2);
        assert_eq!(soup.polygon(0), &[0, 1, 2, 3]);
        assert_eq!(soup.polygon(1), &[0, 2, 3]);
    }

    #[test]
    fn crlf_and_type_aliases() {
        let text = String::from_utf8(ASCII.to_vec())
            .unwrap()
            .replace('\n', "\r\n");
        let text = text.replace("property float", "property float32");
        assert_eq!(read(text.as_bytes()).unwrap(), read(ASCII).unwrap());
    }

    /// A two-triangle square with an extra leading `int` element and a trailing `double`
    /// vertex property, encoded with `put` for the given endianness.
    fn binary(big_endian: bool) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut bytes = format!(
            "ply\nformat {format} 1.0\ncomment x\nelement material 1\nproperty int id\n\
             element vertex 4\nproperty short tag\nproperty double x\nproperty float y\n\
             property int16 z\nproperty double quality\n\
             element face 2\nproperty uchar intensity\nproperty list uchar uint vertex_index\n\
             end_header\n"
        )
        .into_bytes();
        let put = |bytes: &mut Vec<u8>, le: &[u8]| {
            let mut v = le.to_vec();
            if big_endian {
                v.reverse();
            }
            bytes.extend_from_slice(&v);
        };
        put(&mut bytes, &7i32.to_le_bytes());
        for (x, y, z) in [(0.5, 0.0, 0), (1.0, 0.0, -3), (1.0, 1.0, 0), (0.0, 1.0, 2)] {
            put(&mut bytes, &1i16.to_le_bytes());
            put(&mut bytes, &f64::to_le_bytes(x));
            put(&mut bytes, &f32::to_le_bytes(y));
            put(&mut bytes, &i16::to_le_bytes(z));
            put(&mut bytes, &f64::to_le_bytes(0.25));
        }
        for face in [[0u32, 1, 2], [0, 2, 3]] {
            bytes.push(200);
            bytes.push(3);
            for v in face {
                put(&mut bytes, &v.to_le_bytes());
            }
        }
        bytes
    }

    #[test]
    fn binary_little_and_big_endian() {
        for big_endian in [false, true] {
            let soup = read(&binary(big_endian)).unwrap();
            assert_eq!(
                soup.positions,
                vec![
                    [0.5, 0.0, 0.0],
                    [1.0, 0.0, -3.0],
                    [1.0, 1.0, 0.0],
                    [0.0, 1.0, 2.0]
                ],
                "big endian: {big_endian}"
            );
            assert_eq!(soup.indices, vec![0, 1, 2, 0, 2, 3]);
            assert_eq!(soup.offsets, vec![0, 3, 6]);
        }
    }

    #[test]
    fn vertex_only_file_is_a_soup_without_polygons() {
        let bytes = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\n\
property double y\nproperty double z\nend_header\n1 2 3\n4 5 6\n";
        let soup = read(bytes).unwrap();
        assert_eq!(soup.positions, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(soup.polygon_count(), 0);
    }

    #[test]
    fn nan_and_large_indices_are_returned_as_stored() {
        let bytes = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n\
property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n\
end_header\nnan inf -inf\n3 0 7 4000000000\n";
        let soup = read(bytes).unwrap();
        assert!(soup.positions[0][0].is_nan());
        assert_eq!(soup.positions[0][1], f64::INFINITY);
        assert_eq!(soup.polygon(0), &[0, 7, 4_000_000_000]);
    }

    #[test]
    fn empty_file() {
        assert!(message(b"").contains("empty"));
    }

    #[test]
    fn lying_binary_header_fails_fast() {
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 2147483648\n\
property float x\nproperty float y\nproperty float z\nend_header\n"
            .to_vec();
        bytes.extend_from_slice(&[0u8; 100]);
        let m = message(&bytes);
        assert!(
            m.contains("truncated: header declares 2147483648 vertices but the file ends after 8"),
            "{m}"
        );
    }

    #[test]
    fn lying_ascii_header_fails_fast() {
        let bytes = b"ply\nformat ascii 1.0\nelement vertex 4294967296\nproperty float x\n\
property float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n";
        let m = message(bytes);
        assert!(
            m.contains("truncated: header declares 4294967296 vertices but the file ends after 2"),
            "{m}"
        );
    }

    #[test]
    fn truncated_binary_faces() {
        let mut bytes = binary(false);
        bytes.truncate(bytes.len() - 3);
        let m = message(&bytes);
        assert!(
            m.contains("truncated: header declares 2 faces but the file ends after 1"),
            "{m}"
        );
        let mut bytes = binary(true);
        let body = bytes.len() - 4 - 4 * 24 - 2 * 14;
        bytes.truncate(body + 4 + 3 * 24 + 5);
        let m = message(&bytes);
        assert!(
            m.contains("declares 4 vertices but the file ends after 3"),
            "{m}"
        );
    }

    #[test]
    fn lying_list_length_fails_fast() {
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 0\n\
property float x\nproperty float y\nproperty float z\nelement face 1\n\
property list int int vertex_indices\nend_header\n"
            .to_vec();
        bytes.extend_from_slice(&i32::MAX.to_le_bytes());
        bytes.extend_from_slice(&[0u8; 12]);
        let m = message(&bytes);
        assert!(
            m.contains("declares 1 face but the file ends after 0"),
            "{m}"
        );
    }

    #[test]
    fn bad_tokens_are_reported_with_their_line() {
        let text = String::from_utf8(ASCII.to_vec()).unwrap();
        let m = message(text.replace("1 1 0.5 255", "1 1 0.5x 255").as_bytes());
        assert!(
            m.contains("line 19: vertex 2: \"0.5x\" is not a number"),
            "{m}"
        );
        let m = message(text.replace("3 0 2 3 9", "3 0 two 3 9").as_bytes());
        assert!(
            m.contains("line 23: face 1: \"two\" is not an integer vertex index"),
            "{m}"
        );
        let m = message(text.replace("3 0 2 3 9", "3 0 -2 3 9").as_bytes());
        assert!(m.contains("face 1: negative vertex index -2"), "{m}");
        let m = message(text.replace("1 0 0 255", "1 0").as_bytes());
        assert!(
            m.contains("line 18: vertex 1 ends after 2 values, expected property `z`"),
            "{m}"
        );
    }

    #[test]
    fn header_errors() {
        assert!(message(b"plyx\n").contains("line 1 should be \"ply\""));
        assert!(message(b"ply\nformat ascii 1.0\nelement vertex 1\n").contains("no `end_header`"));
        assert!(message(b"ply\nelement vertex 1\nend_header\n").contains("no `format` line"));
        let m = message(b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n");
        assert!(m.contains("header line 3: the element count"), "{m}");
        let m = message(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n");
        assert!(m.contains("header line 4: unknown property type"), "{m}");
        let m = message(b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nend_header\n");
        assert!(m.contains("no scalar property `y`"), "{m}");
        let m = message(b"ply\nformat ascii 1.0\nelement edge 0\nend_header\n");
        assert!(m.contains("no `element vertex`"), "{m}");
        let m = message(b"ply\nformat ascii 1.0\nelement face 0\nproperty int x\nend_header\n");
        assert!(
            m.contains("`element face` has no list property `vertex_indices`"),
            "{m}"
        );
        let m = message(
            b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n\
property float z\nelement tristrips 1\nproperty list int int vertex_indices\nend_header\n",
        );
        assert!(
            m.contains("`element tristrips` (triangle strips) is not supported"),
            "{m}"
        );
        let m = message(b"ply\nformat binary_middle_endian 1.0\nend_header\n");
        assert!(m.contains("header line 2: expected `format"), "{m}");
    }

    #[test]
    fn ascii_records_joined_on_one_line_are_refused() {
        let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                    property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                    end_header\n0 0 0 1 0 0\n0 1 0\n3 0 1 2\n";
        let e = read(text.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("line 10") && e.contains("joined"), "{e}");
    }
}
