//! The learned spectral union operator: two Laplace–Beltrami spectra in, the spectrum of the
//! union of the two shapes out (DESIGN.md §2–3).
//!
//! A [`UnionModel`] is an ONNX file exported by `python_train` (inputs `lambda_a`, `lambda_b`:
//! f32 (batch, k); output `lambda_union`), run in-process by tract-onnx: no Python at run time.
//! [`UnionModel::embedded`] is the model compiled into the binary, [`UnionModel::from_file`]
//! another one. The file carries its [`Contract`] in `metadata_props` (k, boundary condition,
//! mass, normalization, version, training-data hash), read at load time; a [`Spectrum`] computed
//! with another recipe is refused with the `specunion spectrum` flags that would match.
//!
//! [`UnionModel::union`] and [`UnionModel::union_batch`] return spectra whose provenance names
//! both inputs and the model; [`chain`] folds many parts (the paper's eq. 5). The network is f32;
//! everything around it is f64, and under shared-scale normalization the inputs are divided by
//! s = max(λA_k, λB_k) in f64 before the cast, so U(cλA, cλB) = c U(λA, λB) to f64 rounding.
//!
//! ```no_run
//! use union::{Spectrum, UnionModel};
//! use spectrum::Recipe;
//!
//! let model = UnionModel::embedded()?;
//! let a = Spectrum::new((1..=20).map(|n| n as f64).collect(), Recipe::default(), "a");
//! let b = Spectrum::new((1..=20).map(|n| 2.0 * n as f64).collect(), Recipe::default(), "b");
//! let u = model.union(&a, &b)?;
//! println!("{:?} from {}", u.eigenvalues, u.label());
//! # Ok::<(), union::UnionError>(())
//! ```
//!
//! # Speed: tract or a native forward pass
//!
//! See the section at the end of this comment (filled from `benches/compare_union.py`).

pub mod chain;
pub mod contract;
pub mod error;
pub mod model;
pub mod spectra;

pub use chain::{chain, fold_order, Chain, Order};
pub use contract::{Contract, ContractError, Normalization, RecipeMismatch};
pub use error::UnionError;
pub use model::{ModelInfo, UnionModel, CHUNK, EMBEDDED_ONNX};
pub use spectra::{Provenance, Spectrum};
