//! specunion's jobs end to end, over the library crates: what the `specunion` binary runs between
//! parsing its flags and rendering its output, and what a binding calls.
//!
//! - [`parts`]: one input of a union, chain, query or reconstruction (a mesh or point cloud,
//!   whose spectrum is computed with the model's recipe by [`spectrum::compute`], or a spectrum
//!   JSON file read as [`spectrum::SpectrumRecord`]s) as a [`union::TracedSpectrum`].
//! - [`models`]: which union model answers (`--model`, `--route`, the gate).
//! - [`method`]: how a union is predicted: the model, the template body, or their hybrid.
//! - [`query`]: a retrieval query (one part, or the union of several) against an index.
//! - [`batch`]: many inputs in parallel, in order, one failure costing only its own result.
//!
//! Errors are [`anyhow::Error`]s whose message names the file and the problem; the crates' own
//! errors ([`spectrum::Error`], [`union::UnionError`], ...) are inside, for `downcast_ref`.

pub mod batch;
pub mod method;
pub mod models;
pub mod parts;
pub mod query;

pub use method::Method;
pub use models::{ModelChoice, Route};
pub use parts::{InputRecord, PartOptions};
