//! robust-laplacian 1.1.0 (Sharp & Crane) as a peer: `tests/peers/make_robust_vectors.py` wrote
//! its L, M and Neumann eigenvalues for a 2000-point cloud and a non-manifold mesh, and digests for
//! Fibonacci spheres. With `reference: true` we reproduce it entry by entry; the default options
//! differ from it only where it is wrong (see `spectrum::pointcloud`).

use std::path::PathBuf;

use serde_json::Value;
use spectrum::pointcloud::{point_cloud_laplacian, PointCloud, PointCloudOptions};
use spectrum::shapes::fibonacci_sphere;
use spectrum::sparse::Csc;
use spectrum::tufted::{tufted_laplacian, RawMesh};
use spectrum::{
    io, spectrum_of_laplacian, BoundaryCondition, CleanOptions, EigenOptions, Laplacian,
    LaplacianKind, MassKind, Recipe, ShapeCounts,
};

fn data(name: &str) -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/peer/"
    ))
    .join(name)
}

fn vectors() -> Value {
    let text = std::fs::read_to_string(data("robust_vectors.json")).expect("peer vectors");
    serde_json::from_str(&text).expect("valid JSON")
}

fn reference() -> PointCloudOptions {
    PointCloudOptions {
        reference: true,
        ..Default::default()
    }
}

