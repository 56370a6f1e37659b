//! The position loop of one joint: feedback controller (K_r, discretized), nominal-model current
//! feedforward (switchable), the lumped-disturbance observer's compensation (switchable, issue 8), current
//! saturation with anti-windup, and the bumpless reset.
//!
//! The control math is `rtd-control`'s ([`DiscreteController`]: Tustin, well-conditioned sections, conditional
//! integration while clamped; [`Feedforward`] on the nominal model of Eq. 38; [`DisturbanceObserver`]: an
//! extended-state observer of `[θ, ω, d]` on the same nominal model, ZOH at the period); this module only
//! wires them together per cycle:
//!
//! ```text
//! i_q = clamp( K_r(e) + i_ff + i_dob , ±limit ),   i_dob = clamp(d̂/b, ±limit)
//! ```
//!
//! The three terms share the limit: the compensation and the feedforward are summed first (and clamped), the
//! feedback gets the headroom the sum leaves, and `rtd-control` holds the slowest section's integration while
//! that clamp is active. The observer is fed the current actually commanded (after the limit), so a saturated
//! command cannot make its estimate run away, and its innovation is gated ([`OBSERVER_INNOVATION_GATE_RAD`]):
//! a position jump no cycle of the model explains (a stalled control thread) re-seeds the estimate instead of
//! kicking the current.
//!
//! Bumpless: on enable the engine resets the reference to the measured position and calls
//! [`JointLoop::reset`], which zeroes the controller state and re-arms the observer; the next
//! [`JointLoop::step`] starts the observer at the measured position, at rest, with `d̂ = 0`. So the first
//! output is zero and the joint does not jump. Not here: whether a joint runs the observer and at which
//! bandwidth (configuration, [`super::settings::ObserverSettings`]), the rules its settings must meet
//! ([`super::valid`]), the faults a saturated or non-finite
//! output raises (the slot's).

use rtd_control::observer::{DisturbanceObserver, Estimate, ObserverError};
use rtd_control::{DiscreteController, DiscretizeError, Feedforward, FeedforwardError};
use rtd_model::LinearCoefficients;

use super::motion::Reference;
use super::settings::JointSettings;

/// The observer's innovation gate, rad (joint side): a position more than this off the one-cycle prediction
/// re-seeds the estimate instead of correcting it (`DisturbanceObserver::with_innovation_gate`). Modelled
/// dynamics move the prediction error by far less per cycle (a 0.1 N·m load step: 65 µrad at 1 kHz; the
/// resolver's LSB is 1.2 µrad), while a 2 ms stall of the control thread at 8 rad/s leaves 16 mrad. Not
/// tighter: at 1 mrad the gate also cut into the large innovations of a loop whose current loop is a 5 ms
/// dead time, and made it worse (`docs/robustness.md`). Measured effect: `rtd/tests/engine_observer.rs`.
pub const OBSERVER_INNOVATION_GATE_RAD: f64 = 5e-3;

/// Why a joint's loop cannot be built: [`super::EngineSettings::validate`] reports each at its field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LoopBuildError {
    /// The controller cannot be discretized at the period.
    #[error("controller discretization: {0}")]
    Discretize(#[from] DiscretizeError),
    /// The feedforward's nominal model is not physical.
    #[error("feedforward model: {0}")]
    Model(#[from] FeedforwardError),
    /// The observer cannot be built on the nominal model at this period and bandwidth.
    #[error("disturbance observer: {0}")]
    Observer(#[from] ObserverError),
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
    /// Observer compensation `d̂/b` after its own clamp to ±limit, A (0 with the observer off).
    pub compensation_a: f64,
    /// The command hit the current limit.
    pub saturated: bool,
    /// A term (feedback, feedforward or compensation) was NaN or infinite.
    pub non_finite: bool,
}

impl LoopOutput {
    /// No current (a drive that closes the loop itself, CiA 402 CSP); `non_finite` unless `finite`.
    #[must_use]
    pub const fn idle(finite: bool) -> Self {
        Self {
            iq_a: 0.0,
            feedforward_a: 0.0,
            compensation_a: 0.0,
            saturated: false,
            non_finite: !finite,
        }
    }
}

/// The observer and what it needs between cycles.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ObserverState {
    observer: DisturbanceObserver,
    /// The current commanded in the previous cycle (after the limit), A: the observer's input.
    applied_a: f64,
    /// Start from the next measured position (set by [`JointLoop::reset`] and after a non-finite output).
    rearm: bool,
    /// The velocity the estimate starts with when it re-arms, rad/s (0 but for [`JointLoop::reset_moving`]).
    rearm_velocity_rad_s: f64,
}

/// Feedback + feedforward + observer compensation + saturation for one joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLoop {
    controller: DiscreteController,
    feedforward: Option<Feedforward>,
    observer: Option<ObserverState>,
    current_limit_a: f64,
}

