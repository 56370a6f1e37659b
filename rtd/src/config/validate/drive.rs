//! `joint.drive = { kind = "cia402", ... }`: a CiA 402 drive's keys (mode, scalings, heartbeat, PDO misses) and
//! its EDS, which must list every object rtd maps (the PDO map of `engine::cia402::wire`) as mappable. Defaults
//! are the engine's (`Cia402Settings::cst`).

use core::time::Duration;
use std::path::PathBuf;

use super::Checker;
use crate::engine::cia402::settings::MIN_ENABLE_PERIODS;
use crate::engine::{Cia402Mode, Cia402Settings};
use rtd_canopen::cia402::process;
use rtd_canopen::od::{self, Variable};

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

/// The drive's settings for node `node` (already checked), and its EDS path; `key` is `joint[i].drive`.
pub(super) fn cia402(
    c: &mut Checker,
    key: &str,
    node: u8,
    raw: &RawCia402<'_>,
    period: Duration,
) -> (Cia402Settings, Option<PathBuf>) {
    let k = |f: &str| format!("{key}.{f}");
    let mut s = Cia402Settings::cst(node);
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
        check_eds(c, &k("eds"), path, s.mode);
    }
    (s, eds)
}

/// The objects rtd maps in `mode` (rtd-canopen's PDO map; true), and the one it writes by SDO (false).
fn objects(mode: Cia402Mode) -> impl Iterator<Item = (Variable, bool)> {
    process::TPDO1
        .into_iter()
        .chain(process::TPDO2)
        .chain(process::rpdo1(mode.canopen()))
        .map(|m| (m, true))
        .chain([(od::MODES_OF_OPERATION, false)])
}

/// The EDS at `path` lists every object of `mode`'s PDO map with `PDOMapping=1` (and 0x6060).
fn check_eds(c: &mut Checker, key: &str, path: &std::path::Path, mode: Cia402Mode) {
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
    for (object, mapped) in objects(mode) {
        let index = object.addr.index;
        match eds_object(&text, index) {
            None => c.report(
                key,
                path.display(),
                format!(
                    "has no object 0x{index:04X} ({}), which rtd uses in {} mode: this drive does not support it (use \
                     the drive's own EDS, or another mode)",
                    object.name,
                    mode.as_str()
                ),
            ),
            Some(false) if mapped => c.report(
                key,
                path.display(),
                format!(
                    "object 0x{index:04X} ({}) is not PDO-mappable (PDOMapping=0): rtd maps it in {} mode",
                    object.name,
                    mode.as_str()
                ),
            ),
            Some(_) => {}
        }
    }
}

/// Whether the EDS has section `[IIII]`, and its `PDOMapping` (keys case-insensitive, INI comments skipped).
fn eds_object(text: &str, index: u16) -> Option<bool> {
    let header = format!("[{index:04x}]");
    let mut lines = text
        .lines()
        .map(str::trim)
        .skip_while(|l| !l.eq_ignore_ascii_case(&header));
    lines.next()?;
    let mappable = lines
        .take_while(|l| !l.starts_with('['))
        .filter_map(|l| l.split_once('='))
        .find(|(k, _)| k.trim().eq_ignore_ascii_case("PDOMapping"))
        .is_some_and(|(_, v)| v.trim() == "1");
    Some(mappable)
}

#[cfg(test)]
mod tests {
    use super::eds_object;

    #[test]
    fn eds_sections_and_their_mapping_flag() {
        let eds = "[6041]\nParameterName=Statusword\npdomapping = 1\n[6060]\nPDOMapping=0\n[6064sub0]\n";
        assert_eq!(eds_object(eds, 0x6041), Some(true));
        assert_eq!(eds_object(eds, 0x6060), Some(false));
        assert_eq!(eds_object(eds, 0x6064), None);
    }
}
