//! Shape retrieval by Laplace–Beltrami spectra (§6.3 of the paper "Learning Spectral Unions of
//! Partial Deformable 3D Shapes").
//!
//! A [`ShapeIndex`] is one SQLite file of complete shapes' spectra ([`db`]: schema, WAL,
//! transactions, the promises to concurrent readers and crashed writers). A query is a spectrum:
//! a shape's own (plain ShapeDNA) or the union of partial views folded by the union model (the
//! `union` crate; the CLI does the folding). It is turned into a [`Signature`] ([`signature`]:
//! LaPy's ShapeDNA with or without area normalization, a scale-robust log variant for unions,
//! whose area is unknown, and the relative one, log ratios with the scale kept, the best on the
//! Table 4 evaluation) and compared with every comparable row by an exact scan of a packed
//! matrix ([`search`]), cached in the file and rebuilt when stale. [`ShapeIndex::search_adapted`]
//! ([`adapt`]) takes a query as its user means it: a point-cloud query against meshes, a query in
//! other units compared without the scale.
//!
//! ```no_run
//! use retrieve::{Query, ShapeIndex, Signature};
//! use spectrum::Recipe;
//!
//! let mut index = ShapeIndex::open("bodies.db".as_ref())?;
//! let union_spectrum: Vec<f64> = vec![/* 20 eigenvalues from the union model */];
//! let found = index.search(
//!     &Query { eigenvalues: &union_spectrum, recipe: Recipe::default(), area: None, signature: Signature::Relative, weights: None },
//!     10,
//! )?;
//! for m in &found.matches {
//!     println!("{} {:.4} {}", m.rank, m.distance, m.shape.data.path);
//! }
//! # Ok::<(), retrieve::IndexError>(())
//! ```
//!
//! # Cost
//!
//! A query streams one cached matrix (rows × n f64: 16 MB for 100,000 shapes at n = 20) through a
//! 64 KiB buffer and scans it (rows·n flops), then reads its `top` rows. `benches/retrieve.rs` measures the whole
//! query, opening the file included, over 100,000 shapes; `benches/RESULTS.md` has the numbers.
//! The first query after a change rebuilds the matrix from the rows (O(rows), far more than a
//! query: the same report); `specunion index add` and `remove` rebuild the default ones before
//! they exit.
//!
//! # Past one machine
//!
//! The exact scan is linear in the rows (its time over 100,000 rows at n = 20:
//! `benches/RESULTS.md`, *Retrieval*, the scan alone), so one file serves a few million shapes at
//! interactive speed; one SQLite blob caps a matrix near 6 million rows (1 GB). Beyond that, the
//! parts move apart without changing the interfaces:
//! - Shard the rows by content hash across files or machines (uniform, stable under adds); a
//!   query fans out to every shard, each returns its local top N, a coordinator merges them
//!   (exact: the global top N is within the union of the local ones).
//! - Replace the scan per shard by an approximate nearest-neighbour index over the signature
//!   vectors (HNSW or IVF-PQ; Area and Raw are Euclidean already, Relative is Euclidean on
//!   ln λ, Log is Euclidean after centring each row's log-spectrum), re-ranking its candidates by the exact distance.
//! - Move the rows from SQLite to a replicated store (one writer per shard, readers on
//!   replicas); the generation counter becomes a per-shard log position, and the packed matrix
//!   a per-shard snapshot built from it.

pub mod adapt;
pub mod db;
pub mod error;
pub mod search;
pub mod signature;

pub use adapt::Adapted;
pub use db::{
    content_hash, content_identity, Added, Group, Info, Match, PackInfo, PackKey, Query,
    RecipeCount, SearchResult, Shape, ShapeData, ShapeIndex, Target, DEFAULT_K, DEFAULT_WIDTH,
    MAX_EIGENVALUES, SCHEMA_VERSION,
};
pub use error::IndexError;
pub use search::{Hit, Nearest, Packed, QuerySignature};
pub use signature::{
    same_units, scale_ratio, zero_modes, Signature, SignatureError, UNITS_FACTOR, ZERO_MODE,
};
