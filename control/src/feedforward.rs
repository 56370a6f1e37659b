//! Model-based current feedforward from the reference motion, on the paper's nominal joint model (Eq. 38):
//!
//! ```text
//! θ̈ = −a θ̇ + b i_q,   a = (k_b I + K_d)/(J I),   b = k_t/(J I)
//! ⇒  i_ff = (θ̈_ref + a θ̇_ref)/b = (J I θ̈_ref + (k_b I + K_d) θ̇_ref)/k_t
//! ```
//!
//! (joint-side rad/s and rad/s², i_q in A). The coefficients come from `rtd_model`
//! ([`JointParams::coefficients`]), the one place the physics lives. The caller switches it: hold an
//! `Option<Feedforward>` and add [`Feedforward::current`] to the feedback output (before the current limit)
//! only when it is `Some`. Not here: disturbance compensation (loads, seal friction are unknown inputs),
//! limits.

use rtd_model::{JointParams, LinearCoefficients, params::ParamsError};

/// Why a feedforward could not be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FeedforwardError {
    /// The joint parameters are not physical.
    #[error("joint parameters: {0}")]
    Params(#[from] ParamsError),
    /// `a` is not finite and ≥ 0, or `b` not finite and > 0.
    #[error("model coefficients a = {a_per_s} 1/s, b = {b_rad_s2_per_a} rad/s² per A are out of range")]
    Coefficients {
        /// Velocity decay rate, 1/s.
        a_per_s: f64,
        /// Acceleration per ampere, rad/s² per A.
        b_rad_s2_per_a: f64,
    },
}

/// `i_ff = (acc + a·vel)/b` for a nominal joint. `Copy`; [`Feedforward::current`] is two multiply-adds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedforward {
    /// `a/b`: A per rad/s.
    per_velocity_a_s_per_rad: f64,
    /// `1/b`: A per rad/s².
    per_acceleration_a_s2_per_rad: f64,
}

impl Feedforward {
    /// From the nominal joint parameters (validated).
    ///
    /// # Errors
    /// [`FeedforwardError::Params`] if `params` is not physical.
    pub fn from_params(params: &JointParams) -> Result<Self, FeedforwardError> {
        params.validate()?;
        Self::from_coefficients(params.coefficients())
    }

    /// From the model coefficients directly.
    ///
    /// # Errors
    /// [`FeedforwardError::Coefficients`] unless `a` is finite and ≥ 0 and `b` finite and > 0.
    pub fn from_coefficients(c: LinearCoefficients) -> Result<Self, FeedforwardError> {
        let (a, b) = (c.a_per_s, c.b_rad_s2_per_a);
        if !(a.is_finite() && a >= 0.0 && b.is_finite() && b > 0.0) {
            return Err(FeedforwardError::Coefficients {
                a_per_s: a,
                b_rad_s2_per_a: b,
            });
        }
        Ok(Self {
            per_velocity_a_s_per_rad: a / b,
            per_acceleration_a_s2_per_rad: 1.0 / b,
        })
    }

    /// Feedforward current, A, for the reference velocity (rad/s) and acceleration (rad/s²), joint side.
    #[inline]
    #[must_use]
    pub fn current(&self, vel_rad_s: f64, acc_rad_s2: f64) -> f64 {
        self.per_acceleration_a_s2_per_rad * acc_rad_s2 + self.per_velocity_a_s_per_rad * vel_rad_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discrete::DiscreteController;
    use crate::profile::JerkLimitedProfile;
    use crate::tf::TransferFunction;
    use rtd_model::{JointPlant, PlantState};

    #[test]
    fn matches_the_parameter_formula() {
        let p = JointParams::paper_nominal().with_oil_damping(3e-4);
        let ff = Feedforward::from_params(&p).unwrap();
        let (vel, acc) = (2.0, 30.0);
        let want = (p.inertia_kgm2 * p.gear_ratio * acc
            + (p.viscous_damping_nms_per_rad * p.gear_ratio + p.oil_damping_nms_per_rad) * vel)
            / p.torque_constant_nm_per_a;
        assert!((ff.current(vel, acc) / want - 1.0).abs() < 1e-14);
    }

    #[test]
    fn rejects_unphysical_parameters() {
        let mut p = JointParams::paper_nominal();
        p.torque_constant_nm_per_a = 0.0;
        assert!(matches!(
            Feedforward::from_params(&p),
            Err(FeedforwardError::Params(_))
        ));
        let c = LinearCoefficients {
            a_per_s: f64::NAN,
            b_rad_s2_per_a: 1.0,
        };
        assert!(matches!(
            Feedforward::from_coefficients(c),
            Err(FeedforwardError::Coefficients { .. })
        ));
    }

    /// Runs the paper's 3π/2 move through a jerk-limited profile on the exact plant at 1 kHz; returns the
    /// largest |reference − position| over the move and the first second after it.
    fn max_tracking_error(feedback: bool, feedforward: bool, params: &JointParams) -> f64 {
        let period_s = 1e-3;
        let target = 1.5 * core::f64::consts::PI;
        let profile = JerkLimitedProfile::plan(0.0, 0.0, target, 12.0, 60.0, 600.0).unwrap();
        let ff = Feedforward::from_params(&JointParams::paper_nominal()).unwrap();
        let mut ctrl = DiscreteController::tustin(&TransferFunction::paper_kr(), period_s).unwrap();
        let mut plant = JointPlant::new(params, PlantState::default());
        let mut worst = 0.0_f64;
        let steps = ((profile.duration() + 1.0) / period_s) as u32;
        for k in 0..steps {
            let t = f64::from(k) * period_s;
            let r = profile.sample(t);
            let e = r.pos - plant.state().position_rad;
            worst = worst.max(e.abs());
            // The current is held over the period: feed forward the mean of the reference over it.
            let next = profile.sample(t + period_s);
            let u_ff = ff.current(0.5 * (r.vel + next.vel), 0.5 * (r.acc + next.acc));
            let u = f64::from(u8::from(feedback)) * ctrl.step(e) + f64::from(u8::from(feedforward)) * u_ff;
            plant.step(period_s, u, 0.0);
        }
        worst
    }

    #[test]
    fn feedforward_alone_tracks_the_nominal_plant() {
        let nominal = JointParams::paper_nominal();
        let ff_only = max_tracking_error(false, true, &nominal);
        // Measured 1.0e-5 rad (the 3π/2 move; K_r alone lags by up to 0.96 rad during it).
        assert!(ff_only < 1e-4, "open-loop feedforward error {ff_only} rad");
    }

    #[test]
    fn feedforward_reduces_the_tracking_error_of_kr() {
        for params in [JointParams::paper_nominal(), JointParams::sample(7, 3, 0.2)] {
            let fb = max_tracking_error(true, false, &params);
            let both = max_tracking_error(true, true, &params);
            assert!(
                both < 0.2 * fb,
                "{params:?}: with feedforward {both} rad, feedback only {fb} rad"
            );
        }
    }
}
