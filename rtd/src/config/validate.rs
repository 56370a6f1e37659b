//! `RawConfig` → `Config`, collecting every violation instead of stopping at the first.
//!
//! Every default lives here. Ranges are checked by positive containment (`range.contains(&x)`), which
//! rejects NaN without a separate test. Rules that need another crate's knowledge call it: the CAN bit
//! budget comes from rtd-can, the controller's discretizability from rtd-control.

use core::ops::RangeInclusive;
use core::time::Duration;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use rtd_can::bus::udp::{Batching, MIN_MAX_DATAGRAM, UdpConfig, UdpOptions, wire::MAX_UDP_PAYLOAD};
use rtd_can::protocol;
use rtd_ipc_types::{BUS_NAME_LEN, JOINT_NAME_LEN, MAX_BUSES, MAX_JOINTS};

use super::raw::{
    RawBus, RawConfig, RawController, RawFeedforward, RawJoint, RawObserver, RawOilLoss, RawProfile,
    RawSimJoint, RawStrictness, RawTransport,
};
use super::state_file::check_state_file;
use super::{BusConfig, Config, JointConfig, Mode, OilLoss, RtConfig, SimJointConfig, Transport, Violation};
use crate::engine::settings::ObserverSettings;
use crate::engine::{
    ControllerSettings, FeedforwardSettings, FollowingErrorSettings, JointLimits, JointSettings, ProfileShape,
};
use crate::engine::{Engine, EngineError, unwrap};
use crate::rt::{RtThreadSettings, Strictness};

mod budgets;

/// Default control period, µs (1 kHz).
pub(super) const DEFAULT_PERIOD_US: u64 = 1000;
/// Allowed control periods, µs (10 kHz .. 10 Hz).
const PERIOD_US: RangeInclusive<u64> = 100..=100_000;
/// Default SCHED_FIFO priority: above the kernel's threaded interrupt handlers (50) so the loop preempts
/// them, below 90+ where setups put the CAN controller's IRQ thread that the loop depends on.
const DEFAULT_PRIORITY: i64 = 80;
const PRIORITY: RangeInclusive<i64> = 1..=99;
const BITRATE: RangeInclusive<u64> = 10_000..=1_000_000;
const DEFAULT_BITRATE: u64 = 1_000_000;
const NODE_ID: RangeInclusive<i64> = 1..=127;
/// Longest joint name: the IPC info message stores names in `JOINT_NAME_LEN` bytes.
const MAX_NAME_BYTES: usize = JOINT_NAME_LEN;
/// Linux `IFNAMSIZ` − 1.
const MAX_IFNAME_BYTES: usize = 15;
const GEAR_RATIO: RangeInclusive<f64> = 1e-3..=1e5;
/// Any position limit must be a finite joint angle of reasonable size, rad (about ±160 turns).
const POSITION_RAD: RangeInclusive<f64> = -1e3..=1e3;
const VELOCITY_RAD_S: RangeInclusive<f64> = 1e-6..=1e3;
const ACCEL_RAD_S2: RangeInclusive<f64> = 1e-6..=1e6;
const CURRENT_A: RangeInclusive<f64> = 1e-3..=1e3;
const JERK_RAD_S3: RangeInclusive<f64> = 1e-6..=1e9;
const OFFSET_RAD: RangeInclusive<f64> = -core::f64::consts::TAU..=core::f64::consts::TAU;
const FOLLOWING_FLOOR_RAD: RangeInclusive<f64> = 1e-6..=10.0;
const FOLLOWING_PER_SPEED_S: RangeInclusive<f64> = 0.0..=10.0;
/// Timeouts, ms: a positive, finite time of at most a minute.
const TIMEOUT_MS: RangeInclusive<f64> = 1e-3..=60_000.0;
const WATCHDOG_MS: RangeInclusive<i64> = 1..=60_000;
/// What the health frame's bus-voltage signal can carry, V.
const BUS_VOLTAGE_V: RangeInclusive<f64> = 0.0..=655.35;
const INERTIA_KGM2: RangeInclusive<f64> = 1e-12..=1e3;
const TORQUE_CONSTANT: RangeInclusive<f64> = 1e-6..=1e3;
const DAMPING: RangeInclusive<f64> = 0.0..=1e3;
const UNCERTAINTY_REL: RangeInclusive<f64> = 0.0..=0.9;
const NOISE_RAD: RangeInclusive<f64> = 0.0..=1.0;

