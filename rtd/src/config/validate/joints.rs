//! `[[joint]]`: names, buses and node ids, the gear ratio, limits, timeouts, the watchdog, the bus-voltage
//! range, the profile, and `[joint.sim]`; the control sections are [`super::control`]'s. Defaults of the
//! optional keys are the engine's paper wrist joint (`JointSettings::paper_wrist`).

use core::time::Duration;
use std::collections::HashMap;

use super::super::raw::{RawBus, RawDrive, RawJoint, RawOilLoss, RawProfile, RawSimJoint};
use super::super::{BusConfig, JointConfig, OilCase, SimJointConfig, Transport};
use super::{
    ACCEL_RAD_S2, BUS_VOLTAGE_V, CURRENT_A, Checker, FOLLOWING_FLOOR_RAD, FOLLOWING_PER_SPEED_S, GEAR_RATIO,
    JERK_RAD_S3, MAX_NAME_BYTES, OFFSET_RAD, POSITION_RAD, TIMEOUT_MS, UNCERTAINTY_REL, VELOCITY_RAD_S,
    WATCHDOG_MS, budgets, control, drive,
};
use crate::engine::cia402::settings::MasterHeartbeat;
use crate::engine::{DriveSettings, FollowingErrorSettings, JointLimits, JointSettings, ProfileShape};
use rtd_ipc_types::MAX_JOINTS;

