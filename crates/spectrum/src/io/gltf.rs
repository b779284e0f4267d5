//! glTF 2.0, JSON (`.gltf`) or binary (`.glb`), parsed by the `gltf` crate.
//!
//! We take every triangle primitive (`TRIANGLES`, `TRIANGLE_STRIP` and `TRIANGLE_FAN`, the latter
//! two converted to triangles; points and lines are skipped) of every mesh instance in the default
//! scene, or in every scene when none is the default (or, with no scenes, under every root node).
//! Positions are mapped to world space by the node's global transform `M = M_root ⋯ M_node` (each
//! `M` a matrix or `T R S`), computed and applied in f64. Non-indexed primitives get sequential
//! indices. Skins and morph targets are ignored (bind pose).
//!
//! Positions are `FLOAT`, or, under `KHR_mesh_quantization` (gltfpack's default output), signed
//! or unsigned 8- and 16-bit integers, normalized (`c / 255`, `max(c / 127, −1)`, `c / 65535`,
//! `max(c / 32767, −1)`) or not, which the node transform then scales back (read also when a file
//! forgets to declare the extension). Geometry compressed with `KHR_draco_mesh_compression` or
//! `EXT_meshopt_compression` is refused with a message saying so (decompress it first).
//!
//! Buffers are resolved here: the GLB binary chunk, base64 `data:` URIs, or files relative to the
//! `.gltf` file's directory. Every accessor's byte range is checked against its buffer before it
//! is read. Cost: one pass over the positions and indices of each mesh instance.

use std::borrow::Cow;
use std::path::Path;

use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::buffer::Source;
use ::gltf::mesh::{Mode, Semantic};
use ::gltf::scene::Transform;
use ::gltf::{Accessor, Document, Gltf, Node};

use super::{LoadError, PolygonSoup};

/// The name used in error messages for `.gltf` files.
pub const FORMAT: &str = "glTF";
/// The name used in error messages for `.glb` files.
pub const FORMAT_GLB: &str = "GLB";

/// The extension that allows integer positions (read here).
const QUANTIZATION: &str = "KHR_mesh_quantization";

/// Extensions whose geometry lives in a compressed stream (not read here).
const COMPRESSIONS: [&str; 2] = ["KHR_draco_mesh_compression", "EXT_meshopt_compression"];

/// A column-major 4 × 4 matrix: `m[column][row]`.
type Matrix = [[f64; 4]; 4];

const IDENTITY: Matrix = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Parses a glTF file: JSON, or GLB when it starts with the GLB magic `glTF`.
///
/// `base_dir` is where buffers with relative URIs are looked up.
pub fn read(bytes: &[u8], base_dir: Option<&Path>) -> Result<PolygonSoup, LoadError> {
    if bytes.starts_with(b"glTF") {
        return read_glb(bytes, base_dir);
    }
    let err = |message: String| LoadError::parse(FORMAT, message);
    if bytes.is_empty() {
        return Err(err("the file is empty".into()));
    }
    let gltf = parse(bytes).map_err(err)?;
    read_document(&gltf, base_dir).map_err(|e| e.into_load_error(FORMAT))
}

/// Parses a binary glTF (GLB) file.
pub fn read_glb(bytes: &[u8], base_dir: Option<&Path>) -> Result<PolygonSoup, LoadError> {
    let err = |message: String| LoadError::parse(FORMAT_GLB, message);
    if bytes.is_empty() {
        return Err(err("the file is empty".into()));
    }
    if bytes.len() < 12 || !bytes.starts_with(b"glTF") {
        return Err(err(format!(
            "the file does not begin with a 12-byte GLB header with magic \"glTF\" \
             (it has {} bytes)",
            bytes.len()
        )));
    }
    let word =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let (version, length) = (word(4), word(8) as usize);
    if version != 2 {
        return Err(err(format!(
            "GLB version {version}; only version 2 is supported"
        )));
    }
    if length < 20 || length > bytes.len() {
        return Err(err(format!(
            "truncated: the GLB header declares {length} bytes but the file has {}",
            bytes.len()
        )));
    }
    let gltf = parse(&bytes[..length]).map_err(err)?;
    read_document(&gltf, base_dir).map_err(|e| e.into_load_error(FORMAT_GLB))
}

/// Errors of the document stage, before we know which format name to report.
enum Error {
    Message(String),
    Load(LoadError),
}

impl Error {
    fn into_load_error(self, format: &'static str) -> LoadError {
        match self {
            Error::Message(message) => LoadError::parse(format, message),
            Error::Load(error) => error,
        }
    }
}

