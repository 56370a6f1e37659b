//! `RawConfig` → `Config`, collecting every violation instead of stopping at the first.
//!
//! Every default lives here, and every rule about the file: ranges (checked by positive containment,
//! `range.contains(&x)`, which rejects NaN without a separate test), names, references between tables, the
//! bus's bit budget (bit math from rtd-can's `protocol::budget`). The rules on the engine's settings are the
//! engine's: once the file is clean, [`EngineSettings::validate`] checks them (asking each owner: the speed
//! margin the multi-turn count, discretization and the observer rtd-control), and [`engine`] maps each
//! violation's field path to its key and the fix.
//!
//! - [`buses`]: `[[bus]]` and its transports, and the bit budget of each bus;
//! - [`joints`]: `[[joint]]`, its limits and `[joint.sim]`;
//! - [`control`]: `[joint.controller]`, `[joint.feedforward]` and `[joint.observer]`;
//! - [`budgets`]: the unhomed travel and the overrun budget;
//! - [`engine`]: the engine's violations as keys, values and fixes.

use core::ops::RangeInclusive;
use core::time::Duration;
use std::path::{Path, PathBuf};

use rtd_ipc_types::JOINT_NAME_LEN;

use super::raw::{RawConfig, RawStrictness};
use super::state_file::check_state_file;
use super::{Config, Mode, RtConfig, Violation};
use crate::engine::{EngineSettings, valid};
use crate::rt::{RtThreadSettings, Strictness};

mod budgets;
mod buses;
mod control;
mod drive;
mod engine;
mod joints;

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
    // The receive window's rule is the engine's (`valid::check_timing`), reported below with the others.
    let rx_window = Duration::from_micros(raw.rx_window_us.unwrap_or(period_us / 2));
    let timing_valid = c.violations.is_empty() && valid::check_timing(period, rx_window).is_none();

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
    let buses = buses::buses(&mut c, &raw.buses);
    let master = drive::master(&mut c, raw.canopen.as_ref(), period);
    let joints = joints::joints(&mut c, &raw.joints, &raw.buses, &buses, period, master);
    drive::master_node_free(&mut c, &joints, master);
    if timing_valid {
        buses::bus_budget(&mut c, &buses, &joints, period, rx_window);
    }

    // The engine's rules, once: whatever the engine relies on is checked by its own validation, and reported
    // here at the key it is about, so `--check-config` never passes a file that the daemon then rejects. It
    // runs on a partly bad file too (the file's own violations left their values at defaults): a violation
    // at a key the file already got wrong follows from that default and is left out.
    let settings = EngineSettings {
        period,
        rx_window,
        joints: joints.iter().map(|j| j.settings.clone()).collect(),
        overrun_budget: rt.overrun_budget,
    };
    let engine = settings.validate();
    let file_keys: Vec<String> = c.violations.iter().map(|v| v.key.clone()).collect();
    if let Err(e) = &engine {
        for v in &e.0 {
            engine::report(&mut c, raw, &settings, v, &file_keys);
        }
    }
    let engine = match engine {
        Ok(engine) if c.violations.is_empty() => engine,
        _ => return Err(c.violations),
    };
    Ok(Config {
        period,
        rx_window,
        state_file,
        rt,
        buses,
        joints,
        engine,
    })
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
