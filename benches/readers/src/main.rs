//! Compares specunion-spectrum's hand-written PLY/STL/OFF/XYZ readers with stl_io, ply-rs-bw
//! and off-rs. Subcommands:
//!
//!   correct                      fixtures, edge cases, fuzz corpora: what each reader returns
//!   gen DIR                      writes the big benchmark files
//!   bench FILE RUNS              median parse time from bytes, every reader for FILE's format
//!   one READER FILE              reads FILE once from disk (for /usr/bin/time -v)
//!   mutate READER SEED N START   mutation loop child (see `mutdrive`)
//!   mutdrive READER SEED N       runs `mutate` in children under `ulimit -v`, restarts after
//!                                a hang or an abort, prints the tally

mod adapters;

use adapters::*;
use spectrum::io::{read_bytes, Format, PolygonSoup};
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

type Reader = fn(&[u8]) -> Res;

fn ours(fmt: Format) -> impl Fn(&[u8]) -> Res {
    move |b: &[u8]| read_bytes(b, fmt, None).map_err(|e| e.to_string())
}
fn ours_ply(b: &[u8]) -> Res {
    ours(Format::Ply)(b)
}
fn ours_stl(b: &[u8]) -> Res {
    ours(Format::Stl)(b)
}
fn ours_off(b: &[u8]) -> Res {
    ours(Format::Off)(b)
}
fn ours_xyz(b: &[u8]) -> Res {
    ours(Format::Xyz)(b)
}

fn reader_by_name(name: &str) -> Reader {
    match name {
        "ours-ply" => ours_ply,
        "ours-stl" => ours_stl,
        "ours-off" => ours_off,
        "ours-xyz" => ours_xyz,
        "ply-rs-bw" => ply_crate,
        "stl_io" => stl_crate_indexed,
        "stl_io-tris" => stl_crate_tris,
        "off-rs" => off_crate,
        _ => panic!("unknown reader {name}"),
    }
}

/// Silences the default panic message and keeps the last one.
static LAST_PANIC: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());
fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let msg = info.to_string();
        *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = msg;
    }));
}
fn last_panic() -> String {
    LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

#[derive(Debug)]
enum Outcome {
    Ok(PolygonSoup),
    Err(String),
    Panic(String),
}

fn run(r: &dyn Fn(&[u8]) -> Res, b: &[u8]) -> Outcome {
    match catch_unwind(AssertUnwindSafe(|| r(b))) {
        Ok(Ok(s)) => Outcome::Ok(s),
        Ok(Err(e)) => Outcome::Err(e),
        Err(_) => Outcome::Panic(last_panic()),
    }
}

fn short(s: &str) -> String {
    let s: String = s
        .chars()
        .map(|c| if c == '|' || c.is_control() { ' ' } else { c })
        .collect();
    if s.chars().count() > 90 {
        format!("{}…", s.chars().take(90).collect::<String>())
    } else {
        s
    }
}

fn summary(o: &Outcome) -> String {
    match o {
        Outcome::Ok(s) => format!(
            "ok: {} v, {} f",
            s.positions.len(),
            s.polygon_count()
        ),
        Outcome::Err(e) => format!("error: {}", short(e)),
        Outcome::Panic(m) => format!("PANIC: {}", short(m)),
    }
}

/// Polygons as lists of corner positions (bit patterns), so welded and unwelded soups compare.
fn corners(s: &PolygonSoup) -> Option<Vec<Vec<[u64; 3]>>> {
    let mut out = Vec::with_capacity(s.polygon_count());
    for f in 0..s.polygon_count() {
        let mut poly = Vec::new();
        for &i in s.polygon(f) {
            poly.push(s.positions.get(i)?.map(f64::to_bits));
        }
        out.push(poly);
    }
    Some(out)
}

fn round_f32(s: &PolygonSoup) -> PolygonSoup {
    let mut t = s.clone();
    for p in &mut t.positions {
        *p = p.map(|c| c as f32 as f64);
    }
    t
}

/// Compares two Ok results: counts, positions bitwise, faces.
fn compare(a: &PolygonSoup, b: &PolygonSoup) -> String {
    let same_pos = a.positions.len() == b.positions.len()
        && a.positions
            .iter()
            .zip(&b.positions)
            .all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits));
    let same_faces = a.indices == b.indices && a.offsets == b.offsets;
    let ca = corners(a);
    let cb = corners(b);
    let same_corners = ca.is_some() && ca == cb;
    let same_corners_f32 = corners(&round_f32(a)) == corners(&round_f32(b));
    let max_diff = if a.positions.len() == b.positions.len() {
        a.positions
            .iter()
            .zip(&b.positions)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0f64, f64::max)
    } else {
        f64::NAN
    };
    if same_pos && same_faces {
        "identical (positions bitwise, faces)".into()
    } else if same_corners {
        format!(
            "same polygons & corner positions bitwise; vertex lists differ ({} vs {})",
            a.positions.len(),
            b.positions.len()
        )
    } else if same_corners_f32 {
        format!(
            "same only after rounding to f32 (max |Δ| {max_diff:.3e}; vertices {} vs {}, faces {} vs {})",
            a.positions.len(),
            b.positions.len(),
            a.polygon_count(),
            b.polygon_count()
        )
    } else {
        format!(
            "DIFFERENT: vertices {} vs {}, faces {} vs {}, max |Δ| {max_diff:.3e}",
            a.positions.len(),
            b.positions.len(),
            a.polygon_count(),
            b.polygon_count()
        )
    }
}

