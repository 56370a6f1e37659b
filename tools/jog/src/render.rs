//! Text tables and JSON objects of the daemon's state, stats and command replies. Pure: values in,
//! `String` / `serde_json::Value` out.
//!
//! JSON keys carry their units (`_rad`, `_rad_s`, `_a`, `_ns`) like the IPC types they come from; bit
//! sets are lists of the names `rtd-ipc-types` gives them (unknown bits as a hex string).

use core::fmt::Write as _;

use rtd_ipc_types::{
    BusCounters, CommandKind, Counter, DaemonInfo, DaemonStats, FaultBits, JointCanCounters, JointState,
    LatencyHistogram, RejectReason, StateSample, WarningBits,
};
use serde_json::{Value, json};

/// The joint's name from the daemon's info, or `#<index>` if it has none.
pub fn joint_name(info: &DaemonInfo, index: u16) -> String {
    info.joints()
        .get(usize::from(index))
        .and_then(|j| j.name.as_str().ok())
        .filter(|n| !n.is_empty())
        .map_or_else(|| format!("#{index}"), str::to_owned)
}

/// Names of the set fault bits (unknown bits as one hex string).
pub fn fault_names(bits: FaultBits) -> Vec<String> {
    let mut v: Vec<String> = FaultBits::NAMED
        .iter()
        .filter(|(b, _)| bits.contains(*b))
        .map(|(_, n)| (*n).to_owned())
        .collect();
    if bits.unknown_bits() != 0 {
        v.push(format!("{:#x}", bits.unknown_bits()));
    }
    v
}

/// Names of the set warning bits (unknown bits as one hex string).
pub fn warning_names(bits: WarningBits) -> Vec<String> {
    let mut v: Vec<String> = WarningBits::NAMED
        .iter()
        .filter(|(b, _)| bits.contains(*b))
        .map(|(_, n)| (*n).to_owned())
        .collect();
    if bits.unknown_bits() != 0 {
        v.push(format!("{:#x}", bits.unknown_bits()));
    }
    v
}

fn mode_str(j: &JointState) -> String {
    j.mode()
        .map_or_else(|e| format!("?{}", e.0), |m| m.as_str().to_owned())
}

fn motion_str(j: &JointState) -> String {
    j.motion()
        .map_or_else(|e| format!("?{}", e.0), |m| m.as_str().to_owned())
}

/// The faults column: the fault names, and a CiA 402 drive's EMCY code and register with `drive-emcy`.
fn faults_text(j: &JointState) -> String {
    let names = list_or_dash(&fault_names(j.faults));
    match j.drive_emcy() {
        Some((code, register)) => format!("{names} (EMCY {code:#06x}, register {register:#04x})"),
        None => names,
    }
}

/// One joint as a JSON object.
pub fn joint_json(info: &DaemonInfo, index: u16, j: &JointState) -> Value {
    json!({
        "index": index,
        "name": joint_name(info, index),
        "mode": mode_str(j),
        "motion": motion_str(j),
        "homed": j.homed(),
        "homing_restore": crate::status::homing_restore_json(j),
        "position_rad": j.position_rad,
        "velocity_rad_s": j.velocity_rad_s,
        "setpoint_position_rad": j.setpoint_position_rad,
        "setpoint_velocity_rad_s": j.setpoint_velocity_rad_s,
        "following_error_rad": j.following_error_rad,
        "iq_command_a": j.iq_command_a,
        "iq_measured_a": j.iq_measured_a,
        "faults": fault_names(j.faults),
        "drive_emcy": j.drive_emcy().map(|(code, register)| json!({ "code": code, "register": register })),
        "warnings": warning_names(j.warnings),
    })
}

fn histogram_json(h: &LatencyHistogram) -> Value {
    json!({
        "count": h.count,
        "mean_ns": h.mean_ns(),
        "p50_ns": h.percentile(0.5),
        "p99_ns": h.percentile(0.99),
        "max_ns": (!h.is_empty()).then_some(h.max_ns),
    })
}

/// The counters of `table` as a JSON object, every counter by its name (the order of the table).
pub fn counters_json<T>(table: &[Counter<T>], record: &T) -> Value {
    Value::Object(
        table
            .iter()
            .map(|c| (c.name.to_owned(), Value::from((c.get)(record))))
            .collect(),
    )
}

