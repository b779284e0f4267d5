//! Errors of the body decoder and the refinement.

/// What can go wrong between a spectrum and a body.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    #[error("decoder {decoder}: {message} (export it with python_train's reconstruct.py)")]
    Format { decoder: String, message: String },
    #[error("{label}: {found} eigenvalues, the decoder takes k = {expected}")]
    Length {
        label: String,
        expected: usize,
        found: usize,
    },
    #[error(
        "{label}: eigenvalue {index} is {value}; λ2..λk must be positive finite numbers (a \
         spectrum of the decoder's recipe, in 1/m²)"
    )]
    Eigenvalue {
        label: String,
        index: usize,
        value: f64,
    },
    #[error("the body: {0}")]
    Body(String),
}
