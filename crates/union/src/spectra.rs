//! A spectrum as the union model sees it: eigenvalues, the recipe that made them, and where they
//! came from (a shape, or a union of two spectra by a named model).

use spectrum::Recipe;

use crate::model::ModelInfo;
use crate::uncertainty::Interval;

/// k eigenvalues, ascending, in (shape units)⁻², traced: with their recipe and provenance (a shape, or
/// the union of two traced spectra by a named model) and, when predicted, their interval. Made from a
/// computed [`spectrum::Spectrum`] with [`TracedSpectrum::from_computed`], from numbers with
/// [`TracedSpectrum::new`], or returned by [`crate::UnionModel::union`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TracedSpectrum {
    pub eigenvalues: Vec<f64>,
    pub recipe: Recipe,
    pub provenance: Provenance,
    /// A predicted spectrum's 90 % interval, when the model has a spread head.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval: Option<Interval>,
}

/// Where a spectrum came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Provenance {
    /// A shape's own spectrum: `label` is usually its path; the sizes when known.
    Shape {
        label: String,
        #[serde(skip_serializing_if = "Option::is_none")]
        vertices: Option<usize>,
        #[serde(skip_serializing_if = "Option::is_none")]
        faces: Option<usize>,
        /// Surface area, shape units².
        #[serde(skip_serializing_if = "Option::is_none")]
        area: Option<f64>,
    },
    /// U(`inputs[0]`, `inputs[1]`) by `model`.
    Union {
        model: Box<ModelInfo>,
        inputs: Box<[Provenance; 2]>,
    },
}

impl Provenance {
    /// A short name: a shape's label, or `U(a, b)` for a union.
    pub fn label(&self) -> String {
        match self {
            Provenance::Shape { label, .. } => label.clone(),
            Provenance::Union { inputs, .. } => {
                format!("U({}, {})", inputs[0].label(), inputs[1].label())
            }
        }
    }
}

impl TracedSpectrum {
    /// Eigenvalues from anywhere (a file, a database), labelled for messages and provenance.
    pub fn new(eigenvalues: Vec<f64>, recipe: Recipe, label: impl Into<String>) -> Self {
        TracedSpectrum {
            eigenvalues,
            recipe,
            provenance: Provenance::Shape {
                label: label.into(),
                vertices: None,
                faces: None,
                area: None,
            },
            interval: None,
        }
    }

    /// A spectrum computed by the spectrum crate, keeping its sizes and area.
    pub fn from_computed(computed: &spectrum::Spectrum, label: impl Into<String>) -> Self {
        TracedSpectrum {
            eigenvalues: computed.eigenvalues.clone(),
            recipe: computed.recipe,
            provenance: Provenance::Shape {
                label: label.into(),
                vertices: Some(computed.vertices),
                faces: Some(computed.faces),
                area: Some(computed.area),
            },
            interval: None,
        }
    }

    /// This spectrum cut to its first `want.k` eigenvalues, when it holds more and was solved with
    /// `want`'s boundary condition and mass: the k smallest eigenvalues of S φ = λ M φ do not
    /// depend on how many more were asked for (a k = 50 index row's first 20 are its k = 20
    /// spectrum), so a model of k = 20 takes them. `None` when it is not longer or the operator
    /// differs (the recipe check then names the difference).
    pub fn leading(&self, want: &Recipe) -> Option<TracedSpectrum> {
        let longer = self.recipe.k > want.k && self.eigenvalues.len() > want.k;
        let same_operator = self.recipe.bc == want.bc && self.recipe.mass == want.mass;
        (longer && same_operator).then(|| TracedSpectrum {
            eigenvalues: self.eigenvalues[..want.k].to_vec(),
            recipe: Recipe {
                k: want.k,
                ..self.recipe
            },
            provenance: self.provenance.clone(),
            interval: self.interval.as_ref().map(|x| Interval {
                log_half_width: x.log_half_width.iter().take(want.k).copied().collect(),
                ..x.clone()
            }),
        })
    }

    /// The model that predicted this spectrum (behind a gate, the one the gate chose); `None`
    /// for a shape's own spectrum.
    pub fn model(&self) -> Option<&ModelInfo> {
        match &self.provenance {
            Provenance::Union { model, .. } => Some(model),
            Provenance::Shape { .. } => None,
        }
    }

    /// The provenance's short name.
    pub fn label(&self) -> String {
        self.provenance.label()
    }

    /// The surface area implied by the spectrum through Weyl's law λ_n ≈ 4πn / A: the
    /// least-squares slope c of λ_n against n through the origin, A = 4π / c = 4π Σn² / Σ nλ_n
    /// (shape units²). Dirichlet spectra lie above the Weyl line (boundary term ∝ √n), so this
    /// underestimates the area of a part with a long boundary; it orders parts, it does not
    /// measure them. `None` for an empty or all-zero spectrum.
    pub fn weyl_area(&self) -> Option<f64> {
        weyl_area(&self.eigenvalues)
    }
}

/// [`TracedSpectrum::weyl_area`] of ascending eigenvalues λ1..λk.
pub fn weyl_area(eigenvalues: &[f64]) -> Option<f64> {
    let (mut nn, mut nl) = (0.0, 0.0);
    for (i, &l) in eigenvalues.iter().enumerate() {
        let n = (i + 1) as f64;
        nn += n * n;
        nl += n * l;
    }
    (nl > 0.0 && nl.is_finite()).then(|| 4.0 * std::f64::consts::PI * nn / nl)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_longer_spectrum_of_the_same_operator_gives_its_first_k() {
        let long = TracedSpectrum::new(
            (1..=30).map(f64::from).collect(),
            Recipe {
                k: 30,
                ..Recipe::default()
            },
            "a.json",
        );
        let short = long.leading(&Recipe::default()).unwrap();
        assert_eq!(
            short.eigenvalues,
            (1..=20).map(f64::from).collect::<Vec<_>>()
        );
        assert_eq!(short.recipe, Recipe::default());
        assert_eq!(short.label(), "a.json");
        let neumann = Recipe {
            bc: spectrum::BoundaryCondition::Neumann,
            ..Recipe::default()
        };
        assert!(long.leading(&neumann).is_none(), "another operator");
        assert!(short.leading(&Recipe::default()).is_none(), "not longer");
    }

    #[test]
    fn weyl_area_inverts_weyls_law() {
        let area = 3.0;
        let l: Vec<f64> = (1..=20)
            .map(|n| 4.0 * std::f64::consts::PI * n as f64 / area)
            .collect();
        let s = TracedSpectrum::new(l, Recipe::default(), "weyl");
        assert!((s.weyl_area().unwrap() - area).abs() < 1e-12);
        assert_eq!(
            TracedSpectrum::new(vec![0.0; 20], Recipe::default(), "zero").weyl_area(),
            None
        );
    }
}
