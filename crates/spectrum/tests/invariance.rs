//! The spectrum does not depend on how a mesh is stored (vertex order, face orientation), where it
//! is (rigid motions), and scales as s⁻² with the mesh.

use spectrum::{compute_spectrum, shapes, BoundaryCondition, EigenOptions, MassKind, Mesh, Recipe};

/// A hemisphere with a seeded bump field, so no two eigenvalues coincide by symmetry.
fn bumpy_hemisphere() -> Mesh {
    shapes::hemisphere(20).map_positions(|p| {
        let bump = 1.0
            + 0.08 * (3.0 * p[0] + 1.0).sin() * (2.0 * p[1] - 0.5).cos()
            + 0.05 * (5.0 * p[2]).sin();
        [p[0] * bump, p[1] * bump * 1.1, p[2] * bump]
    })
}

fn spectra(mesh: &Mesh) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for bc in [BoundaryCondition::Dirichlet, BoundaryCondition::Neumann] {
        for mass in [MassKind::Lumped, MassKind::Consistent] {
            let recipe = Recipe {
                k: 20,
                bc,
                mass,
                ..Default::default()
            };
            out.push(
                compute_spectrum(mesh, &recipe, &EigenOptions::default(), false)
                    .unwrap()
                    .0
                    .eigenvalues,
            );
        }
    }
    out
}

fn assert_close(a: &[Vec<f64>], b: &[Vec<f64>], scale: f64, what: &str) {
    for (x, y) in a.iter().zip(b) {
        for (u, v) in x.iter().zip(y) {
            let error = (u - v * scale).abs() / u.abs().max(1e-6);
            assert!(
                error < 1e-9 || (u.abs() < 1e-9 && (v * scale).abs() < 1e-9),
                "{what}: {u} vs {}",
                v * scale
            );
        }
    }
}

fn rebuild(mesh: &Mesh, positions: Vec<[f64; 3]>, triangles: Vec<[usize; 3]>) -> Mesh {
    let rebuilt = Mesh::from_triangles(positions, &triangles).unwrap();
    assert_eq!(rebuilt.vertex_count(), mesh.vertex_count());
    rebuilt
}

#[test]
fn vertex_permutation_and_orientation_flips() {
    let mesh = bumpy_hemisphere();
    let reference = spectra(&mesh);
    let n = mesh.vertex_count();
    // A fixed pseudo-random permutation: i ↦ (i · 7919) mod n is a bijection when gcd(7919, n) = 1.
    assert_eq!(gcd(7919, n), 1);
    let new_of = |v: usize| (v * 7919) % n;
    let mut positions = vec![[0.0; 3]; n];
    for (v, p) in mesh.positions().iter().enumerate() {
        positions[new_of(v)] = *p;
    }
    let triangles: Vec<[usize; 3]> = mesh
        .triangles()
        .iter()
        .enumerate()
        .map(|(f, t)| {
            let t = t.map(new_of);
            if f % 3 == 0 {
                [t[0], t[2], t[1]]
            } else {
                t
            }
        })
        .rev()
        .collect();
    assert_close(
        &reference,
        &spectra(&rebuild(&mesh, positions, triangles)),
        1.0,
        "permuted and flipped",
    );
}

#[test]
fn rigid_motions_and_scaling() {
    let mesh = bumpy_hemisphere();
    let reference = spectra(&mesh);
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let moved = mesh.map_positions(|p| {
        // Rotation about z, then about x, then a translation.
        let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        let r = [q[0], c * q[1] - s * q[2], s * q[1] + c * q[2]];
        [r[0] + 12.5, r[1] - 3.25, r[2] + 100.0]
    });
    assert_close(&reference, &spectra(&moved), 1.0, "rigid motion");
    let mirrored = mesh.map_positions(|p| [-p[0], p[1], p[2]]);
    assert_close(&reference, &spectra(&mirrored), 1.0, "reflection");
    for scale in [1e-3, 2.5, 1e3] {
        let scaled = mesh.map_positions(|p| p.map(|x| x * scale));
        assert_close(
            &reference,
            &spectra(&scaled),
            scale * scale,
            &format!("scaled by {scale}"),
        );
    }
}

#[test]
fn disjoint_union_merges_spectra() {
    let disk = shapes::disk(12);
    let sphere = shapes::icosphere(3).map_positions(|p| [0.4 * p[0] + 5.0, 0.4 * p[1], 0.4 * p[2]]);
    let mut positions = disk.positions().to_vec();
    let offset = positions.len();
    positions.extend_from_slice(sphere.positions());
    let mut triangles = disk.triangles().to_vec();
    triangles.extend(sphere.triangles().iter().map(|t| t.map(|v| v + offset)));
    let both = Mesh::from_triangles(positions, &triangles).unwrap();
    assert_eq!(both.component_count(), 2);
    let recipe = Recipe {
        k: 12,
        ..Default::default()
    };
    let get = |m: &Mesh| {
        compute_spectrum(m, &recipe, &EigenOptions::default(), false)
            .unwrap()
            .0
            .eigenvalues
    };
    let mut merged: Vec<f64> = get(&disk).into_iter().chain(get(&sphere)).collect();
    merged.sort_by(f64::total_cmp);
    merged.truncate(12);
    for (u, v) in get(&both).iter().zip(&merged) {
        assert!((u - v).abs() <= 1e-9 * v.abs().max(1.0), "{u} vs {v}");
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}
