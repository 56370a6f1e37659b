//! Control math for rtd, once: continuous transfer functions, their Tustin discretization into a well-conditioned
//! realization, saturation with anti-windup.
//!
//! - [`tf::TransferFunction`]: validated continuous controller (the paper's K_r is [`tf::TransferFunction::paper_kr`]),
//!   evaluation, poles/zeros, DC gain.
//! - [`discrete::DiscreteController`]: Tustin at the daemon's period, realized as delta-operator sections that store
//!   `ε = 1 − z` of each pole directly (K_r's slow pole: ε ≈ 9.93e-7 at 1 kHz), in f64. See the module docs for the
//!   numbers behind that choice.
//!
//! What this crate deliberately does not do: no I/O, no clocks or timing (the caller passes periods and steps once
//! per cycle), no limits policy (the caller owns the current limit and decides what saturation means for safety),
//! no logging. Per-cycle methods do not allocate; constructors (startup) may.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]
#![warn(missing_docs)]

pub mod discrete;
pub mod feedforward;
mod poly;
pub mod profile;
pub mod ss;
pub mod tf;

pub use discrete::{DiscreteController, DiscretizeError, MAX_ORDER, ResetError, SectionCoefficients};
/// Complex numbers used for `s` and `z` (re-exported so callers need no direct `num-complex` dependency).
pub use num_complex::Complex64 as Complex;
pub use poly::RootsError;
pub use tf::{TfError, TransferFunction};
