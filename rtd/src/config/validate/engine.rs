//! The engine's violations ([`EngineSettings::validate`]) as configuration violations: each field path mapped
//! to the TOML key that sets it, the value as written there, and the fix. The rules themselves are the
//! engine's (and their owners'); this module only words them for the file.

use super::Checker;
use super::control::KR_FIX;
use crate::config::raw::{RawConfig, RawDrive};
use crate::engine::joint::LoopBuildError;
use crate::engine::{EngineSettings, FieldPath, JointField, Problem, SettingsViolation};

/// The CiA 402 drive's node id of joint `index` in the file, if it has such a drive.
fn drive_node(raw: &RawConfig, index: usize) -> Option<i64> {
    match raw.joints.get(index)?.drive {
        Some(RawDrive::Cia402 { node, .. }) => Some(node),
        _ => None,
    }
}

/// The TOML key that sets the field at `path` in `raw` (a CiA 402 drive's one node id is `drive.node`).
fn key(raw: &RawConfig, path: FieldPath) -> String {
    if let FieldPath::Joint {
        index,
        field: JointField::ResolverNode | JointField::MotorNode,
    } = path
        && drive_node(raw, index).is_some()
    {
        return format!("joint[{index}].drive.node");
    }
    let (index, field) = match path {
        FieldPath::Joints => return "joint".to_owned(),
        FieldPath::Period => return "period_us".to_owned(),
        FieldPath::RxWindow => return "rx_window_us".to_owned(),
        FieldPath::OverrunBudget => return "rt.overrun_budget".to_owned(),
        FieldPath::OverrunWindow => return "rt.overrun_window_ms".to_owned(),
        FieldPath::OverrunStall => return "rt.overrun_stall_ms".to_owned(),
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

/// The value at `path` as the file wrote it, for the rules whose settings' value may differ from it (a
/// node id that does not fit a `u8`, a budget below zero) or that the file may leave out (defaults).
fn value_in_file(raw: &RawConfig, settings: &EngineSettings, path: FieldPath) -> Option<String> {
    let joint = |index: usize| raw.joints.get(index);
    Some(match path {
        FieldPath::RxWindow => settings.rx_window.as_micros().to_string(),
        FieldPath::OverrunBudget => raw.rt.overrun_budget.map_or_else(
            || settings.overrun_budget.max_overruns.to_string(),
            |n| n.to_string(),
        ),
        FieldPath::OverrunWindow => raw.rt.overrun_window_ms.map_or_else(
            || (settings.overrun_budget.window.as_secs_f64() * 1e3).to_string(),
            |ms| ms.to_string(),
        ),
        FieldPath::OverrunStall => raw.rt.overrun_stall_ms.map_or_else(
            || (settings.overrun_budget.max_stalled.as_secs_f64() * 1e3).to_string(),
            |ms| ms.to_string(),
        ),
        FieldPath::Joint { index, field } => match field {
            JointField::ResolverNode | JointField::MotorNode if drive_node(raw, index).is_some() => {
                drive_node(raw, index)?.to_string()
            }
            JointField::ResolverNode => joint(index)?.resolver_node?.to_string(),
            JointField::MotorNode => joint(index)?.motor_node?.to_string(),
            JointField::PositionLimits => joint(index)?.limits.position_min_rad.to_string(),
            _ => return None,
        },
        FieldPath::Joints | FieldPath::Period => return None,
    })
}

/// Report `v`, a violation of `settings` (built from the file `raw`), at its key with the fix; left out if
/// the file's own checks already reported that key (in `file_keys`: the value there is a default then), or
/// the engine did (one message per key).
/// The rule's words are the engine's ([`Problem`]'s text), so a bad value reads the same from
/// `--check-config` and from [`EngineSettings::validate`].
pub(super) fn report(
    c: &mut Checker,
    raw: &RawConfig,
    settings: &EngineSettings,
    v: &SettingsViolation,
    file_keys: &[String],
) {
    let key = key(raw, v.path);
    // A CiA 402 drive's one node id is both node fields: reported once, at `drive.node`.
    if file_keys.contains(&key) || c.violations.iter().any(|reported| reported.key == key) {
        return;
    }
    let joint = match v.path {
        FieldPath::Joint { index, .. } => settings.joints.get(index),
        _ => None,
    };
    let value = value_in_file(raw, settings, v.path);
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
        (problem, _) => match value {
            Some(value) => c.report(key, value, problem.to_string()),
            None => c.report(
                key,
                "(see message)",
                format!("the control engine refuses it: {problem}"),
            ),
        },
    }
}