struct Checker {
    violations: Vec<Violation>,
}

impl Checker {
    fn report(&mut self, key: impl Into<String>, value: impl ToString, message: impl Into<String>) {
        self.violations.push(Violation {
            key: key.into(),
            value: value.to_string(),
            message: message.into(),
        });
    }

    /// `value` if it lies in `range`, else a violation and `fallback` (validation goes on).
    fn f64_in(
        &mut self,
        key: &str,
        value: f64,
        range: &RangeInclusive<f64>,
        unit: &str,
        fallback: f64,
    ) -> f64 {
        if range.contains(&value) {
            value
        } else {
            self.report(
                key,
                value,
                format!(
                    "must be a finite number within {}..={} {unit}",
                    range.start(),
                    range.end()
                ),
            );
            fallback
        }
    }

    fn i64_in(&mut self, key: &str, value: i64, range: &RangeInclusive<i64>, unit: &str) -> Option<i64> {
        if range.contains(&value) {
            Some(value)
        } else {
            self.report(
                key,
                value,
                format!("must be within {}..={} {unit}", range.start(), range.end()),
            );
            None
        }
    }
}

pub(super) fn validate(raw: &RawConfig, mode: Mode) -> Result<Config, Vec<Violation>> {
    let mut c = Checker {
        violations: Vec::new(),
    };

    let period_us = raw.period_us.unwrap_or(DEFAULT_PERIOD_US);
    let period_us = if PERIOD_US.contains(&period_us) {
        period_us
    } else {
        c.report(
            "period_us",
            period_us,
            format!(
                "must be within {}..={} us (10 kHz to 10 Hz)",
                PERIOD_US.start(),
                PERIOD_US.end()
            ),
        );
        DEFAULT_PERIOD_US
    };
    let period = Duration::from_micros(period_us);
    let rx_window_us = raw.rx_window_us.unwrap_or(period_us / 2);
    if !(1..period_us).contains(&rx_window_us) {
        c.report(
            "rx_window_us",
            rx_window_us,
            format!("must be > 0 and < period_us ({period_us}): the frames are awaited inside the cycle"),
        );
    }
    let rx_window = Duration::from_micros(rx_window_us.clamp(1, period_us.saturating_sub(1).max(1)));
    let timing_valid = c.violations.is_empty();

    let state_file = raw
        .state_file
        .as_ref()
        .and_then(|p| match check_state_file(Path::new(p)) {
            Ok(()) => Some(PathBuf::from(p)),
            Err(message) => {
                c.report("state_file", format!("{p:?}"), message);
                None
            }
        });

    let mut rt = rt_config(&mut c, raw, mode);
    rt.overrun_budget = budgets::overrun_budget(&mut c, &raw.rt, period);
    let buses = buses(&mut c, &raw.buses);
    let joints = joints(&mut c, &raw.joints, &raw.buses, &buses, period);
    if timing_valid {
        bus_budget(&mut c, &buses, &joints, period, rx_window);
    }

    if !c.violations.is_empty() {
        return Err(c.violations);
    }
    let config = Config {
        period,
        rx_window,
        state_file,
        rt,
        buses,
        joints,
    };
    // Last line of defence: whatever the engine itself refuses at startup is a violation here too, so
    // `--check-config` never passes a file that the daemon then rejects.
    if let Err(e) = Engine::new(&config.engine_settings()) {
        engine_violation(&mut c, &config, &e);
        return Err(c.violations);
    }
    Ok(config)
}

