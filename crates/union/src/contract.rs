//! The model's contract: which spectra it was trained on, read from the ONNX `metadata_props`.
//!
//! Keys (written by `python_train/specunion_train/export.py`): `k`, `bc` (`dirichlet`|`neumann`),
//! `mass` (`lumped`|`consistent`), `normalization` (`shared-scale: ...` or `none ...`), `variant`,
//! `version`, `train_hash`, `unions` (`any`, or `whole-body` for the gate's specialist; `any` when
//! absent), and informational ones (`parameters`, `epochs`, `units`, `placeholder`). A file with
//! a spread head adds `outputs`, `spread_config`, `spread_q`, `spread_coverage` and
//! `novelty_reference` ([`crate::uncertainty::Calibration`]).
//! `laplacian` (`cotan`|`tufted`|`point-cloud`) is optional and means `cotan` when absent: the
//! training data are linear-FEM spectra of meshes. An input must match the model's k, boundary
//! condition and mass exactly; its Laplacian may be another discretization of the same
//! Laplace–Beltrami operator (a point cloud's, a non-manifold mesh's tufted one), which the model
//! takes with a note ([`discretization_note`]): the paper's point is that spectra let point clouds
//! and meshes be treated alike, at some cost in accuracy.

use std::collections::BTreeMap;

use spectrum::{BoundaryCondition, LaplacianKind, MassKind, Recipe};

use crate::uncertainty::Calibration;

/// How the network expects its inputs scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalization {
    /// Inputs divided by s = max(λA_k, λB_k) inside the network, the output multiplied by s, so
    /// U(cλA, cλB) = c U(λA, λB). The Rust side also divides by s in f64 before the f32 cast and
    /// multiplies back after, so the equivariance is exact up to f64 rounding, whatever the units.
    SharedScale,
    /// Raw eigenvalues (the paper's faithful variant): the answer depends on the mesh units.
    None,
}

/// Which unions a model was trained to predict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Unions {
    /// Every kind: partial unions and whole-body ones (the general model).
    #[default]
    Any,
    /// Only unions that cover the whole (closed) shape: the specialist behind the gate
    /// ([`crate::UnionModel::with_whole_body`]); trained with `train.py --closed-only true`.
    WholeBody,
}

/// What the model was trained on and who made it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Contract {
    /// The recipe every input spectrum must have.
    pub recipe: Recipe,
    pub normalization: Normalization,
    pub variant: String,
    pub version: String,
    pub train_hash: String,
    pub unions: Unions,
    /// `Some(reason)` when the file says it is a placeholder (untrained; outputs meaningless).
    pub placeholder: Option<String>,
    /// The spread head's calibration, when the file has one ([`crate::uncertainty`]).
    pub spread: Option<Calibration>,
    /// Every metadata_props entry, as written.
    pub metadata: BTreeMap<String, String>,
}

/// The metadata is missing a key or has a value this crate does not know.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContractError {
    #[error("metadata_props has no `{0}` (export the model with python_train's export.py)")]
    Missing(&'static str),
    #[error("metadata_props `{key}` = {value:?} is not one of: {allowed}")]
    Invalid {
        key: &'static str,
        value: String,
        allowed: &'static str,
    },
}

/// The metadata entry `key`, trimmed, or the error that it is missing.
pub(crate) fn entry<'m>(
    metadata: &'m BTreeMap<String, String>,
    key: &'static str,
) -> Result<&'m str, ContractError> {
    metadata
        .get(key)
        .map(|v| v.trim())
        .ok_or(ContractError::Missing(key))
}

/// The error that entry `key` holds `value`, not one of `allowed`.
pub(crate) fn invalid(key: &'static str, value: &str, allowed: &'static str) -> ContractError {
    ContractError::Invalid {
        key,
        value: value.to_owned(),
        allowed,
    }
}

