//! Spectral refinement: move the code until the body's spectrum matches the target (in the spirit
//! of Cosmo et al., "Isospectralization", CVPR 2019, on the decoder's shape space).
//!
//! Minimizes, over the whitened code c,
//!
//!   E(c) = Σ_{i=2..k} (wᵢ (λᵢ(c) − tᵢ) / tᵢ)²  +  α ‖c‖²,
//!
//! the relative misfit of the body's eigenvalues to the target t (λ1, a closed body's zero mode,
//! left out; wᵢ = 1, or the target's 1 / log-sd where it is a prediction with an interval) and a
//! Gaussian prior that keeps the body plausible (α = [`RefineOptions::prior`]),
//! by Levenberg–Marquardt steps on the Gauss–Newton model.
//!
//! **Derivatives.** For an M-orthonormal eigenvector φᵢ of S φ = λ M φ, a change of the vertex
//! positions changes λᵢ by dλᵢ = φᵢᵀ (dS − λᵢ dM) φᵢ (Hellmann–Feynman; simple eigenvalues). S and
//! M are sums over triangles: φᵀSφ = Σ_t Σ_corners h (φ_a − φ_b)², h half the cotangent of the
//! corner opposite edge ab, and φᵀMφ = Σ_t (A_t / 3) Σ_{v∈t} φ_v² (lumped mass). So ∂λᵢ/∂x, x a
//! vertex coordinate, is a sum over the triangles at that vertex of the derivatives of their three
//! half-cotangents and their area, in closed form (`triangle_derivatives`; checked against
//! central differences on the triangle, and the whole gradient against perturbed spectra of the
//! whole body, in the tests); the closed form replaced central differences on each triangle, the
//! first version, because it is faster (measured: `benches/RESULTS.md`, *Reconstruction*). Then
//! ∂λᵢ/∂c_j = Σ_x ∂λᵢ/∂x · ∂x/∂c_j, the decoder's direction j. One eigensolve (with vectors) per
//! step; the connectivity never changes, so the solver's symbolic analysis is made once and
//! reused.

use std::time::Instant;

use faer::linalg::solvers::Solve;
use faer::Mat;
use spectrum::{compute_spectrum, EigenOptions, Mesh};

use crate::decoder::BodyDecoder;
use crate::error::ReconstructError;

/// How the refinement runs.
#[derive(Debug, Clone)]
pub struct RefineOptions {
    /// Accepted steps at most.
    pub iterations: usize,
    /// α, the prior's weight against the squared relative misfit.
    pub prior: f64,
    /// One weight per eigenvalue (k of them; λ1's is unused) on its relative misfit, e.g. the
    /// target's 1 / log-sd where the target is a prediction with an interval, scaled to mean 1
    /// over λ2..λk ([`weights_from_log_sd`]); None: all 1.
    pub weights: Option<Vec<f64>>,
    /// Stop when a step lowers E by less than this share of it.
    pub tolerance: f64,
    pub eigen: EigenOptions,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            iterations: 12,
            prior: 1e-4,
            weights: None,
            tolerance: 1e-3,
            eigen: EigenOptions::default(),
        }
    }
}

/// What the refinement did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Refinement {
    pub code: Vec<f64>,
    /// The refined body's spectrum (the decoder's recipe).
    pub eigenvalues: Vec<f64>,
    /// Mean relative misfit |λᵢ − tᵢ| / tᵢ over λ2..λk, before and after.
    pub start_misfit: f64,
    pub misfit: f64,
    /// Accepted steps, and eigensolves in all (rejected steps included).
    pub iterations: usize,
    pub solves: usize,
    pub seconds: f64,
    /// The refined body.
    #[serde(skip)]
    pub mesh: Mesh,
}

/// One evaluation: the body's mesh, spectrum and eigenvectors at a code.
struct State {
    code: Vec<f64>,
    mesh: Mesh,
    eigenvalues: Vec<f64>,
    vectors: Mat<f64>,
    energy: f64,
}

/// The mean of |λᵢ − tᵢ| / tᵢ over i = 2..k.
pub fn misfit(eigenvalues: &[f64], target: &[f64]) -> f64 {
    let k = target.len().min(eigenvalues.len());
    (1..k)
        .map(|i| (eigenvalues[i] - target[i]).abs() / target[i])
        .sum::<f64>()
        / (k - 1).max(1) as f64
}

