//! The union of many parts: the left fold U(...U(U(λ1, λ2), λ3)..., λm) (the paper's eq. 5).
//!
//! The learned operator is exactly commutative (by construction) but not associative: the fold's
//! result depends on the order of the parts. [`Order::Area`] puts the largest part first (area
//! from Weyl's law on its own spectrum, [`TracedSpectrum::weyl_area`]), so every step adds a smaller
//! part to a larger whole, the situation most training pairs are in.

use crate::error::UnionError;
use crate::model::UnionModel;
use crate::spectra::TracedSpectrum;

/// In which order the parts are folded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Order {
    /// As given.
    #[default]
    Given,
    /// Largest Weyl-law area first (ties keep the given order).
    Area,
}

/// A chain's result and how it was reached.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Chain {
    /// The union of all parts.
    pub union: TracedSpectrum,
    /// Indices into the given parts, in folding order.
    pub order: Vec<usize>,
    /// The intermediate unions: `steps[i]` is the union of the first i + 2 parts in `order`; the
    /// last is `union`.
    pub steps: Vec<TracedSpectrum>,
}

/// The order in which [`chain`] folds `parts`.
pub fn fold_order(parts: &[TracedSpectrum], order: Order) -> Vec<usize> {
    let mut indices: Vec<usize> = (0..parts.len()).collect();
    if order == Order::Area {
        let area = |i: usize| parts[i].weyl_area().unwrap_or(0.0);
        indices.sort_by(|&i, &j| area(j).total_cmp(&area(i)));
    }
    indices
}

/// Folds two or more parts into one union spectrum, left to right in `order`.
pub fn chain(
    model: &UnionModel,
    parts: &[TracedSpectrum],
    order: Order,
) -> Result<Chain, UnionError> {
    if parts.len() < 2 {
        return Err(UnionError::TooFewParts(parts.len()));
    }
    for part in parts {
        model.check(part)?;
    }
    let order = fold_order(parts, order);
    let mut acc = parts[order[0]].clone();
    let mut steps = Vec::with_capacity(parts.len() - 1);
    for &i in &order[1..] {
        acc = model.union(&acc, &parts[i])?;
        steps.push(acc.clone());
    }
    Ok(Chain {
        union: acc,
        order,
        steps,
    })
}
