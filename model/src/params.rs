//! The joint's physical parameters (paper, Section 4) and their seeded ±rel sampling.
//!
//! The paper's model is written on the joint side (x = [θ_j, θ̇_j]) but its parameters are the motor's:
//! `J` is the rotor inertia, `k_b` the motor's viscous damping, `k_t` the torque constant, all on the
//! motor shaft, and `I` the harmonic drive's reduction. `K_d` is the oil-stirring coefficient of Eq. 39
//! (motor-shaft torque per joint-side rad/s, see [`crate::oil`]). This module holds values only: the
//! dynamics (and `JointParams::coefficients`, the model's `a` and `b`) live in the plant module.

use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Largest relative spread accepted by [`JointParams::sample`]; larger values are clamped so that a
/// sampled parameter stays strictly positive.
pub const MAX_SAMPLE_REL: f64 = 0.95;

/// Physical parameters of one joint (paper Eq. 27–39).
///
/// All values are SI. The defaults of [`JointParams::paper_nominal`] are the paper's nominal values with
/// `K_d = 0`; use [`crate::oil::rated_depth_oil_damping`] (or [`crate::oil::OilLossGeometry::damping`])
/// to fill `oil_damping_nms_per_rad` for an oil-filled joint at depth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointParams {
    /// `J`: rotor moment of inertia on the motor shaft, kg·m² (> 0; paper 9.6e-6).
    pub inertia_kgm2: f64,
    /// `k_t`: motor torque constant, N·m/A (> 0; paper 0.132).
    pub torque_constant_nm_per_a: f64,
    /// `k_b`: motor viscous damping, N·m·s/rad on the motor shaft (≥ 0; paper 2e-5).
    pub viscous_damping_nms_per_rad: f64,
    /// `I`: reduction ratio of the harmonic drive, motor turns per joint turn (> 0; paper 80).
    pub gear_ratio: f64,
    /// `K_d`: oil-stirring loss coefficient of Eq. 39, motor-shaft N·m per joint-side rad/s (≥ 0;
    /// 0 for a dry joint). It enters the model as `(k_b I + K_d) / (J I)`.
    pub oil_damping_nms_per_rad: f64,
}

/// A parameter set that cannot describe a physical joint.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// `J`, `k_t` or `I` is not a finite number > 0.
    #[error("{name} must be finite and > 0, got {value}")]
    NotPositive {
        /// Field name in [`JointParams`].
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// `k_b` or `K_d` is not a finite number ≥ 0.
    #[error("{name} must be finite and >= 0, got {value}")]
    Negative {
        /// Field name in [`JointParams`].
        name: &'static str,
        /// The offending value.
        value: f64,
    },
}

impl JointParams {
    /// The paper's nominal joint: J = 9.6e-6 kg·m², k_t = 0.132 N·m/A, k_b = 2e-5 N·m·s/rad, I = 80,
    /// K_d = 0.
    #[must_use]
    pub const fn paper_nominal() -> Self {
        Self {
            inertia_kgm2: 9.6e-6,
            torque_constant_nm_per_a: 0.132,
            viscous_damping_nms_per_rad: 2e-5,
            gear_ratio: 80.0,
            oil_damping_nms_per_rad: 0.0,
        }
    }

    /// The paper's nominal joint with J, k_t and k_b each drawn uniformly in `[(1 − rel)·x, (1 + rel)·x]`
    /// (the paper uses `rel = 0.2`, Eq. 41). Shorthand for `paper_nominal().sample_around(..)`.
    #[must_use]
    pub fn sample(seed: u64, index: u32, rel: f64) -> Self {
        Self::paper_nominal().sample_around(seed, index, rel)
    }

    /// `self` with J, k_t and k_b each drawn uniformly within `±rel` of their values in `self`; `I` and
    /// `K_d` are kept.
    ///
    /// Deterministic per `(seed, index)`: plant number `index` of an ensemble comes from PCG-64 stream
    /// `index` seeded with `seed`, independent of how many other plants are drawn. `rel` is clamped to
    /// `[0, MAX_SAMPLE_REL]` (NaN counts as 0) so that every parameter stays positive.
    #[must_use]
    pub fn sample_around(&self, seed: u64, index: u32, rel: f64) -> Self {
        let rel = if rel.is_nan() {
            0.0
        } else {
            rel.clamp(0.0, MAX_SAMPLE_REL)
        };
        let mut rng = Pcg64::new(u128::from(seed), u128::from(index));
        let mut draw = |x: f64| {
            let factor: f64 = rng.random_range(-1.0..=1.0);
            x * (1.0 + rel * factor)
        };
        Self {
            inertia_kgm2: draw(self.inertia_kgm2),
            torque_constant_nm_per_a: draw(self.torque_constant_nm_per_a),
            viscous_damping_nms_per_rad: draw(self.viscous_damping_nms_per_rad),
            ..*self
        }
    }

