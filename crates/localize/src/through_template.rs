//! The spectrum of a union through the template, an alternative to the union model for unions it
//! never saw: localize every part ([`LocalizationModel::localize`]), take the union of their regions
//! on the template ([`crate::combine::parts`]: each mirrored to overlap the ones before, pointwise
//! maximum), cut that region (faces whose three vertices average ≥ 0.5) out of the template and
//! compute its spectrum with the model's recipe, then bring it to the parts' size by one factor:
//!
//! `s = exp(mean over parts p and eigenvalues i of ln(λ_p,i / λ_T(region_p),i))`, `λ(∪) ≈ s · λ_T(∪)`.
//!
//! Only the parts' spectra go in (no correspondence, no alignment). The route is meant for unions
//! of parts the localizer can place; it is weak on closed unions (the whole body), because a
//! closed surface is matched only by a region complete to the last face: one uncovered face opens
//! a Dirichlet boundary and shifts every eigenvalue by one index. So `hybrid`
//! (`pipeline::method`) keeps the union model where its answer is closed (λ1 < 0.1 λ2, the union
//! model's gate rule) and there takes the geometric mean, eigenvalue by eigenvalue, of that answer
//! and the whole template's spectrum scaled by s ([`whole_of_placed`], [`blend_closed`]): two
//! estimates of the whole body whose errors are partly independent (measured:
//! `python_train/RESULTS_history.md`); everywhere else it takes the
//! template route. Mean relative errors of `model`, `template`, `hybrid` and the true-mask
//! `oracle` on the union report's test rows, with the rows the closed/open rule was chosen on and
//! those held out from that choice: `python_train/RESULTS_template.md` (the same route in Python,
//! `python_train/specunion_train/template_union.py`).

use spectrum::{compute_spectrum, EigenOptions, Mesh};

use crate::error::LocalizeError;
use crate::model::LocalizationModel;

/// A union spectrum through the template.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TemplateUnion {
    pub eigenvalues: Vec<f64>,
    /// The size factor s (dimensionless: the parts' eigenvalues over the template regions').
    pub scale: f64,
    /// Area fraction of the template the union region covers.
    pub covered_area_fraction: f64,
}

/// One part placed on the template: its mask and ln of its size factor (the mean over eigenvalues
/// of ln(λ_part / λ_template(region))). A part in many unions is placed once.
#[derive(Debug, Clone)]
pub struct PlacedPart {
    pub probabilities: Vec<f32>,
    pub log_scale: f64,
}

/// Places a part (a spectrum with the model's recipe; `label` names it in errors).
pub fn place_part(
    model: &LocalizationModel,
    eigenvalues: &[f64],
    label: &str,
) -> Result<PlacedPart, LocalizeError> {
    let probabilities = model.localize(eigenvalues, label)?.probabilities;
    let region = region_spectrum(model, &probabilities, label)?;
    Ok(PlacedPart {
        log_scale: mean_log_ratio(eigenvalues, &region),
        probabilities,
    })
}

/// The union of placed parts: their regions' union (in the given order), its spectrum, the mean
/// size factor.
pub fn union_of_placed(
    model: &LocalizationModel,
    parts: &[&PlacedPart],
) -> Result<TemplateUnion, LocalizeError> {
    let masks: Vec<Vec<f32>> = parts.iter().map(|p| p.probabilities.clone()).collect();
    let union_mask = crate::combine::parts(model.template(), &masks);
    let scale = size_factor(parts);
    let region = region_spectrum(model, &union_mask, "the union")?;
    Ok(TemplateUnion {
        eigenvalues: region.iter().map(|l| scale * l).collect(),
        scale,
        covered_area_fraction: model.template().covered_fraction(&union_mask),
    })
}

/// The whole template at the placed parts' size: `s · λ_T(template)` (the template's spectrum
/// computed once per model).
pub fn whole_of_placed(
    model: &LocalizationModel,
    parts: &[&PlacedPart],
) -> Result<TemplateUnion, LocalizeError> {
    let whole = match model.whole_spectrum.get() {
        Some(w) => w,
        None => {
            let all = vec![1.0f32; model.template().vertices.len()];
            let w = region_spectrum(model, &all, "the whole template")?;
            model.whole_spectrum.get_or_init(|| w)
        }
    };
    let scale = size_factor(parts);
    Ok(TemplateUnion {
        eigenvalues: whole.iter().map(|l| scale * l).collect(),
        scale,
        covered_area_fraction: 1.0,
    })
}