impl Contract {
    /// Reads the contract from ONNX metadata_props entries.
    pub fn from_metadata(metadata: BTreeMap<String, String>) -> Result<Self, ContractError> {
        let get = |key: &'static str| entry(&metadata, key);
        let k = get("k")?;
        let k = k
            .parse::<usize>()
            .ok()
            .filter(|&k| k > 0)
            .ok_or_else(|| invalid("k", k, "a positive integer"))?;
        let bc = match get("bc")? {
            "dirichlet" => BoundaryCondition::Dirichlet,
            "neumann" => BoundaryCondition::Neumann,
            other => return Err(invalid("bc", other, "dirichlet, neumann")),
        };
        let mass = match get("mass")? {
            "lumped" => MassKind::Lumped,
            "consistent" => MassKind::Consistent,
            other => return Err(invalid("mass", other, "lumped, consistent")),
        };
        let laplacian = match metadata.get("laplacian").map(|v| v.trim()) {
            None | Some("cotan") => LaplacianKind::Cotan,
            Some("tufted") => LaplacianKind::Tufted,
            Some("point-cloud") => LaplacianKind::PointCloud,
            Some(other) => return Err(invalid("laplacian", other, "cotan, tufted, point-cloud")),
        };
        let normalization = get("normalization")?;
        let normalization = if normalization.starts_with("shared-scale") {
            Normalization::SharedScale
        } else if normalization.starts_with("none") {
            Normalization::None
        } else {
            return Err(invalid(
                "normalization",
                normalization,
                "\"shared-scale: ...\", \"none ...\"",
            ));
        };
        let unions = match metadata.get("unions").map(|v| v.trim()) {
            None | Some("any") => Unions::Any,
            Some("whole-body") => Unions::WholeBody,
            Some(other) => return Err(invalid("unions", other, "any, whole-body")),
        };
        Ok(Contract {
            recipe: Recipe {
                k,
                bc,
                mass,
                laplacian,
            },
            normalization,
            variant: get("variant")?.to_owned(),
            version: get("version")?.to_owned(),
            train_hash: get("train_hash")?.to_owned(),
            unions,
            placeholder: metadata.get("placeholder").cloned(),
            spread: Calibration::from_metadata(&metadata)?,
            metadata,
        })
    }

    /// Refuses a spectrum computed with another recipe, naming the flags that would match.
    pub fn check(&self, found: &Recipe) -> Result<(), RecipeMismatch> {
        check_recipe(&self.recipe, found)
    }

    /// The `specunion spectrum` flags that produce this contract's recipe.
    pub fn flags(&self) -> String {
        let r = &self.recipe;
        let mut flags = format!("-k {} --bc {} --mass {}", r.k, r.bc.name(), r.mass.name());
        match r.laplacian {
            LaplacianKind::PointCloud => flags.push_str(" --points"),
            other => flags.push_str(&format!(" --laplacian {}", other.name())),
        }
        flags
    }
}

/// Refuses a spectrum computed with `found` where `want` is needed (any model with a fixed
/// recipe: the union model's contract, the localization model), naming the flags that would match.
/// Only k, the boundary condition and the mass must agree; the Laplacian's discretization may
/// differ (see [`discretization_note`]).
pub fn check_recipe(want: &Recipe, found: &Recipe) -> Result<(), RecipeMismatch> {
    let operator = |r: &Recipe| (r.k, r.bc, r.mass);
    if operator(want) == operator(found) {
        return Ok(());
    }
    let mut differences = Vec::new();
    let mut flags = Vec::new();
    if want.k != found.k {
        differences.push(format!("k = {} (the model takes k = {})", found.k, want.k));
        flags.push(format!("-k {}", want.k));
    }
    if want.bc != found.bc {
        differences.push(format!(
            "{} boundary (the model expects {})",
            found.bc.name(),
            want.bc.name()
        ));
        flags.push(format!("--bc {}", want.bc.name()));
    }
    if want.mass != found.mass {
        differences.push(format!(
            "{} mass (the model expects {})",
            found.mass.name(),
            want.mass.name()
        ));
        flags.push(format!("--mass {}", want.mass.name()));
    }
    Err(RecipeMismatch {
        expected: *want,
        found: *found,
        differences: differences.join(", "),
        flags: flags.join(" "),
    })
}

