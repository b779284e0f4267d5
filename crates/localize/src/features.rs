//! The model's input features from a spectrum (`python_train/specunion_train/localize.py::features`).
//!
//! For eigenvalues λ_1 ≤ … ≤ λ_k: f_i = ln(λ_i / λ_k + 10⁻⁴) for i < k (the spectrum's shape, free of
//! scale; the λ_1 = 0 of a closed union becomes ln 10⁻⁴) and, for a model trained with the scale
//! feature, f_k = ln λ_k in 1/m² (by Weyl's law λ_k ≈ 4πk / area: −ln of the area up to a constant,
//! which ties the model to metres and to bodies of the training size). The shipped model is
//! scale-free: a scan in millimetres, or of a smaller body, gets the same features as in metres.
//! Computed in f64, returned as f32.

use crate::error::LocalizeError;

/// Added to every ratio λ_i / λ_k so that a zero eigenvalue has a finite logarithm.
pub const RATIO_FLOOR: f64 = 1e-4;

/// The k − 1 shape features of a k-eigenvalue spectrum, then ln λ_k when `scale`; refuses
/// non-finite, negative (beyond rounding) or descending eigenvalues and an all-zero spectrum.
pub fn features(eigenvalues: &[f64], scale: bool, label: &str) -> Result<Vec<f32>, LocalizeError> {
    let bad = |index: usize, value: f64| LocalizeError::BadEigenvalue {
        label: label.to_string(),
        index: index + 1,
        value,
    };
    let mut previous = f64::NEG_INFINITY;
    for (i, &l) in eigenvalues.iter().enumerate() {
        // A zero mode of a closed mesh can come out as −1e-12; anything clearly negative is refused.
        if !l.is_finite() || l < -1e-9 || l < previous - 1e-9 * previous.abs().max(1.0) {
            return Err(bad(i, l));
        }
        previous = l;
    }
    let top = *eigenvalues.last().ok_or_else(|| LocalizeError::Length {
        label: label.to_string(),
        expected: 1,
        found: 0,
    })?;
    if top <= 1e-12 {
        return Err(LocalizeError::Degenerate {
            label: label.to_string(),
            value: top,
        });
    }
    let k = eigenvalues.len();
    let mut out: Vec<f32> = eigenvalues[..k - 1]
        .iter()
        .map(|&l| (l.max(0.0) / top + RATIO_FLOOR).ln() as f32)
        .collect();
    if scale {
        out.push(top.ln() as f32);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_moves_only_the_last_feature() {
        let lam: Vec<f64> = (0..20).map(|i| 0.5 + i as f64).collect();
        let scaled: Vec<f64> = lam.iter().map(|l| 4.0 * l).collect();
        let (a, b) = (
            features(&lam, true, "a").unwrap(),
            features(&scaled, true, "b").unwrap(),
        );
        for i in 0..19 {
            assert!((a[i] - b[i]).abs() < 1e-6);
        }
        assert!((b[19] - a[19] - 4f32.ln()).abs() < 1e-5);
        assert_eq!(features(&scaled, false, "c").unwrap(), a[..19].to_vec());
    }

    #[test]
    fn refuses_bad_spectra() {
        assert!(features(&[1.0, f64::NAN, 3.0], false, "x").is_err());
        assert!(features(&[2.0, 1.0], false, "x").is_err());
        assert!(features(&[-1.0, 1.0], false, "x").is_err());
        assert!(features(&[0.0, 0.0], false, "x").is_err());
        assert!(features(&[-1e-13, 1.0], false, "x").is_ok());
    }
}
