//! Discrete spectra against the closed-form spectra of the unit disk, hemisphere, sphere and square
//! (their eigenvalues: Bessel zeros, l(l+1), (m² + n²)π²), and the O(h²) convergence of linear FEM.

use std::f64::consts::PI;

use spectrum::{compute_spectrum, shapes, BoundaryCondition, EigenOptions, MassKind, Mesh, Recipe};

/// Zeros j_{m,n} of the Bessel functions J_m (Abramowitz & Stegun, Table 9.5), each with its
/// multiplicity on the disk (1 for m = 0, else 2), in ascending order.
const BESSEL_ZEROS: [(f64, usize); 12] = [
    (2.404825557695773, 1), // j_{0,1}
    (3.831705970207512, 2), // j_{1,1}
    (5.135622301840683, 2), // j_{2,1}
    (5.520078110286311, 1), // j_{0,2}
    (6.380161895923984, 2), // j_{3,1}
    (7.015586669815619, 2), // j_{1,2}
    (7.588342434503805, 2), // j_{4,1}
    (8.417244140399855, 2), // j_{2,2}
    (8.653727912911013, 1), // j_{0,3}
    (8.771483815959954, 2), // j_{5,1}
    (9.761023129981670, 2), // j_{3,2}
    (9.936109524217684, 2), // j_{6,1}
];

fn disk_exact(k: usize) -> Vec<f64> {
    let mut out: Vec<f64> = BESSEL_ZEROS
        .iter()
        .flat_map(|&(j, m)| std::iter::repeat_n(j * j, m))
        .collect();
    out.truncate(k);
    out
}

/// l(l+1) for l ≥ 1, `copies(l)` times each.
fn harmonic_exact(k: usize, start_l: usize, copies: impl Fn(usize) -> usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut l = start_l;
    while out.len() < k {
        out.extend(std::iter::repeat_n((l * (l + 1)) as f64, copies(l)));
        l += 1;
    }
    out.truncate(k);
    out
}

fn square_exact(k: usize) -> Vec<f64> {
    let mut out: Vec<f64> = (1..20)
        .flat_map(|m| (1..20).map(move |n| PI * PI * (m * m + n * n) as f64))
        .collect();
    out.sort_by(f64::total_cmp);
    out.truncate(k);
    out
}

fn eigenvalues(mesh: &Mesh, k: usize, bc: BoundaryCondition) -> Vec<f64> {
    let recipe = Recipe {
        k,
        bc,
        mass: MassKind::Lumped,
        ..Default::default()
    };
    compute_spectrum(mesh, &recipe, &EigenOptions::default(), false)
        .unwrap()
        .0
        .eigenvalues
}

/// Largest relative error, with the zero eigenvalue compared absolutely.
fn worst_error(computed: &[f64], exact: &[f64]) -> f64 {
    assert_eq!(computed.len(), exact.len());
    computed
        .iter()
        .zip(exact)
        .map(|(c, e)| (c - e).abs() / e.max(1.0))
        .fold(0.0, f64::max)
}

fn check(name: &str, coarse: &Mesh, fine: &Mesh, bc: BoundaryCondition, exact: &[f64]) {
    let k = exact.len();
    let fine_values = eigenvalues(fine, k, bc);
    let fine_error = worst_error(&fine_values, exact);
    println!(
        "{name}: {} vertices, worst error {fine_error:.2e}\n  {fine_values:.4?}",
        fine.vertex_count()
    );
    assert!(
        fine_error < 5e-3,
        "{name}: worst relative error {fine_error} at {} vertices",
        fine.vertex_count()
    );
    // Halving h cuts the error about 4× (O(h²)); compare the mean error so one lucky value cannot win.
    let mean = |v: &[f64]| {
        v.iter()
            .zip(exact)
            .map(|(c, e)| (c - e).abs() / e.max(1.0))
            .sum::<f64>()
            / k as f64
    };
    let ratio = mean(&eigenvalues(coarse, k, bc)) / mean(&fine_values);
    println!("  error ratio for h → h/2: {ratio:.2}");
    assert!(
        (3.0..5.5).contains(&ratio),
        "{name}: error ratio {ratio}, expected about 4"
    );
}

