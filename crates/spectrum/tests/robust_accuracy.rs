//! Beyond the peer: the point-cloud and tufted Laplacians against closed-form spectra, at every
//! density, under scaling, with a detected boundary, and against the mesh they were sampled from.

use spectrum::pointcloud::{point_cloud_laplacian, PointCloud, PointCloudOptions};
use spectrum::shapes::{fibonacci_hemisphere, fibonacci_sphere, hemisphere};
use spectrum::tufted::RawMesh;
use spectrum::{
    compute_spectrum, spectrum_of_laplacian, BoundaryCondition, EigenOptions, Laplacian,
    LaplacianKind, MassKind, Recipe, ShapeCounts,
};

const FOUR_PI: f64 = 4.0 * std::f64::consts::PI;

fn recipe(k: usize, bc: BoundaryCondition, laplacian: LaplacianKind) -> Recipe {
    Recipe {
        k,
        bc,
        mass: MassKind::Lumped,
        laplacian,
    }
}

/// (eigenvalues, total mass, boundary points) of a point cloud.
fn cloud_spectrum(points: &[[f64; 3]], k: usize, bc: BoundaryCondition) -> (Vec<f64>, f64, usize) {
    let (cloud, _) = PointCloud::new(points).unwrap();
    let (lap, stats) = Laplacian::point_cloud(&cloud, &PointCloudOptions::default(), bc).unwrap();
    let boundary = lap.boundary_vertex_count;
    let shape = ShapeCounts {
        vertices: cloud.len(),
        faces: 0,
        area: stats.area,
        components: stats.components,
    };
    let r = recipe(k, bc, LaplacianKind::PointCloud);
    let (s, _) = spectrum_of_laplacian(&lap, &r, &EigenOptions::default(), false, shape).unwrap();
    (s.eigenvalues, stats.area, boundary)
}

/// l(l+1) with multiplicity 2l + 1: 0, 2 ×3, 6 ×5, 12 ×7, ...
fn sphere_values(count: usize) -> Vec<f64> {
    (0..)
        .flat_map(|l: usize| std::iter::repeat_n((l * (l + 1)) as f64, 2 * l + 1))
        .take(count)
        .collect()
}

fn max_relative_error(got: &[f64], want: &[f64]) -> f64 {
    got.iter()
        .zip(want)
        .skip_while(|(_, w)| **w == 0.0)
        .map(|(g, w)| (g - w).abs() / w)
        .fold(0.0, f64::max)
}

fn check_fibonacci(n: usize) {
    let (values, mass, _) = cloud_spectrum(&fibonacci_sphere(n), 16, BoundaryCondition::Neumann);
    let err = max_relative_error(&values, &sphere_values(16));
    eprintln!(
        "fibonacci {n}: mass/4π = {:.5}, max rel err λ1..15 = {err:.2e}",
        mass / FOUR_PI
    );
    assert!((mass / FOUR_PI - 1.0).abs() < 5e-3, "mass {mass}");
    assert!(values[0].abs() < 1e-8);
    assert!(err < 0.01, "{values:?}");
}

#[test]
fn fibonacci_sphere_10k() {
    check_fibonacci(10_000);
}

/// robust-laplacian 1.1.0 has mass 0.834 × 4π and λ1 = 1.47 here.
#[test]
fn fibonacci_sphere_40k() {
    check_fibonacci(40_000);
}

/// About 3 s in release (2 cores), so not ignored.
#[test]
fn fibonacci_sphere_100k() {
    check_fibonacci(100_000);
}

