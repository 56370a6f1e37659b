//! The engine's violations ([`EngineSettings::validate`]) as configuration violations: each field path mapped
//! to the TOML key that sets it, the value as written there, and the fix. The rules themselves are the
//! engine's (and their owners'); this module only words them for the file.

use super::Checker;
use super::control::KR_FIX;
use crate::engine::joint::LoopBuildError;
use crate::engine::{EngineSettings, FieldPath, JointField, Problem, SettingsViolation};

/// The TOML key that sets the field at `path`.
fn key(path: FieldPath) -> String {
    let (index, field) = match path {
        FieldPath::Joints => return "joint".to_owned(),
        FieldPath::Period => return "period_us".to_owned(),
        FieldPath::RxWindow => return "rx_window_us".to_owned(),
        FieldPath::OverrunBudget => return "rt.overrun_budget".to_owned(),
        FieldPath::Joint { index, field } => (index, field),
    };
    let field = match field {
        JointField::Bus => "bus",
        JointField::ResolverNode => "resolver_node",
        JointField::MotorNode => "motor_node",
        JointField::GearRatio => "gear_ratio",
        JointField::Model => "feedforward",
        JointField::ResolverOffset => "resolver_offset_rad",
        JointField::PositionLimits => "limits.position_min_rad",
        JointField::Velocity => "limits.max_velocity_rad_s",
        JointField::Acceleration => "limits.max_acceleration_rad_s2",
        JointField::Current => "limits.max_current_a",
        JointField::FollowingError => "following_error",
        JointField::FeedbackTimeout => "feedback_timeout_ms",
        JointField::CommandTimeout => "command_timeout_ms",
        JointField::SaturationTimeout => "saturation_timeout_ms",
        JointField::Watchdog => "watchdog_ms",
        JointField::Controller => "controller",
        JointField::Observer => "observer.bandwidth_rad_s",
        JointField::Drive => "drive",
    };
    format!("joint[{index}].{field}")
}

/// Report `v`, a violation of `settings` (built from the file), at its key with the fix.
pub(super) fn report(c: &mut Checker, settings: &EngineSettings, v: &SettingsViolation) {
    let key = key(v.path);
    let joint = match v.path {
        FieldPath::Joint { index, .. } => settings.joints.get(index),
        _ => None,
    };
    match (&v.problem, joint) {
        (Problem::TooFast { limit_rad_s, max_rad_s }, Some(j)) => c.report(
            key,
            limit_rad_s,
            format!(
                "must be <= {max_rad_s:.3} rad/s at period_us = {} and gear_ratio = {}: the motor would turn more \
                 than a quarter turn per cycle and the multi-turn count could not follow; lower it or shorten \
                 the period",
                settings.period.as_micros(),
                j.model.gear_ratio
            ),
        ),
        (Problem::Loop(LoopBuildError::Discretize(e)), Some(j)) => c.report(
            key,
            format!("num {:?} / den {:?}", j.controller.num(), j.controller.den()),
            format!("does not discretize at the period: {e} {KR_FIX}"),
        ),
        (problem, _) => c.report(
            key,
            "(see message)",
            format!("the control engine refuses it: {problem}"),
        ),
    }
}