impl From<String> for Error {
    fn from(message: String) -> Self {
        Error::Message(message)
    }
}

/// Parses and validates the JSON (and GLB container). A POSITION accessor without `min`/`max`
/// (required by the spec, but often omitted) is tolerated; every other validation error is fatal.
fn parse(bytes: &[u8]) -> Result<Gltf, String> {
    use ::gltf::json::validation::{Checked, Error as Invalid, Validate};
    let gltf = Gltf::from_slice_without_validation(bytes).map_err(|e| match e {
        ::gltf::Error::Binary(e) => format!("bad GLB container: {e}"),
        e => e.to_string(),
    })?;
    let root = gltf.document.as_json();
    // gltf-json's validation indexes `accessors` with the POSITION index unchecked: check first.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = primitive
                .attributes
                .get(&Checked::Valid(Semantic::Positions));
            if let Some(index) = position.filter(|i| i.value() >= root.accessors.len()) {
                return Err(format!(
                    "invalid glTF: meshes[{m}].primitives[{p}].attributes[\"POSITION\"] is \
                     accessor {}, but there are {}",
                    index.value(),
                    root.accessors.len()
                ));
            }
        }
    }
    for compression in COMPRESSIONS {
        if root.extensions_required.iter().any(|e| e == compression) {
            return Err(format!(
                "its geometry is compressed ({compression}), which specunion does not decode: \
                 export the mesh without compression (or decompress it with a glTF tool) first"
            ));
        }
    }
    let mut errors = Vec::new();
    root.validate(root, ::gltf::json::Path::new, &mut |path, error| {
        errors.push((path(), error))
    });
    let fatal: Vec<_> = errors
        .iter()
        .filter(|(path, error)| {
            let bound = path.as_str().ends_with(".min") || path.as_str().ends_with(".max");
            let quantization = path.as_str().starts_with("extensionsRequired")
                && *error == Invalid::Unsupported
                && root.extensions_required.iter().any(|e| e == QUANTIZATION);
            !(bound && *error == Invalid::Missing) && !quantization
        })
        .collect();
    if fatal.is_empty() {
        return Ok(gltf);
    }
    let shown: Vec<String> = fatal
        .iter()
        .take(5)
        .map(|(path, error)| format!("{path}: {error}"))
        .collect();
    let more = if fatal.len() > 5 {
        format!(" (and {} more)", fatal.len() - 5)
    } else {
        String::new()
    };
    Err(format!("invalid glTF: {}{more}", shown.join("; ")))
}

fn read_document(gltf: &Gltf, base_dir: Option<&Path>) -> Result<PolygonSoup, Error> {
    let document = &gltf.document;
    let buffers = load_buffers(document, gltf.blob.as_deref(), base_dir)?;
    let mut soup = PolygonSoup::new();
    for (mesh, matrix) in instances(document)? {
        for primitive in mesh.primitives() {
            let what = format!("mesh {} primitive {}", mesh.index(), primitive.index());
            append_primitive(&mut soup, &primitive, &matrix, &buffers, &what)?;
        }
    }
    Ok(soup)
}

/// Every buffer's bytes, in document order.
fn load_buffers<'a>(
    document: &Document,
    blob: Option<&'a [u8]>,
    base_dir: Option<&Path>,
) -> Result<Vec<Cow<'a, [u8]>>, Error> {
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let i = buffer.index();
        let data: Cow<[u8]> = match buffer.source() {
            Source::Bin => Cow::Borrowed(blob.ok_or_else(|| {
                format!("buffer {i} refers to the GLB binary chunk, but there is none")
            })?),
            Source::Uri(uri) if uri.starts_with("data:") => {
                Cow::Owned(decode_data_uri(uri).map_err(|e| format!("buffer {i}: data URI: {e}"))?)
            }
            Source::Uri(uri) if uri.contains("://") => {
                return Err(format!("buffer {i}: URI {uri:?} is not a relative file path").into())
            }
            Source::Uri(uri) => {
                let Some(dir) = base_dir else {
                    return Err(format!(
                        "buffer {i} is stored in the external file {uri:?}, but no directory was \
                         given to look it up in"
                    )
                    .into());
                };
                let path = dir.join(percent_decode(uri));
                match std::fs::read(&path) {
                    Ok(data) => Cow::Owned(data),
                    Err(source) => {
                        return Err(Error::Load(LoadError::ExternalBuffer {
                            uri: uri.to_string(),
                            path,
                            source,
                        }))
                    }
                }
            }
        };
        if data.len() < buffer.length() {
            return Err(format!(
                "truncated: buffer {i} declares {} bytes but has {}",
                buffer.length(),
                data.len()
            )
            .into());
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// Decodes `data:[<media type>][;base64],<data>`.
fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let Some((header, payload)) = uri["data:".len()..].split_once(',') else {
        return Err("no ',' separates the media type from the data".into());
    };
    if header.ends_with(";base64") {
        decode_base64(payload)
    } else {
        Ok(percent_decode_bytes(payload))
    }
}