/// robust-laplacian 1.1.0 on 10k uniformly random points (another sample, seed 5 in numpy): mass
/// 0.9982 × 4π, max relative error of λ1..15 = 0.0554 (tests/data/peer/robust_vectors.json).
#[test]
fn random_sphere_10k_is_no_worse_than_the_peer() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let points: Vec<[f64; 3]> = (0..10_000)
        .map(|_| {
            let z = 2.0 * uniform() - 1.0;
            let phi = 2.0 * std::f64::consts::PI * uniform();
            let r = (1.0 - z * z).sqrt();
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect();
    let (values, mass, _) = cloud_spectrum(&points, 16, BoundaryCondition::Neumann);
    let err = max_relative_error(&values, &sphere_values(16));
    eprintln!(
        "random 10k: mass/4π = {:.5}, max rel err λ1..15 = {err:.3}",
        mass / FOUR_PI
    );
    assert!((mass / FOUR_PI - 1.0).abs() < 0.01);
    assert!(err <= 0.0554 * 1.1, "{err}");
}

#[test]
fn eigenvalues_scale_as_the_inverse_square() {
    let points = fibonacci_sphere(3000);
    let (base, _, _) = cloud_spectrum(&points, 10, BoundaryCondition::Neumann);
    for s in [1e-3, 1e3] {
        let scaled: Vec<[f64; 3]> = points.iter().map(|p| p.map(|c| c * s)).collect();
        let (values, _, _) = cloud_spectrum(&scaled, 10, BoundaryCondition::Neumann);
        for (v, b) in values.iter().zip(&base).skip(1) {
            let want = b / (s * s);
            assert!((v - want).abs() <= 1e-6 * want, "s = {s}: {v} vs {want}");
        }
    }
}

/// Dirichlet on the unit hemisphere: l(l+1) with l + m odd.
const HEMISPHERE: [f64; 10] = [2.0, 6.0, 6.0, 12.0, 12.0, 12.0, 20.0, 20.0, 20.0, 20.0];

#[test]
fn hemisphere_cloud_with_detected_boundary() {
    let n = 8000;
    // The rim spacing matches the cap's (about √(2π / n)).
    let rim =
        (2.0 * std::f64::consts::PI / (2.0 * std::f64::consts::PI / n as f64).sqrt()) as usize;
    let points = fibonacci_hemisphere(n, rim);
    let (values, _, boundary) = cloud_spectrum(&points, 10, BoundaryCondition::Dirichlet);
    let err = max_relative_error(&values, &HEMISPHERE);
    eprintln!("hemisphere cloud: {boundary} boundary points (rim {rim}), max rel err {err:.4}");
    // The whole rim, and nothing beyond a band two rows wide (the growth may take the second row).
    let spacing = (2.0 * std::f64::consts::PI / n as f64).sqrt();
    let (cloud, _) = PointCloud::new(&points).unwrap();
    let flags = point_cloud_laplacian(&cloud, &PointCloudOptions::default())
        .unwrap()
        .on_boundary;
    let highest = (0..cloud.len())
        .filter(|&i| flags[i])
        .map(|i| cloud.positions()[i][2])
        .fold(0.0, f64::max);
    assert!(
        boundary >= rim && boundary < 2 * rim,
        "{boundary} vs rim {rim}"
    );
    assert!(
        highest < 2.0 * spacing,
        "a flag at z = {highest} (spacing {spacing})"
    );
    assert!(err < 0.03, "{values:?}");
}

#[test]
fn hemisphere_mesh_and_its_vertices_agree() {
    let mesh = hemisphere(48);
    assert!(mesh.vertex_count() > 6900);
    let r = recipe(10, BoundaryCondition::Dirichlet, LaplacianKind::Cotan);
    let (from_mesh, _) = compute_spectrum(&mesh, &r, &EigenOptions::default(), false).unwrap();
    let (from_points, _, boundary) =
        cloud_spectrum(mesh.positions(), 10, BoundaryCondition::Dirichlet);
    let rim = 6 * 48;
    eprintln!(
        "hemisphere(48): mesh {:?}\n  points {:?} ({boundary} boundary, rim {rim})",
        &from_mesh.eigenvalues[..4],
        &from_points[..4]
    );
    assert_eq!(boundary, rim);
    assert!(max_relative_error(&from_points, &from_mesh.eigenvalues) < 0.02);
}

#[test]
fn tufted_equals_cotan_on_a_good_mesh_and_honours_dirichlet() {
    let mesh = hemisphere(16);
    for bc in [BoundaryCondition::Dirichlet, BoundaryCondition::Neumann] {
        let (cotan, _) = compute_spectrum(
            &mesh,
            &recipe(12, bc, LaplacianKind::Cotan),
            &EigenOptions::default(),
            false,
        )
        .unwrap();
        let (lap, _) = Laplacian::tufted(&RawMesh::from_mesh(&mesh), 0.0, bc).unwrap();
        let shape = ShapeCounts {
            vertices: mesh.vertex_count(),
            faces: mesh.face_count(),
            area: mesh.area(),
            components: 1,
        };
        let r = recipe(12, bc, LaplacianKind::Tufted);
        let (tufted, _) =
            spectrum_of_laplacian(&lap, &r, &EigenOptions::default(), false, shape).unwrap();
        for (a, b) in tufted.eigenvalues.iter().zip(&cotan.eigenvalues) {
            assert!((a - b).abs() <= 1e-6 * b.max(1.0), "{bc:?}: {a} vs {b}");
        }
    }
}

#[test]
fn compute_spectrum_honours_the_recipes_laplacian() {
    let mesh = hemisphere(24);
    let mut values = Vec::new();
    for kind in [
        LaplacianKind::Cotan,
        LaplacianKind::Tufted,
        LaplacianKind::PointCloud,
    ] {
        let r = recipe(6, BoundaryCondition::Dirichlet, kind);
        let (s, _) = compute_spectrum(&mesh, &r, &EigenOptions::default(), false).unwrap();
        assert_eq!(s.recipe.laplacian, kind);
        values.push(s.eigenvalues);
    }
    assert!(max_relative_error(&values[1], &values[0]) < 1e-4);
    assert!(max_relative_error(&values[2], &values[0]) < 0.02);
    let consistent = Recipe {
        mass: MassKind::Consistent,
        ..recipe(6, BoundaryCondition::Dirichlet, LaplacianKind::Tufted)
    };
    assert!(compute_spectrum(&mesh, &consistent, &EigenOptions::default(), false).is_err());
}
