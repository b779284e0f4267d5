//! Wall time of each phase of the shift-invert eigensolver, for tuning: with the crate feature
//! `phase-times` each solve prints one line to stderr
//! (`cargo run --release -p specunion-spectrum --features phase-times --example profile -- MESH`);
//! without it the timer is empty and costs nothing.

/// The phases of [`crate::lanczos`].
#[derive(Clone, Copy)]
pub(crate) enum Phase {
    /// Symbolic analysis (AMD, memoized per pattern) and numeric Cholesky factorization.
    Factor,
    /// `M x` and the block solves with the factor.
    Solve,
    /// Orthogonalizing each new block against the basis, and within itself.
    Orthogonalize,
    /// The projected eigenproblem and the residuals, after every block.
    RayleighRitz,
    /// Thick restarts (the basis times the kept Ritz vectors).
    Restart,
}

const NAMES: [&str; 5] = [
    "factor",
    "solve",
    "orthogonalize",
    "rayleigh-ritz",
    "restart",
];

/// Seconds per phase.
#[derive(Default)]
pub(crate) struct PhaseTimes {
    #[cfg(feature = "phase-times")]
    seconds: [f64; 5],
}

/// A started phase ([`PhaseTimes::start`]).
pub(crate) struct Started {
    #[cfg(feature = "phase-times")]
    at: std::time::Instant,
}

impl PhaseTimes {
    #[inline]
    pub(crate) fn start(&self) -> Started {
        Started {
            #[cfg(feature = "phase-times")]
            at: std::time::Instant::now(),
        }
    }

    #[inline]
    pub(crate) fn stop(&mut self, phase: Phase, started: Started) {
        #[cfg(feature = "phase-times")]
        {
            self.seconds[phase as usize] += started.at.elapsed().as_secs_f64();
        }
        let _ = (phase, started);
    }

    /// Prints the totals to stderr (with the feature).
    pub(crate) fn report(&self, n: usize, solves: usize) {
        #[cfg(feature = "phase-times")]
        {
            let phases: Vec<String> = NAMES
                .iter()
                .zip(self.seconds)
                .map(|(name, s)| format!("{name} {s:.4}"))
                .collect();
            eprintln!(
                "phase times (s), n = {n}, {solves} solves: {}",
                phases.join(", ")
            );
        }
        let _ = (n, solves, NAMES);
    }
}
