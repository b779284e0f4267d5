//! What can go wrong between a model file, two spectra and their union.

use std::path::PathBuf;

use crate::contract::{ContractError, RecipeMismatch};

/// Any failure of the union crate. Messages are one line and say what to do.
#[derive(Debug, thiserror::Error)]
pub enum UnionError {
    #[error("{}: cannot read the model: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The bytes are not an ONNX model tract can run (the message is tract's, with its causes).
    #[error("{model}: not a usable ONNX union model: {message}")]
    Load { model: String, message: String },
    /// The native engine cannot use the file's weights (a file from another exporter, or
    /// another architecture); the tract engine may still run it.
    #[error("{model}: {source} (the tract engine, `--engine tract`, runs any graph)")]
    Weights { model: String, source: WeightsError },
    #[error("{model}: {source}")]
    Contract {
        model: String,
        source: ContractError,
    },
    #[error("{label}: {source}")]
    Recipe {
        label: String,
        source: RecipeMismatch,
    },
    #[error("{label}: {found} eigenvalues, the model takes exactly {expected}{hint}")]
    Length {
        label: String,
        expected: usize,
        found: usize,
        /// Why there are fewer, when known.
        hint: &'static str,
    },
    #[error("{label}: eigenvalue {index} is {value}, not a finite number")]
    NonFinite {
        label: String,
        index: usize,
        value: f64,
    },
    #[error(
        "{label}: the eigenvalues are not ascending (λ{} = {} > λ{} = {})",
        index,
        previous,
        index + 1,
        value
    )]
    NotAscending {
        label: String,
        index: usize,
        previous: f64,
        value: f64,
    },
    #[error(
        "{a} and {b}: the largest eigenvalue of both is {scale}; the model normalizes by it and \
         needs it positive"
    )]
    ZeroScale { a: String, b: String, scale: f64 },
    #[error("inference failed: {0}")]
    Inference(String),
    /// The two models of a gate ([`crate::UnionModel::with_whole_body`]) do not fit together.
    #[error("{whole_body} cannot serve behind {general}'s gate: {reason}")]
    Gate {
        general: String,
        whole_body: String,
        reason: String,
    },
    #[error("a chain needs at least two parts, got {0}")]
    TooFewParts(usize),
}

/// Why the native forward pass cannot read a model file's weights.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WeightsError {
    #[error(
        "the weights have no initializer `{0}` (nor `{0}.T`); export the model with \
         python_train's export.py, which names them"
    )]
    Missing(String),
    #[error("initializer `{name}` has shape {found:?}, the architecture needs {expected:?}")]
    Shape {
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    #[error("initializer `{name}` is {what}, not float32 data in the file")]
    Data { name: String, what: String },
    #[error("metadata_props `model_config` {0}")]
    Config(String),
    #[error("initializer `{0}` is a layer that `model_config` does not have")]
    Extra(String),
}
