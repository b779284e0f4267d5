//! How sure a union is: a calibrated interval on every predicted eigenvalue, and a novelty score.
//!
//! A union of two spectra is ambiguous (the spectra do not say how the parts meet), so a model
//! file may carry a *spread head* beside its network: a small MLP of the union's form, on the
//! same scale-free features plus the union's own, whose output `log_sd` is ln σᵢ of the residual
//! ln(λᵢ / λ̂ᵢ) (trained by the Gaussian negative log-likelihood on pairs no central model saw:
//! `python_train/specunion_train/uncertainty.py`). Split-conformal calibration on held-out
//! identities fixes q, per kind of input (meshes, point clouds), so that
//!
//!   λᵢ ∈ [λ̂ᵢ·exp(−hᵢ), λ̂ᵢ·exp(+hᵢ)],  hᵢ = q·σᵢ,
//!
//! holds for 90 % of held-out eigenvalues (metadata `spread_q`, `spread_coverage`). The interval
//! is multiplicative, so it scales with the eigenvalues (the head's features are dimensionless)
//! and is the same for (A, B) and (B, A) (the head adds both orders, as the union does). The
//! log-sd it implies is hᵢ / 1.645.
//!
//! **Chains**: a fold whose inputs carry intervals adds their half-widths to its own in quadrature,
//! index by index, hᵢ = √(h_own,ᵢ² + h_A,ᵢ² + h_B,ᵢ²): of the rules measured (the last fold's own
//! only, this, sampling the input), it is deterministic, costs nothing, and covers more of the
//! chains than the last fold's own alone (coverage per rule: `python_train/RESULTS_uncertainty.md`,
//! *Chains*).
//!
//! **Novelty**: a result's *spread* is the mean of hᵢ over λ2..λk (a closed union's λ1 is its zero
//! mode, whose ratio says nothing); its *novelty* is that over the model's `novelty_reference`,
//! the 99th percentile of the spread on held-out bodies of training identities. Above 1 the pair
//! looks like nothing the model was trained on, and the binary warns.
//!
//! What it can and cannot do is measured in `python_train/RESULTS_uncertainty.md`: the intervals'
//! coverage on every row of the union reports, how well the spread ranks the error, and why no
//! score on the two spectra can flag most of the badly wrong unions (the errors come from how the
//! parts meet, which the spectra do not show).

use std::collections::BTreeMap;

use crate::contract::{entry, invalid, ContractError};

/// The standard normal's 95th percentile: a 90 % interval's half-width in standard deviations.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// The largest log half-width an interval is given: a factor of e²⁰ ≈ 5·10⁸ either way, which
/// says the eigenvalue is unknown (far outside the training world the head's σ grows without
/// bound; this keeps the bounds finite numbers).
pub const MAX_LOG_HALF_WIDTH: f64 = 20.0;

/// The coverage the binary's intervals are calibrated for (metadata `spread_coverage`).
pub const COVERAGE: f64 = 0.9;

/// A spread head's calibration, from the model file's metadata.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// q for pairs of mesh spectra: hᵢ = q·σᵢ.
    pub q_meshes: f64,
    /// q where a part was a point cloud (its spectrum the point-cloud Laplacian's).
    pub q_clouds: f64,
    /// The share of held-out eigenvalues the intervals were calibrated to cover.
    pub coverage: f64,
    /// The spread (mean hᵢ over λ2..λk) at the 99th percentile of held-out bodies of training
    /// identities; a result's novelty is its spread over this.
    pub novelty_reference: f64,
}

