//! `joint.drive = { kind = "cia402", ... }`: a CiA 402 drive's keys (mode, scalings, heartbeat, PDO misses) and
//! its EDS, read and checked by rtd-canopen's `eds` against the drive's boot (every object mapped or written
//! exists, with rtd's type, mappable or writable). Defaults are the engine's (`Cia402Settings::cst`).

use core::time::Duration;
use std::path::PathBuf;

use super::super::JointConfig;
use super::Checker;
use crate::config::raw::RawCanopen;
use crate::engine::cia402::settings::{MIN_ENABLE_PERIODS, MasterHeartbeat};
use crate::engine::{Cia402Mode, Cia402Settings};
use rtd_canopen::boot::BootTimeouts;
use rtd_canopen::eds::{Eds, ProblemKind};

/// What a `cia402` table holds besides its node id.
pub(super) struct RawCia402<'a> {
    pub mode: Option<&'a str>,
    pub eds: Option<&'a str>,
    pub counts_per_turn: i64,
    pub rated_torque_nm: f64,
    pub heartbeat_ms: Option<i64>,
    pub heartbeat_timeout_ms: Option<f64>,
    pub pdo_miss_cycles: Option<i64>,
    pub enable_timeout_ms: Option<f64>,
}

/// `[canopen]`: rtd's node id and heartbeat as the drives' master, and the drives' consumer time for it.
pub(super) fn master(c: &mut Checker, raw: Option<&RawCanopen>, period: Duration) -> MasterHeartbeat {
    let d = MasterHeartbeat::DEFAULT;
    let raw = raw.cloned().unwrap_or_default();
    let mut m = d;
    let node = raw.master_node.unwrap_or(i64::from(d.node));
    match u8::try_from(node) {
        Ok(n @ 1..=127) => m.node = n,
        _ => c.report(
            "canopen.master_node",
            node,
            "must be 1..=127 (rtd's CANopen node id: its heartbeat is 0x700 + node), a node no drive or board on a \
             bus with drives has",
        ),
    }
    let period_ms = period.as_secs_f64() * 1e3;
    // The default is 10 ms, or one period for a slower loop (a heartbeat goes out with a cycle).
    #[allow(clippy::cast_possible_truncation)]
    let default_hb = i64::from(d.heartbeat_ms).max(period_ms.ceil() as i64);
    let hb = raw.heartbeat_ms.unwrap_or(default_hb);
    match u16::try_from(hb) {
        Ok(ms) if ms > 0 && f64::from(ms) >= period_ms => m.heartbeat_ms = ms,
        _ => c.report(
            "canopen.heartbeat_ms",
            hb,
            format!(
                "must be 1..=65535 ms and at least one control period ({period_ms} ms): rtd sends its heartbeat at most \
                 once a cycle (default {default_hb})"
            ),
        ),
    }
    let timeout = raw.drive_timeout_ms.unwrap_or(5 * i64::from(m.heartbeat_ms));
    match u16::try_from(timeout) {
        Ok(ms) if ms > m.heartbeat_ms => m.drive_timeout_ms = ms,
        _ => c.report(
            "canopen.drive_timeout_ms",
            timeout,
            format!(
                "must be longer than canopen.heartbeat_ms ({} ms) and at most 65535 ms: each drive's consumer time for \
                 rtd's heartbeat, after which it faults (default 5 x heartbeat_ms)",
                m.heartbeat_ms
            ),
        ),
    }
    m
}

/// rtd's node id is nobody else's on a bus with drives: no drive and no board there has it.
pub(super) fn master_node_free(c: &mut Checker, joints: &[JointConfig], master: MasterHeartbeat) {
    let drive_buses: Vec<usize> = joints
        .iter()
        .filter(|j| j.settings.drive.cia402().is_some())
        .map(|j| j.settings.bus)
        .collect();
    for (i, j) in joints.iter().enumerate() {
        let s = &j.settings;
        if drive_buses.contains(&s.bus) && (s.resolver_node == master.node || s.motor_node == master.node) {
            c.report(
                "canopen.master_node",
                master.node,
                format!(
                    "is joint[{i}] {:?}'s node id on its bus, which has CiA 402 drives: give rtd a node id no drive \
                     or board on that bus has (default 127)",
                    s.name
                ),
            );
        }
    }
}