struct Case {
    name: String,
    bytes: Vec<u8>,
}

fn case(name: &str, bytes: impl Into<Vec<u8>>) -> Case {
    Case {
        name: name.into(),
        bytes: bytes.into(),
    }
}

fn ply_edge_cases() -> Vec<Case> {
    let tri = "0 0 0\n1 0 0\n0 1 0\n";
    let mut v = vec![
        case(
            "float props in ascii (0.1)",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        ),
        case(
            "double props in ascii (0.1)",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        ),
        case(
            "face list named vertex_index",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_index\nend_header\n{tri}3 0 1 2\n"),
        ),
        case(
            "face list with another name (only list)",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int indices\nend_header\n{tri}3 0 1 2\n"),
        ),
        case(
            "list uint8 uint32 + extra props",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty float nx\nelement face 1\nproperty list uint8 uint32 vertex_indices\nproperty int flags\nend_header\n0 0 0 1 0.5\n1 0 0 2 0.5\n0 1 0 3 0.5\n3 0 1 2 7\n"),
        ),
        case(
            "int64/uint64 property types",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty int64 id\nelement face 1\nproperty list uchar uint64 vertex_indices\nend_header\n0 0 0 1\n1 0 0 2\n0 1 0 3\n3 0 1 2\n"),
        ),
        case(
            "CRLF line endings",
            format!("ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n"),
        ),
        case(
            "extra spaces/tabs in ascii body",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n  0\t0   0  \n1 0 0\n0 1 0\n3   0 1 2   \n"),
        ),
        case(
            "blank line inside ascii body",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n\n0 1 0\n3 0 1 2\n"),
        ),
        case(
            "ascii record split over two lines",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0\n0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        ),
        case(
            "uppercase/odd 'format ASCII'",
            format!("ply\nformat ASCII 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n{tri}"),
        ),
        case(
            "obj_info + comment in header",
            format!("ply\nformat ascii 1.0\ncomment hi\nobj_info x\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{tri}3 0 1 2\n"),
        ),
        case(
            "vertex only (point cloud)",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n{tri}"),
        ),
        case(
            "negative vertex index",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{tri}3 0 -1 2\n"),
        ),
        case(
            "index out of range (7 of 3)",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{tri}3 0 7 2\n"),
        ),
        case(
            "truncated ascii body",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n",
        ),
        case(
            "ascii record with too many values",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 9\n1 0 0\n0 1 0\n3 0 1 2\n"),
        ),
        case(
            "huge vertex count, tiny file",
            "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0",
        ),
        case(
            "huge face count, tiny file (lists)",
            "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 4000000000\nproperty list uchar int vertex_indices\nend_header\n\0\0\0\0",
        ),
        case(
            "no format line",
            format!("ply\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n{tri}"),
        ),
        case(
            "tristrips element only",
            format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement tristrips 1\nproperty list int int vertex_indices\nend_header\n{tri}3 0 1 2\n"),
        ),
        case(
            "nan/inf in ascii",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\nnan 0 0\ninf 0 0\n0 1 0\n",
        ),
    ];
    // A binary double file.
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for p in [[0.1f64, 0.2, 0.3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    b.push(3);
    for i in [0i32, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    v.push(case("binary LE double (0.1,0.2,0.3)", b.clone()));
    let mut pad = b.clone();
    pad.extend_from_slice(b"\0\0\0\0");
    v.push(case("binary LE + 4 trailing bytes", pad));
    let crlf = String::from_utf8_lossy(&b).replace("end_header\n", "end_header\r\n");
    let _ = crlf;
    let mut c = b"ply\r\nformat binary_little_endian 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n".to_vec();
    let hdr_len = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    c.extend_from_slice(&b[hdr_len..]);
    v.push(case("binary LE with CRLF header", c));
    v
}

fn stl_facet(ws: &str) -> String {
    format!("{ws}facet normal 0 0 1\n{ws}{ws}outer loop\n{ws}{ws}{ws}vertex 0.1 0 0\n{ws}{ws}{ws}vertex 1 0 0\n{ws}{ws}{ws}vertex 0 1 0\n{ws}{ws}endloop\n{ws}endfacet\n")
}

fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut h = [b' '; 80];
    h[..header.len()].copy_from_slice(header);
    let mut b = h.to_vec();
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

fn stl_edge_cases() -> Vec<Case> {
    let f = stl_facet("  ");
    let tri = [[0.1f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let bin_solid = binary_stl(b"solid exported by SolidWorks", &[tri, tri]);
    // Triangle count 10 = byte 0x0A: the header then reads as one valid UTF-8 text line.
    let bin_solid10 = binary_stl(b"solid exported by SolidWorks", &[tri; 10]);
    let mut bin_pad = binary_stl(b"binary", &[tri, tri]);
    bin_pad.extend_from_slice(&[0; 7]);
    let mut bin_trunc = binary_stl(b"binary", &[tri, tri]);
    bin_trunc.truncate(bin_trunc.len() - 10);
    let bin_zero = binary_stl(b"binary", &[]);
    let mut bin_huge = binary_stl(b"binary", &[tri]);
    bin_huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    let bin_nan = binary_stl(b"binary", &[[[f32::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]);
    vec![
        case("ascii 'solid name'", format!("solid name\n{f}endsolid name\n")),
        case("ascii 'solid' (no name, no space)", format!("solid\n{f}endsolid\n")),
        case("ascii, tabs as indentation", format!("solid t\n{}endsolid t\n", stl_facet("\t"))),
        case("ascii, CRLF", format!("solid t\n{f}endsolid t\n").replace('\n', "\r\n")),
        case("ascii, leading blank line/space", format!("\n  solid t\n{f}endsolid t\n")),
        case("ascii, double spaces between tokens", format!("solid t\n{}endsolid t\n", f.replace("vertex ", "vertex   ").replace("normal ", "normal  "))),
        case("ascii, UPPERCASE keywords", format!("SOLID T\n{}ENDSOLID T\n", f.to_uppercase())),
        case("ascii, two solids", format!("solid a\n{f}endsolid a\nsolid b\n{f}endsolid b\n")),
        case("ascii, no endsolid", format!("solid a\n{f}")),
        case("ascii, facet with 4 vertices", "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid q\n"),
        case("ascii, nan vertex", format!("solid n\n{}endsolid n\n", f.replace("vertex 0.1", "vertex nan"))),
        case("ascii, facet normal with 2 numbers", "solid q\nfacet normal 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid q\n"),
        case("ascii, truncated mid-facet", format!("solid a\n{}", &f[..f.len() - 20])),
        case("binary, header starts 'solid '", bin_solid),
        case("binary, header starts 'solid ', 10 triangles", bin_solid10),
        case("binary, 7 trailing bytes", bin_pad),
        case("binary, truncated", bin_trunc),
        case("binary, 0 triangles", bin_zero),
        case("binary, count u32::MAX, 1 record", bin_huge),
        case("binary, nan coordinate", bin_nan),
        case("empty file", ""),
    ]
}

fn off_edge_cases() -> Vec<Case> {
    vec![
        case("plain", "OFF\n3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        case("counts on the OFF line", "OFF 3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        case("ModelNet 'OFF3 1 0'", "OFF3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        case("comments and blank lines", "OFF\n# c\n\n3 1 0\n0.1 0 0 # x\n1 0 0\n\n0 1 0\n3 0 1 2\n"),
        case("COFF with colours", "COFF\n3 1 0\n0.1 0 0 255 0 0 255\n1 0 0 255 0 0 255\n0 1 0 255 0 0 255\n3 0 1 2\n"),
        case("face colour columns", "OFF\n3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 1 2 255 0 0\n"),
        case("CRLF", "OFF\r\n3 1 0\r\n0.1 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n"),
        case("negative index", "OFF\n3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"),
        case("index out of range", "OFF\n3 1 0\n0.1 0 0\n1 0 0\n0 1 0\n3 0 7 2\n"),
        case("truncated", "OFF\n3 1 0\n0.1 0 0\n1 0 0\n"),
        case("huge counts, tiny file", "OFF\n4000000000 4000000000 0\n0 0 0\n"),
        case("f64 coordinate 0.1234567890123", "OFF\n3 1 0\n0.1234567890123 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
    ]
}

fn read_dir_files(dir: &str, ext: Option<&str>) -> Vec<Case> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    let mut paths: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    paths.sort();
    for p in paths {
        if !p.is_file() {
            continue;
        }
        if let Some(ext) = ext {
            if p.extension().and_then(|e| e.to_str()) != Some(ext) {
                continue;
            }
        }
        if let Ok(b) = std::fs::read(&p) {
            out.push(Case {
                name: p.file_name().unwrap().to_string_lossy().into(),
                bytes: b,
            });
        }
    }
    out
}

/// One table row per case: what each reader returned, and whether Ok results agree.
fn table(title: &str, cases: &[Case], ours: Reader, crate_name: &str, theirs: Reader) {
    println!("\n### {title}\n");
    println!("| file | ours | {crate_name} | agreement |");
    println!("|---|---|---|---|");
    for c in cases {
        let a = run(&ours, &c.bytes);
        let b = run(&theirs, &c.bytes);
        let agree = match (&a, &b) {
            (Outcome::Ok(x), Outcome::Ok(y)) => compare(x, y),
            _ => "-".into(),
        };
        println!(
            "| {} | {} | {} | {} |",
            c.name,
            summary(&a),
            summary(&b),
            agree
        );
    }
}

/// Tally of outcomes on a whole corpus directory (e.g. the fuzz corpus).
fn corpus_tally(title: &str, cases: &[Case], readers: &[(&str, Reader)]) {
    println!("\n### {title} ({} files)\n", cases.len());
    println!("| reader | ok | error | panic | slowest (ms) |");
    println!("|---|---|---|---|---|");
    let mut oks: Vec<Vec<bool>> = Vec::new();
    for (name, r) in readers {
        let (mut ok, mut er, mut pa) = (0, 0, 0);
        let mut slow = 0.0f64;
        let mut okv = Vec::new();
        let mut msgs = std::collections::BTreeMap::<String, usize>::new();
        for c in cases {
            let t = Instant::now();
            let o = run(r, &c.bytes);
            slow = slow.max(t.elapsed().as_secs_f64() * 1e3);
            okv.push(matches!(o, Outcome::Ok(_)));
            match o {
                Outcome::Ok(_) => ok += 1,
                Outcome::Err(_) => er += 1,
                Outcome::Panic(m) => {
                    pa += 1;
                    *msgs.entry(short(&m)).or_default() += 1;
                }
            }
        }
        println!("| {name} | {ok} | {er} | {pa} | {slow:.1} |");
        for (m, n) in msgs.iter().take(5) {
            println!("|  ↳ panic ×{n} | {m} | | | |");
        }
        oks.push(okv);
    }
    if oks.len() == 2 {
        let mut why = std::collections::BTreeMap::<String, usize>::new();
        for i in 0..cases.len() {
            if oks[0][i] != oks[1][i] {
                let k = if oks[0][i] { 1 } else { 0 };
                if let Outcome::Err(e) = run(&readers[k].1, &cases[i].bytes) {
                    let e: String = e.replace('\n', " ").chars().filter(|c| !c.is_ascii_digit()).take(70).collect();
                    *why.entry(format!("{} refuses: {e}", readers[k].0)).or_default() += 1;
                }
            }
        }
        for (w, n) in &why {
            println!("- ×{n} {}", short(w));
        }
        let only0 = (0..cases.len()).filter(|&i| oks[0][i] && !oks[1][i]).count();
        let only1 = (0..cases.len()).filter(|&i| !oks[0][i] && oks[1][i]).count();
        println!(
            "\naccepted by {} only: {only0}; by {} only: {only1}",
            readers[0].0, readers[1].0
        );
    }
}

fn correct() {
    quiet_panics();
    let fdir = &format!("{}/tests/data/formats", root());
    let f = |n: &str| Case {
        name: n.into(),
        bytes: std::fs::read(format!("{fdir}/{n}")).unwrap(),
    };
    println!("## Fixtures: tests/data/formats (ours vs crate, same bytes)");
    table(
        "PLY fixtures",
        &[f("shape_ascii.ply"), f("shape_le.ply"), f("shape_be.ply")],
        ours_ply,
        "ply-rs-bw 4.0.1",
        ply_crate,
    );
    table(
        "STL fixtures, stl_io read_stl (welded)",
        &[f("shape_ascii.stl"), f("shape_binary.stl")],
        ours_stl,
        "stl_io 0.11.0 read_stl",
        stl_crate_indexed,
    );
    table(
        "STL fixtures, stl_io triangle iterator (unwelded, like ours)",
        &[f("shape_ascii.stl"), f("shape_binary.stl")],
        ours_stl,
        "stl_io 0.11.0 iterator",
        stl_crate_tris,
    );
    let mut offs = vec![f("shape.off")];
    offs.extend(read_dir_files(&format!("{}/tests/data/peer", root()), Some("off")));
    table("OFF fixtures (tests/data/formats + tests/data/peer)", &offs, ours_off, "off-rs 2.0.0", off_crate);

    // Cross-format: every format's reader on the same shape.
    println!("\n### Cross-format: our readers on the same shape vs shape.obj\n");
    let obj = read_bytes(&f("shape.obj").bytes, Format::Obj, None).unwrap();
    println!("| file | result | vs shape.obj (ours) |");
    println!("|---|---|---|");
    for (n, fmt) in [
        ("shape.off", Format::Off),
        ("shape_ascii.ply", Format::Ply),
        ("shape_le.ply", Format::Ply),
        ("shape_be.ply", Format::Ply),
        ("shape.gltf", Format::Gltf),
        ("shape.glb", Format::Glb),
    ] {
        let r = read_bytes(&f(n).bytes, fmt, Path::new(fdir).into());
        match r {
            Ok(s) => println!(
                "| {n} | ok: {} v, {} f | {} |",
                s.positions.len(),
                s.polygon_count(),
                compare(&obj, &s)
            ),
            Err(e) => println!("| {n} | error {e} | |"),
        }
    }

    println!("\n## Edge cases (hand-made inputs)");
    table("PLY edge cases", &ply_edge_cases(), ours_ply, "ply-rs-bw", ply_crate);
    table("STL edge cases (stl_io read_stl)", &stl_edge_cases(), ours_stl, "stl_io", stl_crate_indexed);
    table("OFF edge cases", &off_edge_cases(), ours_off, "off-rs", off_crate);

    println!("\n## Fuzz corpora (fuzz/corpus after `fuzz/run.sh`, libFuzzer-minimised inputs for our readers)");
    corpus_tally(
        "mesh_ply",
        &read_dir_files(&format!("{}/fuzz/corpus/mesh_ply", root()), None),
        &[("ours", ours_ply), ("ply-rs-bw", ply_crate)],
    );
    corpus_tally(
        "mesh_stl",
        &read_dir_files(&format!("{}/fuzz/corpus/mesh_stl", root()), None),
        &[("ours", ours_stl), ("stl_io", stl_crate_indexed)],
    );
    corpus_tally(
        "mesh_off",
        &read_dir_files(&format!("{}/fuzz/corpus/mesh_off", root()), None),
        &[("ours", ours_off), ("off-rs", off_crate)],
    );
    corpus_tally(
        "points_xyz",
        &read_dir_files(&format!("{}/fuzz/corpus/points_xyz", root()), None),
        &[("ours", ours_xyz)],
    );
    corpus_tally(
        "fuzz/artifacts/mesh_ply",
        &read_dir_files(&format!("{}/fuzz/artifacts/mesh_ply", root()), None),
        &[("ours", ours_ply), ("ply-rs-bw", ply_crate)],
    );
}

// ----------------------------------------------------------------------------------------------
// Big files.

fn gen(dir: &str) {
    std::fs::create_dir_all(dir).unwrap();
    let n = 1000usize; // n × n grid: 1,000,000 vertices, 2 × 999² = 1,996,002 triangles
    let pos = |i: usize, j: usize| -> [f64; 3] {
        let (x, y) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64);
        [x, y, 0.1 * (7.0 * x).sin() * (5.0 * y).cos()]
    };
    let mut tris = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = i * n + j;
            tris.push([a, a + n, a + 1]);
            tris.push([a + 1, a + n, a + n + 1]);
        }
    }
    for (name, double) in [("grid_f32.ply", false), ("grid_f64.ply", true)] {
        let ty = if double { "double" } else { "float" };
        let mut b = format!(
            "ply\nformat binary_little_endian 1.0\ncomment 1000x1000 grid\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            n * n,
            tris.len()
        )
        .into_bytes();
        for i in 0..n {
            for j in 0..n {
                for c in pos(i, j) {
                    if double {
                        b.extend_from_slice(&c.to_le_bytes());
                    } else {
                        b.extend_from_slice(&(c as f32).to_le_bytes());
                    }
                }
            }
        }
        for t in &tris {
            b.push(3);
            for &k in t {
                b.extend_from_slice(&(k as i32).to_le_bytes());
            }
        }
        std::fs::write(format!("{dir}/{name}"), &b).unwrap();
        println!("{name}: {} bytes", b.len());
    }
    // ASCII PLY of the same grid (float), to time the text paths too.
    {
        let mut s = format!(
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            n * n,
            tris.len()
        );
        use std::fmt::Write as _;
        for i in 0..n {
            for j in 0..n {
                let p = pos(i, j).map(|c| c as f32);
                writeln!(s, "{} {} {}", p[0], p[1], p[2]).unwrap();
            }
        }
        for t in &tris {
            writeln!(s, "3 {} {} {}", t[0], t[1], t[2]).unwrap();
        }
        std::fs::write(format!("{dir}/grid_ascii.ply"), &s).unwrap();
        println!("grid_ascii.ply: {} bytes", s.len());
    }
    // Binary STL: the same 1,996,002 triangles.
    let stl_tris: Vec<[[f32; 3]; 3]> = tris
        .iter()
        .map(|t| t.map(|k| pos(k / n, k % n).map(|c| c as f32)))
        .collect();
    let b = binary_stl(b"binary grid", &stl_tris);
    std::fs::write(format!("{dir}/grid.stl"), &b).unwrap();
    println!("grid.stl: {} bytes", b.len());
    // ASCII STL, first 400,000 triangles.
    {
        use std::fmt::Write as _;
        let mut s = String::from("solid grid\n");
        for t in stl_tris.iter().take(400_000) {
            s.push_str("facet normal 0 0 1\nouter loop\n");
            for v in t {
                writeln!(s, "vertex {:e} {:e} {:e}", v[0], v[1], v[2]).unwrap();
            }
            s.push_str("endloop\nendfacet\n");
        }
        s.push_str("endsolid grid\n");
        std::fs::write(format!("{dir}/grid_ascii_400k.stl"), &s).unwrap();
        println!("grid_ascii_400k.stl: {} bytes", s.len());
    }
    // OFF of the grid (ascii).
    {
        use std::fmt::Write as _;
        let mut s = format!("OFF\n{} {} 0\n", n * n, tris.len());
        for i in 0..n {
            for j in 0..n {
                let p = pos(i, j);
                writeln!(s, "{} {} {}", p[0], p[1], p[2]).unwrap();
            }
        }
        for t in &tris {
            writeln!(s, "3 {} {} {}", t[0], t[1], t[2]).unwrap();
        }
        std::fs::write(format!("{dir}/grid.off"), &s).unwrap();
        println!("grid.off: {} bytes", s.len());
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn time_it(runs: usize, mut f: impl FnMut() -> usize) -> (f64, usize) {
    let mut ts = Vec::new();
    let mut check = 0;
    for _ in 0..runs {
        let t = Instant::now();
        check = std::hint::black_box(f());
        ts.push(t.elapsed().as_secs_f64() * 1e3);
    }
    (median(ts), check)
}

fn bench(file: &str, runs: usize) {
    let bytes = std::fs::read(file).unwrap();
    let ext = Path::new(file).extension().unwrap().to_str().unwrap();
    let fmt = Format::from_extension(ext).unwrap();
    let soup_size = |s: &PolygonSoup| s.positions.len() * 1_000_000_000 + s.polygon_count();
    println!("{file} ({} bytes), median of {runs} runs, parse from bytes in memory:", bytes.len());
    let (t_ours, c) = time_it(runs, || soup_size(&read_bytes(&bytes, fmt, None).unwrap()));
    println!("  ours                          {t_ours:9.1} ms   ({} v, {} f)", c / 1_000_000_000, c % 1_000_000_000);
    let row = |name: &str, f: &mut dyn FnMut() -> usize| {
        let (t, c) = time_it(runs, f);
        println!(
            "  {name:<29} {t:9.1} ms   ({} v, {} f)   crate/ours = {:.2}",
            c / 1_000_000_000,
            c % 1_000_000_000,
            t / t_ours
        );
    };
    match fmt {
        Format::Ply => {
            row("ply-rs-bw (own structs)", &mut || {
                let (v, f) = ply_crate_raw(&bytes).unwrap();
                v.len() * 1_000_000_000 + f.len()
            });
            row("ply-rs-bw -> PolygonSoup", &mut || soup_size(&ply_crate(&bytes).unwrap()));
        }
        Format::Stl => {
            row("stl_io read_stl (welds)", &mut || {
                let m = stl_crate_indexed_raw(&bytes).unwrap();
                m.vertices.len() * 1_000_000_000 + m.faces.len()
            });
            row("stl_io read_stl -> soup", &mut || soup_size(&stl_crate_indexed(&bytes).unwrap()));
            row("stl_io iterator -> soup", &mut || soup_size(&stl_crate_tris(&bytes).unwrap()));
        }
        Format::Off => {
            row("off-rs -> PolygonSoup", &mut || soup_size(&off_crate(&bytes).unwrap()));
        }
        _ => {}
    }
    let a = read_bytes(&bytes, fmt, None).unwrap();
    let b = match fmt {
        Format::Ply => ply_crate(&bytes),
        Format::Stl => stl_crate_tris(&bytes),
        Format::Off => off_crate(&bytes),
        _ => return,
    }
    .unwrap();
    println!("  agreement: {}", compare(&a, &b));
}

/// Reads a file from disk once, each reader in its natural way (ours: fs::read + parse;
/// the crates: streaming from a BufReader<File>), for /usr/bin/time -v.
fn one(reader: &str, file: &str) {
    let t = Instant::now();
    let (v, f) = match reader {
        "ours" => {
            let s = spectrum::io::read_path(Path::new(file)).unwrap();
            (s.positions.len(), s.polygon_count())
        }
        "ply-rs-bw" => {
            let r = std::io::BufReader::new(std::fs::File::open(file).unwrap());
            let (v, f) = ply_crate_raw_from(r).unwrap();
            (v.len(), f.len())
        }
        "ply-rs-bw-soup" => {
            let r = std::io::BufReader::new(std::fs::File::open(file).unwrap());
            let (v, f) = ply_crate_raw_from(r).unwrap();
            let s = ply_to_soup(v, f).unwrap();
            (s.positions.len(), s.polygon_count())
        }
        "stl_io" => {
            let mut r = std::io::BufReader::new(std::fs::File::open(file).unwrap());
            let m = stl_io::read_stl(&mut r).unwrap();
            (m.vertices.len(), m.faces.len())
        }
        "stl_io-tris" => {
            let r = std::io::BufReader::new(std::fs::File::open(file).unwrap());
            let s = stl_crate_tris_from(r).unwrap();
            (s.positions.len(), s.polygon_count())
        }
        "off-rs" => {
            let b = std::fs::read(file).unwrap();
            let s = off_crate(&b).unwrap();
            (s.positions.len(), s.polygon_count())
        }
        _ => panic!("reader?"),
    };
    println!("{reader} {file}: {v} v, {f} f, {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
}

// ----------------------------------------------------------------------------------------------
// Mutation loop.

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        // splitmix64
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const INTERESTING: &[&[u8]] = &[
    b"4294967295", b"-1", b"999999999999999999999", b"0", b"nan", b"1e308", b"\0", b"\n",
    b"\xff\xff\xff\xff", b"\xff\xff\xff\x7f", b"\x00\x00\x00\x80", b"list", b"element", b"end_header\n",
    b"double", b"int64", b"solid ", b"endsolid", b"facet", b"vertex", b"OFF", b"#",
];

/// Mutation `i` of `seed`: deterministic in (seed bytes, i).
fn mutate(seed: &[u8], i: u64) -> Vec<u8> {
    let mut r = Rng(0xC0FFEE ^ i.wrapping_mul(0x2545F4914F6CDD1D));
    let mut b = seed.to_vec();
    let ops = 1 + r.below(4);
    for _ in 0..ops {
        let len = b.len();
        match r.below(8) {
            0 => b.truncate(r.below(len + 1)),
            1 | 2 => {
                // overwrite 1..8 random bytes
                for _ in 0..1 + r.below(8) {
                    if !b.is_empty() {
                        let k = r.below(b.len());
                        b[k] = r.next() as u8;
                    }
                }
            }
            3 => {
                // flip one bit
                if !b.is_empty() {
                    let k = r.below(b.len());
                    b[k] ^= 1 << r.below(8);
                }
            }
            4 => {
                // insert an interesting token
                let k = r.below(len + 1);
                let t = INTERESTING[r.below(INTERESTING.len())];
                b.splice(k..k, t.iter().copied());
            }
            5 => {
                // overwrite with an interesting token
                let k = r.below(len + 1);
                let t = INTERESTING[r.below(INTERESTING.len())];
                for (j, &c) in t.iter().enumerate() {
                    if k + j < b.len() {
                        b[k + j] = c;
                    }
                }
            }
            6 => {
                // delete a range
                let k = r.below(len + 1);
                let e = (k + 1 + r.below(64)).min(len);
                if k < e {
                    b.drain(k..e);
                }
            }
            _ => {
                // duplicate a chunk
                if len > 0 {
                    let k = r.below(len);
                    let e = (k + 1 + r.below(256)).min(len);
                    let chunk = b[k..e].to_vec();
                    let at = r.below(b.len() + 1);
                    b.splice(at..at, chunk);
                }
            }
        }
    }
    b
}

/// Child: mutations START..N of SEED through READER; hang = no answer in 2 s -> exit 3.
/// Progress (the index being run) goes to PROGRESS so the parent knows where an abort hit.
fn mutate_child(reader: &str, seed: &str, n: u64, start: u64, progress: &str) {
    quiet_panics();
    let r = reader_by_name(reader);
    let seed_bytes = std::fs::read(seed).unwrap();
    let (tx_job, rx_job) = mpsc::channel::<Vec<u8>>();
    let (tx_res, rx_res) = mpsc::channel::<u8>();
    std::thread::spawn(move || {
        for b in rx_job {
            let o = match catch_unwind(AssertUnwindSafe(|| r(&b))) {
                Ok(Ok(_)) => 0,
                Ok(Err(_)) => 1,
                Err(_) => 2,
            };
            if tx_res.send(o).is_err() {
                return;
            }
        }
    });
    let mut pf = std::fs::File::create(progress).unwrap();
    let (mut ok, mut er, mut pa) = (0u64, 0u64, 0u64);
    let mut panic_msgs = std::collections::BTreeMap::<String, u64>::new();
    let mut slowest = 0.0f64;
    let out = |ok, er, pa, slowest: f64, msgs: &std::collections::BTreeMap<String, u64>| {
        println!("TALLY ok={ok} err={er} panic={pa} slowest_ms={slowest:.1}");
        for (m, k) in msgs {
            println!("PANICMSG {k} {m}");
        }
    };
    for i in start..n {
        use std::io::Seek;
        pf.seek(std::io::SeekFrom::Start(0)).unwrap();
        pf.write_all(format!("{i:020} {ok:020} {er:020} {pa:020}").as_bytes()).unwrap();
        let b = mutate(&seed_bytes, i);
        let t = Instant::now();
        tx_job.send(b.clone()).unwrap();
        match rx_res.recv_timeout(Duration::from_secs(2)) {
            Ok(0) => ok += 1,
            Ok(1) => er += 1,
            Ok(_) => {
                pa += 1;
                let m = short(&last_panic());
                let m = m.split(':').skip(3).collect::<Vec<_>>().join(":");
                *panic_msgs.entry(format!("{}", m.trim())).or_default() += 1;
            }
            Err(_) => {
                out(ok, er, pa, slowest, &panic_msgs);
                let _ = std::fs::write(format!("{progress}.hang{i}"), &b);
                println!("HANG {i}");
                std::io::stdout().flush().unwrap();
                std::process::exit(3);
            }
        }
        slowest = slowest.max(t.elapsed().as_secs_f64() * 1e3);
    }
    out(ok, er, pa, slowest, &panic_msgs);
}

fn mutate_driver(reader: &str, seed: &str, n: u64, vmem_kb: u64) {
    let exe = std::env::current_exe().unwrap();
    let progress = format!(
        "{}/progress-{reader}-{}", scratch(),
        Path::new(seed).file_name().unwrap().to_string_lossy()
    );
    std::fs::create_dir_all(scratch()).unwrap();
    let (mut ok, mut er, mut pa, mut hangs, mut aborts) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut slowest = 0.0f64;
    let mut msgs = std::collections::BTreeMap::<String, u64>::new();
    let mut abort_at = Vec::new();
    let mut start = 0u64;
    let t = Instant::now();
    while start < n {
        let cmd = format!(
            "ulimit -v {vmem_kb}; exec {} mutate {reader} {seed} {n} {start} {progress}",
            exe.display()
        );
        let out = std::process::Command::new("sh").arg("-c").arg(&cmd).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        for line in stdout.lines() {
            if let Some(rest) = line.strip_prefix("TALLY ") {
                for kv in rest.split(' ') {
                    let (k, v) = kv.split_once('=').unwrap();
                    match k {
                        "ok" => ok += v.parse::<u64>().unwrap(),
                        "err" => er += v.parse::<u64>().unwrap(),
                        "panic" => pa += v.parse::<u64>().unwrap(),
                        "slowest_ms" => slowest = slowest.max(v.parse().unwrap()),
                        _ => {}
                    }
                }
            } else if let Some(rest) = line.strip_prefix("PANICMSG ") {
                let (k, m) = rest.split_once(' ').unwrap();
                *msgs.entry(m.to_string()).or_default() += k.parse::<u64>().unwrap();
            }
        }
        let prog: Vec<u64> = std::fs::read_to_string(&progress)
            .unwrap_or_default()
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        let at = prog.first().copied().unwrap_or(start);
        match out.status.code() {
            Some(0) => break,
            Some(3) => {
                hangs += 1;
                start = at + 1;
            }
            _ => {
                // killed by a signal (abort on failed allocation under ulimit -v, or overflow)
                aborts += 1;
                abort_at.push(at);
                if prog.len() == 4 {
                    ok += prog[1];
                    er += prog[2];
                    pa += prog[3];
                }
                let stderr = String::from_utf8_lossy(&out.stderr);
                let _ = std::fs::write(format!("{progress}.abort{at}"), mutate(&std::fs::read(seed).unwrap(), at));
                eprintln!("abort at {at}: {}", stderr.lines().last().unwrap_or(""));
                start = at + 1;
            }
        }
    }
    println!(
        "{reader} on {} ×{n}: ok {ok}, err {er}, panic {pa}, hang(>2s) {hangs}, abort(alloc>{} MiB or crash) {aborts} {:?}, slowest {slowest:.1} ms, wall {:.1} s",
        Path::new(seed).file_name().unwrap().to_string_lossy(),
        vmem_kb / 1024,
        abort_at,
        t.elapsed().as_secs_f64()
    );
    for (m, k) in msgs.iter() {
        println!("    panic ×{k}: {m}");
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    match a.get(1).map(String::as_str) {
        Some("correct") => correct(),
        Some("probe") => {
            quiet_panics();
            let r = reader_by_name(&a[2]);
            for f in &a[3..] {
                let b = std::fs::read(f).unwrap();
                println!("{f}: {}", summary(&run(&r, &b)));
            }
        }
        Some("gen") => gen(&a[2]),
        Some("bench") => bench(&a[2], a[3].parse().unwrap()),
        Some("one") => one(&a[2], &a[3]),
        Some("mutate") => mutate_child(&a[2], &a[3], a[4].parse().unwrap(), a[5].parse().unwrap(), &a[6]),
        Some("mutdrive") => mutate_driver(
            &a[2],
            &a[3],
            a[4].parse().unwrap(),
            a.get(5).map(|s| s.parse().unwrap()).unwrap_or(2 * 1024 * 1024),
        ),
        _ => eprintln!("usage: see the top of src/main.rs"),
    }
}

/// The repository's root (this crate is benches/readers).
fn root() -> String {
    format!("{}/../..", env!("CARGO_MANIFEST_DIR"))
}

/// Where the mutation loop keeps its progress files.
fn scratch() -> String {
    format!("{}/target/mut", env!("CARGO_MANIFEST_DIR"))
}
