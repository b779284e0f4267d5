//! What can go wrong between a localization model file and a spectrum.

/// Any failure of the localize crate. Messages are one line and say what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum LocalizeError {
    #[error("{path}: cannot read the localization model: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    /// Not a safetensors file, or one without the tensors and metadata this crate reads.
    #[error("{model}: not a specunion localization model: {message}")]
    Format { model: String, message: String },
    #[error("{label}: {found} eigenvalues, the localization model takes exactly {expected}")]
    Length {
        label: String,
        expected: usize,
        found: usize,
    },
    #[error("{label}: eigenvalue {index} is {value}; the model needs finite, non-negative, ascending eigenvalues")]
    BadEigenvalue {
        label: String,
        index: usize,
        value: f64,
    },
    #[error("{label}: the largest eigenvalue is {value}; the spectrum is degenerate (all zero?)")]
    Degenerate { label: String, value: f64 },
    /// The template route ([`crate::through_template`]) could not compute a region's spectrum.
    #[error("{label}: through the template: {reason}")]
    Region { label: String, reason: String },
    #[error("{label}: {found} vertices, the model's template has {expected}")]
    TemplateMismatch {
        label: String,
        expected: usize,
        found: usize,
    },
}