impl JointLoop {
    /// Build from the joint's settings at `period_s` (startup: may allocate). Called by the settings'
    /// validation, which keeps the built loop for [`super::Engine::new`].
    ///
    /// # Errors
    /// Every [`LoopBuildError`]: each part that is invalid.
    pub(super) fn new(settings: &JointSettings, period_s: f64) -> Result<Self, Vec<LoopBuildError>> {
        let mut errors = Vec::new();
        let controller = DiscreteController::tustin(&settings.controller, period_s)
            .map_err(|e| errors.push(e.into()))
            .ok();
        let params = &settings.model;
        let feedforward = if settings.feedforward {
            Feedforward::from_params(params)
                .map_err(|e| errors.push(e.into()))
                .ok()
        } else {
            None
        };
        let obs = settings.observer;
        // Built only when on: a model the feedforward tolerates (its NaN is a run-time fault) must not stop a
        // joint that does not use the observer. The configuration checks the bandwidth either way.
        let observer = if obs.enabled {
            DisturbanceObserver::new(
                LinearCoefficients::from_params(params),
                period_s,
                obs.bandwidth_rad_s,
            )
            .map_err(|e| errors.push(e.into()))
            .ok()
            .map(|o| ObserverState {
                observer: o.with_innovation_gate(Some(OBSERVER_INNOVATION_GATE_RAD)),
                applied_a: 0.0,
                rearm: true,
                rearm_velocity_rad_s: 0.0,
            })
        } else {
            None
        };
        let limit = settings.limits.current_a;
        if !(limit.is_finite() && limit > 0.0) {
            errors.push(LoopBuildError::CurrentLimit(limit));
        }
        match controller {
            Some(controller) if errors.is_empty() => Ok(Self {
                controller,
                feedforward,
                observer,
                current_limit_a: limit,
            }),
            _ => Err(errors),
        }
    }

    /// Bumpless start: zero the controller state and re-arm the observer, which starts from the position
    /// measured in the next [`JointLoop::step`] (at rest, `d̂ = 0`).
    pub fn reset(&mut self) {
        self.reset_moving(0.0);
    }

    /// [`JointLoop::reset`] for a joint that moves at `velocity_rad_s` (enabled while it coasts): the observer
    /// starts from the next measured position at this velocity. Started at rest instead, its one-cycle prediction
    /// misses by the joint's travel per cycle, which its innovation gate takes for a stall: the estimate keeps
    /// re-seeding at zero velocity and, once the joint slows under the gate, corrects the whole velocity error
    /// into its disturbance at once (`rtd/tests/engine_commands.rs`, the coasting joint: a −4.9 A kick 0.2 s after
    /// the joint came to rest). Not finite counts as rest.
    pub fn reset_moving(&mut self, velocity_rad_s: f64) {
        self.controller.reset();
        if let Some(o) = &mut self.observer {
            o.rearm = true;
            o.applied_a = 0.0;
            o.rearm_velocity_rad_s = if velocity_rad_s.is_finite() {
                velocity_rad_s
            } else {
                0.0
            };
        }
    }

    /// Whether the observer's compensation is applied.
    #[must_use]
    pub fn observer_enabled(&self) -> bool {
        self.observer.is_some()
    }

    /// The observer's estimate after the last step (`None` with the observer off).
    #[must_use]
    pub fn observer_estimate(&self) -> Option<Estimate> {
        self.observer.map(|o| o.observer.estimate())
    }

    /// The nominal model's current for a reference: `i_ff = (acc + a·vel) / b` (the inverse of Eq. 38), or 0
    /// with the feedforward off.
    #[must_use]
    pub fn feedforward_a(&self, reference: &Reference) -> f64 {
        self.feedforward.map_or(0.0, |ff| {
            ff.current(reference.velocity_rad_s, reference.acceleration_rad_s2)
        })
    }

    /// The observer's compensation for this cycle, after updating it with `position_rad` and the previous
    /// command (0 with the observer off).
    fn compensation(&mut self, position_rad: f64) -> f64 {
        let limit = self.current_limit_a;
        let Some(o) = &mut self.observer else {
            return 0.0;
        };
        if !position_rad.is_finite() {
            return 0.0;
        }
        if o.rearm {
            o.observer.reset_to(Estimate {
                position_rad,
                velocity_rad_s: o.rearm_velocity_rad_s,
                disturbance_rad_s2: 0.0,
            });
            o.applied_a = 0.0;
            o.rearm = false;
            o.rearm_velocity_rad_s = 0.0;
        }
        o.observer.update(position_rad, o.applied_a);
        o.observer.compensation_a().clamp(-limit, limit)
    }

    /// One cycle: feedback on `reference.position − position`, plus feedforward, plus the observer's
    /// compensation (if on), saturated at the limit.
    ///
    /// Anti-windup: feedforward and compensation are summed and clamped to ±limit, the feedback is clamped to
    /// the headroom the sum leaves (`limit − |i_ff + i_dob|`), and `rtd-control` holds the slowest section's
    /// integration while that clamp is active; the observer sees the command after the limit.
    pub fn step(&mut self, reference: &Reference, position_rad: f64) -> LoopOutput {
        self.step_with_current(reference, position_rad, 0.0)
    }