/// `label value` for each counter of `table`, separated by spaces; counters of one transport only when non-zero.
pub fn counters_text<T>(table: &[Counter<T>], record: &T) -> String {
    let mut out = String::new();
    for c in table {
        let v = (c.get)(record);
        if c.always || v != 0 {
            if !out.is_empty() {
                out.push(' ');
            }
            let _ = write!(out, "{} {v}", c.label);
        }
    }
    out
}

/// The loop statistics as a JSON object: every counter of `rtd_ipc_types`' tables by its name (`seq` and `t_ns`
/// included), each histogram's summary, the buses' and the joints' counters.
pub fn stats_json(s: &DaemonStats) -> Value {
    let mut v = counters_json(DaemonStats::COUNTERS, s);
    if let Some(obj) = v.as_object_mut() {
        for h in DaemonStats::HISTOGRAMS {
            obj.insert(h.name.to_owned(), histogram_json((h.get)(s)));
        }
        let buses = s
            .buses()
            .iter()
            .map(|b| counters_json(BusCounters::FIELDS, b))
            .collect();
        obj.insert("buses".to_owned(), Value::Array(buses));
        let joints = s
            .joints()
            .iter()
            .map(|j| counters_json(JointCanCounters::FIELDS, j))
            .collect();
        obj.insert("joints".to_owned(), Value::Array(joints));
    }
    v
}

/// `jog status --json`: daemon, joints and loop statistics (`null` if no snapshot arrived yet).
pub fn status_json(info: &DaemonInfo, state: &StateSample, stats: Option<&DaemonStats>) -> Value {
    let joints: Vec<Value> = state
        .joints()
        .iter()
        .zip(0u16..)
        .map(|(j, i)| joint_json(info, i, j))
        .collect();
    json!({
        "daemon": {
            "pid": info.pid,
            "schema_version": info.schema_version,
            "period_ns": info.period_ns,
        },
        "seq": state.seq,
        "t_ns": state.t_ns,
        "overruns": state.overruns,
        "joints": joints,
        "stats": stats.map(stats_json),
    })
}

fn us(ns: Option<u64>) -> String {
    ns.map_or_else(|| "-".to_owned(), |v| format!("{:.1}", v as f64 / 1e3))
}

fn list_or_dash(v: &[String]) -> String {
    if v.is_empty() { "-".to_owned() } else { v.join("|") }
}

/// `jog status`: one row per joint, then one line of loop statistics.
pub fn status_text(info: &DaemonInfo, state: &StateSample, stats: Option<&DaemonStats>) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>3} {:<12} {:<10} {:<8} {:<5} {:>10} {:>10} {:>10} {:>8} {:<20} WARNINGS",
        "ID", "JOINT", "MODE", "MOTION", "HOMED", "POS rad", "SETPT rad", "ERR rad", "IQ A", "FAULTS"
    );
    for (j, i) in state.joints().iter().zip(0u16..) {
        let _ = writeln!(
            out,
            "{:>3} {:<12} {:<10} {:<8} {:<5} {:>10.5} {:>10.5} {:>10.2e} {:>8.3} {:<20} {}",
            i,
            joint_name(info, i),
            mode_str(j),
            motion_str(j),
            if j.homed() { "yes" } else { "no" },
            j.position_rad,
            j.setpoint_position_rad,
            j.following_error_rad,
            j.iq_measured_a,
            faults_text(j),
            list_or_dash(&warning_names(j.warnings)),
        );
    }
    for (i, reason) in crate::status::discarded_homings(state.joints()) {
        let _ = writeln!(
            out,
            "{}: stored homing discarded at start: {reason}",
            joint_name(info, i)
        );
    }
    let period_ms = info.period_ns as f64 / 1e6;
    let _ = write!(out, "loop: period {period_ms:.3} ms, cycle {}", state.seq);
    match stats {
        Some(s) => {
            let _ = write!(
                out,
                ", overruns {}, lateness p99 {} µs max {} µs, busy p99 {} µs max {} µs, commands {}",
                s.overruns,
                us(s.lateness.percentile(0.99)),
                us((!s.lateness.is_empty()).then_some(s.lateness.max_ns)),
                us(s.busy.percentile(0.99)),
                us((!s.busy.is_empty()).then_some(s.busy.max_ns)),
                s.commands,
            );
            for (b, i) in s.buses().iter().zip(0u16..) {
                let name = info
                    .bus_names()
                    .get(usize::from(i))
                    .map_or_else(|| i.to_string(), ToString::to_string);
                let _ = write!(out, "\nbus {name}: {}", counters_text(BusCounters::FIELDS, b));
            }
            for (j, i) in s.joints().iter().zip(0u16..) {
                let _ = write!(
                    out,
                    "\ncan {}: {}",
                    joint_name(info, i),
                    counters_text(JointCanCounters::FIELDS, j)
                );
            }
        }
        None => {
            let _ = write!(out, ", overruns {} (no statistics snapshot yet)", state.overruns);
        }
    }
    out
}

