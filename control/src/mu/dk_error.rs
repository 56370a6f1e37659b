//! Why a D-K iteration ([`super::dk`]) or one of its D steps ([`super::dstep`]) failed: the one error type
//! of both, in a module of its own so that neither imports the other.

use super::analysis::AnalysisError;
use super::dfit::FitError;
use crate::hinf::HinfError;
use crate::ss::SsError;

/// Why the iteration failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DkError {
    /// A K step failed (an assumption, infeasibility or its check).
    #[error("D-K iteration {iteration}: K step: {source}")]
    Hinf {
        /// The iteration.
        iteration: usize,
        /// The synthesis's error.
        source: HinfError,
    },
    /// A μ sweep failed.
    #[error("D-K: μ sweep: {0}")]
    Analysis(#[from] AnalysisError),
    /// A D-scale fit failed.
    #[error("D-K: {0}")]
    Fit(#[from] FitError),
    /// An interconnection failed.
    #[error("D-K: {0}")]
    Ss(#[from] SsError),
    /// The options are out of range.
    #[error("D-K: {what}")]
    Options {
        /// What is wrong.
        what: &'static str,
    },
}
