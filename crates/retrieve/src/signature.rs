//! ShapeDNA signatures (Reuter et al. 2006) and their distances, by LaPy's conventions.
//!
//! A signature turns the first n eigenvalues λ_1 ≤ … ≤ λ_n of a shape (1-based, in
//! (shape units)⁻²) into a vector s; two shapes are compared by a distance between their vectors.
//!
//! - [`Signature::Area`], s_i = λ_i·A / i, Euclidean: LaPy's `normalize_ev(method="geometry")`
//!   (λ·A, A the surface area) then `reweight_ev` (λ_i / i, 1-based), then `compute_distance`
//!   ("euc"). Dimensionless, so shapes in different units compare; it needs the query's area.
//! - [`Signature::Raw`], s_i = λ_i / i, Euclidean: `reweight_ev` alone, in (units)⁻². It keeps the
//!   size of the shape, which identifies a body as much as its proportions do, but only when the
//!   query and every indexed shape share units.
//! - [`Signature::Log`], scale-robust, for a union of parts, whose area is unknown. With
//!   d_i = ln q_i − ln r_i over the m compared indices, the best common scale c of the query,
//!   min_c Σ (ln(c·q_i) − ln r_i)², is reached at ln c = −mean(d), leaving
//!   D(q, r) = √((1/m) Σ (d_i − mean d)²), the standard deviation of the log-ratios ln(q_i / r_i).
//!   D(cq, r) = D(q, r) for every c > 0; D ≈ 0.01 means the spectra agree to about 1 % once
//!   scaled. LaPy's 1/i reweighting is a constant shift in log space and cancels in d_i, so none
//!   is applied; the mean over m (not a sum) keeps rows with different m comparable.
//! - [`Signature::Relative`], relative differences with the scale kept: with the same d_i,
//!   D(q, r) = √((1/m) Σ d_i²), the root mean square of ln(q_i / r_i) (≈ the relative difference
//!   of each eigenvalue). Like Raw it needs shared units (D(cq, q) = |ln c|). By Weyl's law
//!   (λ_i ≈ 4πi / A) Raw's λ_i / i are of one size for every i, so Raw is near a relative
//!   comparison already, but weighted by the shapes' size (1/A) and linear in each error, where
//!   Relative weighs a large and a small body alike and compresses a large error (|ln(1 + e)| <
//!   |e| for e > 0): one eigenvalue of the union model's far off costs a match less. On the Table 4
//!   evaluation (`python_train/RESULTS_retrieval.md`) it is the best signature for complete shapes
//!   and for unions, so it is the CLI's default.
//!
//! # Zero eigenvalues
//!
//! A closed component (no boundary) has the constant function as an eigenfunction with λ = 0, so
//! a complete closed body under the "Dirichlet" recipe (there is no boundary to clamp, the
//! problem is the Neumann one) has λ_1 = 0 up to solver round-off (about 1e-12·λ_n). An
//! eigenvalue at or below [`ZERO_MODE`]·λ_n is counted as such a zero mode ([`zero_modes`]
//! counts the leading ones).
//!
//! - Area and Raw keep it, as LaPy does: `compute_shapedna` returns λ_1 ≈ 0 for a closed
//!   surface and `reweight_ev` divides the whole array by 1, 2, …, n (older LaPy skipped it
//!   with `evals[1:] / arange(1, k)`, which also shifts every weight). Between two closed shapes
//!   the term is ≈ 0 either way, and a closed query against an open shape (λ_1 > 0) is rightly
//!   far.
//! - Log and Relative cannot take ln 0: for a query with z_q leading zero modes and a row with
//!   z_r, the first max(z_q, z_r) indices are left out of both. A union predicted by the model
//!   for a closed body has a small positive λ_1 rather than 0; against the closed rows it is left
//!   out.

use serde::{Deserialize, Serialize};