pub(super) fn joints(
    c: &mut Checker,
    raw: &[RawJoint],
    raw_buses: &[RawBus],
    buses: &[BusConfig],
    period: Duration,
    master: MasterHeartbeat,
) -> Vec<JointConfig> {
    if raw.is_empty() {
        c.report("joint", "[]", "at least one [[joint]] table is needed");
    }
    if raw.len() > MAX_JOINTS {
        c.report(
            "joint",
            raw.len(),
            format!("at most {MAX_JOINTS} joints are supported (rtd-ipc-types MAX_JOINTS)"),
        );
    }
    // Defaults of the optional per-joint keys: the engine's paper wrist joint (one source of truth).
    let defaults = JointSettings::paper_wrist("");
    let mut names: HashMap<&str, usize> = HashMap::new();
    let mut out = Vec::with_capacity(raw.len());
    for (i, j) in raw.iter().enumerate() {
        let key = |k: &str| format!("joint[{i}].{k}");
        if j.name.is_empty() || j.name.len() > MAX_NAME_BYTES || j.name.chars().any(char::is_control) {
            c.report(
                key("name"),
                format!("{:?}", j.name),
                format!("must be 1..={MAX_NAME_BYTES} bytes without control characters"),
            );
        } else if let Some(first) = names.insert(j.name.as_str(), i) {
            c.report(
                key("name"),
                format!("{:?}", j.name),
                format!("is already used by joint[{first}]; names must be unique"),
            );
        }
        let bus = raw_buses.iter().position(|b| b.name == j.bus);
        if bus.is_none() {
            let known: Vec<&str> = raw_buses.iter().map(|b| b.name.as_str()).collect();
            c.report(
                key("bus"),
                format!("{:?}", j.bus),
                format!("names no [[bus]]; known buses: {known:?}"),
            );
        }
        // Node ids (valid, unique per bus) are the engine's rules (`EngineSettings::validate`, reported at
        // `resolver_node`/`motor_node`, or `drive.node` for a CiA 402 drive); an id that does not fit the
        // settings' u8 becomes 0, which the engine refuses, and the report shows the file's value.
        let node = |_: &mut Checker, _: &str, id: i64| -> u8 { u8::try_from(id).unwrap_or(0) };
        let (resolver_node, motor_node, drive, eds) = match &j.drive {
            None | Some(RawDrive::Boards) => {
                let board = |c: &mut Checker, field: &str, id: Option<i64>| match id {
                    Some(id) => node(c, field, id),
                    None => {
                        c.report(
                            key(field),
                            "(missing)",
                            "the paper's boards need resolver_node and motor_node (1..=127); for a CiA 402 drive set \
                             drive = { kind = \"cia402\", node = .. } instead",
                        );
                        1
                    }
                };
                let resolver_node = board(c, "resolver_node", j.resolver_node);
                let motor_node = board(c, "motor_node", j.motor_node);
                (resolver_node, motor_node, DriveSettings::Boards, None)
            }
            Some(RawDrive::Cia402 {
                node: id,
                mode,
                eds,
                counts_per_turn,
                rated_torque_nm,
                heartbeat_ms,
                heartbeat_timeout_ms,
                pdo_miss_cycles,
                enable_timeout_ms,
            }) => {
                for (field, v) in [("resolver_node", j.resolver_node), ("motor_node", j.motor_node)] {
                    if let Some(v) = v {
                        c.report(
                            key(field),
                            v,
                            "a cia402 drive has one node id, drive.node: remove resolver_node and motor_node",
                        );
                    }
                }
                let n = node(c, "drive.node", *id);
                let raw = drive::RawCia402 {
                    mode: mode.as_deref(),
                    eds: eds.as_deref(),
                    counts_per_turn: *counts_per_turn,
                    rated_torque_nm: *rated_torque_nm,
                    heartbeat_ms: *heartbeat_ms,
                    heartbeat_timeout_ms: *heartbeat_timeout_ms,
                    pdo_miss_cycles: *pdo_miss_cycles,
                    enable_timeout_ms: *enable_timeout_ms,
                };
                let (settings, eds) = drive::cia402(c, &key("drive"), n, &raw, period, master);
                (n, n, DriveSettings::Cia402(settings), eds)
            }
        };

        let gear_ratio = c.f64_in(
            &key("gear_ratio"),
            j.gear_ratio,
            &GEAR_RATIO,
            "(motor turns per joint turn)",
            1.0,
        );
        let resolver_offset_rad = c.f64_in(
            &key("resolver_offset_rad"),
            j.resolver_offset_rad.unwrap_or(0.0),
            &OFFSET_RAD,
            "rad",
            0.0,
        );
        let limits = limits(c, &key("limits"), j);
        let following_error = match &j.following_error {
            None => defaults.following_error,
            Some(f) => FollowingErrorSettings {
                floor_rad: c.f64_in(
                    &key("following_error.floor_rad"),
                    f.floor_rad,
                    &FOLLOWING_FLOOR_RAD,
                    "rad",
                    defaults.following_error.floor_rad,
                ),
                per_speed_s: c.f64_in(
                    &key("following_error.per_speed_s"),
                    f.per_speed_s,
                    &FOLLOWING_PER_SPEED_S,
                    "s",
                    0.0,
                ),
            },
        };
        let period_ms = period.as_secs_f64() * 1e3;
        let timeout =
            |c: &mut Checker, field: &str, v: Option<f64>, default_ms: f64, periods: f64| -> Duration {
                let k = key(field);
                let ms = c.f64_in(&k, v.unwrap_or(default_ms), &TIMEOUT_MS, "ms", default_ms);
                if ms < periods * period_ms {
                    c.report(
                        &k,
                        ms,
                        format!(
                            "must be at least {periods} control periods ({} ms) or it fires on every cycle",
                            periods * period_ms
                        ),
                    );
                }
                Duration::from_secs_f64(ms / 1e3)
            };
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let feedback_timeout = timeout(
            c,
            "feedback_timeout_ms",
            j.feedback_timeout_ms,
            ms(defaults.feedback_timeout),
            2.0,
        );
        let command_timeout = timeout(
            c,
            "command_timeout_ms",
            j.command_timeout_ms,
            ms(defaults.command_timeout),
            2.0,
        );
        let saturation_timeout = timeout(
            c,
            "saturation_timeout_ms",
            j.saturation_timeout_ms,
            ms(defaults.saturation_timeout),
            1.0,
        );
        let watchdog_ms = j.watchdog_ms.unwrap_or(i64::from(defaults.watchdog_ms));
        let watchdog_ms = match c.i64_in(&key("watchdog_ms"), watchdog_ms, &WATCHDOG_MS, "ms") {
            Some(ms) if (ms as f64) < 2.0 * period_ms => {
                c.report(
                    key("watchdog_ms"),
                    ms,
                    format!(
                        "must be at least 2 control periods ({} ms): every cycle refreshes it",
                        2.0 * period_ms
                    ),
                );
                defaults.watchdog_ms
            }
            Some(ms) => u16::try_from(ms).unwrap_or(u16::MAX),
            None => defaults.watchdog_ms,
        };
        let (default_min, default_max) = defaults.bus_voltage_range_v;
        let vmin = j.bus_voltage_min_v.unwrap_or(default_min);
        let vmin = c.f64_in(&key("bus_voltage_min_v"), vmin, &BUS_VOLTAGE_V, "V", default_min);
        let vmax = j.bus_voltage_max_v.unwrap_or(default_max);
        let vmax = c.f64_in(&key("bus_voltage_max_v"), vmax, &BUS_VOLTAGE_V, "V", default_max);
        let bus_voltage_range_v = if vmin < vmax {
            (vmin, vmax)
        } else {
            c.report(
                key("bus_voltage_max_v"),
                vmax,
                format!("must be above bus_voltage_min_v ({vmin} V); e.g. 40 and 56 for a 48 V supply"),
            );
            defaults.bus_voltage_range_v
        };
        let controller = control::controller(c, &key("controller"), j.controller.as_ref());
        let (feedforward, model) =
            control::feedforward(c, &key("feedforward"), j.feedforward.as_ref(), gear_ratio);
        let observer = control::observer(c, &key("observer"), j.observer.as_ref(), period);
        let profile = match &j.profile {
            None | Some(RawProfile::Trapezoid) => ProfileShape::Trapezoid,
            Some(RawProfile::JerkLimited { jerk_rad_s3 }) => ProfileShape::JerkLimited {
                jerk_rad_s3: c.f64_in(
                    &key("profile.jerk_rad_s3"),
                    *jerk_rad_s3,
                    &JERK_RAD_S3,
                    "rad/s^3",
                    1.0,
                ),
            },
        };
        let on_sim_bus = bus
            .and_then(|b| buses.get(b))
            .is_some_and(|b| matches!(b.transport, Transport::Sim { .. }));
        let sim = match (&j.sim, on_sim_bus) {
            (Some(_), false) if bus.is_some() => {
                c.report(
                    key("sim"),
                    "{ .. }",
                    format!("only joints on a sim bus have a simulated plant; bus {:?} is not sim: remove [joint.sim]", j.bus),
                );
                None
            }
            (s, true) => Some(sim_joint(c, &key("sim"), s.as_ref())),
            _ => None,
        };
        out.push(JointConfig {
            settings: JointSettings {
                name: j.name.clone(),
                bus: bus.unwrap_or(0),
                resolver_node,
                motor_node,
                model,
                resolver_offset_rad,
                limits,
                following_error,
                feedback_timeout,
                command_timeout,
                saturation_timeout,
                controller,
                feedforward,
                observer,
                profile,
                watchdog_ms,
                bus_voltage_range_v,
                drive,
            },
            sim,
            eds,
        });
    }
    out
}

