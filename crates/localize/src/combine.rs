//! The localization of several parts from their masks and their union's
//! (`python_train/specunion_train/localize.py::combine`, whose report measures each method).
//!
//! - [`Combine::Union`] (the paper): the mask of the union model's spectrum U(λ1, λ2, ...).
//! - [`Combine::Parts`]: each part's own mask, mirrored left ↔ right when that overlaps the parts
//!   before it more, combined by the pointwise maximum.
//! - [`Combine::Blend`]: the mean of the two, the union's mask mirrored to overlap the parts'.
//! - [`Combine::Auto`] (default): `Blend` where the union's and the parts' masks agree (IoU above
//!   [`AGREEMENT`]: the union spectrum looks like a region the model knows), else `Parts`. On unions
//!   of region types seen in training the union's mask is the better one, on unseen ones the parts';
//!   `Auto` keeps most of both (`python_train/RESULTS.md`).

use serde::Serialize;

use crate::template::Template;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    Auto,
    Blend,
    Union,
    Parts,
}

/// The IoU above which [`Combine::Auto`] trusts the union's mask: the training data's own rule for
/// "the same region" (a union is seen when a training union has IoU > 0.7 with it).
pub const AGREEMENT: f64 = 0.7;

/// Area-weighted IoU of two masks (each thresholded at 0.5), as given; 1 for two empty masks.
pub fn agreement(template: &Template, p: &[f32], q: &[f32]) -> f64 {
    let either: f64 = p
        .iter()
        .zip(q)
        .zip(&template.vertex_area)
        .filter(|((a, b), _)| **a >= 0.5 || **b >= 0.5)
        .map(|(_, w)| w)
        .sum();
    if either > 0.0 {
        overlap(template, p, q) / either
    } else {
        1.0
    }
}

/// Area (m²) that both masks cover, each thresholded at 0.5.
pub fn overlap(template: &Template, p: &[f32], q: &[f32]) -> f64 {
    p.iter()
        .zip(q)
        .zip(&template.vertex_area)
        .filter(|((a, b), _)| **a >= 0.5 && **b >= 0.5)
        .map(|(_, w)| w)
        .sum()
}

/// `p` or its mirror image, whichever overlaps `reference` more (ties keep `p`).
pub fn align(template: &Template, reference: &[f32], p: &[f32]) -> Vec<f32> {
    let mirrored = template.mirrored(p);
    if overlap(template, reference, &mirrored) > overlap(template, reference, p) {
        mirrored
    } else {
        p.to_vec()
    }
}

/// The parts' masks folded left: acc ← max(acc, align(acc, p)).
pub fn parts(template: &Template, masks: &[Vec<f32>]) -> Vec<f32> {
    let mut acc = masks[0].clone();
    for p in &masks[1..] {
        let p = align(template, &acc, p);
        for (a, b) in acc.iter_mut().zip(p) {
            *a = a.max(b);
        }
    }
    acc
}

/// What [`combine`] produced: the mask, the method that made it (`Auto` resolves to `Blend` or
/// `Parts`), and the agreement (IoU) of the union's and the parts' masks where it was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Combined {
    #[serde(skip)]
    pub probabilities: Vec<f32>,
    pub used: Combine,
    pub agreement: Option<f64>,
}

/// The mask of several parts by `method`, from the union spectrum's mask and each part's.
pub fn combine(
    template: &Template,
    union: &[f32],
    masks: &[Vec<f32>],
    method: Combine,
) -> Combined {
    let done = |probabilities, used, agreement| Combined {
        probabilities,
        used,
        agreement,
    };
    match method {
        Combine::Union => done(union.to_vec(), Combine::Union, None),
        Combine::Parts => done(parts(template, masks), Combine::Parts, None),
        Combine::Blend | Combine::Auto => {
            let acc = parts(template, masks);
            let u = align(template, &acc, union);
            let agree = agreement(template, &u, &acc);
            if method == Combine::Auto && agree <= AGREEMENT {
                return done(acc, Combine::Parts, Some(agree));
            }
            let mean = acc.iter().zip(u).map(|(a, b)| 0.5 * (a + b)).collect();
            done(mean, Combine::Blend, Some(agree))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four vertices on a line of two mirrored pairs (0 ↔ 3, 1 ↔ 2), equal areas.
    fn strip() -> Template {
        Template::new(
            vec![
                [-1.5, 0.0, 0.0],
                [-0.5, 0.0, 0.0],
                [0.5, 0.0, 0.0],
                [1.5, 0.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![[0, 1, 4], [1, 2, 4], [2, 3, 4]],
            vec![3, 2, 1, 0, 4],
        )
    }

    #[test]
    fn parts_are_mirrored_to_overlap_then_maxed() {
        let t = strip();
        let a = vec![1.0, 1.0, 0.0, 0.0, 0.0];
        // B's mask came out on the other side: {2, 3}; mirrored it is {0, 1}... which overlaps A fully.
        let b = vec![0.0, 0.0, 1.0, 1.0, 0.0];
        assert_eq!(parts(&t, &[a.clone(), b]), a);
        // A B that overlaps A as given stays as given.
        let b = vec![0.0, 1.0, 1.0, 0.0, 0.0];
        assert_eq!(parts(&t, &[a.clone(), b]), vec![1.0, 1.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn blend_is_the_mean_of_the_aligned_masks() {
        let t = strip();
        let a = vec![1.0, 0.0, 0.0, 0.0, 0.0];
        let union = vec![0.0, 0.0, 0.8, 0.8, 0.0]; // the mirror of {0, 1}
        let out = combine(&t, &union, &[a.clone()], Combine::Blend).probabilities;
        let want = [0.9, 0.4, 0.0, 0.0, 0.0];
        assert!(
            out.iter().zip(want).all(|(o, w)| (o - w).abs() < 1e-6),
            "{out:?}"
        );
        assert_eq!(
            combine(&t, &union, &[a.clone()], Combine::Union).probabilities,
            union
        );
        assert_eq!(
            combine(&t, &union, &[a.clone()], Combine::Parts).probabilities,
            a
        );
        // The aligned union {0, 1} and the parts' {0} agree with IoU a0 / (a0 + a1) = 1/3 (vertex 0
        // has one of the three triangles, vertex 1 two): Auto keeps the parts'.
        let a01 = t.vertex_area[0] / (t.vertex_area[0] + t.vertex_area[1]);
        assert!((a01 - 1.0 / 3.0).abs() < 1e-12);
        assert!((agreement(&t, &align(&t, &a, &union), &a) - a01).abs() < 1e-12);
        assert_eq!(
            combine(&t, &union, &[a.clone()], Combine::Auto).probabilities,
            a
        );
        // A union mask that agrees is blended.
        let close = vec![0.9, 0.0, 0.0, 0.0, 0.0];
        let out = combine(&t, &close, &[a.clone()], Combine::Auto).probabilities;
        assert!((out[0] - 0.95).abs() < 1e-6 && out[1] == 0.0);
    }
}