/// Relative threshold of a zero eigenvalue: λ_i ≤ `ZERO_MODE`·λ_n (λ_n the largest compared).
/// Solver round-off on a closed mesh is ~1e-12·λ_n; an open shape's Dirichlet λ_1 is far above
/// 1e-6·λ_n (even a pin-hole of radius ε in a closed surface only brings λ_1 down like
/// 1 / ln(1/ε)), so the threshold separates them with orders of magnitude to spare.
pub const ZERO_MODE: f64 = 1e-6;

/// How a spectrum becomes a vector, and how two vectors are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Signature {
    /// λ_i·A / i, Euclidean (ShapeDNA as LaPy computes it).
    Area,
    /// λ_i / i, Euclidean (no area normalization: same units required).
    Raw,
    /// Standard deviation of ln(q_i / r_i): invariant to the scale of either spectrum.
    Log,
    /// Root mean square of ln(q_i / r_i): relative differences, the scale kept.
    Relative,
}

/// A query spectrum that cannot be turned into the signature asked for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SignatureError {
    #[error(
        "the area signature needs the query's surface area, and a union of parts has none; use \
         --signature relative or raw (same units), or log (scale-robust)"
    )]
    NeedsArea,
    #[error("the surface area {0} is not a positive number")]
    BadArea(f64),
    #[error("no eigenvalues to compare")]
    Empty,
    #[error("{found} eigenvalues, {needed} are compared")]
    TooShort { found: usize, needed: usize },
    #[error("eigenvalue {index} is {value}, not a finite number")]
    NonFinite { index: usize, value: f64 },
    #[error("every eigenvalue is zero; the log signature has nothing to compare")]
    AllZero,
}

