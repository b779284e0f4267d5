//! The learned spectral union operator: two Laplace–Beltrami spectra in, the spectrum of the
//! union of the two shapes out (DESIGN.md §2–3).
//!
//! A [`UnionModel`] is an ONNX file exported by `python_train` (inputs `lambda_a`, `lambda_b`:
//! f32 (batch, k); output `lambda_union`), run in-process: no Python at run time. The default
//! [`Engine::Native`] is this architecture's forward pass written out in Rust ([`native`]) on the
//! file's named weights; [`Engine::Tract`] runs the ONNX graph itself with tract-onnx.
//! [`UnionModel::embedded`] is the model compiled into the binary, [`UnionModel::from_file`]
//! another one (the `*_with` variants take the engine). The file carries its [`Contract`] in
//! `metadata_props` (k, boundary condition, mass, normalization, version, training-data hash),
//! read at load time; a [`Spectrum`] computed with another recipe is refused with the
//! `specunion spectrum` flags that would match.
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
//! 100 triples of overlapping regions on test poses): U(U(a,b),c) is 27.7 % from the true λ(A ∪ B ∪ C)
//! (mean relative error), U(a,U(b,c)) 26.4 %, and the two fold orders are 26.3 % apart (the model
//! before it, trained without the extra region types: 31.2 %, 32.1 %, 51.1 %); merging the
//! three spectra is 45.7 % off. So the fold order matters about as much as the model's own error.
//! [`Order::Area`] (largest part first) is offered because each step then adds a smaller part to a
//! larger whole.
//!
//! # Speed: a native forward pass; tract kept for checking
//!
//! The issue asked for at least onnxruntime's throughput at batch 1024 and its latency at batch
//! 1. tract 0.23 on the exported graph (7369 ONNX nodes, nn.Transformer without its fused fast
//! path; 1774 after tract's declutter: 45 Softmax over rows of 20, 258 EinSum, 81 LayerNorm) was
//! 3.5–8× slower than onnxruntime 1.32, and neither a fixed batch (80 pairs/s at batch 1 and
//! 256, no gain) nor batching (1.4× for tract, 2–3× for onnxruntime) closed the gap: the cost is
//! per-node work that does not amortize over rows. So [`Engine::Native`], the default, is this
//! fixed architecture's forward pass written out ([`native`]): f32, the weights read by name from
//! the same ONNX file's initializers (export.py names them), every buffer allocated once per
//! chunk of [`native::PAIRS_PER_TASK`] pairs, chunks in parallel on rayon's pool. Its kernels
//! (y = x Wᵀ + b in 4 × 16 register tiles, attention, LayerNorm) are written in 8-lane vector
//! operations, compiled for AVX2 + FMA when the CPU has them and portably otherwise; attention
//! runs with the features in heads-minor order (the projections' weights permuted at load) so
//! that its 8 heads fill one vector. Left to the auto-vectorizer, the first version ran at 300
//! pairs/s: the short loops (20 tokens, 4 features per head) stayed scalar.
//! [`Engine::Tract`] (`--engine tract`) runs the ONNX graph itself and is kept to check the
//! native pass against (1.3–2.9 s to load and optimize; the native engine loads in 15–50 ms).
//!
//! `benches/compare_union.py` (both engines and onnxruntime on the same file, one run, each cell
//! the best of 3 rounds; `benches/RESULTS.md`), pairs per second on the shared 2-core development
//! machine, Intel Xeon with AVX-512 (used here as AVX2). Other sessions' builds and tests ran on
//! it during the run (1-minute load 1.4–2.4), so the numbers are indicative and the 2-thread rows
//! least of all:
//!
//! | batch | threads | native | tract | onnxruntime | native / onnxruntime |
//! |---:|---:|---:|---:|---:|---:|
//! | 1 | 1 | 2,717 | 102 | 317 | 8.6× |
//! | 1024 | 1 | 2,754 | 136 | 731 | 3.8× |
//! | 1 | 2 | 4,589 | 194 | 258 | 17.8× |
//! | 1024 | 2 | 4,974 | 267 | 773 | 6.4× |
//!
//! One pair takes about 0.4 ms of one core: 7.0 M multiply-adds (60 % of the time, at about
//! 25 G/s), 45 attention blocks with 3 200 exponentials each (30 %), 81 LayerNorms over 20 rows.
//!
//! Parity (tests/contract.rs): on the committed PyTorch vectors the native engine is within
//! 6.1e-5 absolute, 5.9e-7 relative of PyTorch, tract within 4.3e-4, 4.0e-6 (outputs up to 456,
//! where one f32 ulp is 3e-5; onnxruntime itself is 6.1e-5 absolute, 5e-7 relative from PyTorch).
//! Native against tract, |Δ| / max(1, |λ|): 4.0e-6 on the committed vectors, 2.8e-6, 3.0e-6 and
//! 4.2e-6 on random ascending inputs at batch 1, 7 and 1024; the tests bound both by 1e-5. A
//! pair's result is bitwise the same alone or in any batch, and U(A, B) = U(B, A) bitwise, on
//! either engine; the AVX2 + FMA and portable kernels differ in the last bits (fused multiply-add
//! rounds once).

pub mod chain;
pub mod contract;
pub mod error;
pub mod model;
pub mod native;
pub mod spectra;

pub use chain::{chain, fold_order, Chain, Order};
pub use contract::{
    check_recipe, discretization_note, Contract, ContractError, Normalization, RecipeMismatch,
};
pub use error::{UnionError, WeightsError};
pub use model::{Engine, ModelInfo, UnionModel, CHUNK, EMBEDDED_ONNX};
pub use spectra::{Provenance, Spectrum};
