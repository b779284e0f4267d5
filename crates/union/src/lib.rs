//! The learned spectral union operator: two Laplace–Beltrami spectra in, the spectrum of the
//! union of the two shapes out (the operator of the paper "Learning Spectral Unions of Partial
//! Deformable 3D Shapes"; the network is `python_train/specunion_train/model.py`'s).
//!
//! A [`UnionModel`] is an ONNX file exported by `python_train` (inputs `lambda_a`, `lambda_b`:
//! f32 (batch, k); output `lambda_union`), run in-process: no Python at run time.
//! [`UnionModel::embedded`] is the model compiled into the binary, [`UnionModel::from_file`]
//! another one (the `*_with` variants take the [`Engine`]).
//!
//! # The contract
//!
//! The file carries its [`Contract`] in `metadata_props` (k, boundary condition, mass,
//! normalization, version, training-data hash), read at load time: the spectra it takes must be
//! computed with the recipe it was trained on, and a [`TracedSpectrum`] computed with another
//! recipe is refused with the `specunion spectrum` flags that would match.
//!
//! [`UnionModel::union`] and [`UnionModel::union_batch`] return spectra whose provenance names
//! both inputs and the model; [`chain()`] folds many parts (the paper's eq. 5). The network is f32;
//! everything around it is f64. Eigenvalues are in 1/length² of the inputs' units.
//!
//! - **Scale equivariance**: under shared-scale normalization the inputs are divided by
//!   s = max(λA_k, λB_k) in f64 before the cast to f32 and the output is multiplied by s, so
//!   U(cλA, cλB) = c U(λA, λB) to f64 rounding: the model does not depend on the shapes' units.
//! - **Commutativity**: both architectures run one network on both orders and add,
//!   z = g(x1, x2) + g(x2, x1); float addition commutes, so U(A, B) and U(B, A) are bitwise
//!   equal (tested).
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
//! embedded models are `python_train`'s `mlp` variant, trained on its wide-world dataset
//! (`world.py`: identities over anny's whole shape space, parts re-meshed on their own, a share
//! given as point clouds) beside the older dataset's rows; `models/README.md` says how they were
//! made.
//!
//! # How sure: a 90 % interval on every union
//!
//! The embedded files carry a spread head beside each network ([`uncertainty`]): every union
//! they predict has an [`Interval`] (`TracedSpectrum::interval`), λᵢ ∈ λ̂ᵢ·exp(±hᵢ), calibrated to
//! cover 90 % of held-out eigenvalues, commutative and scale-free like the union itself; a fold
//! of unions carries its inputs' intervals (in quadrature), and a result whose spread is beyond
//! the training world's 99th percentile has novelty above 1 (the CLI warns).
//!
//! # Chain and associativity
//!
//! The operator is commutative by construction but nothing makes it associative:
//! U(U(A, B), C) and U(A, U(B, C)) differ, by about as much as the model's own error, most of it in
//! the λ1 of nearly closed folds. [`Order::Area`] (largest part first) is offered because each
//! step then adds a smaller part to a larger whole.
//!
//! # Engines
//!
//! [`Engine::Native`], the default, is the forward pass of each architecture `python_train`
//! exports (the `mlp` variant that ships, and the paper's transformer, kept for files of that
//! variant) written out in Rust ([`native`]): f32, the weights read by name from the same ONNX
//! file's initializers (`export.py` names them), every buffer allocated once per chunk of
//! [`native::PAIRS_PER_TASK`] pairs, chunks in parallel on rayon's pool. Its kernels (y = x Wᵀ + b
//! in 6 × 16 register tiles over weights packed in contiguous column panels, GELU with FreeBSD's
//! erf on every lane, attention, LayerNorm) are written in 8-lane vector operations, compiled for
//! AVX2 + FMA when the CPU has them and portably otherwise; they call no closures, which would be
//! compiled without the CPU features. It exists because tract's cost on the transformer's graph is
//! per-node work that neither a fixed batch nor batching amortizes, which left tract several
//! times slower than onnxruntime.
//!
//! [`Engine::Tract`] (`--engine tract`) runs the ONNX graph itself with tract-onnx (any graph with
//! these inputs and outputs) and is kept to check the native pass against. The contract between
//! them (tests/contract.rs), in |Δ| / max(1, |λ|): each engine within 1e-5 of PyTorch's committed
//! vectors, native and tract within 5e-5 of each other on random ascending inputs; a pair's result
//! is bitwise the same alone or in any batch, and U(A, B) = U(B, A) bitwise, on either engine; the
//! AVX2 + FMA and portable kernels differ in the last bits (fused multiply-add rounds once).
//!
//! # Accuracy and speed
//!
//! The numbers live in the reports, not here. Accuracy of the embedded models on the wide world's
//! held-out rows, with the gate, the completion model and chains (rows `*/chain_*`):
//! `python_train/RESULTS_world.md`; on the older dataset's TEST A / TEST B pairs, against the
//! baselines and the models before them, with associativity on triples:
//! `python_train/RESULTS.md`; coverage of the intervals and what the novelty can and cannot flag:
//! `python_train/RESULTS_uncertainty.md`. Pairs per second of both engines against onnxruntime,
//! load times and the engines' agreement: `benches/RESULTS.md` (*Union model: native and tract
//! against onnxruntime*), regenerated by `benches/compare_union.py`.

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
pub use spectra::{weyl_area, Provenance, TracedSpectrum};
pub use uncertainty::{Calibration, Interval, IntervalRecord};