/// Refines `start` (a code) towards a body whose spectrum is `target` (the decoder's recipe).
pub fn refine(
    decoder: &BodyDecoder,
    target: &[f64],
    start: &[f64],
    options: &RefineOptions,
) -> Result<Refinement, ReconstructError> {
    let clock = Instant::now();
    let k = decoder.info().recipe.k;
    assert_eq!(
        target.len(),
        k,
        "the target has the decoder's k eigenvalues"
    );
    let weights = options.weights.clone().unwrap_or_else(|| vec![1.0; k]);
    assert_eq!(weights.len(), k, "one weight per eigenvalue");
    let mut solves = 0;
    let mut evaluate = |code: Vec<f64>| -> Result<State, ReconstructError> {
        solves += 1;
        let mesh = decoder.mesh(&code)?;
        let (spectrum, vectors) =
            compute_spectrum(&mesh, &decoder.info().recipe, &options.eigen, true)
                .map_err(|e| ReconstructError::Body(e.to_string()))?;
        if spectrum.eigenvalues.len() != k {
            return Err(ReconstructError::Body(format!(
                "{} eigenvalues of the body, {k} wanted",
                spectrum.eigenvalues.len()
            )));
        }
        let energy = energy(
            &spectrum.eigenvalues,
            target,
            &weights,
            &code,
            options.prior,
        );
        Ok(State {
            code,
            mesh,
            eigenvalues: spectrum.eigenvalues,
            vectors: vectors.expect("asked for vectors"),
            energy,
        })
    };
    let mut state = evaluate(start.to_vec())?;
    let start_misfit = misfit(&state.eigenvalues, target);
    let c = decoder.components();
    let mut damping = 1e-3;
    let (mut iterations, mut converged) = (0, false);
    while iterations < options.iterations && !converged {
        let mut jacobian = code_jacobian(decoder, &state, target);
        for (row, w) in jacobian.iter_mut().zip(&weights[1..]) {
            row.iter_mut().for_each(|x| *x *= w);
        }
        let residual: Vec<f64> = (1..k)
            .map(|i| weights[i] * (state.eigenvalues[i] - target[i]) / target[i])
            .collect();
        // Normal equations of the Gauss–Newton model with the prior: A = JᵀJ + αI, g = Jᵀr + αc.
        let mut a = Mat::<f64>::zeros(c, c);
        let mut g = vec![0.0; c];
        for p in 0..c {
            for q in 0..=p {
                let v: f64 = (0..k - 1).map(|i| jacobian[i][p] * jacobian[i][q]).sum();
                a[(p, q)] = v;
                a[(q, p)] = v;
            }
            a[(p, p)] += options.prior;
            g[p] = (0..k - 1)
                .map(|i| jacobian[i][p] * residual[i])
                .sum::<f64>()
                + options.prior * state.code[p];
        }
        let mut accepted = false;
        for _ in 0..8 {
            // Non-finite derivatives (a body folded onto itself far outside the prior): stop here.
            let Some(step) = solve_damped(&a, &g, damping) else {
                break;
            };
            let code: Vec<f64> = state.code.iter().zip(&step).map(|(x, d)| x + d).collect();
            let next = evaluate(code)?;
            if next.energy < state.energy {
                let gain = (state.energy - next.energy) / state.energy;
                state = next;
                damping = (damping / 3.0).max(1e-9);
                accepted = true;
                iterations += 1;
                converged = gain < options.tolerance;
                break;
            }
            damping *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    Ok(Refinement {
        misfit: misfit(&state.eigenvalues, target),
        code: state.code,
        eigenvalues: state.eigenvalues,
        start_misfit,
        iterations,
        solves,
        seconds: clock.elapsed().as_secs_f64(),
        mesh: state.mesh,
    })
}

/// E(c) of the module docs.
fn energy(eigenvalues: &[f64], target: &[f64], weights: &[f64], code: &[f64], prior: f64) -> f64 {
    let fit: f64 = (1..target.len())
        .map(|i| (weights[i] * (eigenvalues[i] - target[i]) / target[i]).powi(2))
        .sum();
    fit + prior * code.iter().map(|x| x * x).sum::<f64>()
}

/// Weights 1 / sᵢ from a target's log-sd sᵢ, scaled to mean 1 over λ2..λk (λ1's set to 1).
pub fn weights_from_log_sd(log_sd: &[f64]) -> Vec<f64> {
    let inverse: Vec<f64> = log_sd.iter().map(|s| 1.0 / s.max(1e-12)).collect();
    let mean = inverse[1..].iter().sum::<f64>() / (inverse.len() - 1).max(1) as f64;
    std::iter::once(1.0)
        .chain(inverse[1..].iter().map(|w| w / mean))
        .collect()
}

/// Δ solving (A + μ diag(A)) Δ = −g (Levenberg–Marquardt), by Cholesky (A is SPD: JᵀJ + αI); None
/// when A or g is not finite.
fn solve_damped(a: &Mat<f64>, g: &[f64], damping: f64) -> Option<Vec<f64>> {
    if !g.iter().all(|x| x.is_finite()) {
        return None;
    }
    let c = g.len();
    let mut m = a.clone();
    for p in 0..c {
        m[(p, p)] *= 1.0 + damping;
    }
    let rhs = Mat::<f64>::from_fn(c, 1, |p, _| -g[p]);
    let llt = m.llt(faer::Side::Lower).ok()?;
    let x = llt.solve(&rhs);
    let step: Vec<f64> = (0..c).map(|p| x[(p, 0)]).collect();
    step.iter().all(|x| x.is_finite()).then_some(step)
}

/// J[i − 1][j] = ∂λᵢ/∂c_j / tᵢ for i = 2..k.
fn code_jacobian(decoder: &BodyDecoder, state: &State, target: &[f64]) -> Vec<Vec<f64>> {
    let k = target.len();
    let gradients = eigenvalue_gradients(&state.mesh, &state.eigenvalues, &state.vectors, 1..k);
    gradients
        .iter()
        .zip(1..k)
        .map(|(g, i)| {
            (0..decoder.components())
                .map(|j| {
                    g.iter()
                        .zip(decoder.direction(j))
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                        / target[i]
                })
                .collect()
        })
        .collect()
}

/// For each eigenvalue index in `which` (0-based), ∂λᵢ/∂x for every vertex coordinate (3n,
/// x, y, z per vertex), by the Hellmann–Feynman formula of the module docs on the lumped-mass
/// cotangent operator; `vectors` are `compute_spectrum`'s (M-orthonormal, zero off the unknowns).
pub fn eigenvalue_gradients(
    mesh: &Mesh,
    eigenvalues: &[f64],
    vectors: &Mat<f64>,
    which: std::ops::Range<usize>,
) -> Vec<Vec<f64>> {
    let p = mesh.positions();
    let n = p.len();
    let modes: Vec<usize> = which.collect();
    let mut out = vec![vec![0.0; 3 * n]; modes.len()];
    // The normalization φᵀMφ (1 up to the solver's tolerance), taken as it is, on the lumped mass.
    let mut mass = vec![0.0; n];
    for t in mesh.triangles() {
        let third = triangle_terms(&t.map(|v| p[v])).3 / 3.0;
        t.iter().for_each(|&v| mass[v] += third);
    }
    let norms: Vec<f64> = modes
        .iter()
        .map(|&i| (0..n).map(|v| mass[v] * vectors[(v, i)].powi(2)).sum())
        .collect();
    for t in mesh.triangles() {
        let d = triangle_derivatives(&t.map(|v| p[v]));
        for (m, &i) in modes.iter().enumerate() {
            let phi = t.map(|v| vectors[(v, i)]);
            // Edge (t[e], t[e+1]) is opposite corner t[e+2], whose half-cotangent is h_e.
            let edge = |e: usize| (phi[e] - phi[(e + 1) % 3]).powi(2);
            let squares: f64 = phi.iter().map(|x| x * x).sum();
            let (e0, e1, e2) = (edge(0), edge(1), edge(2));
            let lambda = eigenvalues[i];
            for (slot, row) in d.iter().enumerate() {
                let stiffness = row[0] * e0 + row[1] * e1 + row[2] * e2;
                let mass = row[3] / 3.0 * squares;
                out[m][3 * t[slot / 3] + slot % 3] += (stiffness - lambda * mass) / norms[m];
            }
        }
    }
    out
}

/// d(h0, h1, h2, area) / d(coordinate) for the 9 coordinates of a triangle (slot 3 · corner +
/// axis), analytically: for the corner c opposite edge (a, b), with u = a − c, w = b − c,
/// N = u × w, n = |N|, N̂ = N / n and d = u · w, cot = d / n has ∂/∂a = (w n − d (w × N̂)) / n²,
/// ∂/∂b = (u n − d (N̂ × u)) / n² and ∂/∂c = −(∂/∂a + ∂/∂b); the area ½|(q1 − q0) × (q2 − q0)| has
/// ∂/∂q1 = ½ (q2 − q0) × N̂, ∂/∂q2 = ½ N̂ × (q1 − q0), ∂/∂q0 = −(the two). (Checked against central
/// differences of [`triangle_terms`] in the tests.)
fn triangle_derivatives(q: &[[f64; 3]; 3]) -> [[f64; 4]; 9] {
    let mut out = [[0.0; 4]; 9];
    for e in 0..3 {
        let (ia, ib, ic) = (e, (e + 1) % 3, (e + 2) % 3);
        let (u, w) = (sub(q[ia], q[ic]), sub(q[ib], q[ic]));
        let normal = cross(u, w);
        let n = norm(normal);
        let unit = scale(normal, 1.0 / n);
        let d = dot(u, w);
        let da = scale(sub(scale(w, n), scale(cross(w, unit), d)), 0.5 / (n * n));
        let db = scale(sub(scale(u, n), scale(cross(unit, u), d)), 0.5 / (n * n));
        for axis in 0..3 {
            out[3 * ia + axis][e] += da[axis];
            out[3 * ib + axis][e] += db[axis];
            out[3 * ic + axis][e] -= da[axis] + db[axis];
        }
    }
    let normal = cross(sub(q[1], q[0]), sub(q[2], q[0]));
    let unit = scale(normal, 1.0 / norm(normal));
    let d1 = scale(cross(sub(q[2], q[0]), unit), 0.5);
    let d2 = scale(cross(unit, sub(q[1], q[0])), 0.5);
    for axis in 0..3 {
        out[3 + axis][3] = d1[axis];
        out[6 + axis][3] = d2[axis];
        out[axis][3] = -(d1[axis] + d2[axis]);
    }
    out
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// (h0, h1, h2, area) of a triangle: h_e half the cotangent of the angle at corner e + 2, opposite
/// edge (e, e + 1), as `spectrum::cotan` assembles it.
fn triangle_terms(q: &[[f64; 3]; 3]) -> (f64, f64, f64, f64) {
    let half_cot = |e: usize| {
        let (a, b, c) = (q[e], q[(e + 1) % 3], q[(e + 2) % 3]);
        let double_area = norm(cross(sub(a, c), sub(b, c)));
        0.5 * dot(sub(a, c), sub(b, c)) / double_area
    };
    let area = 0.5 * norm(cross(sub(q[1], q[0]), sub(q[2], q[0])));
    (half_cot(0), half_cot(1), half_cot(2), area)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_derivatives_are_the_central_differences() {
        let q = [[0.1, -0.2, 0.05], [1.3, 0.1, -0.2], [0.4, 0.9, 0.3]];
        let d = triangle_derivatives(&q);
        let h = 1e-6;
        for slot in 0..9 {
            let moved = |delta: f64| {
                let mut r = q;
                r[slot / 3][slot % 3] += delta;
                let t = triangle_terms(&r);
                [t.0, t.1, t.2, t.3]
            };
            let (plus, minus) = (moved(h), moved(-h));
            for term in 0..4 {
                let numeric = (plus[term] - minus[term]) / (2.0 * h);
                assert!(
                    (d[slot][term] - numeric).abs() < 1e-7,
                    "slot {slot} term {term}: {} vs {numeric}",
                    d[slot][term]
                );
            }
        }
    }
}
