//! Structured singular value (μ) analysis of the joint's loop, and its pieces.
//!
//! - [`structure`]: the block structure of Δ (real and complex scalars, full complex blocks);
//! - [`joint`]: the ±20 % on J, k_t, k_b of the paper pulled out of the plant as an LFT, and the
//!   generalized plant of robust performance with the paper's weights;
//! - [`upper`]: the D-scaled upper bound at one frequency (Osborne, then descent on σ̄);
//! - [`lower`]: lower bounds (Packard–Doyle power iteration; a real-parameter search);
//! - [`analysis`]: μ for robust stability and robust performance over frequency for a controller;
//! - [`dfit`]: stable, minimum-phase rational fits of the frequency-wise D-scales;
//! - [`dstep`]: the D step (the fits refined against the scaled peak of the current loop);
//! - [`dk`]: μ-synthesis by D-K iteration (fitted D-scales absorbed into the plant, H∞ K steps).
//!
//! Everything here is offline design code on nalgebra (it allocates); nothing runs per cycle.
//! Independent check: `tools/joint-design/crosscheck/check_mu.py` (an LMI per frequency in cvxpy).

pub mod analysis;
pub mod dfit;
pub mod dk;
pub mod dk_error;
pub mod dstep;
pub mod joint;
pub mod lower;
pub mod structure;
pub mod upper;

#[cfg(test)]
mod dk_tests;
#[cfg(test)]
mod tests;
