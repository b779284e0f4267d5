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
//! both inputs and the model; [`chain()`] folds many parts (the paper's eq. 5). The network is f32;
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
//! # Chain and associativity
//!
//! The operator is commutative by construction (z = T_A(x1, x2) + T_A(x2, x1); float addition
//! commutes, so U(A, B) and U(B, A) are bitwise equal, tested) but nothing makes it associative:
//! U(U(A, B), C) and U(A, U(B, C)) differ. Measured on the shipped model (`python_train/RESULTS.md`,
//! 100 triples of overlapping regions on test poses): U(U(a,b),c) is 30.0 % from the true λ(A ∪ B ∪ C)
//! (mean relative error), U(a,U(b,c)) 31.8 %, and the two fold orders are 32.7 % apart; merging the
//! three spectra is 45.7 % off. So the fold order matters about as much as the model's own error.
//! [`Order::Area`] (largest part first) is offered because each step then adds a smaller part to a
//! larger whole.
//!
//! # Speed: tract or a native forward pass (decision pending)
//!
//! Measured by `benches/compare_union.py` (tables in `benches/RESULTS.md`) on the placeholder,
//! which has the shipped graph: 7369 ONNX nodes (nn.Transformer exported without the fused fast
//! path), 1774 after tract's declutter (45 Softmax over rows of 20, 258 EinSum, 81 LayerNorm).
//! On the shared 2-core development machine (load average 4–5, so absolute numbers are low and the
//! 2-thread rows unreliable), pairs per second, tract / onnxruntime 1.32:
//!
//! | batch | threads | tract | onnxruntime |
//! |---:|---:|---:|---:|
//! | 1 | 1 | 60–88 | 211–318 |
//! | 1024 | 1 | 78–125 | 606–688 |
//!
//! tract 0.23 is 3.5–8× slower, as the prototype found. Tried: tract's `into_optimized` (used);
//! a fixed batch instead of the symbolic one (batch 1 and 256 concretized before optimizing:
//! 80 pairs/s both, no gain); batching itself barely helps tract (1.4×) while it gives
//! onnxruntime 2–3×, so the cost is per-node work that does not amortize over rows. Loading and
//! optimizing the graph takes 1.5–2.4 s, paid once per process ([`UnionModel::embedded`] caches it).
//! Decision: tract misses the target by far, so the plan is the native forward pass of this
//! fixed architecture (f32, weights read from the ONNX initializers, tested against tract to 1e-5);
//! it is not written yet. Until then inference runs on tract and is correct but slow.
//!
//! Parity (tests/contract.rs): tract reproduces the committed PyTorch vectors to 3.1e-4 absolute,
//! 3.4e-6 relative (outputs up to 456, where one f32 ulp is 3e-5; onnxruntime itself is 6.1e-5
//! absolute, 5e-7 relative from PyTorch), so the test bounds |Δ| / max(1, |λ|) by 1e-5.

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