    /// [`JointLoop::step`] with `extra_a` of current added to the feedforward (a planner's torque feedforward,
    /// through the motor constant): it shares the limit and the anti-windup with the feedforward, and the observer
    /// sees it in the command. `extra_a` 0 is exactly [`JointLoop::step`].
    pub fn step_with_current(
        &mut self,
        reference: &Reference,
        position_rad: f64,
        extra_a: f64,
    ) -> LoopOutput {
        let limit = self.current_limit_a;
        let ff = self.feedforward_a(reference);
        let comp = self.compensation(position_rad);
        let error = reference.position_rad - position_rad;
        if !(ff.is_finite() && error.is_finite() && comp.is_finite() && extra_a.is_finite()) {
            return self.fail(ff, comp);
        }
        let feedforward = if extra_a == 0.0 { ff } else { ff + extra_a };
        let bias = (feedforward + comp).clamp(-limit, limit);
        let headroom = limit - bias.abs();
        let fb = self.controller.step_limited(error, headroom);
        let raw = fb + bias;
        if !raw.is_finite() {
            self.controller.reset();
            return self.fail(ff, comp);
        }
        let iq = raw.clamp(-limit, limit);
        let saturated = fb.abs() >= headroom || raw.abs() >= limit;
        if let Some(o) = &mut self.observer {
            o.applied_a = iq;
        }
        LoopOutput {
            iq_a: iq,
            feedforward_a: ff,
            compensation_a: comp,
            saturated,
            non_finite: false,
        }
    }

    /// A non-finite term: zero current, and the observer starts over from the next good measurement.
    fn fail(&mut self, ff: f64, comp: f64) -> LoopOutput {
        if let Some(o) = &mut self.observer {
            o.rearm = true;
            o.applied_a = 0.0;
            o.rearm_velocity_rad_s = 0.0;
        }
        LoopOutput {
            iq_a: 0.0,
            feedforward_a: ff,
            compensation_a: comp,
            saturated: false,
            non_finite: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::settings::JointSettings;
    use rtd_model::JointParams;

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
        off.feedforward = false;
        assert_eq!(JointLoop::new(&off, 1e-3).unwrap().feedforward_a(&r), 0.0);
    }

    /// K_r and the feedforward alone (the observer is on by default).
    fn without_observer() -> JointSettings {
        let mut s = JointSettings::paper_wrist("j");
        s.observer.enabled = false;
        s
    }

    #[test]
    fn output_saturates_at_the_limit_and_flags_it() {
        let s = without_observer();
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

    fn with_observer() -> JointSettings {
        let s = JointSettings::paper_wrist("j");
        assert!(s.observer.enabled, "the observer is on by default");
        s
    }

    #[test]
    fn observer_is_bumpless_on_enable_at_any_position() {
        let mut l = JointLoop::new(&with_observer(), 1e-3).unwrap();
        assert!(l.observer_enabled());
        // Run against a fake load so the estimate is far from zero, then re-enable somewhere else.
        for _ in 0..200 {
            l.step(&Reference::at_rest(0.0), -0.01);
        }
        l.reset();
        let out = l.step(&Reference::at_rest(2.5), 2.5);
        assert_eq!(out.iq_a, 0.0);
        assert_eq!(out.compensation_a, 0.0);
        let e = l.observer_estimate().unwrap();
        assert_eq!(
            (e.position_rad, e.velocity_rad_s, e.disturbance_rad_s2),
            (2.5, 0.0, 0.0)
        );
        assert!(
            JointLoop::new(&without_observer(), 1e-3)
                .unwrap()
                .observer_estimate()
                .is_none()
        );
    }

    #[test]
    fn compensation_shares_the_current_limit() {
        let s = with_observer();
        let limit = s.limits.current_a;
        let mut l = JointLoop::new(&s, 1e-3).unwrap();
        l.reset();
        // A joint that does not move under any current: the estimated disturbance grows until the command
        // saturates, and neither the compensation nor the total ever passes the limit.
        let mut out = LoopOutput::default();
        for _ in 0..2000 {
            out = l.step(&Reference::at_rest(0.5), 0.0);
            assert!(
                out.iq_a.abs() <= limit && out.compensation_a.abs() <= limit,
                "{out:?}"
            );
        }
        assert_eq!(out.iq_a, limit);
        assert!(out.saturated);
        // Anti-windup: fed the command after the limit, the estimate settles at what 10 A explains for a
        // joint that does not move (d = b · 10 A), instead of growing without bound.
        let b = rtd_model::LinearCoefficients::from_params(&JointParams::paper_nominal()).b_rad_s2_per_a;
        let d = l.observer_estimate().unwrap().disturbance_rad_s2;
        assert!((d / (b * limit) - 1.0).abs() < 1e-3, "{d} vs {}", b * limit);
    }

    #[test]
    fn observer_bandwidth_is_checked() {
        let mut s = with_observer();
        s.observer.bandwidth_rad_s = 5000.0; // > π/T at 1 kHz
        assert!(matches!(
            JointLoop::new(&s, 1e-3).err().as_deref(),
            Some([LoopBuildError::Observer(_)])
        ));
    }
}
