//! A retrieval query: one part's spectrum (plain ShapeDNA), or the union of several parts folded
//! by the completion model, searched in a [`retrieve::ShapeIndex`] (the query's own
//! discretization first, then another of the same operator; see
//! [`retrieve::ShapeIndex::search_adapted`]).

use anyhow::{bail, Result};
use retrieve::{Query, SearchResult, ShapeIndex, Signature};
use spectrum::Recipe;

use crate::parts::InputRecord;

/// How to search.
#[derive(Clone, Copy, Debug)]
pub struct Ask {
    /// Eigenvalues compared (None: all of the query's).
    pub wanted: Option<usize>,
    pub signature: Signature,
    /// Compare without the scale (log) instead when the query's scale is off by more than
    /// [`retrieve::UNITS_FACTOR`] (`--signature auto`).
    pub auto: bool,
    /// Matches kept.
    pub top: usize,
    /// Weigh a union query's terms by its 1 / log-sd where it has an interval.
    pub weighted: bool,
}

/// A query answered: the spectrum searched with and what the index returned.
#[derive(Debug)]
pub struct Answer {
    pub query: union::TracedSpectrum,
    /// The query's area (one part; a union's is unknown).
    pub area: Option<f64>,
    /// Eigenvalues compared.
    pub compared: usize,
    /// Whether the terms were weighted by the query's 1 / log-sd.
    pub weighted: bool,
    pub found: SearchResult,
    /// Warnings and notes about the query, one finished line each (`warning: LABEL: ...`).
    pub notes: Vec<String>,
}

/// The recipe of a one-part query: `wanted` eigenvalues (default [`retrieve::DEFAULT_WIDTH`]),
/// the default recipe otherwise.
pub fn single_recipe(wanted: Option<usize>) -> Recipe {
    Recipe {
        k: wanted.unwrap_or(retrieve::DEFAULT_WIDTH),
        ..Recipe::default()
    }
}

/// Searches `index` with one part's spectrum, or with the union of several folded by `model`
/// (`records` are the parts', for the one part's area).
pub fn answer(
    index: &mut ShapeIndex,
    model: Option<&union::UnionModel>,
    spectra: &[union::TracedSpectrum],
    records: &[InputRecord],
    ask: &Ask,
) -> Result<Answer> {
    let (query, area) = match model {
        _ if spectra.len() == 1 => (spectra[0].clone(), records[0].area),
        None => bail!("{} parts need the union model", spectra.len()),
        Some(m) => {
            let spectra: Vec<union::TracedSpectrum> =
                spectra.iter().map(|s| m.conform(s.clone())).collect();
            (union::chain(m, &spectra, union::Order::Given)?.union, None)
        }
    };
    let n = ask.wanted.unwrap_or(query.eigenvalues.len());
    if n > query.eigenvalues.len() {
        bail!(
            "--eigenvalues {n}: the query has only {} ({})",
            query.eigenvalues.len(),
            query.label()
        );
    }
    let mut notes = Vec::new();
    if let Some(w) = query
        .interval
        .as_ref()
        .and_then(|x| x.warning(&query.label()))
    {
        notes.push(format!("warning: {w}"));
    }
    let weights: Option<Vec<f64>> = query
        .interval
        .as_ref()
        .filter(|_| ask.weighted && matches!(ask.signature, Signature::Log | Signature::Relative))
        .map(|x| x.log_sd()[..n].iter().map(|sd| 1.0 / sd).collect());
    let adapted = index.search_adapted(
        &Query {
            eigenvalues: &query.eigenvalues[..n],
            recipe: query.recipe,
            area,
            signature: ask.signature,
            weights: weights.as_deref(),
        },
        ask.top,
        ask.auto,
    )?;
    // Reading a part whose Laplacian is not the expected (cotan) one already said so.
    if adapted.laplacian != query.recipe.laplacian
        && adapted.laplacian != Recipe::default().laplacian
    {
        let held = Recipe {
            laplacian: adapted.laplacian,
            ..query.recipe
        };
        if let Some(note) = union::discretization_note(&held, &query.recipe) {
            notes.push(format!("warning: {}: {note}", query.label()));
        }
    }
    if let Some(ratio) = adapted.rescaled {
        notes.push(format!(
            "note: {}: the query's eigenvalues are {}× the nearest shape's (more than {}× off: \
             other units, such as millimetres against metres, 10⁶×), so --signature auto \
             compares without the scale (log); --signature relative keeps it",
            query.label(),
            spectrum::notes::significant(ratio),
            retrieve::UNITS_FACTOR
        ));
    }
    Ok(Answer {
        query,
        area,
        compared: n,
        weighted: weights.is_some(),
        found: adapted.found,
        notes,
    })
}

/// A warning when the best match's eigenvalues are far from the query's under a signature that
/// keeps their scale (raw, relative; area and log remove it): beyond [`retrieve::UNITS_FACTOR`]
/// either way ([`retrieve::scale_ratio`]) suggests shapes in other units (a scan in millimetres
/// against an index in metres gives 10⁶).
pub fn units_warning(answer: &Answer) -> Option<String> {
    let found = &answer.found;
    if !matches!(found.signature, Signature::Raw | Signature::Relative) {
        return None;
    }
    let best = &found.matches.first()?.shape.data.eigenvalues;
    let ratio = retrieve::scale_ratio(&answer.query.eigenvalues, best, answer.compared)?;
    (!retrieve::same_units(ratio)).then(|| {
        format!(
            "warning: {}: the query's eigenvalues are {}× the best match's: if the shapes are in \
             other units (millimetres against metres: 10⁶×), rescale them, or compare without \
             the scale (--signature area for one complete shape, log for a union)",
            answer.query.label(),
            spectrum::notes::significant(ratio)
        )
    })
}