/// Standard (RFC 4648) base64, also accepting the URL-safe alphabet; whitespace is skipped and
/// `=` padding is optional.
fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    let (mut acc, mut bits, mut padded) = (0u32, 0u32, false);
    for (i, c) in text.bytes().enumerate() {
        let value = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => {
                padded = true;
                continue;
            }
            b' ' | b'\t' | b'\r' | b'\n' => continue,
            _ => {
                let shown = text[i..].chars().next().unwrap_or('?');
                return Err(format!(
                    "invalid base64 character {shown:?} at position {i}"
                ));
            }
        };
        if padded {
            return Err(format!(
                "base64 data continues after '=' padding at position {i}"
            ));
        }
        acc = (acc << 6) | u32::from(value);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
}

fn percent_decode_bytes(text: &str) -> Vec<u8> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let hex = |b: u8| (b as char).to_digit(16);
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    out
}

/// A URI path with `%XX` escapes decoded (`my%20mesh.bin` → `my mesh.bin`).
fn percent_decode(uri: &str) -> String {
    String::from_utf8_lossy(&percent_decode_bytes(uri)).into_owned()
}

/// Every (mesh, global transform) pair to read.
fn instances(document: &Document) -> Result<Vec<(::gltf::Mesh<'_>, Matrix)>, String> {
    let scenes: Vec<Vec<Node>> = match document.default_scene() {
        Some(scene) => vec![scene.nodes().collect()],
        None if document.scenes().len() > 0 => document
            .scenes()
            .map(|scene| scene.nodes().collect())
            .collect(),
        None => {
            // No scenes: every node that is nobody's child is a root.
            let mut is_child = vec![false; document.nodes().len()];
            for node in document.nodes() {
                for child in node.children() {
                    is_child[child.index()] = true;
                }
            }
            if is_child.is_empty() {
                // Not even nodes: each mesh once, untransformed.
                return Ok(document.meshes().map(|mesh| (mesh, IDENTITY)).collect());
            }
            vec![document.nodes().filter(|n| !is_child[n.index()]).collect()]
        }
    };
    let mut found = Vec::new();
    for roots in scenes {
        let mut seen = vec![false; document.nodes().len()];
        // Pre-order depth-first: push in reverse so that nodes pop in document order.
        let mut stack: Vec<(Node, Matrix)> =
            roots.into_iter().rev().map(|n| (n, IDENTITY)).collect();
        while let Some((node, parent)) = stack.pop() {
            if std::mem::replace(&mut seen[node.index()], true) {
                return Err(format!(
                    "node {} is reached twice: the node hierarchy must be a tree",
                    node.index()
                ));
            }
            let global = multiply(&parent, &local_matrix(&node)?);
            if let Some(mesh) = node.mesh() {
                found.push((mesh, global));
            }
            let children: Vec<Node> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|child| (child, global)));
        }
    }
    Ok(found)
}

/// The node's local transform: its matrix, or `T R S` with the rotation quaternion normalised.
fn local_matrix(node: &Node) -> Result<Matrix, String> {
    match node.transform() {
        Transform::Matrix { matrix } => Ok(matrix.map(|column| column.map(f64::from))),
        Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let [x, y, z, w] = rotation.map(f64::from);
            let norm = (x * x + y * y + z * z + w * w).sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return Err(format!(
                    "node {}: the rotation quaternion has norm {norm}",
                    node.index()
                ));
            }
            let (x, y, z, w) = (x / norm, y / norm, z / norm, w / norm);
            let r = [
                [
                    1.0 - 2.0 * (y * y + z * z),
                    2.0 * (x * y + z * w),
                    2.0 * (x * z - y * w),
                ],
                [
                    2.0 * (x * y - z * w),
                    1.0 - 2.0 * (x * x + z * z),
                    2.0 * (y * z + x * w),
                ],
                [
                    2.0 * (x * z + y * w),
                    2.0 * (y * z - x * w),
                    1.0 - 2.0 * (x * x + y * y),
                ],
            ];
            let s = scale.map(f64::from);
            let t = translation.map(f64::from);
            let mut m = IDENTITY;
            for c in 0..3 {
                for row in 0..3 {
                    m[c][row] = r[c][row] * s[c];
                }
                m[3][c] = t[c];
            }
            Ok(m)
        }
    }
}