impl Signature {
    pub const ALL: [Signature; 4] = [
        Signature::Area,
        Signature::Raw,
        Signature::Log,
        Signature::Relative,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Signature::Area => "area",
            Signature::Raw => "raw",
            Signature::Log => "log",
            Signature::Relative => "relative",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Writes the signature of `eigenvalues` into `out` (same length) and returns the number of
    /// leading zero modes. Log and Relative mark zero modes NaN (they are never compared). `area`
    /// is used by [`Signature::Area`] only.
    pub fn transform(
        self,
        eigenvalues: &[f64],
        area: Option<f64>,
        out: &mut [f64],
    ) -> Result<usize, SignatureError> {
        debug_assert_eq!(eigenvalues.len(), out.len());
        let Some(&last) = eigenvalues.last() else {
            return Err(SignatureError::Empty);
        };
        if let Some((index, &value)) = eigenvalues.iter().enumerate().find(|(_, v)| !v.is_finite())
        {
            return Err(SignatureError::NonFinite {
                index: index + 1,
                value,
            });
        }
        let zeros = zero_modes(eigenvalues);
        match self {
            Signature::Area | Signature::Raw => {
                let factor = match (self, area) {
                    (Signature::Raw, _) => 1.0,
                    (_, None) => return Err(SignatureError::NeedsArea),
                    (_, Some(a)) if !(a.is_finite() && a > 0.0) => {
                        return Err(SignatureError::BadArea(a))
                    }
                    (_, Some(a)) => a,
                };
                for (i, (o, &l)) in out.iter_mut().zip(eigenvalues).enumerate() {
                    *o = l * factor / (i + 1) as f64;
                }
            }
            Signature::Log | Signature::Relative => {
                if zeros == eigenvalues.len() || last <= 0.0 {
                    return Err(SignatureError::AllZero);
                }
                for (i, (o, &l)) in out.iter_mut().zip(eigenvalues).enumerate() {
                    *o = if i < zeros { f64::NAN } else { l.ln() };
                }
            }
        }
        Ok(zeros)
    }

    /// The distance between two signatures of equal length, with their leading zero-mode counts.
    #[inline]
    pub fn distance(self, q: &[f64], zq: usize, r: &[f64], zr: usize) -> f64 {
        self.weighted_distance(q, zq, r, zr, None)
    }

    /// [`Signature::distance`] with each eigenvalue's term multiplied by its weight under the log
    /// and relative signatures (the query's 1 / log-sd: each difference of logarithms counted in
    /// the query's own standard deviations; the log signature's offset is then the weighted mean),
    /// rms over the compared eigenvalues. The area and raw signatures, not logarithms, take no
    /// weights: `weights` is ignored there.
    #[inline]
    pub fn weighted_distance(
        self,
        q: &[f64],
        zq: usize,
        r: &[f64],
        zr: usize,
        weights: Option<&[f64]>,
    ) -> f64 {
        match self {
            Signature::Area | Signature::Raw => q
                .iter()
                .zip(r)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt(),
            Signature::Log | Signature::Relative => {
                let skip = zq.max(zr).min(q.len());
                let m = (q.len() - skip) as f64;
                if m == 0.0 {
                    return f64::INFINITY;
                }
                // Log: two passes, as mean(d²) − mean(d)² would cancel to ~1e-8 for a scaled
                // copy. Relative: no common scale is removed.
                let (q, r) = (&q[skip..], &r[skip..]);
                if let Some(w) = weights {
                    let w = &w[skip..];
                    let offset = match self {
                        Signature::Relative => 0.0,
                        _ => {
                            let ww: f64 = w.iter().map(|w| w * w).sum();
                            q.iter()
                                .zip(r)
                                .zip(w)
                                .map(|((a, b), w)| w * w * (a - b))
                                .sum::<f64>()
                                / ww
                        }
                    };
                    let mean_square = q
                        .iter()
                        .zip(r)
                        .zip(w)
                        .map(|((a, b), w)| (w * (a - b - offset)).powi(2))
                        .sum::<f64>()
                        / m;
                    return mean_square.sqrt();
                }
                let offset = match self {
                    Signature::Relative => 0.0,
                    _ => q.iter().zip(r).map(|(a, b)| a - b).sum::<f64>() / m,
                };
                let mean_square = q
                    .iter()
                    .zip(r)
                    .map(|(a, b)| (a - b - offset) * (a - b - offset))
                    .sum::<f64>()
                    / m;
                mean_square.sqrt()
            }
        }
    }
}

/// A query whose eigenvalues are more than this factor above (or below 1 / this factor of) its
/// best match's, by [`scale_ratio`], is taken to be in other units: a length scale off by 2×.
pub const UNITS_FACTOR: f64 = 4.0;

/// The median of λ_i(query) / λ_i(shape) over the first `n` pairs where both are positive and
/// finite (`None` with fewer than 3): about 1 for shapes of one size in one unit, 10⁶ for a query
/// in millimetres against an index in metres (eigenvalues scale as length⁻²).
pub fn scale_ratio(query: &[f64], shape: &[f64], n: usize) -> Option<f64> {
    let mut ratios: Vec<f64> = query
        .iter()
        .zip(shape)
        .take(n)
        .filter(|(q, m)| **q > 0.0 && **m > 0.0 && q.is_finite() && m.is_finite())
        .map(|(q, m)| q / m)
        .collect();
    if ratios.len() < 3 {
        return None;
    }
    ratios.sort_by(f64::total_cmp);
    Some(ratios[ratios.len() / 2])
}

/// Whether `ratio` ([`scale_ratio`]) is within [`UNITS_FACTOR`] of 1.
pub fn same_units(ratio: f64) -> bool {
    (1.0 / UNITS_FACTOR..=UNITS_FACTOR).contains(&ratio)
}

/// The number of leading eigenvalues at or below [`ZERO_MODE`]·λ_n (the zero modes of closed
/// components; negative round-off included).
pub fn zero_modes(eigenvalues: &[f64]) -> usize {
    let Some(&last) = eigenvalues.last() else {
        return 0;
    };
    let threshold = ZERO_MODE * last.abs();
    eigenvalues.iter().take_while(|&&l| l <= threshold).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn millimetres_against_metres_are_a_million_apart() {
        let metres = [0.0, 2.9, 3.0, 8.8, 12.0];
        let millimetres: Vec<f64> = metres.iter().map(|l| l * 1e-6).collect();
        let r = scale_ratio(&millimetres, &metres, 5).unwrap();
        assert!((r / 1e-6 - 1.0).abs() < 1e-12, "{r}");
        assert!(!same_units(r) && same_units(1.5));
        assert_eq!(
            scale_ratio(&metres[..2], &metres, 5),
            None,
            "one positive pair"
        );
    }

    fn signature(s: Signature, l: &[f64], area: Option<f64>) -> (Vec<f64>, usize) {
        let mut out = vec![0.0; l.len()];
        let z = s.transform(l, area, &mut out).unwrap();
        (out, z)
    }

    fn distance(
        s: Signature,
        a: &[f64],
        area_a: Option<f64>,
        b: &[f64],
        area_b: Option<f64>,
    ) -> f64 {
        let (qa, za) = signature(s, a, area_a);
        let (qb, zb) = signature(s, b, area_b);
        s.distance(&qa, za, &qb, zb)
    }

    #[test]
    fn area_signature_is_lapys_normalize_then_reweight() {
        // LaPy: normalize_ev(geometry) = λ·A, reweight_ev = λ / arange(1, n + 1).
        let (s, z) = signature(Signature::Area, &[0.0, 2.0, 6.0, 12.0], Some(3.0));
        assert_eq!(z, 1);
        assert_eq!(s, vec![0.0, 3.0, 6.0, 9.0]);
        let (s, _) = signature(Signature::Raw, &[1.0, 2.0, 6.0], Some(3.0));
        assert_eq!(s, vec![1.0, 1.0, 2.0]);
        // Euclidean.
        let d = distance(Signature::Raw, &[1.0, 2.0], None, &[4.0, 10.0], None);
        assert!((d - 5.0).abs() < 1e-15);
    }

    #[test]
    fn area_normalization_removes_the_scale_and_raw_keeps_it() {
        let l: Vec<f64> = (1..=20)
            .map(|n| n as f64 * (1.0 + 0.01 * n as f64))
            .collect();
        // The shape scaled by s: λ / s², A·s².
        let s2 = 9.0;
        let scaled: Vec<f64> = l.iter().map(|x| x / s2).collect();
        let area = 2.0;
        assert!(distance(Signature::Area, &l, Some(area), &scaled, Some(area * s2)) < 1e-12);
        assert!(distance(Signature::Raw, &l, None, &scaled, None) > 1.0);
    }

    #[test]
    fn log_distance_is_scale_invariant_and_is_the_residual_of_the_best_scale() {
        let a: Vec<f64> = (1..=20)
            .map(|n| 4.0 * n as f64 + (n as f64).sqrt())
            .collect();
        let b: Vec<f64> = a
            .iter()
            .enumerate()
            .map(|(i, x)| x * (1.0 + 0.02 * ((i * 7 % 5) as f64 - 2.0)))
            .collect();
        let d = distance(Signature::Log, &a, None, &b, None);
        for c in [1e-3, 0.5, 7.0, 1e4] {
            let cb: Vec<f64> = b.iter().map(|x| x * c).collect();
            assert!((distance(Signature::Log, &a, None, &cb, None) - d).abs() < 1e-12);
        }
        // Brute force over the scale: min_c RMS(ln(c a) − ln b) equals D.
        let best = (-2000..=2000)
            .map(|t| {
                let lc = t as f64 * 1e-5;
                let s: f64 = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| (lc + x.ln() - y.ln()).powi(2))
                    .sum();
                (s / a.len() as f64).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(d > 0.005 && (best - d).abs() < 1e-6, "{d} vs {best}");
        assert_eq!(distance(Signature::Log, &a, None, &a, None), 0.0);
    }

    #[test]
    fn relative_distance_is_the_rms_log_ratio_and_keeps_the_scale() {
        let a: Vec<f64> = (1..=20).map(|n| 3.0 * n as f64 + 1.0).collect();
        // Eigenvalue i off by the factor (1 + e_i): D = √(mean ln²(1 + e_i)), by hand.
        let e: Vec<f64> = (0..20).map(|i| 0.01 * ((i * 7 % 5) as f64 - 2.0)).collect();
        let b: Vec<f64> = a.iter().zip(&e).map(|(x, e)| x * (1.0 + e)).collect();
        let by_hand = (e.iter().map(|e| (1.0 + e).ln().powi(2)).sum::<f64>() / 20.0).sqrt();
        let d = distance(Signature::Relative, &a, None, &b, None);
        assert!((d - by_hand).abs() < 1e-15, "{d} vs {by_hand}");
        // Relative² = Log² + (the mean log ratio)²: Log is what is left once the scale is removed.
        let mean = e.iter().map(|e| (1.0 + e).ln()).sum::<f64>() / 20.0;
        let log = distance(Signature::Log, &a, None, &b, None);
        assert!((d * d - (log * log + mean * mean)).abs() < 1e-15);
        // A scaled copy is |ln c| away (Log: 0), in either direction.
        for c in [0.25, 2.0, 9.0] {
            let ca: Vec<f64> = a.iter().map(|x| x * c).collect();
            let d = distance(Signature::Relative, &a, None, &ca, None);
            assert!((d - f64::ln(c).abs()).abs() < 1e-14, "{c}: {d}");
            assert!(distance(Signature::Log, &a, None, &ca, None) < 1e-14);
        }
        // Every eigenvalue weighs by its relative difference: 1 % off at λ_1 costs what 1 % off at
        // λ_20 does (Raw weighs the absolute difference of λ_i / i).
        let off = |i: usize| {
            let mut x = a.clone();
            x[i] *= 1.01;
            distance(Signature::Relative, &a, None, &x, None)
        };
        assert!((off(0) - off(19)).abs() < 1e-15);
        assert_eq!(distance(Signature::Relative, &a, None, &a, None), 0.0);
    }

    #[test]
    fn zero_modes_are_counted_and_left_out_of_the_log_signature() {
        let closed = [-3e-13, 2.0, 2.0, 2.0, 6.0];
        let open = [0.5, 2.0, 2.0, 2.0, 6.0];
        assert_eq!(zero_modes(&closed), 1);
        assert_eq!(zero_modes(&open), 0);
        assert_eq!(zero_modes(&[0.0, 0.0, 1.0]), 2);
        // The closed shape's λ_1 is skipped against either; what remains is equal.
        assert_eq!(distance(Signature::Log, &closed, None, &open, None), 0.0);
        assert_eq!(
            distance(Signature::Relative, &closed, None, &open, None),
            0.0
        );
        let (s, z) = signature(Signature::Log, &closed, None);
        assert!(s[0].is_nan() && z == 1 && s[1] == 2f64.ln());
        // Linear signatures keep the zero: closed vs open differ by λ_1 of the open one.
        assert!((distance(Signature::Raw, &closed, None, &open, None) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn unusable_queries_are_refused() {
        let mut out = [0.0; 2];
        let t = |s: Signature, l: &[f64], a, out: &mut [f64]| s.transform(l, a, out);
        assert_eq!(
            t(Signature::Area, &[1.0, 2.0], None, &mut out),
            Err(SignatureError::NeedsArea)
        );
        assert_eq!(
            t(Signature::Area, &[1.0, 2.0], Some(-1.0), &mut out),
            Err(SignatureError::BadArea(-1.0))
        );
        assert!(matches!(
            t(Signature::Raw, &[1.0, f64::NAN], None, &mut out),
            Err(SignatureError::NonFinite { index: 2, .. })
        ));
        assert_eq!(
            t(Signature::Log, &[0.0, 0.0], None, &mut out),
            Err(SignatureError::AllZero)
        );
        assert_eq!(Signature::from_name("log"), Some(Signature::Log));
        assert_eq!(Signature::from_name("relative"), Some(Signature::Relative));
        assert_eq!(
            t(Signature::Relative, &[0.0, 0.0], None, &mut out),
            Err(SignatureError::AllZero)
        );
        assert_eq!(Signature::from_name("euclid"), None);
    }
}
