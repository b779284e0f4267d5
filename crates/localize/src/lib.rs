//! Region localization (the paper's §6.2): from the spectrum of a part, or the union model's
//! spectrum of several parts, the region of a fixed template body that they cover, as one
//! probability per template vertex. No correspondence, no alignment: the input is k eigenvalues.
//!
//! A [`LocalizationModel`] (trained and exported by `python_train`, `specunion_train.localize`)
//! carries its template ([`Template`]: the anny body, 13,348 vertices) and a small MLP; the shipped
//! one is compact: the network predicts logits on a decimated template (2,001 vertices) that reach
//! every template vertex through a fixed barycentric map, 1.6 M parameters stored in f16 (under
//! 5 MB with the template) instead of the paper's ~100 M-parameter per-vertex MLP. Accuracy of both
//! on the union report's splits: `python_train/RESULTS.md`.
//!
//! A spectrum and its mirror image's are equal, so a mask and its left/right mirror are equally
//! valid answers ([`Template::mirrored`]).
//!
//! ```no_run
//! let model = localize::LocalizationModel::embedded()?;
//! let eigenvalues: Vec<f64> = (1..=20).map(|n| 2.0 * n as f64).collect();
//! let loc = model.localize(&eigenvalues, "part.ply")?;
//! println!("covers {:.0} % of the template", 100.0 * loc.covered_area_fraction);
//! std::fs::write("mask.ply", localize::write::ply(model.template(), &loc.probabilities)).unwrap();
//! # Ok::<(), localize::LocalizeError>(())
//! ```

pub mod colormap;
pub mod combine;
pub mod error;
pub mod features;
pub mod model;
pub mod template;
pub mod tensors;
pub mod through_template;
pub mod write;

pub use combine::{combine, Combine, Combined};
pub use error::LocalizeError;
pub use model::{Localization, LocalizationModel, ModelInfo, EMBEDDED_MODEL};
pub use template::Template;
pub use through_template::{
    blend_closed, place_part, union_of_placed, union_through_template, whole_of_placed, PlacedPart,
    TemplateUnion,
};