fn multiply(a: &Matrix, b: &Matrix) -> Matrix {
    let mut m = [[0.0; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            m[c][r] = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

fn transform_point(m: &Matrix, [x, y, z]: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[0][r] * x + m[1][r] * y + m[2][r] * z + m[3][r])
}

/// The positions of a `FLOAT` or (`KHR_mesh_quantization`) integer accessor, in f64, normalized
/// integers mapped as the spec says; `None` when the accessor has no data (all zeros).
fn read_positions(accessor: &Accessor, buffers: &[Cow<[u8]>]) -> Option<Vec<[f64; 3]>> {
    use ::gltf::accessor::{util::Item, Iter};
    /// Each component as f64, divided by `divisor` and, when `floor` is set, clamped below at −1
    /// (signed normalized integers: −128 and −127 both map to −1).
    fn read<'a, T: Item + Copy + Into<f64>>(
        accessor: &Accessor<'a>,
        buffers: &'a [Cow<[u8]>],
        divisor: f64,
        floor: bool,
    ) -> Option<Vec<[f64; 3]>> {
        let get = |buffer: ::gltf::Buffer<'a>| buffers.get(buffer.index()).map(|b| &b[..]);
        let map = |c: T| {
            let x = c.into() / divisor;
            if floor {
                x.max(-1.0)
            } else {
                x
            }
        };
        Some(
            Iter::<[T; 3]>::new(accessor.clone(), get)?
                .map(|p| p.map(map))
                .collect(),
        )
    }
    let n = accessor.normalized();
    let unit = |max: f64| if n { max } else { 1.0 };
    match accessor.data_type() {
        DataType::F32 => read::<f32>(accessor, buffers, 1.0, false),
        DataType::I8 => read::<i8>(accessor, buffers, unit(127.0), n),
        DataType::U8 => read::<u8>(accessor, buffers, unit(255.0), false),
        DataType::I16 => read::<i16>(accessor, buffers, unit(32767.0), n),
        DataType::U16 => read::<u16>(accessor, buffers, unit(65535.0), false),
        _ => None,
    }
}

/// Checks that `count` elements of `size` bytes at `offset` in `view` lie inside the view and
/// the view inside its buffer, so that the `gltf` reader cannot run off the end.
fn check_range(
    view: &::gltf::buffer::View,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[Cow<[u8]>],
    what: &str,
) -> Result<(), String> {
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "{what}: byte stride {stride} is less than the element size {size}"
        ));
    }
    let end = count
        .checked_sub(1)
        .and_then(|n| n.checked_mul(stride))
        .and_then(|n| n.checked_add(size))
        .and_then(|n| n.checked_add(offset));
    if end.is_none_or(|end| end > view.length()) {
        return Err(format!(
            "truncated: {what} declares {count} elements of {size} bytes (stride {stride}) \
             at offset {offset}, more than buffer view {} holds ({} bytes)",
            view.index(),
            view.length()
        ));
    }
    let buffer = view.buffer().index();
    let available = buffers.get(buffer).map_or(0, |b| b.len());
    if view
        .offset()
        .checked_add(view.length())
        .is_none_or(|end| end > available)
    {
        return Err(format!(
            "truncated: buffer view {} (bytes {}..+{}) runs past the end of buffer {buffer} \
             ({available} bytes)",
            view.index(),
            view.offset(),
            view.length()
        ));
    }
    Ok(())
}

