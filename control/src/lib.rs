//! Control math for rtd, once: the daemon, the simulator's tests and the design tool all use these types.
//!
//! - [`tf::TransferFunction`]: a validated continuous controller (the paper's μ-synthesis K_r is
//!   [`TransferFunction::paper_kr`]); evaluation, poles/zeros, DC gain.
//! - [`discrete::DiscreteController`]: Tustin at the daemon's period, realized as first/second-order
//!   delta-operator sections in f64; per cycle [`DiscreteController::step`] or, with the current limit and
//!   anti-windup, [`DiscreteController::step_limited`] / [`DiscreteController::step_clamped`].
//! - [`excitation`]: the multisine and sweeps that excite a joint for identification (`jog excite`).
//! - [`profile`]: trapezoidal and jerk-limited moves from the current position and velocity, braking to rest,
//!   velocity ramps.
//! - [`spline::Segment`]: cubic Hermite and quintic segments through a trajectory's waypoints.
//! - [`feedforward::Feedforward`]: the nominal model's current for a reference velocity and acceleration.
//! - [`observer::DisturbanceObserver`]: extended-state observer of the lumped disturbance (issue 8).
//! - [`ss`]: state-space realizations, ZOH, interconnections: closed loops for analysis and tests.
//! - [`mu`]: the structured uncertainty of the joint and μ analysis (upper and lower bounds, D-scales).
//! - [`riccati`], [`sign`]: the continuous algebraic Riccati and Lyapunov equations (matrix sign function).
//!
//! # The realization, and why
//! K_r = (173.7 s² + 362.6 s + 95.88)/(s³ + 61.22 s² + 2430 s + 2.414) has a slow pole at −9.934e-4 rad/s
//! (poles −30.61 ± 38.64j, zeros −1.776 and −0.311). At 1 kHz Tustin maps it to z = 1 − ε with ε = 9.93e-7.
//! In direct form (coefficients of z-polynomials) the DC gain 95.88/2.414 = 39.72 A/rad is a ratio of two
//! sums of order 1e-9 and 1e-7 formed from coefficients of order 1: with the coefficients rounded to 10
//! significant digits it comes out 46.5 at 1 kHz (+17 %), and in f32 the 1 kHz pole lands exactly on z = 1
//! (at 500 Hz the DC gain comes out ~12 instead of 39.7); the test
//! `naive_direct_form_in_f32_puts_a_pole_on_the_unit_circle` shows both. This crate instead maps every root
//! in closed form to ε = 1 − z, groups them into sections written in δ = z − 1 (whose coefficients are sums
//! and products of ε's), and runs each as a transposed direct form with accumulators. Measured: frequency
//! response equal to the continuous one at the Tustin-warped frequency to < 1e-9 relative at 1 kHz and 500
//! Hz; DC gain to 1e-14; step response following the matrix-exponential solution to 3000 s (7e-4 of the peak
//! in the first 10 s, the O(T²) Tustin error).
//!
//! # What this crate deliberately does not do
//! No I/O, no clocks or timing (the caller passes the period at construction and calls `step` once per
//! cycle), no limits policy (the caller owns the current, velocity and position limits and decides what
//! saturation means for safety), no logging. Per-cycle methods do not allocate; constructors and [`ss`]
//! (startup, analysis) do.
//!
//! # Example
//! ```
//! use rtd_control::{DiscreteController, TransferFunction};
//! use rtd_control::profile::TrapezoidProfile;
//!
//! let kr = TransferFunction::paper_kr();
//! let mut ctrl = DiscreteController::tustin(&kr, 1e-3)?; // 1 kHz
//! assert!((ctrl.dc_gain().unwrap() - 95.88 / 2.414).abs() < 1e-9);
//!
//! let profile = TrapezoidProfile::plan(0.0, 0.0, 1.5 * std::f64::consts::PI, 12.0, 60.0)?;
//! let measured_rad = 0.0;
//! let reference = profile.sample(0.010); // 10 ms into the move
//! let iq_a = ctrl.step_limited(reference.pos - measured_rad, 10.0); // ±10 A, anti-windup
//! assert!(iq_a.abs() <= 10.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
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

pub mod balred;
pub mod discrete;
pub mod excitation;
pub mod feedforward;
pub mod hinf;
pub mod mu;
pub mod observer;
mod poly;
pub mod profile;
pub mod riccati;
pub mod sign;
pub mod spline;
pub mod ss;
pub mod tf;

pub use discrete::{DiscreteController, DiscretizeError, MAX_ORDER, ResetError, SectionCoefficients};
pub use feedforward::{Feedforward, FeedforwardError};
/// Complex numbers used for `s` and `z` (re-exported so callers need no direct `num-complex` dependency).
pub use num_complex::Complex64 as Complex;
pub use poly::RootsError;
pub use tf::{TfError, TransferFunction};