/// Report an [`EngineError`] at the key it is about, with the fix.
fn engine_violation(c: &mut Checker, config: &Config, e: &EngineError) {
    match *e {
        EngineError::TooFast { joint, limit_rad_s } => {
            let period_s = config.period.as_secs_f64();
            let gear = config.joints.get(joint).map_or(1.0, |j| j.settings.gear_ratio);
            let max = 0.5 * unwrap::max_motor_speed_rad_s(period_s) / gear;
            c.report(
                format!("joint[{joint}].limits.max_velocity_rad_s"),
                limit_rad_s,
                format!(
                    "must be <= {max:.3} rad/s at period_us = {} and gear_ratio = {gear}: the motor would turn \
                     more than a quarter turn per cycle and the multi-turn count could not follow; lower it or \
                     shorten the period",
                    config.period.as_micros()
                ),
            );
        }
        EngineError::BusIndex { joint, .. }
        | EngineError::NodeId { joint, .. }
        | EngineError::Setting { joint, .. }
        | EngineError::Loop { joint, .. } => {
            c.report(
                format!("joint[{joint}]"),
                "(see message)",
                format!("the control engine refuses it: {e}"),
            );
        }
        _ => c.report(
            "period_us",
            config.period.as_micros(),
            format!("the control engine refuses it: {e}"),
        ),
    }
}

fn rt_config(c: &mut Checker, raw: &RawConfig, mode: Mode) -> RtConfig {
    let priority = raw.rt.priority.unwrap_or(DEFAULT_PRIORITY);
    let priority = c
        .i64_in("rt.priority", priority, &PRIORITY, "(SCHED_FIFO priority)")
        .and_then(|p| u8::try_from(p).ok())
        .unwrap_or(1);
    let mut cpus = Vec::new();
    for (i, &cpu) in raw.rt.cpu_affinity.iter().flatten().enumerate() {
        let key = format!("rt.cpu_affinity[{i}]");
        match usize::try_from(cpu) {
            Ok(cpu) if cpu < nix::sched::CpuSet::count() => {
                if cpus.contains(&cpu) {
                    c.report(key, cpu, "is listed twice; list each CPU once");
                } else {
                    cpus.push(cpu);
                }
            }
            _ => c.report(key, cpu, "must be a CPU index >= 0 (as in /proc/cpuinfo)"),
        }
    }
    let strictness = match (raw.rt.strictness, mode) {
        (Some(RawStrictness::Fail), _) | (None, Mode::Hardware) => Strictness::Fail,
        (Some(RawStrictness::Warn), _) | (None, Mode::Sim) => Strictness::Warn,
    };
    RtConfig {
        thread: RtThreadSettings {
            priority,
            cpus,
            lock_memory: raw.rt.lock_memory.unwrap_or(true),
        },
        strictness,
        overrun_budget: crate::engine::OverrunBudget::DEFAULT,
    }
}

fn buses(c: &mut Checker, raw: &[RawBus]) -> Vec<BusConfig> {
    if raw.is_empty() {
        c.report("bus", "[]", "at least one [[bus]] table is needed");
    }
    if raw.len() > MAX_BUSES {
        c.report(
            "bus",
            raw.len(),
            format!("at most {MAX_BUSES} buses are supported (rtd-ipc-types MAX_BUSES)"),
        );
    }
    let mut out = Vec::with_capacity(raw.len());
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (i, b) in raw.iter().enumerate() {
        let key = |k: &str| format!("bus[{i}].{k}");
        if b.name.is_empty() || b.name.len() > BUS_NAME_LEN || b.name.chars().any(char::is_control) {
            c.report(
                key("name"),
                format!("{:?}", b.name),
                format!("must be 1..={BUS_NAME_LEN} bytes without control characters"),
            );
        } else if let Some(first) = seen.insert(b.name.as_str(), i) {
            c.report(
                key("name"),
                format!("{:?}", b.name),
                format!("is already used by bus[{first}]; names must be unique"),
            );
        }
        let bitrate = b.bitrate_bit_s.unwrap_or(DEFAULT_BITRATE);
        if !BITRATE.contains(&bitrate) {
            c.report(
                key("bitrate_bit_s"),
                bitrate,
                format!(
                    "must be within {}..={} bit/s (classic CAN)",
                    BITRATE.start(),
                    BITRATE.end()
                ),
            );
        }
        let transport = match &b.transport {
            RawTransport::Socketcan { interface } => {
                if interface.is_empty() || interface.len() > MAX_IFNAME_BYTES || interface.contains('/') {
                    c.report(
                        key("transport.interface"),
                        format!("{interface:?}"),
                        format!(
                            "must be a network interface name of 1..={MAX_IFNAME_BYTES} bytes, e.g. \"can0\""
                        ),
                    );
                }
                Transport::SocketCan {
                    interface: interface.clone(),
                }
            }
            RawTransport::Udp {
                bind,
                remote,
                batching,
                max_datagram,
            } => Transport::Udp(udp_transport(
                c,
                &key,
                bind,
                remote,
                batching.as_deref(),
                *max_datagram,
            )),
            RawTransport::Sim {
                seed,
                resolver_noise_rad,
            } => {
                let noise = c.f64_in(
                    &key("transport.resolver_noise_rad"),
                    resolver_noise_rad.unwrap_or(0.0),
                    &NOISE_RAD,
                    "rad",
                    0.0,
                );
                Transport::Sim {
                    seed: seed.unwrap_or(1),
                    resolver_noise_rad: noise,
                }
            }
        };
        out.push(BusConfig {
            name: b.name.clone(),
            bitrate_bit_s: bitrate,
            transport,
        });
    }
    out
}

