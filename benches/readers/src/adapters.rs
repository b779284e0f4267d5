//! The crates' readers, wrapped so that each returns a `PolygonSoup` like ours does.
//!
//! The wrapping code is what a switch would have to add; it is written to be panic-free
//! (no indexing, no unwrap), so a panic counted for a crate reader is the crate's own.

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{BeginList, Encoding, PropertyAccess, PropertyAccessResult};
use spectrum::io::PolygonSoup;

pub type Res = Result<PolygonSoup, String>;

// ----------------------------------------------------------------------------------------------
// PLY: ply-rs-bw with typed elements (its fast path: no per-vertex property map).

#[derive(Default)]
pub struct V {
    pub p: [f64; 3],
}

impl V {
    fn set(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        match name {
            "x" => self.p[0] = v,
            "y" => self.p[1] = v,
            "z" => self.p[2] = v,
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for V {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, n: &str, v: i8) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_uchar(&mut self, n: &str, v: u8) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_short(&mut self, n: &str, v: i16) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_ushort(&mut self, n: &str, v: u16) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_int(&mut self, n: &str, v: i32) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_uint(&mut self, n: &str, v: u32) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_float(&mut self, n: &str, v: f32) -> PropertyAccessResult {
        self.set(n, v.into())
    }
    fn set_double(&mut self, n: &str, v: f64) -> PropertyAccessResult {
        self.set(n, v)
    }
}

#[derive(Default)]
pub struct F {
    pub i: Vec<i32>,
    pub u: Vec<u32>,
    pub o: Vec<i64>,
    pub which: u8, // 0 none, 1 i, 2 u, 3 o
}

fn is_idx(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

impl F {
    fn other(&mut self, name: &str, v: impl Iterator<Item = i64>) -> PropertyAccessResult {
        if !is_idx(name) {
            return PropertyAccessResult::Ignored;
        }
        self.o = v.collect();
        self.which = 3;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for F {
    fn new() -> Self {
        Self::default()
    }
    fn begin_list_int(&mut self, name: &str, _len: usize) -> BeginList<'_, i32> {
        if is_idx(name) {
            self.which = 1;
            BeginList::Fill(&mut self.i)
        } else {
            BeginList::UseSetter
        }
    }
    fn begin_list_uint(&mut self, name: &str, _len: usize) -> BeginList<'_, u32> {
        if is_idx(name) {
            self.which = 2;
            BeginList::Fill(&mut self.u)
        } else {
            BeginList::UseSetter
        }
    }
    fn set_list_char(&mut self, n: &str, v: Vec<i8>) -> PropertyAccessResult {
        self.other(n, v.into_iter().map(i64::from))
    }
    fn set_list_uchar(&mut self, n: &str, v: Vec<u8>) -> PropertyAccessResult {
        self.other(n, v.into_iter().map(i64::from))
    }
    fn set_list_short(&mut self, n: &str, v: Vec<i16>) -> PropertyAccessResult {
        self.other(n, v.into_iter().map(i64::from))
    }
    fn set_list_ushort(&mut self, n: &str, v: Vec<u16>) -> PropertyAccessResult {
        self.other(n, v.into_iter().map(i64::from))
    }
}

/// Any other element: everything ignored.
pub struct Skip;
impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

pub fn ply_crate_raw(bytes: &[u8]) -> Result<(Vec<V>, Vec<F>), String> {
    ply_crate_raw_from(bytes)
}

pub fn ply_crate_raw_from<R: std::io::BufRead>(src: R) -> Result<(Vec<V>, Vec<F>), String> {
    let mut reader = Reader::new(src);
    let vp = Parser::<V>::new();
    let fp = Parser::<F>::new();
    let sp = Parser::<Skip>::new();
    let header = vp.read_header(&mut reader).map_err(|e| e.to_string())?;
    let _ = Encoding::Ascii;
    let mut verts = None;
    let mut faces = None;
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                verts = Some(
                    vp.read_payload_for_element(&mut reader, def, &header)
                        .map_err(|e| e.to_string())?,
                )
            }
            "face" => {
                faces = Some(
                    fp.read_payload_for_element(&mut reader, def, &header)
                        .map_err(|e| e.to_string())?,
                )
            }
            _ => {
                sp.read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    let verts = verts.ok_or("no vertex element")?;
    Ok((verts, faces.unwrap_or_default()))
}

pub fn ply_to_soup(verts: Vec<V>, faces: Vec<F>) -> Res {
    let mut soup = PolygonSoup::new();
    soup.positions = verts.into_iter().map(|v| v.p).collect();
    soup.offsets.reserve(faces.len());
    for f in &faces {
        match f.which {
            1 => {
                for &k in &f.i {
                    soup.indices
                        .push(usize::try_from(k).map_err(|_| "negative index".to_string())?);
                }
            }
            2 => soup.indices.extend(f.u.iter().map(|&k| k as usize)),
            3 => {
                for &k in &f.o {
                    soup.indices
                        .push(usize::try_from(k).map_err(|_| "negative index".to_string())?);
                }
            }
            _ => return Err("face without vertex_indices/vertex_index".into()),
        }
        soup.offsets.push(soup.indices.len());
    }
    Ok(soup)
}

pub fn ply_crate(bytes: &[u8]) -> Res {
    let (v, f) = ply_crate_raw(bytes)?;
    ply_to_soup(v, f)
}

// ----------------------------------------------------------------------------------------------
// STL: stl_io.

/// `stl_io::read_stl`: its main API, which welds bitwise-equal corners (HashMap).
pub fn stl_crate_indexed_raw(bytes: &[u8]) -> Result<stl_io::IndexedMesh, String> {
    let mut cur = std::io::Cursor::new(bytes);
    stl_io::read_stl(&mut cur).map_err(|e| e.to_string())
}

pub fn stl_crate_indexed(bytes: &[u8]) -> Res {
    let m = stl_crate_indexed_raw(bytes)?;
    let mut soup = PolygonSoup::new();
    soup.positions = m.vertices.iter().map(|v| v.0.map(f64::from)).collect();
    for f in &m.faces {
        soup.push_polygon(&f.vertices);
    }
    Ok(soup)
}

/// `stl_io::create_stl_reader`: the triangle iterator, 3 fresh corners per facet like ours.
pub fn stl_crate_tris(bytes: &[u8]) -> Res {
    let mut cur = std::io::Cursor::new(bytes);
    let it = stl_io::create_stl_reader(&mut cur).map_err(|e| e.to_string())?;
    let mut soup = PolygonSoup::new();
    for t in it {
        let t = t.map_err(|e| e.to_string())?;
        let b = soup.positions.len();
        for v in t.vertices {
            soup.positions.push(v.0.map(f64::from));
        }
        soup.push_polygon(&[b, b + 1, b + 2]);
    }
    Ok(soup)
}

pub fn stl_crate_tris_from<R: std::io::Read + std::io::Seek>(mut r: R) -> Res {
    let it = stl_io::create_stl_reader(&mut r).map_err(|e| e.to_string())?;
    let mut soup = PolygonSoup::new();
    for t in it {
        let t = t.map_err(|e| e.to_string())?;
        let b = soup.positions.len();
        for v in t.vertices {
            soup.positions.push(v.0.map(f64::from));
        }
        soup.push_polygon(&[b, b + 1, b + 2]);
    }
    Ok(soup)
}

// ----------------------------------------------------------------------------------------------
// OFF: off-rs (f32 positions, &str input). Limits::MAX: the default limits (10,000 vertices,
// 1,000 faces) would refuse ordinary meshes.

pub fn off_crate(bytes: &[u8]) -> Res {
    let s = std::str::from_utf8(bytes).map_err(|e| e.to_string())?;
    let opts = off_rs::parser::options::Options {
        limits: off_rs::parser::options::Limits::MAX,
        ..Default::default()
    };
    let m = off_rs::parse(s, opts).map_err(|e| match e {
        off_rs::Error::ParserError(p) => format!("{p:?}"),
        e => e.to_string(),
    })?;
    let mut soup = PolygonSoup::new();
    soup.positions = m
        .vertices
        .iter()
        .map(|v| [v.position.x as f64, v.position.y as f64, v.position.z as f64])
        .collect();
    for f in &m.faces {
        soup.push_polygon(&f.vertices);
    }
    Ok(soup)
}
