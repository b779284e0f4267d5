//! Shape from spectrum: a body on the template's connectivity, in metres, in the rest pose, whose
//! Laplace–Beltrami spectrum matches a given one (the first use of a union spectrum in the paper's
//! §6.1, after Marin et al., "Instant recovery of shape from spectrum via latent space
//! connections", 3DV 2019).
//!
//! Bodies are in anny's frame: z up, metres. Two stages ([`reconstruct`]):
//! 1. **A learned start** ([`BodyDecoder`]): an MLP from the spectrum (ln λ2..λk, in 1/m²: the
//!    eigenvalues carry the size) to the code of a PCA basis of rest-pose anny bodies over anny's
//!    whole shape space; the code decodes to a body.
//! 2. **Spectral refinement** ([`refine()`]): Levenberg–Marquardt on the code, with the eigenvalue
//!    derivatives dλᵢ = φᵢᵀ(dS − λᵢ dM)φᵢ through the basis and a Gaussian prior on the code, until
//!    the body's own spectrum (computed as `specunion spectrum` computes any) matches the target.
//!
//! What a spectrum gives back and what it cannot: isometries leave it unchanged, so no pose (the
//! body comes in the rest pose), no mirror image (left and right may swap) and no rigid motion;
//! twenty eigenvalues carry the coarse shape (size, proportions, girth), not fine detail.
//! Accuracy, on identities no stage was fitted on: `python_train/RESULTS_reconstruct.md`.
//!
//! ```no_run
//! use reconstruct::{reconstruct, BodyDecoder, RefineOptions};
//!
//! let decoder = BodyDecoder::embedded()?;
//! let target: Vec<f64> = vec![/* 20 eigenvalues of a complete body, Dirichlet, lumped, 1/m² */];
//! let body = reconstruct(&decoder, &target, "scan.ply", Some(&RefineOptions::default()))?;
//! println!("{} m tall, {:.2} % off the target spectrum", body.height, 100.0 * body.misfit);
//! # Ok::<(), reconstruct::ReconstructError>(())
//! ```

pub mod decoder;
pub mod error;
pub mod refine;
pub mod write;

use std::time::Instant;

pub use decoder::{BodyDecoder, DecoderInfo, EMBEDDED_DECODER};
pub use error::ReconstructError;
pub use refine::{misfit, refine, weights_from_log_sd, RefineOptions, Refinement};
pub use write::{write, BodyFormat};

use spectrum::{compute_spectrum, EigenOptions, Mesh};

/// A body reconstructed from a spectrum.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Reconstruction {
    /// The spectrum asked for.
    pub target: Vec<f64>,
    /// The body's own spectrum (the decoder's recipe).
    pub eigenvalues: Vec<f64>,
    /// Mean |λᵢ − tᵢ| / tᵢ over λ2..λk: of the network's body, and of the result.
    pub start_misfit: f64,
    pub misfit: f64,
    /// The network's code, and the result's (whitened: a priori N(0, I)).
    pub start_code: Vec<f64>,
    pub code: Vec<f64>,
    /// Accepted refinement steps and eigensolves (0 and 1 without refinement).
    pub iterations: usize,
    pub solves: usize,
    pub seconds: f64,
    /// Height (extent along z, anny's up axis, m) and surface area (m²) of the body.
    pub height: f64,
    pub area: f64,
    /// The body: the template's connectivity at the result's positions.
    #[serde(skip)]
    pub mesh: Mesh,
}

/// Above this misfit (mean relative, λ2..λk) a result is warned about: no body of the decoder's
/// space has that spectrum (held-out bodies end at 0.4–0.6 %).
pub const IMPLAUSIBLE_MISFIT: f64 = 0.05;

/// Above this root mean square of the whitened code a result is warned about: the body lies
/// beyond three standard deviations of the training bodies on average.
pub const IMPLAUSIBLE_CODE: f64 = 3.0;

impl Reconstruction {
    /// (λᵢ − tᵢ) / tᵢ per eigenvalue, 0 where the target is 0 (a closed body's λ1, not fitted).
    pub fn residual(&self) -> Vec<f64> {
        self.eigenvalues
            .iter()
            .zip(&self.target)
            .map(|(l, t)| if *t > 0.0 { (l - t) / t } else { 0.0 })
            .collect()
    }

    /// The root mean square of the whitened code.
    pub fn code_rms(&self) -> f64 {
        (self.code.iter().map(|c| c * c).sum::<f64>() / self.code.len().max(1) as f64).sqrt()
    }

    /// A warning for a result called `label` that is not a body the decoder can vouch for (its
    /// spectrum far from the target, or its code far outside the training bodies'), None otherwise.
    pub fn warning(&self, label: &str) -> Option<String> {
        let (misfit, rms) = (self.misfit, self.code_rms());
        (misfit > IMPLAUSIBLE_MISFIT || rms > IMPLAUSIBLE_CODE).then(|| {
            format!(
                "{label}: the body is a guess: its spectrum is {:.1} % off the target and its code \
                 {rms:.1} standard deviations (rms) from the training bodies' mean: the spectrum is \
                 not that of a body like the training ones (a complete human body, Dirichlet, in \
                 metres)",
                100.0 * misfit
            )
        })
    }
}

/// The body of `target` (k eigenvalues of the decoder's recipe, in 1/m²): the network's code,
/// refined when `refine_options` is given. `label` names the spectrum in errors.
pub fn reconstruct(
    decoder: &BodyDecoder,
    target: &[f64],
    label: &str,
    refine_options: Option<&RefineOptions>,
) -> Result<Reconstruction, ReconstructError> {
    let clock = Instant::now();
    let start_code = decoder.code(target, label)?;
    let (code, eigenvalues, start_misfit, iterations, solves, mesh) = match refine_options {
        Some(options) => {
            let r = refine(decoder, target, &start_code, options)?;
            (
                r.code,
                r.eigenvalues,
                r.start_misfit,
                r.iterations,
                r.solves,
                r.mesh,
            )
        }
        None => {
            let mesh = decoder.mesh(&start_code)?;
            let (s, _) = compute_spectrum(
                &mesh,
                &decoder.info().recipe,
                &EigenOptions::default(),
                false,
            )
            .map_err(|e| ReconstructError::Body(e.to_string()))?;
            let m = misfit(&s.eigenvalues, target);
            (start_code.clone(), s.eigenvalues, m, 0, 1, mesh)
        }
    };
    let (lo, hi) = mesh
        .positions()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[2]), hi.max(p[2]))
        });
    Ok(Reconstruction {
        target: target.to_vec(),
        misfit: misfit(&eigenvalues, target),
        eigenvalues,
        start_misfit,
        start_code,
        code,
        iterations,
        solves,
        seconds: clock.elapsed().as_secs_f64(),
        height: hi - lo,
        area: mesh.area(),
        mesh,
    })
}