/// `transport = { kind = "udp", ... }`: addresses parse, differ and share a family; batching and datagram size
/// are ones rtd-can's `UdpBus` accepts.
fn udp_transport(
    c: &mut Checker,
    key: &dyn Fn(&str) -> String,
    bind: &str,
    remote: &str,
    batching: Option<&str>,
    max_datagram: Option<i64>,
) -> UdpConfig {
    let unspecified = SocketAddr::from(([0, 0, 0, 0], 0));
    let addr = |c: &mut Checker, field: &str, text: &str| match text.parse::<SocketAddr>() {
        Ok(a) => a,
        Err(_) => {
            c.report(
                key(field),
                format!("{text:?}"),
                "must be an IP:PORT socket address, e.g. \"127.0.0.1:20000\" or \"[::1]:20000\"".to_owned(),
            );
            unspecified
        }
    };
    let bind_addr = addr(c, "transport.bind", bind);
    let remote_addr = addr(c, "transport.remote", remote);
    if bind_addr != unspecified && remote_addr != unspecified {
        if bind_addr.is_ipv4() != remote_addr.is_ipv4() {
            c.report(
                key("transport.remote"),
                format!("{remote:?}"),
                format!("must be of the same address family as transport.bind ({bind:?})"),
            );
        } else if bind_addr == remote_addr {
            c.report(
                key("transport.remote"),
                format!("{remote:?}"),
                "must differ from transport.bind: the bus would receive its own frames".to_owned(),
            );
        }
    }
    let mut options = UdpOptions::default();
    if let Some(name) = batching {
        match Batching::from_name(name) {
            Some(b) => options.batching = b,
            None => c.report(
                key("transport.batching"),
                format!("{name:?}"),
                format!(
                    "must be \"{}\" or \"{}\"",
                    Batching::PerFrame.name(),
                    Batching::UntilFlush.name()
                ),
            ),
        }
    }
    if let Some(size) = max_datagram {
        match usize::try_from(size) {
            Ok(s) if (MIN_MAX_DATAGRAM..=MAX_UDP_PAYLOAD).contains(&s) => options.max_datagram = s,
            _ => c.report(
                key("transport.max_datagram"),
                size,
                format!("must be within {MIN_MAX_DATAGRAM}..={MAX_UDP_PAYLOAD} bytes"),
            ),
        }
    }
    UdpConfig {
        bind: bind_addr,
        remote: remote_addr,
        options,
    }
}

