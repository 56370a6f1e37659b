//! `[joint.controller]`, `[joint.feedforward]` and `[joint.observer]`: rtd-control's transfer function, the
//! nominal model (rtd-model's `JointParams`, the paper's values where left out) and the observer's bandwidth
//! within rtd-control's design rule.

use core::time::Duration;

use rtd_control::{TransferFunction, observer};
use rtd_model::JointParams;

use super::super::raw::{RawController, RawFeedforward, RawObserver};
use super::{Checker, DAMPING, INERTIA_KGM2, TORQUE_CONSTANT};
use crate::engine::ObserverSettings;

/// `[joint.controller]`: a valid transfer function (rtd-control's rules); left out, the paper's K_r. Whether it
/// discretizes at the period is the engine's rule (reported through [`super::engine`]).
pub(super) fn controller(c: &mut Checker, key: &str, raw: Option<&RawController>) -> TransferFunction {
    let Some(raw) = raw else {
        return TransferFunction::paper_kr();
    };
    TransferFunction::new(&raw.numerator, &raw.denominator).unwrap_or_else(|e| {
        c.report(
            key,
            format!("num {:?} / den {:?}", raw.numerator, raw.denominator),
            format!("is not a valid transfer function: {e} {KR_FIX}"),
        );
        TransferFunction::paper_kr()
    })
}

/// The fix every controller violation ends with.
pub(super) const KR_FIX: &str = "(or leave [joint.controller] out for the paper's K_r)";

/// `[joint.observer]`: `bandwidth_rad_s` must be finite, > 0 and at most `1/period`
/// (rtd-control's design rule, `observer::max_bandwidth_rad_s`); checked while disabled too. Left out, it is the default
/// (800 rad/s), capped at `1/period` for slower loops (500 rad/s at 2 ms). `enabled` left out is true (a
/// section is written to use it); the whole section left out is off: a hardware joint opts in once its
/// board's current loop is known, because a dead-time-like current loop (the paper's 5 ms delay) makes
/// 800 rad/s unstable (`docs/robustness.md`, "The default").
pub(super) fn observer(
    c: &mut Checker,
    key: &str,
    raw: Option<&RawObserver>,
    period: Duration,
) -> ObserverSettings {
    let max = observer::max_bandwidth_rad_s(period.as_secs_f64());
    let d = ObserverSettings {
        bandwidth_rad_s: observer::default_bandwidth_rad_s(period.as_secs_f64()),
        ..ObserverSettings::paper_default()
    };
    let Some(r) = raw else {
        return ObserverSettings { enabled: false, ..d };
    };
    let k = format!("{key}.bandwidth_rad_s");
    let bw = r.bandwidth_rad_s.unwrap_or(d.bandwidth_rad_s);
    let bandwidth_rad_s = if bw.is_finite() && bw > 0.0 && bw <= max {
        bw
    } else {
        c.report(
            k,
            bw,
            format!(
                "must be finite, > 0 and <= 1/period ({max:.0} rad/s at period_us = {}): above it the observer is \
                 nearly deadbeat and the loop keeps less than ~3 periods of delay margin; lower bandwidth_rad_s \
                 (default {:.0}) or shorten period_us",
                period.as_micros(),
                ObserverSettings::DEFAULT_BANDWIDTH_RAD_S
            ),
        );
        d.bandwidth_rad_s
    };
    ObserverSettings {
        enabled: r.enabled.unwrap_or(d.enabled),
        bandwidth_rad_s,
    }
}

/// `[joint.feedforward]`: whether it is on, and the nominal model it (and the observer) assume, with the
/// joint's `gear_ratio`; every left-out value is the paper's (rtd-model's `JointParams::paper_nominal`).
pub(super) fn feedforward(
    c: &mut Checker,
    key: &str,
    raw: Option<&RawFeedforward>,
    gear_ratio: f64,
) -> (bool, JointParams) {
    let d = JointParams {
        gear_ratio,
        ..JointParams::paper_nominal()
    };
    let Some(raw) = raw else { return (true, d) };
    let k = |f: &str| format!("{key}.{f}");
    let model = JointParams {
        inertia_kgm2: c.f64_in(
            &k("inertia_kgm2"),
            raw.inertia_kgm2.unwrap_or(d.inertia_kgm2),
            &INERTIA_KGM2,
            "kg m^2",
            d.inertia_kgm2,
        ),
        torque_constant_nm_per_a: c.f64_in(
            &k("torque_constant_nm_per_a"),
            raw.torque_constant_nm_per_a.unwrap_or(d.torque_constant_nm_per_a),
            &TORQUE_CONSTANT,
            "N m/A",
            d.torque_constant_nm_per_a,
        ),
        viscous_damping_nms_per_rad: c.f64_in(
            &k("viscous_damping_nms_per_rad"),
            raw.viscous_damping_nms_per_rad
                .unwrap_or(d.viscous_damping_nms_per_rad),
            &DAMPING,
            "N m s/rad",
            d.viscous_damping_nms_per_rad,
        ),
        gear_ratio,
        oil_damping_nms_per_rad: c.f64_in(
            &k("oil_damping_nms_per_rad"),
            raw.oil_damping_nms_per_rad.unwrap_or(d.oil_damping_nms_per_rad),
            &DAMPING,
            "N m s/rad",
            d.oil_damping_nms_per_rad,
        ),
    };
    (raw.enabled.unwrap_or(true), model)
}
