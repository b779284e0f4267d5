//! Which union model answers: a file or the embedded one, alone or behind the gate, or the
//! whole-body (completion) model alone.

use std::path::{Path, PathBuf};

use anyhow::Result;

/// Which model predicts each union.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Route {
    /// The general model, and where its union is closed (λ1 < [`union::CLOSED_RATIO`] λ2: the
    /// parts cover a whole body) the whole-body model.
    Gate,
    /// The general model for every union.
    General,
    /// The whole-body model for every pair: the embedded one is a completion model (it predicts
    /// the complete body the parts came from).
    WholeBody,
}

impl Route {
    /// The flag's value.
    pub fn name(self) -> &'static str {
        match self {
            Route::Gate => "gate",
            Route::General => "general",
            Route::WholeBody => "whole-body",
        }
    }
}

/// The models asked for: a union model file (None: the embedded one), the route (None: the
/// command's default, or `general` for a file given without a whole-body model), a whole-body
/// model file (None: the embedded one), and what runs them.
#[derive(Debug, Clone, Default)]
pub struct ModelChoice {
    pub model: Option<PathBuf>,
    pub route: Option<Route>,
    pub whole_body_model: Option<PathBuf>,
    pub engine: union::Engine,
}

impl ModelChoice {
    /// The route taken when the command's default is `default_route`.
    pub fn route_or(&self, default_route: Route) -> Route {
        self.route
            .unwrap_or(if self.model.is_some() && self.whole_body_model.is_none() {
                Route::General
            } else {
                default_route
            })
    }
}

/// The union model `choice` asks for, by its route (default `default_route`).
pub fn model(choice: &ModelChoice, default_route: Route) -> Result<union::UnionModel> {
    let engine = choice.engine;
    let whole_body = || -> Result<union::UnionModel> {
        Ok(match &choice.whole_body_model {
            Some(p) => union::UnionModel::from_file_with(p, engine)?,
            None => union::UnionModel::embedded_whole_body_with(engine)?,
        })
    };
    Ok(match choice.route_or(default_route) {
        Route::General => union_model(choice.model.as_deref(), engine)?,
        Route::Gate => {
            union_model(choice.model.as_deref(), engine)?.with_whole_body(whole_body()?)?
        }
        Route::WholeBody => {
            let w = whole_body()?;
            anyhow::ensure!(
                w.contract().unions == union::Unions::WholeBody,
                "--route whole-body: {} is not a whole-body model (metadata_props `unions`)",
                w.info().source
            );
            w
        }
    })
}

/// The completion model for a query of several parts (several paths, or one JSON file of several
/// spectra): `choice`'s, by default the whole-body route, as `retrieve` and `reconstruct` fold
/// them; None for one shape.
pub fn completion_model(
    inputs: &[PathBuf],
    choice: &ModelChoice,
) -> Result<Option<union::UnionModel>> {
    crate::parts::several(inputs)
        .then(|| model(choice, Route::WholeBody))
        .transpose()
}

/// The union model in `path`, or the embedded one, alone (no gate), on `engine`.
pub fn union_model(path: Option<&Path>, engine: union::Engine) -> Result<union::UnionModel> {
    Ok(match path {
        Some(p) => union::UnionModel::from_file_with(p, engine)?,
        None => union::UnionModel::embedded_with(engine)?,
    })
}

/// One warning for each of `model`'s networks that is a placeholder (untrained).
pub fn placeholder_warnings(model: &union::UnionModel) -> Vec<String> {
    std::iter::once(model)
        .chain(model.whole_body())
        .filter_map(|m| {
            m.info().placeholder.as_ref().map(|reason| {
                format!(
                    "the union model ({}) is a placeholder, its outputs are meaningless: {reason}",
                    m.info().source
                )
            })
        })
        .collect()
}
