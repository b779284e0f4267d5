//! How a union's eigenvalues are predicted: by the union model (the paper's method), through the
//! template body (localize each part on it, cut the union of their regions out, scale that
//! region's spectrum to the parts' size), or their hybrid (where the model's union is closed, the
//! whole body, the geometric mean of it and the whole template; the template elsewhere).
//! Accuracy of each: python_train/RESULTS_template.md.

use anyhow::Result;
use serde::Serialize;

use crate::models::Route;

#[derive(Clone, Copy, PartialEq, Eq, Debug, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Model,
    Template,
    Hybrid,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Model => "model",
            Method::Template => "template",
            Method::Hybrid => "hybrid",
        }
    }

    /// Why `route` does not go with this method, if it does not: `template` uses no union model for
    /// the union's eigenvalues, `hybrid` the general model alone ([`Method::model_for`]).
    pub fn refuses(self, route: Option<Route>) -> Option<String> {
        match (self, route) {
            (Method::Template, Some(route)) => Some(format!(
                "--method template does not use the union model, so --route {} has no effect; \
                 drop --route, or use --method model",
                route.name()
            )),
            (Method::Hybrid, Some(route)) if route != Route::General => Some(format!(
                "--method hybrid blends the general model's union (as measured in its report), \
                 not --route {}'s; drop --route, or use --method model",
                route.name()
            )),
            _ => None,
        }
    }

    /// The union model this method takes: `model` for the model route; its general model alone
    /// for the template and hybrid routes (their report, RESULTS_template.md, measured them on it).
    pub fn model_for(self, model: union::UnionModel) -> union::UnionModel {
        match self {
            Method::Model => model,
            Method::Template | Method::Hybrid => model.general(),
        }
    }

    /// The embedded localization model when this method needs it, checked against the union
    /// model's recipe.
    pub fn template(
        self,
        model: &union::UnionModel,
    ) -> Result<Option<localize::LocalizationModel>> {
        if self == Method::Model {
            return Ok(None);
        }
        let t = localize::LocalizationModel::embedded()?;
        let (want, have) = (model.contract().recipe, t.info().recipe);
        anyhow::ensure!(
            want.k == have.k && want.bc == have.bc && want.mass == have.mass,
            "--method {}: the localization model's recipe (k = {}, {}, {}) is not the union \
             model's (k = {}, {}, {})",
            self.name(),
            have.k,
            have.bc.name(),
            have.mass.name(),
            want.k,
            want.bc.name(),
            want.mass.name()
        );
        Ok(Some(t))
    }
}

/// The union's eigenvalues by `method`, given the model's union `model_union` of `parts` and the
/// template (loaded by [`Method::template`] for `template` and `hybrid`), and the method that
/// gave them (`hybrid` gives `template` where the model's union is open).
pub fn predict(
    method: Method,
    template: Option<&localize::LocalizationModel>,
    parts: &[&union::TracedSpectrum],
    model_union: Vec<f64>,
) -> Result<(Vec<f64>, Method)> {
    if method == Method::Model {
        return Ok((model_union, Method::Model));
    }
    let Some(template) = template else {
        anyhow::bail!(
            "--method {}: the template model is not loaded (Method::template)",
            method.name()
        );
    };
    let placed = parts
        .iter()
        .map(|p| localize::place_part(template, &p.eigenvalues, &p.label()))
        .collect::<Result<Vec<_>, _>>()?;
    let placed: Vec<&localize::PlacedPart> = placed.iter().collect();
    Ok(through_template(method, template, &placed, model_union)?)
}

/// `template` or `hybrid` from the parts placed on the template: the union of their regions, or
/// (`hybrid`, where the model's union is closed) the blend of the model's union with the whole
/// template.
pub fn through_template(
    method: Method,
    template: &localize::LocalizationModel,
    placed: &[&localize::PlacedPart],
    model_union: Vec<f64>,
) -> Result<(Vec<f64>, Method), localize::LocalizeError> {
    // The hybrid rule: where the model's union is closed (the whole body, which the template route
    // cannot match) blend it with the whole template; elsewhere the template's.
    if method == Method::Hybrid && union::looks_closed(&model_union) {
        let whole = localize::whole_of_placed(template, placed)?;
        return Ok((
            localize::blend_closed(&model_union, &whole.eigenvalues),
            Method::Hybrid,
        ));
    }
    let union = localize::union_of_placed(template, placed)?;
    Ok((union.eigenvalues, Method::Template))
}

/// `u`'s interval where the reported eigenvalues are the model's own (`method` model): the
/// template and hybrid routes change them, and no interval was calibrated for that.
pub fn interval_of(u: &union::TracedSpectrum, method: Method) -> Option<&union::Interval> {
    (method == Method::Model)
        .then_some(u.interval.as_ref())
        .flatten()
}

/// The model that gave `u` (behind a gate, the one it chose), or `model` itself for a spectrum
/// no model made.
pub fn model_of<'a>(
    u: &'a union::TracedSpectrum,
    model: &'a union::UnionModel,
) -> &'a union::ModelInfo {
    u.model().unwrap_or(model.info())
}
