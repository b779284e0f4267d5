//! Meshes of shapes whose Laplace–Beltrami spectra are known in closed form, for tests, benchmarks
//! and examples. All have unit size; `resolution` sets the edge length h ≈ 1/resolution.

use std::collections::HashMap;
use std::f64::consts::PI;

use crate::mesh::Mesh;

/// The unit square [0, 1]² in the plane z = 0: a grid of `resolution × resolution` cells, each split
/// along alternating diagonals. Dirichlet spectrum `π²(m² + n²)`, m, n ≥ 1.
pub fn square(resolution: usize) -> Mesh {
    let r = resolution.max(1);
    let id = |i: usize, j: usize| i * (r + 1) + j;
    let mut positions = Vec::with_capacity((r + 1) * (r + 1));
    for i in 0..=r {
        for j in 0..=r {
            positions.push([j as f64 / r as f64, i as f64 / r as f64, 0.0]);
        }
    }
    let mut triangles = Vec::with_capacity(2 * r * r);
    for i in 0..r {
        for j in 0..r {
            let (a, b, c, d) = (id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
            if (i + j) % 2 == 0 {
                triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                triangles.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    Mesh::from_triangles(positions, &triangles).expect("the square grid is a valid mesh")
}

/// The unit disk in the plane z = 0: `rings` concentric rings, ring i with 6i vertices (1 + 3r(r+1)
/// vertices in all). Dirichlet spectrum `j²_{m,n}` (squared zeros of the Bessel functions).
pub fn disk(rings: usize) -> Mesh {
    ring_mesh(rings, |t, phi| [t * phi.cos(), t * phi.sin(), 0.0])
}

/// The unit hemisphere z ≥ 0 with its equator as boundary, built like [`disk`] with ring i at polar
/// angle (π/2)·i/rings. Dirichlet spectrum `l(l+1)` for l + m odd: 2, 6 ×2, 12 ×3, 20 ×4, ...
pub fn hemisphere(rings: usize) -> Mesh {
    ring_mesh(rings, |t, phi| {
        let polar = 0.5 * PI * t;
        [
            polar.sin() * phi.cos(),
            polar.sin() * phi.sin(),
            polar.cos(),
        ]
    })
}

/// `n` points of the unit sphere on a Fibonacci lattice (evenly spread, no two on one circle of
/// latitude): `z_i = 1 − 2(i + ½)/n`, `φ_i = π(1 + √5)(i + ½)`. Spectrum as [`icosphere`].
pub fn fibonacci_sphere(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let t = i as f64 + 0.5;
            let z = 1.0 - 2.0 * t / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = PI * (1.0 + 5f64.sqrt()) * t;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

/// `n` points of the unit hemisphere z ≥ 0 on a Fibonacci lattice of the cap (equal area per
/// point), with the equator sampled by `rim` evenly spaced points so that the boundary is sharp.
pub fn fibonacci_hemisphere(n: usize, rim: usize) -> Vec<[f64; 3]> {
    let mut points: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let t = i as f64 + 0.5;
            let z = 1.0 - t / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = PI * (1.0 + 5f64.sqrt()) * t;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect();
    points.extend((0..rim).map(|j| {
        let phi = 2.0 * PI * j as f64 / rim as f64;
        [phi.cos(), phi.sin(), 0.0]
    }));
    points
}

/// The unit sphere: an icosahedron subdivided `level` times at edge midpoints, projected to the
/// sphere (10·4^level + 2 vertices). Closed; spectrum `l(l+1)` with multiplicity 2l + 1.
pub fn icosphere(level: usize) -> Mesh {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<[f64; 3]> = [
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| normalized(p))
    .collect();
    let mut triangles: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut midpoint: HashMap<(usize, usize), usize> = HashMap::new();
        let mut mid = |a: usize, b: usize, positions: &mut Vec<[f64; 3]>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (positions[a], positions[b]);
                positions.push(normalized([p[0] + q[0], p[1] + q[1], p[2] + q[2]]));
                positions.len() - 1
            })
        };
        let mut finer = Vec::with_capacity(4 * triangles.len());
        for [a, b, c] in triangles {
            let (ab, bc, ca) = (
                mid(a, b, &mut positions),
                mid(b, c, &mut positions),
                mid(c, a, &mut positions),
            );
            finer.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = finer;
    }
    Mesh::from_triangles(positions, &triangles).expect("the icosphere is a valid mesh")
}

fn normalized(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}

/// Concentric rings t = i/rings, ring i with 6i vertices at angles 2πj/(6i), mapped by `place(t, φ)`;
/// neighbouring rings are stitched by sweeping both in angle.
fn ring_mesh(rings: usize, place: impl Fn(f64, f64) -> [f64; 3]) -> Mesh {
    let rings = rings.max(1);
    let mut positions = vec![place(0.0, 0.0)];
    let mut ring_start = vec![0usize];
    for i in 1..=rings {
        ring_start.push(positions.len());
        let count = 6 * i;
        for j in 0..count {
            positions.push(place(
                i as f64 / rings as f64,
                2.0 * PI * j as f64 / count as f64,
            ));
        }
    }
    let mut triangles = Vec::new();
    for j in 0..6 {
        triangles.push([0, 1 + j, 1 + (j + 1) % 6]);
    }
    for i in 1..rings {
        let (inner, outer) = (6 * i, 6 * (i + 1));
        let (a0, b0) = (ring_start[i], ring_start[i + 1]);
        let (mut a, mut b) = (0usize, 0usize);
        while a < inner || b < outer {
            let next_a = (a + 1) as f64 / inner as f64;
            let next_b = (b + 1) as f64 / outer as f64;
            if b == outer || (a < inner && next_a <= next_b) {
                triangles.push([a0 + a % inner, a0 + (a + 1) % inner, b0 + b % outer]);
                a += 1;
            } else {
                triangles.push([a0 + a % inner, b0 + (b + 1) % outer, b0 + b % outer]);
                b += 1;
            }
        }
    }
    Mesh::from_triangles(positions, &triangles).expect("the ring mesh is a valid mesh")
}
