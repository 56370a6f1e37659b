//! The daemon's own log (its stderr) read back: the overruns it reported (`cycle N: overrun, K
//! period(s) skipped (late L ns, busy B ns)`), the faults it latched, and the records its RT log
//! ring lost. The texts are `rtd::logging::LogRecord`'s `Display`; the parser keys on them and
//! ignores everything else. Also the attribution of a fault to a preceding RT stall.

use serde::{Deserialize, Serialize};

/// One overrun as the daemon logged it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Overrun {
    /// The cycle (`seq`) that overran.
    pub cycle: u64,
    /// Whole periods skipped.
    pub skipped: u64,
    /// Wake-up lateness, ns.
    pub late_ns: u64,
    /// Busy time of the cycle, ns.
    pub busy_ns: u64,
}

impl Overrun {
    /// How long the RT thread was held up past its deadline: lateness plus the cycle's busy time
    /// (time from the missed deadline to the end of the late cycle's work), ns.
    pub fn stall_ns(&self) -> u64 {
        self.late_ns.saturating_add(self.busy_ns)
    }
}

/// One latched fault as the daemon logged it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Latched {
    /// The cycle.
    pub cycle: u64,
    /// The joint index.
    pub joint: u64,
    /// The fault bits (`rtd_ipc_types::FaultBits`).
    pub bits: u32,
}

/// What the log holds.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DaemonLog {
    /// Every overrun, in order.
    pub overruns: Vec<Overrun>,
    /// Every latched fault, in order.
    pub faults: Vec<Latched>,
    /// Records the RT log ring lost (then the overrun list is incomplete).
    pub records_lost: u64,
    /// Lines with "state ring full" (the daemon dropped samples before publishing).
    pub state_ring_full: u64,
    /// Lines at ERROR level.
    pub errors: Vec<String>,
}

fn number_after<'a>(s: &'a str, key: &str) -> Option<(u64, &'a str)> {
    let rest = &s[s.find(key)? + key.len()..];
    let end = rest
        .find(|c: char| !c.is_ascii_alphanumeric())
        .unwrap_or(rest.len());
    let text = &rest[..end];
    let value = match text.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16).ok()?,
        None => text.parse().ok()?,
    };
    Some((value, &rest[end..]))
}

/// Parse the daemon's log text.
pub fn parse(text: &str) -> DaemonLog {
    let mut log = DaemonLog::default();
    for line in text.lines() {
        if line.contains(": overrun, ") {
            let parsed = (|| {
                let (cycle, rest) = number_after(line, "cycle ")?;
                let (skipped, rest) = number_after(rest, "overrun, ")?;
                let (late_ns, rest) = number_after(rest, "late ")?;
                let (busy_ns, _) = number_after(rest, "busy ")?;
                Some(Overrun {
                    cycle,
                    skipped,
                    late_ns,
                    busy_ns,
                })
            })();
            log.overruns.extend(parsed);
        } else if line.contains("latched fault bits") {
            let parsed = (|| {
                let (cycle, rest) = number_after(line, "cycle ")?;
                let (joint, rest) = number_after(rest, "joint ")?;
                let (bits, _) = number_after(rest, "fault bits ")?;
                Some(Latched {
                    cycle,
                    joint,
                    bits: u32::try_from(bits).ok()?,
                })
            })();
            log.faults.extend(parsed);
        } else if line.contains("RT log ring full") {
            log.records_lost += number_after(line, "full: ").map_or(1, |(n, _)| n);
        } else if line.contains("state ring full") {
            log.state_ring_full += 1;
        } else if line.contains("ERROR") {
            log.errors.push(line.to_owned());
        }
    }
    log
}

/// The longest overrun at most `window` cycles before `cycle` (or in it), if any.
pub fn longest_before(overruns: &[Overrun], cycle: u64, window: u64) -> Option<Overrun> {
    overruns
        .iter()
        .filter(|o| o.cycle <= cycle && cycle - o.cycle <= window)
        .max_by_key(|o| o.stall_ns())
        .copied()
}

/// The RT stall a fault at `cycle` is attributed to: the longest overrun at most `window` cycles
/// before it whose gap between two motor commands, one period plus the stall
/// ([`Overrun::stall_ns`]), exceeds the board's command watchdog `watchdog_ns`.
pub fn stall_before(
    overruns: &[Overrun],
    cycle: u64,
    window: u64,
    watchdog_ns: u64,
    period_ns: u64,
) -> Option<Overrun> {
    longest_before(overruns, cycle, window).filter(|o| o.stall_ns() + period_ns > watchdog_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "\
2026-12-17T22:00:00Z  WARN rtd::logging: cycle 7: overrun, 2 period(s) skipped (late 1500 ns, busy 2100000 ns)
2026-12-17T22:00:00Z  INFO rtd::logging: cycle 9: joint 1 mode 1 -> 3
2026-12-17T22:00:00Z  WARN rtd::logging: cycle 30: overrun, 25 period(s) skipped (late 24000000 ns, busy 90000 ns)
2026-12-17T22:00:00Z  WARN rtd::logging: cycle 31: joint 4 latched fault bits 0x800
2026-12-17T22:00:00Z  WARN rtd::logging: RT log ring full: 3 record(s) lost
";

    #[test]
    fn overruns_faults_and_losses_are_read_from_the_daemons_texts() {
        let log = parse(LOG);
        assert_eq!(
            log.overruns,
            vec![
                Overrun {
                    cycle: 7,
                    skipped: 2,
                    late_ns: 1500,
                    busy_ns: 2_100_000
                },
                Overrun {
                    cycle: 30,
                    skipped: 25,
                    late_ns: 24_000_000,
                    busy_ns: 90_000
                }
            ]
        );
        assert_eq!(
            log.faults,
            vec![Latched {
                cycle: 31,
                joint: 4,
                bits: 0x800
            }]
        );
        assert_eq!(log.records_lost, 3);
    }

    #[test]
    fn a_fault_is_attributed_only_to_a_long_enough_stall_shortly_before_it() {
        let log = parse(LOG);
        let (watchdog, period) = (20_000_000, 1_000_000);
        assert_eq!(
            stall_before(&log.overruns, 31, 100, watchdog, period).map(|o| o.cycle),
            Some(30)
        );
        // Too long after the stall, before it, or a stall shorter than the watchdog: not attributed.
        assert_eq!(stall_before(&log.overruns, 200, 100, watchdog, period), None);
        assert_eq!(stall_before(&log.overruns, 29, 100, watchdog, period), None);
        assert_eq!(stall_before(&log.overruns, 8, 100, watchdog, period), None);
        assert_eq!(longest_before(&log.overruns, 8, 100).map(|o| o.cycle), Some(7));
    }

    #[test]
    fn the_board_sees_one_period_more_than_the_stall() {
        // A 19.56 ms stall at 1 kHz leaves 20.56 ms between two commands: past a 20 ms watchdog
        // (seen in the soak: the boards' watchdog faults at the cycle of such an overrun).
        let o = [Overrun {
            cycle: 22920,
            skipped: 19,
            late_ns: 19_551_580,
            busy_ns: 22_152,
        }];
        assert_eq!(stall_before(&o, 22920, 200, 20_000_000, 1_000_000), Some(o[0]));
        assert_eq!(stall_before(&o, 22920, 200, 20_000_000, 0), None);
    }
}
