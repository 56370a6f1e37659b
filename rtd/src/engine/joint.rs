//! The position loop of one joint: feedback controller (K_r, discretized), nominal-model current
//! feedforward (switchable), current saturation with anti-windup, and the bumpless reset.
//!
//! The control math is `rtd-control`'s ([`DiscreteController`]: Tustin, well-conditioned sections, conditional
//! integration while clamped; [`Feedforward`] on the nominal model of Eq. 38); this module only
//! wires them together per cycle. Bumpless: on enable the engine resets the reference to the measured position
//! and calls [`JointLoop::reset`], which zeroes the controller state, so the first output is zero and the joint
//! does not jump.

use rtd_control::{
    DiscreteController, DiscretizeError, Feedforward, FeedforwardError, TfError, TransferFunction,
};
use rtd_model::JointParams;

use super::motion::Reference;
use super::settings::JointSettings;

/// Why a joint's loop cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LoopBuildError {
    /// The controller coefficients do not form a valid transfer function.
    #[error("controller: {0}")]
    Controller(#[from] TfError),
    /// The controller cannot be discretized at the period.
    #[error("controller discretization: {0}")]
    Discretize(#[from] DiscretizeError),
    /// The feedforward's nominal model is not physical.
    #[error("feedforward model: {0}")]
    Model(#[from] FeedforwardError),
    /// The current limit is not finite and > 0.
    #[error("current limit must be finite and > 0 A, got {0}")]
    CurrentLimit(f64),
}

/// What the loop produced this cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopOutput {
    /// Current command after saturation, A (0 if any term was not finite).
    pub iq_a: f64,
    /// Feedforward part (before saturation), A.
    pub feedforward_a: f64,
    /// The command hit the current limit.
    pub saturated: bool,
    /// A term (feedback or feedforward) was NaN or infinite.
    pub non_finite: bool,
}

/// Feedback + feedforward + saturation for one joint.
#[derive(Debug)]
pub struct JointLoop {
    controller: DiscreteController,
    feedforward: Option<Feedforward>,
    current_limit_a: f64,
}

impl JointLoop {
    /// Build from the joint's settings at `period_s` (startup: may allocate).
    ///
    /// # Errors
    /// [`LoopBuildError`] naming the part that is invalid.
    pub fn new(settings: &JointSettings, period_s: f64) -> Result<Self, LoopBuildError> {
        let tf = TransferFunction::new(&settings.controller.numerator, &settings.controller.denominator)?;
        let controller = DiscreteController::tustin(&tf, period_s)?;
        let ff = &settings.feedforward;
        let feedforward = if ff.enabled {
            let params = JointParams {
                inertia_kgm2: ff.inertia_kgm2,
                torque_constant_nm_per_a: ff.torque_constant_nm_per_a,
                viscous_damping_nms_per_rad: ff.viscous_damping_nms_per_rad,
                gear_ratio: settings.gear_ratio,
                oil_damping_nms_per_rad: ff.oil_damping_nms_per_rad,
            };
            Some(Feedforward::from_params(&params)?)
        } else {
            None
        };
        let limit = settings.limits.current_a;
        if !(limit.is_finite() && limit > 0.0) {
            return Err(LoopBuildError::CurrentLimit(limit));
        }
        Ok(Self {
            controller,
            feedforward,
            current_limit_a: limit,
        })
    }

    /// Zero the controller state (bumpless start at zero error).
    pub fn reset(&mut self) {
        self.controller.reset();
    }

    /// The nominal model's current for a reference: `i_ff = (acc + a·vel) / b` (the inverse of Eq. 38), or 0
    /// with the feedforward off.
    #[must_use]
    pub fn feedforward_a(&self, reference: &Reference) -> f64 {
        self.feedforward.map_or(0.0, |ff| {
            ff.current(reference.velocity_rad_s, reference.acceleration_rad_s2)
        })
    }

    /// One cycle: feedback on `reference.position − position`, plus feedforward, saturated at the limit.
    ///
    /// Anti-windup: the feedback is clamped to the headroom the feedforward leaves (`limit − |i_ff|`), and
    /// `rtd-control` holds the slowest section's integration while that clamp is active.
    pub fn step(&mut self, reference: &Reference, position_rad: f64) -> LoopOutput {
        let limit = self.current_limit_a;
        let ff = self.feedforward_a(reference);
        let error = reference.position_rad - position_rad;
        if !(ff.is_finite() && error.is_finite()) {
            return LoopOutput {
                iq_a: 0.0,
                feedforward_a: ff,
                saturated: false,
                non_finite: true,
            };
        }
        let headroom = (limit - ff.abs()).max(0.0);
        let fb = self.controller.step_limited(error, headroom);
        let raw = fb + ff;
        if !raw.is_finite() {
            self.controller.reset();
            return LoopOutput {
                iq_a: 0.0,
                feedforward_a: ff,
                saturated: false,
                non_finite: true,
            };
        }
        let iq = raw.clamp(-limit, limit);
        let saturated = fb.abs() >= headroom || raw.abs() >= limit;
        LoopOutput {
            iq_a: iq,
            feedforward_a: ff,
            saturated,
            non_finite: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::settings::JointSettings;

    #[test]
    fn bumpless_reset_gives_zero_output_at_zero_error() {
        let s = JointSettings::paper_wrist("j");
        let mut l = JointLoop::new(&s, 1e-3).unwrap();
        for _ in 0..100 {
            l.step(&Reference::at_rest(0.1), 0.0);
        }
        l.reset();
        let out = l.step(&Reference::at_rest(0.5), 0.5);
        assert_eq!(out.iq_a, 0.0);
        assert!(!out.saturated);
    }

    #[test]
    fn feedforward_inverts_the_nominal_model() {
        let s = JointSettings::paper_wrist("j");
        let l = JointLoop::new(&s, 1e-3).unwrap();
        let p = JointParams::paper_nominal();
        let c = rtd_model::plant::LinearCoefficients::from_params(&p);
        let r = Reference {
            position_rad: 0.0,
            velocity_rad_s: 3.0,
            acceleration_rad_s2: 100.0,
        };
        let i = l.feedforward_a(&r);
        // Plugging the current back into Eq. 38 gives the reference acceleration.
        assert!((-c.a_per_s * 3.0 + c.b_rad_s2_per_a * i - 100.0).abs() < 1e-9);
        let mut off = s.clone();
        off.feedforward.enabled = false;
        assert_eq!(JointLoop::new(&off, 1e-3).unwrap().feedforward_a(&r), 0.0);
    }

    #[test]
    fn output_saturates_at_the_limit_and_flags_it() {
        let s = JointSettings::paper_wrist("j");
        let mut l = JointLoop::new(&s, 1e-3).unwrap();
        let mut out = LoopOutput::default();
        for _ in 0..50 {
            out = l.step(&Reference::at_rest(10.0), 0.0);
        }
        assert_eq!(out.iq_a, s.limits.current_a);
        assert!(out.saturated);
        // Anti-windup: the output leaves the limit as soon as the error reverses.
        for _ in 0..50 {
            out = l.step(&Reference::at_rest(-10.0), 0.0);
        }
        assert_eq!(out.iq_a, -s.limits.current_a);
    }

    #[test]
    fn non_finite_inputs_give_zero_current() {
        let s = JointSettings::paper_wrist("j");
        let mut l = JointLoop::new(&s, 1e-3).unwrap();
        let out = l.step(&Reference::at_rest(f64::NAN), 0.0);
        assert!(out.non_finite);
        assert_eq!(out.iq_a, 0.0);
        let r = Reference {
            position_rad: 0.0,
            velocity_rad_s: f64::INFINITY,
            acceleration_rad_s2: 0.0,
        };
        assert!(l.step(&r, 0.0).non_finite);
    }
}