impl Calibration {
    /// The calibration in `metadata` (`spread_q`, `spread_coverage`, `novelty_reference`), None for
    /// a file without a spread head (no `spread_config`).
    pub fn from_metadata(
        metadata: &BTreeMap<String, String>,
    ) -> Result<Option<Self>, ContractError> {
        if !metadata.contains_key("spread_config") {
            return Ok(None);
        }
        let get = |key: &'static str| entry(metadata, key);
        let positive = |key: &'static str, value: &str| {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| invalid(key, value, "a positive number"))
        };
        #[derive(serde::Deserialize)]
        struct Q {
            meshes: f64,
            clouds: f64,
        }
        let q_text = get("spread_q")?;
        let q: Q = serde_json::from_str(q_text).map_err(|_| {
            invalid(
                "spread_q",
                q_text,
                "JSON {\"meshes\": q, \"clouds\": q}, q > 0",
            )
        })?;
        if !(q.meshes.is_finite() && q.meshes > 0.0 && q.clouds.is_finite() && q.clouds > 0.0) {
            return Err(invalid(
                "spread_q",
                q_text,
                "JSON {\"meshes\": q, \"clouds\": q}, q > 0",
            ));
        }
        let coverage_text = get("spread_coverage")?;
        let coverage = positive("spread_coverage", coverage_text)?;
        if (coverage - COVERAGE).abs() > 1e-12 {
            return Err(invalid(
                "spread_coverage",
                coverage_text,
                "0.9 (90 % intervals)",
            ));
        }
        Ok(Some(Calibration {
            q_meshes: q.meshes,
            q_clouds: q.clouds,
            coverage,
            novelty_reference: positive("novelty_reference", get("novelty_reference")?)?,
        }))
    }

    /// hᵢ = q·σᵢ from the head's ln σᵢ, q by the kind of input, at most
    /// [`MAX_LOG_HALF_WIDTH`].
    pub fn half_widths(&self, log_sd: &[f32], clouds: bool) -> Vec<f64> {
        let q = if clouds { self.q_clouds } else { self.q_meshes };
        log_sd
            .iter()
            .map(|&l| (q * f64::from(l).exp()).min(MAX_LOG_HALF_WIDTH))
            .collect()
    }
}

/// A result's 90 % interval: λᵢ ∈ [λ̂ᵢ·exp(−hᵢ), λ̂ᵢ·exp(+hᵢ)].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Interval {
    /// hᵢ, the log half-width per eigenvalue.
    pub log_half_width: Vec<f64>,
    /// The share of true eigenvalues such intervals covered on held-out identities (0.9).
    pub coverage: f64,
    /// The spread over the model's novelty reference: above 1 the inputs look like nothing the
    /// model was trained on.
    pub novelty: f64,
}

impl Interval {
    /// The interval of hᵢ = `own` widened by the inputs' intervals (in quadrature, index by index),
    /// its novelty against `calibration`.
    pub fn new(own: Vec<f64>, inputs: [Option<&Interval>; 2], calibration: &Calibration) -> Self {
        let log_half_width: Vec<f64> = own
            .iter()
            .enumerate()
            .map(|(i, &h)| {
                let carried: f64 = inputs
                    .iter()
                    .flatten()
                    .map(|x| x.log_half_width.get(i).copied().unwrap_or(0.0).powi(2))
                    .sum();
                (h * h + carried).sqrt()
            })
            .collect();
        let novelty = spread(&log_half_width) / calibration.novelty_reference;
        Interval {
            log_half_width,
            coverage: calibration.coverage,
            novelty,
        }
    }

    /// λ̂ᵢ·exp(−hᵢ).
    pub fn lower(&self, central: &[f64]) -> Vec<f64> {
        central
            .iter()
            .zip(&self.log_half_width)
            .map(|(&v, &h)| v * (-h).exp())
            .collect()
    }

    /// λ̂ᵢ·exp(+hᵢ).
    pub fn upper(&self, central: &[f64]) -> Vec<f64> {
        central
            .iter()
            .zip(&self.log_half_width)
            .map(|(&v, &h)| v * h.exp())
            .collect()
    }

    /// The log-sd the interval implies, hᵢ / 1.645 (a Gaussian on ln λᵢ).
    pub fn log_sd(&self) -> Vec<f64> {
        self.log_half_width.iter().map(|h| h / Z90).collect()
    }

    /// The one-number spread: mean hᵢ over λ2..λk.
    pub fn spread(&self) -> f64 {
        spread(&self.log_half_width)
    }

    /// Whether the result is beyond the training world (novelty above 1).
    pub fn beyond_training(&self) -> bool {
        self.novelty > 1.0
    }
}

/// An interval as a result's JSON carries it (beside `eigenvalues`, the central values).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IntervalRecord {
    /// λ̂ᵢ·exp(−hᵢ), per eigenvalue.
    pub lower: Vec<f64>,
    /// λ̂ᵢ·exp(+hᵢ), per eigenvalue.
    pub upper: Vec<f64>,
    /// The log-sd the interval implies, hᵢ / 1.645.
    pub log_sd: Vec<f64>,
    /// The interval's calibrated coverage (0.9).
    pub coverage: f64,
    /// Mean hᵢ over λ2..λk.
    pub spread: f64,
    /// The spread over the model's training-world 99th percentile; above 1: warned.
    pub novelty: f64,
}