fn joints(
    c: &mut Checker,
    raw: &[RawJoint],
    raw_buses: &[RawBus],
    buses: &[BusConfig],
    period: Duration,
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
    // (bus index, node id) -> the key that first used it.
    let mut nodes: HashMap<(usize, i64), String> = HashMap::new();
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
        let mut node = |c: &mut Checker, field: &str, id: i64| -> u8 {
            let k = key(field);
            let Some(id) = c.i64_in(&k, id, &NODE_ID, "(CAN node id)") else {
                return 1;
            };
            if let Some(b) = bus {
                if let Some(first) = nodes.get(&(b, id)) {
                    c.report(
                        &k,
                        id,
                        format!(
                            "is already used by {first} on bus {:?}; node ids must be unique per bus",
                            j.bus
                        ),
                    );
                } else {
                    nodes.insert((b, id), k.clone());
                }
            }
            u8::try_from(id).unwrap_or(1)
        };
        let resolver_node = node(c, "resolver_node", j.resolver_node);
        let motor_node = node(c, "motor_node", j.motor_node);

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
        let controller = controller(c, &key("controller"), j.controller.as_ref(), period);
        let feedforward = feedforward(c, &key("feedforward"), j.feedforward.as_ref());
        let observer = observer(c, &key("observer"), j.observer.as_ref(), period);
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
                gear_ratio,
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
            },
            sim,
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
    if POSITION_RAD.contains(&l.position_min_rad) && POSITION_RAD.contains(&l.position_max_rad) && min >= max
    {
        c.report(
            k("position_min_rad"),
            min,
            format!("must be < position_max_rad ({max})"),
        );
    }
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

fn controller(
    c: &mut Checker,
    key: &str,
    raw: Option<&RawController>,
    period: Duration,
) -> ControllerSettings {
    let Some(raw) = raw else {
        return ControllerSettings::paper_kr();
    };
    let settings = ControllerSettings {
        numerator: raw.numerator.clone(),
        denominator: raw.denominator.clone(),
    };
    if let Err(message) = check_controller(&settings, period) {
        c.report(
            key,
            format!("num {:?} / den {:?}", raw.numerator, raw.denominator),
            format!("{message} (or leave [joint.controller] out for the paper's K_r)"),
        );
    }
    settings
}

/// The observer design rule: `ω_o · T` at most this (the triple pole `e^{−ω_o T}` no closer to the origin than
/// `e^{−1}` ≈ 0.37). Past it the ZOH observer turns nearly deadbeat: the loop's delay margin at the plant input
/// falls below about 3 periods (3.1 ms at 1 kHz and 1000 rad/s, with the board's 1.25 ms current lag; 1.25 ms
/// at 3000 rad/s) and the current noise it makes of the resolver's LSBs grows as `ω_o²`
/// (`docs/robustness.md`, "Bandwidth rule").
const OBSERVER_MAX_BANDWIDTH_PERIODS: f64 = 1.0;