/// Checks an accessor's type and byte ranges (including sparse storage) before it is read.
fn check_accessor(
    accessor: &Accessor,
    types: &[DataType],
    dimensions: Dimensions,
    buffers: &[Cow<[u8]>],
    what: &str,
) -> Result<(), String> {
    if !types.contains(&accessor.data_type()) || accessor.dimensions() != dimensions {
        return Err(format!(
            "{what} is {:?} of {:?}; expected {dimensions:?} of {}",
            accessor.dimensions(),
            accessor.data_type(),
            types
                .iter()
                .map(|t| format!("{t:?}"))
                .collect::<Vec<_>>()
                .join(" or ")
        ));
    }
    let (count, size) = (accessor.count(), accessor.size());
    if let Some(view) = accessor.view() {
        check_range(&view, accessor.offset(), count, size, buffers, what)?;
    }
    if let Some(sparse) = accessor.sparse() {
        let k = sparse.count();
        if k == 0 {
            return Err(format!("{what}: sparse storage with count 0"));
        }
        let indices = sparse.indices();
        let index_size = indices.index_type().size();
        check_range(
            &indices.view(),
            indices.offset(),
            k,
            index_size,
            buffers,
            what,
        )?;
        let values = sparse.values();
        check_range(&values.view(), values.offset(), k, size, buffers, what)?;
    }
    Ok(())
}

fn append_primitive(
    soup: &mut PolygonSoup,
    primitive: &::gltf::Primitive,
    matrix: &Matrix,
    buffers: &[Cow<[u8]>],
    what: &str,
) -> Result<(), String> {
    let mode = primitive.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    let Some(positions) = primitive.get(&Semantic::Positions) else {
        return Err(format!("{what} has no POSITION attribute"));
    };
    let position_what = format!("{what}: the POSITION accessor");
    let position_types = [
        DataType::F32,
        DataType::I8,
        DataType::U8,
        DataType::I16,
        DataType::U16,
    ];
    check_accessor(
        &positions,
        &position_types,
        Dimensions::Vec3,
        buffers,
        &position_what,
    )?;
    let count = positions.count();
    if count == 0 {
        return Ok(());
    }
    let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(|b| &b[..]));
    let base = soup.positions.len();
    soup.positions.reserve(count);
    match read_positions(&positions, buffers) {
        Some(points) => soup
            .positions
            .extend(points.into_iter().map(|p| transform_point(matrix, p))),
        // No buffer view and no sparse storage: the spec says all zeros.
        None => soup
            .positions
            .extend((0..count).map(|_| transform_point(matrix, [0.0; 3]))),
    }
    if soup.positions.len() - base != count {
        return Err(format!(
            "{position_what} declares {count} positions but {} could be read",
            soup.positions.len() - base
        ));
    }

    let indices: Vec<u32> = match primitive.indices() {
        Some(accessor) => {
            let index_what = format!("{what}: the indices accessor");
            let types = [DataType::U8, DataType::U16, DataType::U32];
            check_accessor(&accessor, &types, Dimensions::Scalar, buffers, &index_what)?;
            if accessor.count() == 0 {
                return Ok(());
            }
            let read = reader
                .read_indices()
                .ok_or_else(|| format!("{index_what} has no data (no buffer view)"))?;
            let indices: Vec<u32> = read.into_u32().collect();
            if indices.len() != accessor.count() {
                return Err(format!(
                    "{index_what} declares {} indices but {} could be read",
                    accessor.count(),
                    indices.len()
                ));
            }
            indices
        }
        None => (0..count as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
        return Err(format!(
            "{what}: index {bad} is out of range: the primitive has {count} vertices"
        ));
    }

    let corner = |i: u32| base + i as usize;
    let n = indices.len();
    match mode {
        Mode::Triangles => {
            if n % 3 != 0 {
                return Err(format!(
                    "{what}: {n} triangle indices is not a multiple of 3"
                ));
            }
            soup.offsets.reserve(n / 3);
            for t in indices.chunks_exact(3) {
                soup.push_polygon(&[corner(t[0]), corner(t[1]), corner(t[2])]);
            }
        }
        // glTF 2.0 §3.7.2.1: strip triangle i is (i, i + 1 + i % 2, i + 2 - i % 2); fan triangle i
        // is (i + 1, i + 2, 0).
        Mode::TriangleStrip => {
            for i in 0..n.saturating_sub(2) {
                let (b, c) = if i % 2 == 0 {
                    (i + 1, i + 2)
                } else {
                    (i + 2, i + 1)
                };
                soup.push_polygon(&[corner(indices[i]), corner(indices[b]), corner(indices[c])]);
            }
        }
        Mode::TriangleFan => {
            for i in 0..n.saturating_sub(2) {
                let t = [indices[i + 1], indices[i + 2], indices[0]];
                soup.push_polygon(&t.map(corner));
            }
        }
        _ => {}
    }
    Ok(())
}