#[test]
fn unit_disk_dirichlet() {
    check(
        "disk",
        &shapes::disk(24),
        &shapes::disk(48),
        BoundaryCondition::Dirichlet,
        &disk_exact(20),
    );
}

#[test]
fn unit_hemisphere_dirichlet() {
    let exact = harmonic_exact(20, 1, |l| l);
    check(
        "hemisphere",
        &shapes::hemisphere(24),
        &shapes::hemisphere(48),
        BoundaryCondition::Dirichlet,
        &exact,
    );
}

#[test]
fn unit_sphere_closed() {
    let mut exact = vec![0.0];
    exact.extend(harmonic_exact(19, 1, |l| 2 * l + 1));
    check(
        "sphere",
        &shapes::icosphere(4),
        &shapes::icosphere(5),
        BoundaryCondition::Dirichlet,
        &exact,
    );
}

#[test]
fn unit_square_dirichlet() {
    check(
        "square",
        &shapes::square(42),
        &shapes::square(84),
        BoundaryCondition::Dirichlet,
        &square_exact(20),
    );
}

/// Every copy of a repeated eigenvalue is found: on the icosphere, icosahedral symmetry keeps the
/// l = 1 triple and the l = 2 quintuple exactly degenerate.
#[test]
fn icosphere_multiplicities_are_complete() {
    let values = eigenvalues(&shapes::icosphere(3), 9, BoundaryCondition::Neumann);
    assert!(values[0].abs() < 1e-9, "λ0 = {}", values[0]);
    for v in &values[1..4] {
        assert!((v / values[1] - 1.0).abs() < 1e-9, "{values:?}");
    }
    for v in &values[4..9] {
        assert!((v / values[4] - 1.0).abs() < 1e-9, "{values:?}");
    }
    assert!(
        (values[1] - 2.0).abs() < 0.05 && (values[4] - 6.0).abs() < 0.15,
        "{values:?}"
    );
}

/// Two identical disjoint hemispheres double every eigenvalue (the hemisphere's own doubles become
/// quadruples). Even blocks narrower than the multiplicity find every copy here, and the inertia
/// count of `verify` (which would widen the block if one were missing) agrees.
#[test]
fn narrow_blocks_find_every_copy_and_the_inertia_count_agrees() {
    let one = shapes::hemisphere(16);
    let other = one.map_positions(|p| [p[0] + 3.0, p[1], p[2]]);
    let mut positions = one.positions().to_vec();
    positions.extend_from_slice(other.positions());
    let n = one.vertex_count();
    let mut triangles = one.triangles().to_vec();
    triangles.extend(other.triangles().iter().map(|t| t.map(|v| v + n)));
    let twins = Mesh::from_triangles(positions, &triangles).unwrap();
    let recipe = Recipe {
        k: 12,
        bc: BoundaryCondition::Dirichlet,
        mass: MassKind::Lumped,
        ..Default::default()
    };
    let single = compute_spectrum(
        &one,
        &Recipe { k: 6, ..recipe },
        &EigenOptions::default(),
        false,
    )
    .unwrap()
    .0;
    let mut exact: Vec<f64> = single.eigenvalues.iter().flat_map(|&v| [v, v]).collect();
    exact.truncate(12);
    for block in [1, 2] {
        let options = EigenOptions {
            block_size: Some(block),
            verify: true,
            ..Default::default()
        };
        let (spectrum, _) = compute_spectrum(&twins, &recipe, &options, false).unwrap();
        println!(
            "block {block} → {}: {:?}",
            spectrum.solver.block_size, spectrum.eigenvalues
        );
        for (got, want) in spectrum.eigenvalues.iter().zip(&exact) {
            assert!(
                (got / want - 1.0).abs() < 1e-8,
                "block {block}: {:?} vs {exact:?}",
                spectrum.eigenvalues
            );
        }
    }
}