/// A short stable identifier of a rejection, for scripts (`reason_code` in JSON).
pub fn reason_code(r: &RejectReason) -> &'static str {
    match r {
        RejectReason::UnknownJoint { .. } => "unknown-joint",
        RejectReason::WrongMode { .. } => "wrong-mode",
        RejectReason::NotHomed => "not-homed",
        RejectReason::OutsideLimits { .. } => "outside-limits",
        RejectReason::HomingOutsideLimits { .. } => "homing-outside-limits",
        RejectReason::OutsideTravel { .. } => "outside-travel",
        RejectReason::ProfileTooLong { .. } => "profile-too-long",
        RejectReason::LimitExceeded { .. } => "limit-exceeded",
        RejectReason::InvalidArgument { .. } => "invalid-argument",
        RejectReason::UnknownCommand { .. } => "unknown-command",
        RejectReason::Faulted { .. } => "faulted",
        RejectReason::Busy => "busy",
        RejectReason::NoPosition => "no-position",
        RejectReason::StreamHeld { .. } => "stream-held",
        RejectReason::NotStreamHolder { .. } => "not-stream-holder",
        RejectReason::SchemaMismatch { .. } => "schema-mismatch",
        RejectReason::QueueFull => "queue-full",
        RejectReason::Timeout => "timeout",
        RejectReason::ShuttingDown => "shutting-down",
        RejectReason::Malformed { .. } => "malformed",
        _ => "other",
    }
}

/// A command's outcome for one joint as a JSON object.
pub fn reply_json(
    info: &DaemonInfo,
    index: u16,
    kind: CommandKind,
    outcome: Result<(), RejectReason>,
) -> Value {
    let mut v = json!({
        "command": kind.as_str(),
        "joint": index,
        "name": joint_name(info, index),
        "accepted": outcome.is_ok(),
    });
    if let (Err(r), Some(obj)) = (outcome, v.as_object_mut()) {
        obj.insert("reason".into(), Value::from(r.to_string()));
        obj.insert("reason_code".into(), Value::from(reason_code(&r)));
    }
    v
}