/// Compares S (upper triangle, both stored) and the lumped mass with the peer's, entry by entry;
/// returns (L entries off by more than 1e-9, M entries off by more than 1e-9 relative).
fn compare_matrices(s: &Csc, mass: &[f64], peer: &Value, what: &str) -> (usize, usize) {
    let mut ours: Vec<(usize, usize, f64)> = Vec::new();
    let s = s.as_ref();
    for c in 0..s.ncols() {
        for (&r, &v) in s.row_idx_of_col_raw(c).iter().zip(s.val_of_col(c)) {
            if r <= c && v != 0.0 {
                ours.push((r, c, v));
            }
        }
    }
    ours.sort_by_key(|&(r, c, _)| (r, c));
    let theirs: Vec<(usize, usize, f64)> = peer["L_upper"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t[2].as_f64().unwrap() != 0.0)
        .map(|t| {
            (
                t[0].as_u64().unwrap() as usize,
                t[1].as_u64().unwrap() as usize,
                t[2].as_f64().unwrap(),
            )
        })
        .collect();
    let mut both: std::collections::BTreeMap<(usize, usize), (f64, f64)> = Default::default();
    for &(r, c, v) in &ours {
        both.entry((r, c)).or_default().0 += v;
    }
    for &(r, c, v) in &theirs {
        both.entry((r, c)).or_default().1 += v;
    }
    let mut worst = 0.0f64;
    let mut mismatched = 0;
    for (&(r, c), &(x, y)) in &both {
        let d = (x - y).abs();
        if d > 1e-9 {
            if mismatched < 12 && std::env::var_os("PEER_DEBUG").is_some() {
                eprintln!("{what}: L[{r},{c}] ours {x} peer {y}");
            }
            mismatched += 1;
        }
        worst = worst.max(d);
    }
    let peer_mass: Vec<f64> = peer["M_diagonal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(mass.len(), peer_mass.len());
    let mass_off = mass
        .iter()
        .zip(&peer_mass)
        .filter(|(x, y)| (*x - *y).abs() > 1e-9 * y.abs())
        .count();
    eprintln!("{what}: {mismatched} of {} L entries and {mass_off} of {} M entries differ (worst L {worst:e})", both.len(), mass.len());
    (mismatched, mass_off)
}

fn assert_matrices_match(s: &Csc, mass: &[f64], peer: &Value, what: &str) {
    let (l_off, m_off) = compare_matrices(s, mass, peer, what);
    assert_eq!(
        (l_off, m_off),
        (0, 0),
        "{what}: entries differ from the peer"
    );
}

fn neumann(laplacian: Laplacian, area: f64, k: usize, kind: LaplacianKind) -> Vec<f64> {
    let recipe = Recipe {
        k,
        bc: BoundaryCondition::Neumann,
        mass: MassKind::Lumped,
        laplacian: kind,
    };
    let shape = ShapeCounts {
        vertices: laplacian.vertex_count,
        faces: 0,
        area,
        components: 1,
    };
    spectrum_of_laplacian(&laplacian, &recipe, &EigenOptions::default(), false, shape)
        .unwrap()
        .0
        .eigenvalues
}

fn assert_eigenvalues_match(ours: &[f64], peer: &Value, tolerance: f64, what: &str) {
    let theirs: Vec<f64> = peer
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (i, (x, y)) in ours.iter().zip(&theirs).enumerate() {
        assert!(
            (x - y).abs() <= tolerance * y.abs().max(1.0),
            "{what}: λ{i} = {x}, peer {y}"
        );
    }
}

/// Every L entry and mass agrees with the peer to 1e-9 on this irregular cloud. Before the normals
/// were taken from Eigen's JacobiSVD (`spectrum::svd3`), 353 of 8004 L entries and 164 of 2000
/// masses differed: the kNN lists, the normals up to sign and the tufted flips were the peer's
/// (the peer's `mesh_laplacian` on our triangle soup gave our L exactly), but 990 normals had the
/// other sign, which reverses those fans and changes how ties among repeated triangles are broken.
#[test]
fn cloud_matches_the_peer_entry_by_entry() {
    let peer = &vectors()["cloud"];
    let soup = io::read_path(&data("robust_cloud.xyz")).unwrap();
    let (cloud, report) = PointCloud::new(&soup.positions).unwrap();
    assert_eq!(report.duplicate_points + report.non_finite_points, 0);
    let l = point_cloud_laplacian(&cloud, &reference()).unwrap();
    assert_matrices_match(&l.stiffness, &l.mass, peer, "cloud");
    let area = l.mass.iter().sum();
    let lap = Laplacian::from_lumped(
        l.stiffness,
        l.mass,
        &l.on_boundary,
        BoundaryCondition::Neumann,
    );
    let ours = neumann(lap, area, 20, LaplacianKind::PointCloud);
    eprintln!("cloud reference λ: {:?}", &ours[..6]);
    assert_eigenvalues_match(&ours, &peer["neumann"], 1e-8, "cloud");

    // The default (translation-invariant normals) is within 0.5 % of the peer on this cloud.
    let (lap, stats) = Laplacian::point_cloud(
        &cloud,
        &PointCloudOptions::default(),
        BoundaryCondition::Neumann,
    )
    .unwrap();
    let ours = neumann(lap, stats.area, 20, LaplacianKind::PointCloud);
    eprintln!("cloud default λ: {:?}", &ours[..6]);
    assert_eigenvalues_match(&ours, &peer["neumann"], 5e-3, "cloud, default options");
}

#[test]
fn nonmanifold_mesh_matches_the_peer_entry_by_entry() {
    let peer = &vectors()["mesh"];
    let soup = io::read_path(&data("robust_nonmanifold.off")).unwrap();
    let (mesh, report) = RawMesh::from_soup(&soup, &CleanOptions::default()).unwrap();
    assert!(report.is_clean(), "{report:?}");
    assert!(spectrum::Mesh::from_soup(&soup, &CleanOptions::default()).is_err());
    let t = tufted_laplacian(mesh.positions(), mesh.triangles(), 1e-5, 1.0).unwrap();
    assert!(t.stats.mollification > 0.0);
    assert_matrices_match(&t.stiffness, &t.mass, peer, "mesh");
    let area = t.mass.iter().sum();
    let (lap, _) = Laplacian::tufted(&mesh, 1e-5, BoundaryCondition::Neumann).unwrap();
    let ours = neumann(lap, area, 20, LaplacianKind::Tufted);
    assert_eigenvalues_match(&ours, &peer["neumann"], 1e-8, "mesh");
}

fn digest(s: &Csc, mass: &[f64]) -> [f64; 7] {
    let s = s.as_ref();
    let n = s.ncols();
    let v1: Vec<f64> = (0..n).map(|i| (0.37 * i as f64).cos()).collect();
    let v2: Vec<f64> = (0..n).map(|i| (1.3 * i as f64 + 0.2).sin()).collect();
    let (mut trace, mut frob, mut q11, mut q12) = (0.0, 0.0, 0.0, 0.0);
    for c in 0..n {
        for (&r, &v) in s.row_idx_of_col_raw(c).iter().zip(s.val_of_col(c)) {
            if r == c {
                trace += v;
            }
            frob += v * v;
            q11 += v1[r] * v * v1[c];
            q12 += v1[r] * v * v2[c];
        }
    }
    let total: f64 = mass.iter().sum();
    let mv1: f64 = mass.iter().zip(&v1).map(|(m, v)| m * v).sum();
    let msq: f64 = mass.iter().map(|m| m * m).sum();
    [trace, frob, q11, q12, total, mv1, msq]
}

fn peer_digest(peer: &Value) -> [f64; 7] {
    [
        "trace",
        "frobenius2",
        "v1Lv1",
        "v1Lv2",
        "mass_total",
        "mass_v1",
        "mass_sq",
    ]
    .map(|key| peer[key].as_f64().unwrap())
}

/// The peer's 40k failure is reproduced exactly with its centroid, and gone with ours.
#[test]
fn fibonacci_spheres_reproduce_the_peer_and_its_failure() {
    let peer = vectors();
    for n in [10_000usize, 40_000] {
        let p = &peer["fibonacci"][n.to_string()];
        let (cloud, _) = PointCloud::new(&fibonacci_sphere(n)).unwrap();
        let l = point_cloud_laplacian(&cloud, &reference()).unwrap();
        let ours = digest(&l.stiffness, &l.mass);
        let theirs = peer_digest(p);
        if n == 10_000 {
            for (i, (x, y)) in ours.iter().zip(&theirs).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-8 * y.abs().max(1.0),
                    "fibonacci {n}, digest {i}: {x} vs peer {y}"
                );
            }
        } else {
            // In the failing regime the two smallest covariance eigenvalues nearly tie, so which
            // tangent direction becomes the "normal" is up to rounding: only the mass is compared.
            assert!(
                (ours[4] / theirs[4] - 1.0).abs() < 0.01,
                "{} vs {}",
                ours[4],
                theirs[4]
            );
        }
        let fixed = point_cloud_laplacian(&cloud, &PointCloudOptions::default()).unwrap();
        let mass: f64 = fixed.mass.iter().sum();
        let four_pi = 4.0 * std::f64::consts::PI;
        assert!(
            (mass / four_pi - 1.0).abs() < 5e-3,
            "fibonacci {n}: mass {mass}"
        );
        if n == 40_000 {
            assert!(
                (ours[4] / four_pi - 0.834).abs() < 0.01,
                "{}",
                ours[4] / four_pi
            );
        }
    }
}