impl Interval {
    /// The record of this interval around `central`.
    pub fn record(&self, central: &[f64]) -> IntervalRecord {
        IntervalRecord {
            lower: self.lower(central),
            upper: self.upper(central),
            log_sd: self.log_sd(),
            coverage: self.coverage,
            spread: self.spread(),
            novelty: self.novelty,
        }
    }

    /// The warning for a result called `label` whose novelty is above 1, None otherwise.
    pub fn warning(&self, label: &str) -> Option<String> {
        self.beyond_training().then(|| {
            format!(
                "{label}: its spread is {:.2}× the largest the model gives 99 % of the pairs of \
                 its training world: the parts look like nothing it was trained on, and its \
                 interval was calibrated on parts that did",
                self.novelty
            )
        })
    }
}

/// The mean of `h` over λ2..λk (all of it for k = 1).
pub fn spread(h: &[f64]) -> f64 {
    let tail = if h.len() > 1 { &h[1..] } else { h };
    tail.iter().sum::<f64>() / tail.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calibration() -> Calibration {
        Calibration {
            q_meshes: 1.5,
            q_clouds: 2.0,
            coverage: COVERAGE,
            novelty_reference: 0.5,
        }
    }

    #[test]
    fn an_interval_is_multiplicative_and_inputs_widen_it_in_quadrature() {
        let c = calibration();
        let own = c.half_widths(&[0.1f32.ln(), 0.2f32.ln()], false);
        assert!((own[0] - 0.15).abs() < 1e-7 && (own[1] - 0.3).abs() < 1e-7);
        let alone = Interval::new(own.clone(), [None, None], &c);
        let central = [2.0, 4.0];
        let (lo, hi) = (alone.lower(&central), alone.upper(&central));
        assert!(
            (lo[1] * hi[1] - 16.0).abs() < 1e-12,
            "geometric mean is the centre"
        );
        assert!(
            (alone.spread() - own[1]).abs() < 1e-15,
            "λ1 is left out of the spread"
        );
        assert!((alone.novelty - own[1] / 0.5).abs() < 1e-12);
        let folded = Interval::new(own.clone(), [Some(&alone), Some(&alone)], &c);
        for (f, h) in folded.log_half_width.iter().zip(&own) {
            assert!((f - h * 3f64.sqrt()).abs() < 1e-12);
        }
        assert!(folded.novelty > alone.novelty);
        assert!(
            (c.half_widths(&[0.0], true)[0] - 2.0).abs() < 1e-15,
            "clouds take their own q"
        );
    }

    #[test]
    fn calibration_metadata_is_read_and_checked() {
        let mut m = BTreeMap::new();
        assert_eq!(Calibration::from_metadata(&m).unwrap(), None);
        m.insert("spread_config".to_owned(), "{}".to_owned());
        assert_eq!(
            Calibration::from_metadata(&m).unwrap_err(),
            ContractError::Missing("spread_q")
        );
        m.insert(
            "spread_q".to_owned(),
            r#"{"meshes": 1.5, "clouds": 2.0}"#.to_owned(),
        );
        m.insert("spread_coverage".to_owned(), "0.9".to_owned());
        m.insert("novelty_reference".to_owned(), "0.5".to_owned());
        assert_eq!(Calibration::from_metadata(&m).unwrap(), Some(calibration()));
        m.insert("spread_coverage".to_owned(), "0.8".to_owned());
        assert!(matches!(
            Calibration::from_metadata(&m),
            Err(ContractError::Invalid {
                key: "spread_coverage",
                ..
            })
        ));
        m.insert("spread_coverage".to_owned(), "0.9".to_owned());
        m.insert(
            "spread_q".to_owned(),
            r#"{"meshes": -1, "clouds": 2.0}"#.to_owned(),
        );
        assert!(matches!(
            Calibration::from_metadata(&m),
            Err(ContractError::Invalid {
                key: "spread_q",
                ..
            })
        ));
    }
}