/// Hybrid's answer for a union the model predicts closed: `√(λ_model,i · λ_whole,i)` for each i
/// (negative values, a model's error around λ1 = 0, count as 0).
pub fn blend_closed(model_union: &[f64], whole: &[f64]) -> Vec<f64> {
    model_union
        .iter()
        .zip(whole)
        .map(|(m, w)| (m.max(0.0) * w.max(0.0)).sqrt())
        .collect()
}

/// `s`: the geometric mean of the parts' size factors.
fn size_factor(parts: &[&PlacedPart]) -> f64 {
    (parts.iter().map(|p| p.log_scale).sum::<f64>() / parts.len() as f64).exp()
}

/// The union of `parts` (spectra with the model's recipe; `labels` name them in errors).
pub fn union_through_template(
    model: &LocalizationModel,
    parts: &[&[f64]],
    labels: &[&str],
) -> Result<TemplateUnion, LocalizeError> {
    let placed = parts
        .iter()
        .zip(labels)
        .map(|(p, l)| place_part(model, p, l))
        .collect::<Result<Vec<_>, LocalizeError>>()?;
    union_of_placed(model, &placed.iter().collect::<Vec<_>>())
}

/// Mean over eigenvalues above 1e-6 in both of ln(λ / λ_ref) (0 when there are none).
fn mean_log_ratio(lam: &[f64], reference: &[f64]) -> f64 {
    let (sum, count) = lam
        .iter()
        .zip(reference)
        .filter(|(a, b)| **a > 1e-6 && **b > 1e-6)
        .fold((0.0, 0usize), |(s, c), (a, b)| (s + (a / b).ln(), c + 1));
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// The spectrum (the model's recipe) of the template's faces whose vertices' probabilities
/// average at least 0.5.
fn region_spectrum(
    model: &LocalizationModel,
    probabilities: &[f32],
    label: &str,
) -> Result<Vec<f64>, LocalizeError> {
    let template = model.template();
    let triangles: Vec<[usize; 3]> = template
        .faces
        .iter()
        .filter(|f| f.iter().map(|&v| probabilities[v as usize]).sum::<f32>() / 3.0 >= 0.5)
        .map(|f| f.map(|v| v as usize))
        .collect();
    let region = |reason: String| LocalizeError::Region {
        label: label.to_string(),
        reason,
    };
    if triangles.is_empty() {
        return Err(region("its region on the template is empty".into()));
    }
    let positions = template.vertices.iter().map(|p| p.map(f64::from)).collect();
    let mesh = Mesh::from_triangles(positions, &triangles).map_err(|e| region(e.to_string()))?;
    let recipe = &model.info().recipe;
    let (spectrum, _) = compute_spectrum(&mesh, recipe, &EigenOptions::default(), false)
        .map_err(|e| region(e.to_string()))?;
    if spectrum.eigenvalues.len() < recipe.k {
        return Err(region(format!(
            "its region has only {} eigenvalues",
            spectrum.eigenvalues.len()
        )));
    }
    Ok(spectrum.eigenvalues)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_log_ratio_recovers_a_uniform_scale_and_skips_zeros() {
        let reference = [0.0, 2.0, 5.0, 9.0];
        let lam: Vec<f64> = reference.iter().map(|l| 0.25 * l).collect();
        assert!((mean_log_ratio(&lam, &reference) - 0.25f64.ln()).abs() < 1e-14);
        assert_eq!(mean_log_ratio(&[0.0], &[0.0]), 0.0);
    }

    #[test]
    fn the_blend_is_the_geometric_mean_and_clamps_a_negative_model_value() {
        let got = blend_closed(&[-1e-3, 2.0, 3.0], &[0.0, 8.0, 12.0]);
        assert_eq!(got, vec![0.0, 4.0, 6.0]);
    }
}