/// The drive's settings for node `node` (already checked) under master `master`, and its EDS path; `key` is
/// `joint[i].drive`.
pub(super) fn cia402(
    c: &mut Checker,
    key: &str,
    node: u8,
    raw: &RawCia402<'_>,
    period: Duration,
    master: MasterHeartbeat,
) -> (Cia402Settings, Option<PathBuf>) {
    let k = |f: &str| format!("{key}.{f}");
    let mut s = Cia402Settings::cst(node);
    s.master = Some(master);
    s.mode = match raw.mode {
        None | Some("cst") => Cia402Mode::Cst,
        Some("csp") => Cia402Mode::Csp,
        Some(other) => {
            c.report(k("mode"), format!("{other:?}"), "must be \"cst\" (rtd's loop sends target torque) or \"csp\" (the drive closes the position loop)");
            Cia402Mode::Cst
        }
    };
    match u32::try_from(raw.counts_per_turn) {
        Ok(n) if n > 0 => s.counts_per_turn = n,
        _ => c.report(
            k("counts_per_turn"),
            raw.counts_per_turn,
            "must be 1..=4294967295 position counts per motor turn (the drive's encoder resolution, e.g. 4096)",
        ),
    }
    if raw.rated_torque_nm.is_finite() && raw.rated_torque_nm > 0.0 && raw.rated_torque_nm <= 1e4 {
        s.rated_torque_nm = raw.rated_torque_nm;
    } else {
        c.report(
            k("rated_torque_nm"),
            raw.rated_torque_nm,
            "must be the motor's rated torque (the drive's 0x6076), a finite number within 0..=10000 N·m, > 0",
        );
    }
    let period_ms = period.as_secs_f64() * 1e3;
    let hb = raw.heartbeat_ms.unwrap_or(i64::from(s.heartbeat_producer_ms));
    match u16::try_from(hb) {
        Ok(ms) if ms > 0 => s.heartbeat_producer_ms = ms,
        _ => c.report(
            k("heartbeat_ms"),
            hb,
            "must be 1..=65535 ms (the drive's heartbeat producer time, 0x1017)",
        ),
    }
    let producer_ms = f64::from(s.heartbeat_producer_ms);
    let timeout_ms = raw.heartbeat_timeout_ms.unwrap_or(5.0 * producer_ms);
    if timeout_ms.is_finite()
        && timeout_ms > producer_ms
        && timeout_ms >= 2.0 * period_ms
        && timeout_ms <= 60_000.0
    {
        s.heartbeat_timeout = Duration::from_secs_f64(timeout_ms / 1e3);
    } else {
        c.report(
            k("heartbeat_timeout_ms"),
            timeout_ms,
            format!(
                "must be longer than heartbeat_ms ({producer_ms} ms) and 2 control periods ({} ms), at most 60000 ms \
                 (default 5 x heartbeat_ms)",
                2.0 * period_ms
            ),
        );
        s.heartbeat_timeout = Duration::from_secs_f64(5.0 * producer_ms / 1e3);
    }
    let misses = raw.pdo_miss_cycles.unwrap_or(1);
    match u8::try_from(misses) {
        Ok(n) if n > 0 => s.pdo_miss_cycles = n,
        _ => c.report(
            k("pdo_miss_cycles"),
            misses,
            "must be 1..=255 consecutive cycles (1: the first TPDO missing from a cycle latches pdo-missing)",
        ),
    }
    let shortest_ms = f64::from(MIN_ENABLE_PERIODS) * period_ms;
    let default_ms = s.enable_timeout.as_secs_f64() * 1e3;
    let enable_ms = raw.enable_timeout_ms.unwrap_or(default_ms.max(shortest_ms));
    if enable_ms.is_finite() && enable_ms >= shortest_ms && enable_ms <= 60_000.0 {
        s.enable_timeout = Duration::from_secs_f64(enable_ms / 1e3);
    } else {
        c.report(
            k("enable_timeout_ms"),
            enable_ms,
            format!(
                "must be at least {MIN_ENABLE_PERIODS} control periods ({shortest_ms} ms: shutdown, switch on and enable \
                 operation each take two cycles) and at most 60000 ms (default {default_ms} ms)"
            ),
        );
    }
    let eds = raw.eds.map(PathBuf::from);
    if let Some(path) = &eds {
        check_eds(c, &k("eds"), path, &s, period);
    }
    (s, eds)
}

/// The EDS at `path` has every object `settings`' boot writes and its PDOs map, typed, writable and mappable as
/// rtd uses them (rtd-canopen's [`Eds::check`]); each problem is a violation at `key` naming the object.
fn check_eds(
    c: &mut Checker,
    key: &str,
    path: &std::path::Path,
    settings: &Cia402Settings,
    period: Duration,
) {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            c.report(
                key,
                path.display(),
                format!("cannot be read ({e}): give the path of the drive's EDS file"),
            );
            return;
        }
    };
    let eds = match Eds::parse(&text) {
        Ok(eds) => eds,
        Err(e) => {
            c.report(
                key,
                path.display(),
                format!("is not an EDS rtd reads ({e}): give the drive maker's EDS file (CiA 306)"),
            );
            return;
        }
    };
    let Some(boot) = settings.boot_config(period, BootTimeouts::default()) else {
        return; // the node id's own violation names it
    };
    let mode = settings.mode.as_str();
    for problem in eds.check(&boot) {
        let fix = match problem.kind {
            ProblemKind::Missing => format!(
                "rtd uses it in {mode} mode, so this drive does not support it: use the drive's own EDS, or another mode"
            ),
            ProblemKind::DataType { .. } => {
                "the drive would read rtd's bytes as another type: use the drive's own EDS, or a drive whose object has rtd's type".to_owned()
            }
            ProblemKind::NotMappable => format!("in {mode} mode: use another mode, or a drive that can map it"),
            ProblemKind::NotWritable { .. } => {
                "the drive would refuse the boot's SDO write: use the drive's own EDS, or a drive that accepts it".to_owned()
            }
        };
        c.report(key, path.display(), format!("{problem}; {fix}"));
    }
}
