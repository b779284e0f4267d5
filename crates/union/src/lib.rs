//! The learned spectral union operator: two Laplace–Beltrami spectra in, the spectrum of the
//! union of the two shapes out (DESIGN.md §2–3).
//!
//! A [`UnionModel`] is an ONNX file exported by `python_train` (inputs `lambda_a`, `lambda_b`:
//! f32 (batch, k); output `lambda_union`), run in-process: no Python at run time. The default
//! [`Engine::Native`] is the forward pass of the architectures `python_train` exports (the MLP
//! that ships, the paper's transformer) written out in Rust ([`native`]) on the file's named
//! weights; [`Engine::Tract`] runs the ONNX graph itself with tract-onnx.
//! [`UnionModel::embedded`] is the model compiled into the binary, [`UnionModel::from_file`]
//! another one (the `*_with` variants take the engine). The file carries its [`Contract`] in
//! `metadata_props` (k, boundary condition, mass, normalization, version, training-data hash),
//! read at load time; a [`TracedSpectrum`] computed with another recipe is refused with the
//! `specunion spectrum` flags that would match.
//!
//! [`UnionModel::union`] and [`UnionModel::union_batch`] return spectra whose provenance names
//! both inputs and the model; [`chain()`] folds many parts (the paper's eq. 5). The network is f32;
//! everything around it is f64, and under shared-scale normalization the inputs are divided by
//! s = max(λA_k, λB_k) in f64 before the cast, so U(cλA, cλB) = c U(λA, λB) to f64 rounding.
//!
//! ```no_run
//! use union::{TracedSpectrum, UnionModel};
//! use spectrum::Recipe;
//!
//! let model = UnionModel::embedded()?;
//! let a = TracedSpectrum::new((1..=20).map(|n| n as f64).collect(), Recipe::default(), "a");
//! let b = TracedSpectrum::new((1..=20).map(|n| 2.0 * n as f64).collect(), Recipe::default(), "b");
//! let u = model.union(&a, &b)?;
//! println!("{:?} from {}", u.eigenvalues, u.label());
//! # Ok::<(), union::UnionError>(())
//! ```
//!
//! # The whole-body gate and the completion model
//!
//! Two parts that together cover a whole shape have a closed union: its λ1 is (near) zero under
//! Dirichlet, while an open union's λ1 is a sizeable fraction of its λ2. One network serves both
//! badly, so a second model, [`EMBEDDED_WHOLE_BODY_ONNX`] (`models/whole_body.onnx`, metadata
//! `unions` = `whole-body`), sits behind a gate: [`UnionModel::with_whole_body`]
//! ([`UnionModel::embedded_gated_with`] for the two embedded files) predicts every pair with the
//! general model and predicts again, with the whole-body model, the rows whose predicted union
//! [`looks_closed`] (λ1 < [`CLOSED_RATIO`] λ2). The gate reads only the two spectra; each result's
//! provenance names the model that made it. A pair with a point-cloud part takes the same road
//! (the embedded models learned clouds beside meshes); its union's recipe says a cloud was in it.
//! The CLI's `union` and `chain` use the gate by default (`--route gate|general|whole-body`),
//! `retrieve` the whole-body model (its database holds complete shapes).
//!
//! The embedded whole-body model is a *completion* model: C(λA, λB) is the spectrum of the complete
//! body the parts came from, trained on parts that cover at least 60 % of a body (depth-camera
//! views, cuts, covers in several pieces); for parts that cover the body it is their union. Both
//! embedded models were trained on `python_train`'s wide-world dataset (`world.py`: 1,000
//! identities over anny's whole shape space, parts re-meshed on their own, a share given as point
//! clouds) beside the old dataset's rows; their accuracy, against the models before them and the
//! baselines, is in `python_train/RESULTS_world.md` and `RESULTS.md` (`models/README.md` says how
//! they were made).
//!
//! # How sure: a 90 % interval on every union
//!
//! The embedded files carry a spread head beside each network ([`uncertainty`]): every union
//! they predict has an [`Interval`] (`TracedSpectrum::interval`), λᵢ ∈ λ̂ᵢ·exp(±hᵢ), calibrated to
//! cover 90 % of held-out eigenvalues, commutative and scale-free like the union itself; a fold
//! of unions carries its inputs' intervals (in quadrature), and a result whose spread is beyond
//! the training world's 99th percentile has novelty above 1 (the CLI warns). Coverage on every
//! row of the reports, and what the novelty can and cannot flag: `python_train/RESULTS_uncertainty.md`.
//!
//! # Chain and associativity
//!
//! The operator is commutative by construction (both architectures run one network on both
//! orders and add, z = g(x1, x2) + g(x2, x1); float addition commutes, so U(A, B) and U(B, A) are
//! bitwise equal, tested) but nothing makes it associative: U(U(A, B), C) and U(A, U(B, C))
//! differ. Measured on the general MLP shipped until 2026-12-24 (`python_train/RESULTS.md`, 100
//! triples of overlapping regions on test poses): U(U(a,b),c) is 28.7 % from the true λ(A ∪ B ∪ C) (mean
//! relative error), U(a,U(b,c)) 29.3 %, and the two fold orders are 270 % apart, almost all of it
//! in the λ_1 of nearly closed folds (the 100-epoch MLP before it: 28.2 %, 27.7 %, 41.7 %; the
//! transformer: 27.9 %, 27.1 %, 24.2 %); merging the three spectra is 45.7 % off. So the fold
//! order matters about as much as the model's own error. The current models' chains (cut triples
//! and three views) are in `python_train/RESULTS_world.md` (rows `*/chain_*`).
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
//! per-node work that does not amortize over rows. So [`Engine::Native`], the default, is the
//! forward pass of each exported architecture written out ([`native`]: the transformer, and the
//! MLP that replaced it): f32, the weights read by name from
//! the same ONNX file's initializers (export.py names them), every buffer allocated once per
//! chunk of [`native::PAIRS_PER_TASK`] pairs, chunks in parallel on rayon's pool. Its kernels
//! (y = x Wᵀ + b in 6 × 16 register tiles over weights packed in contiguous column panels,
//! GELU with FreeBSD's erf on every lane, attention, LayerNorm) are written in 8-lane vector
//! operations (and call no closures, which would be compiled without the CPU features), compiled for AVX2 + FMA when the CPU has them and portably otherwise; attention
//! runs with the features in heads-minor order (the projections' weights permuted at load) so
//! that its 8 heads fill one vector. Left to the auto-vectorizer, the first version ran at 300
//! pairs/s: the short loops (20 tokens, 4 features per head) stayed scalar.
//! [`Engine::Tract`] (`--engine tract`) runs the ONNX graph itself and is kept to check the
//! native pass against (the transformer takes it 1.3–3.5 s to load and optimize, the MLP 0.02
//! s; the native engine loads either in 10–50 ms). On the shipped MLP tract is the faster in
//! large batches (1.2×), the native pass one pair at a time (1.5×).
//!
//! `benches/compare_union.py` times both engines and onnxruntime on the same file in one run
//! (pairs per second at batch 1 and 1024, on 1 and 2 threads, each cell the best of 3 rounds) and
//! writes its table into `benches/RESULTS.md`, for the shipped MLP and for the transformer fixture
//! (`--tag transformer`); the numbers live there, with the machine and its load. Per pair the
//! transformer costs 7.0 M multiply-adds (60 % of its time), 45 attention blocks with 3 200
//! exponentials each (30 %) and 81 LayerNorms over 20 rows; the shipped 3 × 512 MLP costs 1.1 M
//! multiply-adds and 3,072 erf, both orders of a chunk's pairs as the rows of one matrix product;
//! its spread head adds 51 k multiply-adds and 512 erf per pair (`union_batch` runs it, `run_f32`
//! does not).
//!
//! Parity (tests/contract.rs), in |Δ| / max(1, |λ|) with the absolute |Δ| after it: on the
//! committed PyTorch vectors of the shipped general MLP (outputs up to 637, where one f32 ulp is
//! 6e-5) the native engine is within 3.2e-6 (1.8e-4) of PyTorch and tract within 7.6e-6
//! (6.7e-4); onnxruntime itself is 3.5e-6 from PyTorch (at export). Native against tract: 5.3e-6
//! on those vectors, 0.7e-6 to 4.3e-6 on random ascending inputs at batch 1, 7, 8, 9 and 1024. The
//! transformer fixture (tests/data): native 1.5e-6, tract 2.8e-6 from PyTorch. The whole-body
//! model: native against tract 3.6e-6 on its vectors, up to 1.7e-5 on the random inputs, which lie
//! far outside its training range. The tests bound the committed vectors by 1e-5 and the random
//! inputs by 5e-5. A pair's result is bitwise the same alone or in any batch, and
//! U(A, B) = U(B, A) bitwise, on either engine; the AVX2 + FMA and portable kernels differ in the
//! last bits (fused multiply-add rounds once).

pub mod chain;
pub mod contract;
pub mod error;
pub mod model;
pub mod native;
pub mod spectra;
pub mod uncertainty;

pub use chain::{chain, fold_order, Chain, Order};
pub use contract::{
    check_recipe, discretization_note, Contract, ContractError, Normalization, RecipeMismatch,
    Unions,
};
pub use error::{UnionError, WeightsError};
pub use model::{
    looks_closed, Engine, ModelInfo, UnionModel, CHUNK, CLOSED_RATIO, EMBEDDED_ONNX,
    EMBEDDED_WHOLE_BODY_ONNX,
};
pub use spectra::{Provenance, TracedSpectrum};
pub use uncertainty::{Calibration, Interval, IntervalRecord};
