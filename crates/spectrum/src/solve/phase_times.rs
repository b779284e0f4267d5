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

/// Seconds per phase, and since the solver began (the rest of the total: setup, allocation).
pub(crate) struct PhaseTimes {
    #[cfg(feature = "phase-times")]
    seconds: [f64; 5],
    #[cfg(feature = "phase-times")]
    began: std::time::Instant,
}

impl Default for PhaseTimes {
    fn default() -> Self {
        Self {
            #[cfg(feature = "phase-times")]
            seconds: [0.0; 5],
            #[cfg(feature = "phase-times")]
            began: std::time::Instant::now(),
        }
    }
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
            let total = self.began.elapsed().as_secs_f64();
            let rest = total - self.seconds.iter().sum::<f64>();
            eprintln!(
                "phase times (s), n = {n}, {solves} solves: {}, other {rest:.4} (total {total:.4})",
                phases.join(", ")
            );
        }
        let _ = (n, solves, NAMES);
    }
}