/// A GLB file (glTF 2.0 binary container) of a JSON document and one binary buffer: the 12-byte
/// header, then the JSON chunk padded with spaces and the BIN chunk padded with zeros to 4 bytes.
pub fn glb_container(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let pad = |bytes: &[u8], fill: u8| {
        let mut v = bytes.to_vec();
        v.resize(bytes.len().div_ceil(4) * 4, fill);
        v
    };
    let (json, bin) = (pad(json, b' '), pad(bin, 0));
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode_base64(bytes: &[u8]) -> String {
        const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for chunk in bytes.chunks(3) {
            let b = [
                chunk[0],
                *chunk.get(1).unwrap_or(&0),
                *chunk.get(2).unwrap_or(&0),
            ];
            let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= chunk.len() {
                    out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    /// A unit square in the z = 0 plane: 4 f32 positions (48 bytes) then 6 u16 indices (12 bytes).
    fn square_buffer() -> Vec<u8> {
        let mut bytes = Vec::new();
        for p in [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ] {
            for c in p {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        for i in [0u16, 1, 2, 0, 2, 3] {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
        bytes
    }

    /// glTF JSON with one square mesh under a parent node with `parent` and a child node with
    /// `child` properties; `uri` names the buffer (absent for GLB).
    fn square_json(uri: Option<&str>, parent: &str, child: &str, extra_primitive: &str) -> String {
        let uri = uri
            .map(|u| format!(r#""uri": "{u}", "#))
            .unwrap_or_default();
        format!(
            r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"children": [1] {parent}}}, {{"mesh": 0 {child}}}],
  "meshes": [{{"primitives": [
    {{"attributes": {{"POSITION": 0}}, "indices": 1}} {extra_primitive}
  ]}}],
  "buffers": [{{{uri}"byteLength": 60}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#
        )
    }

    fn data_uri() -> String {
        format!(
            "data:application/octet-stream;base64,{}",
            encode_base64(&square_buffer())
        )
    }

    fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
        super::glb_container(json.as_bytes(), bin)
    }

    fn message(result: Result<PolygonSoup, LoadError>) -> String {
        result.unwrap_err().to_string()
    }

    /// One triangle whose positions are 3 × 3 integers of `component_type` (the bytes given,
    /// `stride` apart), `normalized` or not, under a node scaled by 2 and moved by (10, 0, 0), with
    /// `required` extensions.
    fn quantized_json(
        component_type: u32,
        normalized: bool,
        (positions, stride): (&[u8], usize),
        required: &str,
    ) -> String {
        let mut bytes = positions.to_vec();
        while bytes.len() % 4 != 0 {
            bytes.push(0);
        }
        let index_offset = bytes.len();
        for i in [0u16, 1, 2] {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
        format!(
            r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": [{required}], "extensionsRequired": [{required}],
  "scene": 0, "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "scale": [2, 2, 2], "translation": [10, 0, 0]}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
  "buffers": [{{"uri": "data:application/octet-stream;base64,{}", "byteLength": {}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": {}, "byteStride": {}}},
    {{"buffer": 0, "byteOffset": {index_offset}, "byteLength": 6}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": {component_type}, "normalized": {normalized},
      "count": 3, "type": "VEC3"}},
    {{"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}}
  ]
}}"#,
            encode_base64(&bytes),
            bytes.len(),
            positions.len(),
            stride,
        )
    }

    #[test]
    fn quantized_positions_are_read_and_compressed_ones_refused() {
        let quantization = r#""KHR_mesh_quantization""#;
        // u16, normalized: 0, 65535 and 32768 of 65535, then the node's scale 2 and shift 10.
        let mut u16s = Vec::new();
        for p in [[0u16, 0, 0], [65535, 0, 0], [0, 32768, 0]] {
            for c in p {
                u16s.extend_from_slice(&c.to_le_bytes());
            }
            u16s.extend_from_slice(&[0, 0]); // stride 8
        }
        let json = quantized_json(5123, true, (&u16s[..22], 8), quantization);
        let soup = read(json.as_bytes(), None).unwrap();
        let y = 2.0 * 32768.0 / 65535.0;
        assert_eq!(
            soup.positions,
            vec![[10.0, 0.0, 0.0], [12.0, 0.0, 0.0], [10.0, y, 0.0]]
        );
        // i8, normalized: −128 and −127 are both −1; i8, not normalized: the integers themselves.
        let i8s: Vec<u8> = [[-128i8, 127, 0], [-127, 0, 64], [0, 0, 1]]
            .iter()
            .flat_map(|p| p.iter().map(|&c| c as u8).chain([0]))
            .collect();
        let normalized = read(
            quantized_json(5120, true, (&i8s[..11], 4), quantization).as_bytes(),
            None,
        )
        .unwrap();
        assert_eq!(normalized.positions[0], [8.0, 2.0, 0.0]);
        assert_eq!(normalized.positions[1], [8.0, 0.0, 2.0 * 64.0 / 127.0]);
        let raw = read(
            quantized_json(5120, false, (&i8s[..11], 4), quantization).as_bytes(),
            None,
        )
        .unwrap();
        assert_eq!(raw.positions[1], [10.0 - 254.0, 0.0, 128.0]);
        // A file that uses integer positions without declaring the extension is read alike.
        let undeclared = read(
            quantized_json(5123, true, (&u16s[..22], 8), "").as_bytes(),
            None,
        );
        assert_eq!(undeclared.unwrap().positions, soup.positions);
        let draco = quantized_json(
            5123,
            true,
            (&u16s[..22], 8),
            r#""KHR_draco_mesh_compression""#,
        );
        let e = message(read(draco.as_bytes(), None));
        assert!(
            e.contains("compressed") && e.contains("KHR_draco_mesh_compression"),
            "{e}"
        );
    }

    #[test]
    fn base64_round_trip() {
        for n in 0..10 {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 + 11) as u8).collect();
            assert_eq!(decode_base64(&encode_base64(&bytes)).unwrap(), bytes);
        }
        assert_eq!(decode_base64("aGVsbG8").unwrap(), b"hello");
        assert!(decode_base64("aGV*bG8=")
            .unwrap_err()
            .contains("'*' at position 3"));
        assert!(decode_base64("aGU=bG8=")
            .unwrap_err()
            .contains("after '=' padding"));
        assert_eq!(percent_decode("my%20mesh%2Fa.bin%zz"), "my mesh/a.bin%zz");
        assert_eq!(decode_data_uri("data:,a%41b").unwrap(), b"aAb");
    }

    #[test]
    fn data_uri_with_translation_and_scale() {
        let json = square_json(
            Some(&data_uri()),
            r#", "translation": [10, 0, -1]"#,
            r#", "scale": [2, 3, 1]"#,
            "",
        );
        let soup = read(json.as_bytes(), None).unwrap();
        assert_eq!(
            soup.positions,
            vec![
                [10.0, 0.0, -1.0],
                [12.0, 0.0, -1.0],
                [12.0, 3.0, -1.0],
                [10.0, 3.0, -1.0]
            ]
        );
        assert_eq!(soup.indices, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(soup.offsets, vec![0, 3, 6]);
    }

    #[test]
    fn rotation_and_matrix_hierarchy() {
        // Parent: a matrix translating by (0, 0, 5). Child: 90° about z, (x, y) -> (-y, x).
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let json = square_json(
            Some(&data_uri()),
            r#", "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,5,1]"#,
            &format!(r#", "rotation": [0, 0, {half}, {half}]"#),
            "",
        );
        let soup = read(json.as_bytes(), None).unwrap();
        let expected = [
            [0.0, 0.0, 5.0],
            [0.0, 1.0, 5.0],
            [-1.0, 1.0, 5.0],
            [-1.0, 0.0, 5.0],
        ];
        for (p, q) in soup.positions.iter().zip(expected) {
            for k in 0..3 {
                assert!((p[k] - q[k]).abs() < 1e-7, "{p:?} vs {q:?}");
            }
        }
    }

    #[test]
    fn glb_with_binary_chunk() {
        let json = square_json(None, "", r#", "translation": [0.5, 0, 0]"#, "");
        let bytes = glb(&json, &square_buffer());
        let soup = read_glb(&bytes, None).unwrap();
        assert_eq!(soup.positions[1], [1.5, 0.0, 0.0]);
        assert_eq!(soup.polygon_count(), 2);
        assert_eq!(read(&bytes, None).unwrap(), soup);
    }

    #[test]
    fn external_buffer_relative_to_base_dir() {
        let dir = std::env::temp_dir().join(format!("specunion-gltf-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("square data.bin"), square_buffer()).unwrap();
        let json = square_json(Some("square%20data.bin"), "", "", "");
        let soup = read(json.as_bytes(), Some(&dir)).unwrap();
        assert_eq!(soup.polygon_count(), 2);
        let m = message(read(json.as_bytes(), None));
        assert!(m.contains("no directory was given"), "{m}");
        let json = square_json(Some("missing.bin"), "", "", "");
        let e = read(json.as_bytes(), Some(&dir)).unwrap_err();
        assert!(matches!(e, LoadError::ExternalBuffer { .. }), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn strips_fans_non_indexed_and_skipped_modes() {
        // Extra primitives on the same buffer: a non-indexed strip over the 4 positions (mode 5),
        // a fan (mode 6), and lines (mode 1), which are skipped.
        let extra = r#", {"attributes": {"POSITION": 0}, "mode": 5},
                        {"attributes": {"POSITION": 0}, "mode": 6},
                        {"attributes": {"POSITION": 0}, "mode": 1}"#;
        let json = square_json(Some(&data_uri()), "", "", extra);
        let soup = read(json.as_bytes(), None).unwrap();
        assert_eq!(soup.positions.len(), 12);
        let polygons: Vec<&[usize]> = (0..soup.polygon_count()).map(|f| soup.polygon(f)).collect();
        assert_eq!(
            polygons,
            vec![
                &[0, 1, 2][..],
                &[0, 2, 3],
                &[4, 5, 6],
                &[5, 7, 6],
                &[9, 10, 8],
                &[10, 11, 8]
            ]
        );
    }

    #[test]
    fn missing_min_max_is_tolerated() {
        let json = square_json(Some(&data_uri()), "", "", "").replace(
            r#",
      "min": [0, 0, 0], "max": [1, 1, 0]"#,
            "",
        );
        assert!(!json.contains("min"));
        assert_eq!(read(json.as_bytes(), None).unwrap().polygon_count(), 2);
    }

    #[test]
    fn errors() {
        assert!(message(read(b"", None)).contains("empty"));
        assert!(message(read_glb(b"", None)).contains("empty"));
        assert!(message(read(b"{ not json", None)).contains("glTF"));
        assert!(message(read_glb(b"{}", None)).contains("magic"));

        // Truncated GLB: the header declares more bytes than the file has.
        let json = square_json(None, "", "", "");
        let bytes = glb(&json, &square_buffer());
        let m = message(read_glb(&bytes[..bytes.len() - 8], None));
        assert!(m.contains("truncated: the GLB header declares"), "{m}");
        // A lying BIN chunk length, fixed up in the header so that only the chunk is wrong.
        let mut short = glb(&json, &square_buffer()[..40]);
        let m = message(read_glb(&short, None));
        assert!(
            m.contains("truncated: buffer 0 declares 60 bytes but has 40"),
            "{m}"
        );
        let n = short.len();
        short[n - 48..n - 44].copy_from_slice(&1000u32.to_le_bytes());
        let m = message(read_glb(&short, None));
        assert!(m.contains("bad GLB container"), "{m}");

        // Accessor larger than its view.
        let json = square_json(Some(&data_uri()), "", "", "").replace(
            r#""count": 4, "type": "VEC3""#,
            r#""count": 4000000000, "type": "VEC3""#,
        );
        let m = message(read(json.as_bytes(), None));
        assert!(
            m.contains("declares 4000000000 elements of 12 bytes"),
            "{m}"
        );

        // Out-of-range index.
        let mut buffer = square_buffer();
        buffer[48 + 10..].copy_from_slice(&9u16.to_le_bytes());
        let uri = format!(
            "data:application/gltf-buffer;base64,{}",
            encode_base64(&buffer)
        );
        let json = square_json(Some(&uri), "", "", "");
        let m = message(read(json.as_bytes(), None));
        assert!(
            m.contains("mesh 0 primitive 0: index 9 is out of range: the primitive has 4"),
            "{m}"
        );

        // Wrong accessor types.
        let json = square_json(Some(&data_uri()), "", "", "")
            .replace(r#""componentType": 5123"#, r#""componentType": 5126"#);
        let m = message(read(json.as_bytes(), None));
        assert!(m.contains("the indices accessor is Scalar of F32"), "{m}");

        // Invalid references are caught by validation.
        let json =
            square_json(Some(&data_uri()), "", "", "").replace(r#""mesh": 0"#, r#""mesh": 3"#);
        let m = message(read(json.as_bytes(), None));
        assert!(m.contains("invalid glTF: nodes[1].mesh"), "{m}");

        // Bad base64 and a node cycle.
        let json = square_json(Some("data:;base64,AAA*"), "", "", "");
        assert!(message(read(json.as_bytes(), None)).contains("invalid base64 character"));
        let json = square_json(Some(&data_uri()), "", r#", "children": [0]"#, "");
        let m = message(read(json.as_bytes(), None));
        assert!(m.contains("reached twice"), "{m}");
    }
}