    /// `self` with `K_d` replaced.
    #[must_use]
    pub const fn with_oil_damping(self, oil_damping_nms_per_rad: f64) -> Self {
        Self {
            oil_damping_nms_per_rad,
            ..self
        }
    }

    /// Checks that the parameters describe a physical joint.
    ///
    /// # Errors
    /// [`ParamsError`] names the first field that is out of range (NaN fails every check).
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = [
            ("inertia_kgm2", self.inertia_kgm2),
            ("torque_constant_nm_per_a", self.torque_constant_nm_per_a),
            ("gear_ratio", self.gear_ratio),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::NotPositive { name, value });
            }
        }
        let non_negative = [
            ("viscous_damping_nms_per_rad", self.viscous_damping_nms_per_rad),
            ("oil_damping_nms_per_rad", self.oil_damping_nms_per_rad),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::Negative { name, value });
            }
        }
        Ok(())
    }
}

impl Default for JointParams {
    fn default() -> Self {
        Self::paper_nominal()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_is_deterministic_per_seed_and_index() {
        let a = JointParams::sample(7, 3, 0.2);
        let b = JointParams::sample(7, 3, 0.2);
        assert_eq!(a, b);
        assert_ne!(a, JointParams::sample(7, 4, 0.2));
        assert_ne!(a, JointParams::sample(8, 3, 0.2));
    }

    #[test]
    fn samples_stay_within_bounds_and_spread_over_them() {
        let nominal = JointParams::paper_nominal();
        let rel = 0.2;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for index in 0..2000 {
            let p = JointParams::sample(42, index, rel);
            let pairs = [
                (p.inertia_kgm2, nominal.inertia_kgm2),
                (p.torque_constant_nm_per_a, nominal.torque_constant_nm_per_a),
                (p.viscous_damping_nms_per_rad, nominal.viscous_damping_nms_per_rad),
            ];
            for (k, (x, x0)) in pairs.into_iter().enumerate() {
                let r = x / x0 - 1.0;
                assert!(r.abs() <= rel + 1e-12, "index {index} param {k}: {r}");
                lo[k] = lo[k].min(r);
                hi[k] = hi[k].max(r);
            }
            assert_eq!(p.gear_ratio, nominal.gear_ratio);
            assert_eq!(p.oil_damping_nms_per_rad, nominal.oil_damping_nms_per_rad);
        }
        // Uniform over the band: 2000 draws come within 1 % of both edges.
        for k in 0..3 {
            assert!(lo[k] < -0.19 && hi[k] > 0.19, "param {k}: [{}, {}]", lo[k], hi[k]);
        }
    }

    #[test]
    fn zero_and_nan_rel_give_the_base_values() {
        let base = JointParams::paper_nominal().with_oil_damping(0.01);
        assert_eq!(base.sample_around(1, 1, 0.0), base);
        assert_eq!(base.sample_around(1, 1, f64::NAN), base);
        let p = base.sample_around(1, 1, 5.0);
        assert!(p.validate().is_ok(), "rel is clamped, parameters stay positive");
    }

    #[test]
    fn validate_rejects_unphysical_values() {
        assert!(JointParams::paper_nominal().validate().is_ok());
        let p = JointParams {
            inertia_kgm2: 0.0,
            ..JointParams::paper_nominal()
        };
        assert!(matches!(
            p.validate(),
            Err(ParamsError::NotPositive {
                name: "inertia_kgm2",
                ..
            })
        ));
        let p = JointParams::paper_nominal().with_oil_damping(f64::NAN);
        assert!(matches!(
            p.validate(),
            Err(ParamsError::Negative {
                name: "oil_damping_nms_per_rad",
                ..
            })
        ));
    }
}