/// A command's outcome for one joint as a line of text.
pub fn reply_text(
    info: &DaemonInfo,
    index: u16,
    kind: CommandKind,
    outcome: Result<(), RejectReason>,
) -> String {
    let name = joint_name(info, index);
    match outcome {
        Ok(()) => format!("{name} ({index}): {kind} accepted"),
        Err(r) => format!("{name} ({index}): {kind} rejected: {r}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_ipc_types::{FixedStr, JointMode};

    fn info() -> DaemonInfo {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = 2;
        info.period_ns = 1_000_000;
        info.joints[0].name = FixedStr::new("wrist").unwrap();
        info
    }

    #[test]
    fn names_fall_back_to_the_index() {
        assert_eq!(joint_name(&info(), 0), "wrist");
        assert_eq!(joint_name(&info(), 1), "#1");
        assert_eq!(joint_name(&info(), 9), "#9");
    }

    #[test]
    fn bits_become_names_and_unknown_bits_survive() {
        let f = FaultBits::BUS_OFF | FaultBits::from_bits_retain(1 << 30);
        assert_eq!(fault_names(f), ["bus-off", "0x40000000"]);
        assert!(warning_names(WarningBits::empty()).is_empty());
    }

    #[test]
    fn status_shows_every_joint_and_the_loop() {
        let mut s = StateSample::ZERO;
        s.joint_count = 2;
        s.seq = 42;
        s.joints[0].set_mode(JointMode::Fault);
        s.joints[0].faults = FaultBits::WATCHDOG;
        s.joints[1].set_homed(true);
        s.joints[1].position_rad = 1.25;
        let mut stats = DaemonStats::ZERO;
        stats.lateness.record(12_000);
        s.joints[0].set_homing_restore(rtd_ipc_types::HomingRestore::AngleMismatch);
        let text = status_text(&info(), &s, Some(&stats));
        assert!(
            text.contains("wrist: stored homing discarded at start: the motor angle differs"),
            "{text}"
        );
        assert_eq!(
            status_json(&info(), &s, None)["joints"][0]["homing_restore"],
            "discarded-angle-mismatch"
        );
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5, "{text}");
        assert!(lines[1].contains("wrist") && lines[1].contains("fault") && lines[1].contains("watchdog"));
        // A CiA 402 drive's EMCY shows with its code and register, in the table and in JSON.
        let mut e = s;
        e.joints[0].faults = FaultBits::DRIVE_EMCY;
        e.joints[0].set_drive_emcy(Some((0x2310, 0x03)));
        let text = status_text(&info(), &e, Some(&stats));
        assert!(text.contains("drive-emcy (EMCY 0x2310, register 0x03)"), "{text}");
        let v = joint_json(&info(), 0, &e.joints[0]);
        assert_eq!(
            (
                v["drive_emcy"]["code"].as_u64(),
                v["drive_emcy"]["register"].as_u64()
            ),
            (Some(0x2310), Some(3))
        );
        assert!(joint_json(&info(), 1, &e.joints[1])["drive_emcy"].is_null());
        assert!(lines[2].contains("#1") && lines[2].contains("yes") && lines[2].contains("1.25000"));
        assert!(
            lines[4].contains("cycle 42") && lines[4].contains("lateness p99"),
            "{}",
            lines[4]
        );

        let v = status_json(&info(), &s, None);
        assert_eq!(v["joints"][0]["faults"][0], "watchdog");
        assert_eq!(v["joints"][1]["position_rad"], 1.25);
        assert!(v["stats"].is_null());
    }

    #[test]
    fn every_counter_of_the_tables_is_in_the_text_and_the_json() {
        // Each counter a distinct value, so a view that drops or swaps one fails.
        let mut stats = DaemonStats::ZERO;
        let mut v = 1000u64;
        for c in DaemonStats::COUNTERS {
            (c.set)(&mut stats, v);
            v += 1;
        }
        stats.bus_count = 1;
        stats.joint_count = 1;
        for c in BusCounters::FIELDS {
            (c.set)(&mut stats.buses[0], v);
            v += 1;
        }
        for c in JointCanCounters::FIELDS {
            (c.set)(&mut stats.joints[0], v);
            v += 1;
        }
        let json = stats_json(&stats);
        for c in DaemonStats::COUNTERS {
            assert_eq!(json[c.name], (c.get)(&stats), "{}", c.name);
        }
        for h in DaemonStats::HISTOGRAMS {
            assert!(json[h.name].is_object(), "{}", h.name);
        }
        let mut s = StateSample::ZERO;
        s.joint_count = 1;
        let text = status_text(&info(), &s, Some(&stats));
        let bus = text.lines().find(|l| l.starts_with("bus ")).unwrap();
        for c in BusCounters::FIELDS {
            assert_eq!(json["buses"][0][c.name], (c.get)(&stats.buses[0]), "{}", c.name);
            let want = format!("{} {}", c.label, (c.get)(&stats.buses[0]));
            assert!(bus.contains(&want), "{want:?} not in {bus:?}");
        }
        let can = text.lines().find(|l| l.starts_with("can ")).unwrap();
        for c in JointCanCounters::FIELDS {
            assert_eq!(json["joints"][0][c.name], (c.get)(&stats.joints[0]), "{}", c.name);
            let want = format!("{} {}", c.label, (c.get)(&stats.joints[0]));
            assert!(can.contains(&want), "{want:?} not in {can:?}");
        }
        // A counter of one transport only is left out of the text while zero, never out of the JSON.
        if let Some(c) = BusCounters::FIELDS.iter().find(|c| !c.always) {
            (c.set)(&mut stats.buses[0], 0);
            let text = status_text(&info(), &s, Some(&stats));
            assert!(!text.contains(&format!(" {} 0", c.label)), "{text}");
            assert_eq!(stats_json(&stats)["buses"][0][c.name], 0);
        }
    }

    #[test]
    fn replies_carry_the_typed_reason() {
        let r = Err(RejectReason::WrongMode {
            mode: JointMode::Disabled,
        });
        let v = reply_json(&info(), 0, CommandKind::MoveTo, r);
        assert_eq!(v["accepted"], false);
        assert_eq!(v["reason_code"], "wrong-mode");
        assert_eq!(v["reason"], "not allowed in mode disabled");
        assert_eq!(
            reply_text(&info(), 0, CommandKind::MoveTo, r),
            "wrist (0): move-to rejected: not allowed in mode disabled"
        );
        assert!(
            reply_json(&info(), 0, CommandKind::Enable, Ok(()))
                .get("reason")
                .is_none()
        );
    }
}
