//! `joint-design identify`: the joint model fitted to a recording of an excitation (`jog excite` recorded by
//! `rtd-log record`).
//!
//! The steps, one module each:
//! - [`data`]: the recording's samples of one joint (rtd-log's reader; the contiguous runs of state `seq`);
//! - [`current`]: the motor board's current loop, a dead time followed by a first-order lag, fitted to the
//!   measured i_q against the commanded one (nonlinear least squares on a grid, then refined);
//! - [`mechanics`]: `J`, the total viscous coefficient `k_b·I + K_d`, the Coulomb friction and a constant
//!   torque, by linear least squares on the time data: the equation of motion
//!   `J·I·θ̈ + (k_b·I + K_d)·θ̇ + c·sign(θ̇) + d₀ = k_t·i` is weighted over each sample's triangle
//!   `[t_{k−1}, t_{k+1}]` (so the second difference of the position is exact, and the current's integral is
//!   taken in closed form from the fitted current loop: no filter delay to correct), then every column is
//!   smoothed by the same symmetric window (zero phase, so again no delay);
//! - [`stats`]: least squares with heteroskedasticity-and-autocorrelation-consistent (Newey–West) covariance:
//!   the residuals of smoothed data are correlated over the window, and plain `σ²(XᵀX)⁻¹` would be too
//!   narrow by about the window's length;
//! - [`estimate`]: the parameters and their intervals from the fits, [`estimate::identify`] the whole;
//! - [`simulate`]: the validation experiment on rtd-model's joint in process;
//! - [`snippet`]: the result as TOML (the format below);
//! - [`plot`]: the fit and its residuals.
//!
//! `k_t` cannot be identified from i_q and the position alone: the data fix `b = k_t/(J·I)` and
//! `a = (k_b·I + K_d)/(J·I)`, and any `k_t` with `J ∝ k_t` fits equally well. So `identify` takes `k_t` from
//! the motor's datasheet (`--torque-constant`, default the paper's 0.132 N·m/A) and reports `J` and the viscous
//! coefficient for it; `a` and `b` are reported too, and they need no `k_t`. Likewise the total viscous
//! coefficient is what the data give; the oil loss is `K_d = total − k_b·I` with `k_b` from `--viscous-damping`
//! (default the paper's 2e-5, or the value identified on the joint at the surface, where `K_d ≈ 0`).
//!
//! # The output snippet (the format `joint-design synthesize` reads)
//!
//! ```toml
//! # joint-design identify run.mcap: joint "wrist" (0), 49 812 samples in 1 run(s)
//! [joint]                                    # rtd-model's JointParams, as analyze's and synthesize's [joint]
//! inertia_kgm2 = 9.83e-6                     # identified (for the given k_t)
//! torque_constant_nm_per_a = 0.132           # given: --torque-constant
//! viscous_damping_nms_per_rad = 2e-5         # given: --viscous-damping (k_b)
//! gear_ratio = 80.0                          # from the recording's daemon info
//! oil_damping_nms_per_rad = 0.01101          # identified total − k_b·I
//!
//! [current_loop]                             # as analyze's [current_loop]: the dominant of the two parts,
//! kind = "lag"                               # with the other one's time added (dead time + lag ≈ either)
//! time_constant_s = 0.00155
//!
//! [identified]                               # every fitted parameter: value and 95 % interval
//! interval = "95 %, Newey-West covariance of the least squares (current loop: of its linearization)"
//! inertia_kgm2 = { value = 9.83e-6, low = 9.80e-6, high = 9.86e-6 }
//! viscous_total_nms_per_rad = { value = 0.01261, low = 0.01255, high = 0.01267 }   # k_b·I + K_d
//! oil_damping_nms_per_rad = { value = 0.01101, low = 0.01095, high = 0.01107 }     # total − given k_b·I
//! coulomb_nm = { value = 1.2e-5, low = -3.1e-5, high = 5.5e-5 }        # motor-shaft N·m
//! offset_nm = { value = -2.0e-6, low = -9.0e-6, high = 5.0e-6 }        # constant torque, motor shaft
//! a_per_s = { value = 16.4, low = 16.3, high = 16.5 }                  # (k_b·I + K_d)/(J·I)
//! b_rad_s2_per_a = { value = 168.0, low = 167.5, high = 168.5 }        # k_t/(J·I)
//! current_delay_s = { value = 3.0e-4, low = 2.9e-4, high = 3.1e-4 }    # command → current, incl. the bus
//! current_lag_s = { value = 1.25e-3, low = 1.24e-3, high = 1.26e-3 }
//! samples = 49812
//! residual_rms_rad_s2 = 0.41
//! ```
//!
//! Units are rtd-model's: J in kg·m² on the motor shaft, viscous coefficients in motor-shaft N·m per
//! joint-side rad/s (as `K_d` in Eq. 39), torques on the motor shaft. Every interval is two-sided 95 %
//! (`value ± 1.96 σ`). The `[identified]` table is [`snippet::Identified`]; a reader that wants the intervals
//! deserializes [`snippet::Snippet`].
//!
//! What it does not do: identify `k_t` (see above), a load-dependent or position-dependent friction, or the
//! resolver's errors; or drive the joint (that is `jog excite`).

pub mod current;
pub mod data;
pub mod estimate;
pub mod mechanics;
pub mod simulate;
pub mod snippet;
pub mod stats;
pub mod systematic;
pub mod validate;