fn limits(c: &mut Checker, key: &str, j: &RawJoint) -> JointLimits {
    let l = &j.limits;
    let k = |f: &str| format!("{key}.{f}");
    let min = c.f64_in(
        &k("position_min_rad"),
        l.position_min_rad,
        &POSITION_RAD,
        "rad",
        -1.0,
    );
    let max = c.f64_in(
        &k("position_max_rad"),
        l.position_max_rad,
        &POSITION_RAD,
        "rad",
        1.0,
    );
    // min < max is the engine's rule (`EngineSettings::validate`).
    JointLimits {
        position_min_rad: min,
        position_max_rad: max,
        velocity_rad_s: c.f64_in(
            &k("max_velocity_rad_s"),
            l.max_velocity_rad_s,
            &VELOCITY_RAD_S,
            "rad/s",
            1.0,
        ),
        acceleration_rad_s2: c.f64_in(
            &k("max_acceleration_rad_s2"),
            l.max_acceleration_rad_s2,
            &ACCEL_RAD_S2,
            "rad/s^2",
            1.0,
        ),
        current_a: c.f64_in(&k("max_current_a"), l.max_current_a, &CURRENT_A, "A", 1.0),
        unhomed_travel_rad: budgets::unhomed_travel(
            c,
            &k("unhomed_travel_rad"),
            l.unhomed_travel_rad,
            min,
            max,
        ),
    }
}

fn sim_joint(c: &mut Checker, key: &str, raw: Option<&RawSimJoint>) -> SimJointConfig {
    let default = RawSimJoint::default();
    let raw = raw.unwrap_or(&default);
    let k = |f: &str| format!("{key}.{f}");
    let rel = c.f64_in(
        &k("uncertainty_rel"),
        raw.uncertainty_rel.unwrap_or(0.2),
        &UNCERTAINTY_REL,
        "",
        0.2,
    );
    if raw.uncertainty_seed.is_none() && (raw.uncertainty_index.is_some() || raw.uncertainty_rel.is_some()) {
        c.report(
            k("uncertainty_seed"),
            "(missing)",
            "uncertainty_index/uncertainty_rel need uncertainty_seed; set it to draw a perturbed plant",
        );
    }
    SimJointConfig {
        oil_loss: match raw.oil_loss {
            None | Some(RawOilLoss::None) => OilCase::Dry,
            Some(RawOilLoss::RatedDepth) => OilCase::RatedDepth,
        },
        uncertainty: raw
            .uncertainty_seed
            .map(|s| (s, raw.uncertainty_index.unwrap_or(0), rel)),
        initial_position_rad: c.f64_in(
            &k("initial_position_rad"),
            raw.initial_position_rad.unwrap_or(0.0),
            &POSITION_RAD,
            "rad",
            0.0,
        ),
    }
}