/// What to tell a user whose spectrum `found` discretizes the Laplacian otherwise than the
/// model's training spectra `want` (a point cloud given to a model trained on meshes); `None` when
/// they agree.
pub fn discretization_note(want: &Recipe, found: &Recipe) -> Option<String> {
    (want.laplacian != found.laplacian).then(|| {
        let effect = match found.laplacian {
            // python_train/RESULTS_world.md and RESULTS.md, the `*_points` rows against the mesh
            // rows, measured with the embedded models (trained on clouds beside meshes).
            LaplacianKind::PointCloud => {
                "the embedded models learned clouds beside meshes, and unions of point-cloud \
                 parts of other people's bodies came out 15-27 % off where mesh parts gave \
                 12-18 %; give the parts as meshes where you have them"
            }
            _ => {
                "on a well-shaped manifold mesh the two Laplacians agree closely (the difference \
                 was not measured on unions); give the cotan spectrum where the mesh allows it"
            }
        };
        format!(
            "computed with the {} Laplacian where {} spectra are expected: taken as another \
             discretization of the same operator; {effect}",
            found.laplacian.name(),
            want.laplacian.name()
        )
    })
}

/// A spectrum whose recipe is not the model's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "computed with {differences}; recompute it with `specunion spectrum {flags}` (the model expects {flags})"
)]
pub struct RecipeMismatch {
    pub expected: Recipe,
    pub found: Recipe,
    /// What differs, in words.
    pub differences: String,
    /// The flags that would match.
    pub flags: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metadata(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    fn shipped() -> BTreeMap<String, String> {
        metadata(&[
            ("k", "20"),
            ("bc", "dirichlet"),
            ("mass", "lumped"),
            ("normalization", "shared-scale: inputs divided by s"),
            ("variant", "default"),
            ("version", "0.1.0"),
            ("train_hash", "abc"),
        ])
    }

    #[test]
    fn reads_the_shipped_keys() {
        let c = Contract::from_metadata(shipped()).unwrap();
        assert_eq!(c.recipe, Recipe::default());
        assert_eq!(c.normalization, Normalization::SharedScale);
        assert!(c.placeholder.is_none());
        assert_eq!(c.unions, Unions::Any, "absent means any");
        let mut m = shipped();
        m.insert("unions".into(), "whole-body".into());
        assert_eq!(
            Contract::from_metadata(m).unwrap().unions,
            Unions::WholeBody
        );
        assert_eq!(
            c.flags(),
            "-k 20 --bc dirichlet --mass lumped --laplacian cotan"
        );
    }

    #[test]
    fn refuses_missing_and_unknown_values() {
        let mut m = shipped();
        m.remove("mass");
        assert_eq!(
            Contract::from_metadata(m).unwrap_err(),
            ContractError::Missing("mass")
        );
        let mut m = shipped();
        m.insert("bc".into(), "robin".into());
        let e = Contract::from_metadata(m).unwrap_err().to_string();
        assert!(
            e.contains("robin") && e.contains("dirichlet, neumann"),
            "{e}"
        );
        let mut m = shipped();
        m.insert("unions".into(), "most".into());
        let e = Contract::from_metadata(m).unwrap_err().to_string();
        assert!(e.contains("most") && e.contains("any, whole-body"), "{e}");
    }

    #[test]
    fn a_mismatch_names_the_matching_flags() {
        let c = Contract::from_metadata(shipped()).unwrap();
        let found = Recipe {
            k: 30,
            mass: MassKind::Consistent,
            ..Recipe::default()
        };
        let e = c.check(&found).unwrap_err().to_string();
        assert!(e.contains("k = 30") && e.contains("consistent mass"), "{e}");
        assert!(e.contains("-k 20 --mass lumped"), "{e}");
        assert!(c.check(&Recipe::default()).is_ok());
    }

    #[test]
    fn another_discretization_passes_with_a_note() {
        let c = Contract::from_metadata(shipped()).unwrap();
        let cloud = Recipe {
            laplacian: LaplacianKind::PointCloud,
            ..Recipe::default()
        };
        assert!(c.check(&cloud).is_ok());
        let note = discretization_note(&c.recipe, &cloud).unwrap();
        assert!(
            note.contains("point-cloud") && note.contains("cotan"),
            "{note}"
        );
        // The size of the effect and what to do, no path into the source tree.
        assert!(
            note.contains('%') && note.contains("as meshes") && !note.contains(".md"),
            "{note}"
        );
        assert!(discretization_note(&c.recipe, &Recipe::default()).is_none());
        // The discretization does not excuse another k.
        let e = c.check(&Recipe { k: 10, ..cloud }).unwrap_err().to_string();
        assert!(e.contains("k = 10") && !e.contains("Laplacian"), "{e}");
    }
}