/// `[joint.observer]`: `bandwidth_rad_s` must be finite, > 0 and at most `1/period`
/// ([`OBSERVER_MAX_BANDWIDTH_PERIODS`]); checked while disabled too. Left out, it is the default
/// (800 rad/s), capped at `1/period` for slower loops (500 rad/s at 2 ms). `enabled` left out is true (a
/// section is written to use it); the whole section left out is off: a hardware joint opts in once its
/// board's current loop is known, because a dead-time-like current loop (the paper's 5 ms delay) makes
/// 800 rad/s unstable (`docs/robustness.md`, "The default").
fn observer(c: &mut Checker, key: &str, raw: Option<&RawObserver>, period: Duration) -> ObserverSettings {
    let max = OBSERVER_MAX_BANDWIDTH_PERIODS / period.as_secs_f64();
    let mut d = ObserverSettings::paper_default();
    d.bandwidth_rad_s = d.bandwidth_rad_s.min(max);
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

fn feedforward(c: &mut Checker, key: &str, raw: Option<&RawFeedforward>) -> FeedforwardSettings {
    let d = FeedforwardSettings::paper_nominal();
    let Some(raw) = raw else { return d };
    let k = |f: &str| format!("{key}.{f}");
    FeedforwardSettings {
        enabled: raw.enabled.unwrap_or(d.enabled),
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
        oil_damping_nms_per_rad: c.f64_in(
            &k("oil_damping_nms_per_rad"),
            raw.oil_damping_nms_per_rad.unwrap_or(d.oil_damping_nms_per_rad),
            &DAMPING,
            "N m s/rad",
            d.oil_damping_nms_per_rad,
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
            None | Some(RawOilLoss::None) => OilLoss::None,
            Some(RawOilLoss::RatedDepth) => OilLoss::RatedDepth,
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

/// Every bus must carry one cycle of its joints' frames within the period (worst case: bit stuffing, and
/// as many health frames in one cycle as motor boards share a health slot).
///
/// The replies (everything but the motor commands) must also arrive within the receive window.
fn bus_budget(
    c: &mut Checker,
    buses: &[BusConfig],
    joints: &[JointConfig],
    period: Duration,
    rx_window: Duration,
) {
    for (i, b) in buses.iter().enumerate() {
        let on_bus: Vec<&JointSettings> = joints
            .iter()
            .map(|j| &j.settings)
            .filter(|s| s.bus == i)
            .collect();
        if on_bus.is_empty() || !BITRATE.contains(&b.bitrate_bit_s) {
            continue;
        }
        let bits = cycle_bits(&on_bus);
        let needed_ns = protocol::bits_to_ns(bits, u32::try_from(b.bitrate_bit_s).unwrap_or(u32::MAX));
        let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
        if needed_ns > period_ns {
            c.report(
                format!("bus[{i}]"),
                format!("{} joints at {} bit/s", on_bus.len(), b.bitrate_bit_s),
                format!(
                    "one cycle needs {bits} bits worst case = {} us on this bus, more than period_us ({}): \
                     lengthen period_us to at least {}, raise bitrate_bit_s, or move joints to another bus",
                    needed_ns.div_ceil(1000),
                    period.as_micros(),
                    needed_ns.div_ceil(1000)
                ),
            );
        }
        let command_bits = u32::try_from(on_bus.len())
            .unwrap_or(u32::MAX)
            .saturating_mul(protocol::frame_bits_worst_case(protocol::FRAME_LEN));
        let reply_ns = protocol::bits_to_ns(
            bits.saturating_sub(command_bits),
            u32::try_from(b.bitrate_bit_s).unwrap_or(u32::MAX),
        );
        let window_ns = u64::try_from(rx_window.as_nanos()).unwrap_or(u64::MAX);
        if reply_ns > window_ns {
            c.report(
                "rx_window_us",
                rx_window.as_micros(),
                format!(
                    "bus[{i}] needs {} us worst case for SYNC and the replies of its {} joint(s): raise rx_window_us to \
                     at least that (and period_us with it), or move joints to another bus",
                    reply_ns.div_ceil(1000),
                    on_bus.len()
                ),
            );
        }
    }
}

/// Worst-case bits of one cycle on a bus with these joints: rtd-can's [`protocol::cycle_bits`] assumes
/// the health frames spread evenly over the health slots; add one frame for every extra motor board that
/// shares the fullest slot.
fn cycle_bits(joints: &[&JointSettings]) -> u32 {
    let mut per_slot = [0u32; protocol::HEALTH_EVERY_SYNCS as usize];
    for s in joints {
        if let Some(node) = protocol::NodeId::new(s.motor_node)
            && let Some(n) = per_slot.get_mut(usize::from(protocol::health_slot(node)))
        {
            *n += 1;
        }
    }
    let fullest = per_slot.iter().copied().max().unwrap_or(0);
    let spread =
        u32::try_from(joints.len().div_ceil(usize::from(protocol::HEALTH_EVERY_SYNCS))).unwrap_or(u32::MAX);
    let extra = fullest
        .saturating_sub(spread)
        .saturating_mul(protocol::frame_bits_worst_case(protocol::FRAME_LEN));
    protocol::cycle_bits(joints.len()).saturating_add(extra)
}

/// Whether the controller is a proper, finite transfer function that discretizes (Tustin, rtd-control)
/// at `period`.
fn check_controller(settings: &ControllerSettings, period: Duration) -> Result<(), String> {
    let tf = rtd_control::TransferFunction::new(&settings.numerator, &settings.denominator)
        .map_err(|e| format!("is not a valid transfer function: {e}"))?;
    rtd_control::DiscreteController::tustin(&tf, period.as_secs_f64())
        .map(drop)
        .map_err(|e| format!("does not discretize at the period: {e}"))
}
