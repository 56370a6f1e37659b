//! `jog watch`: the status table redrawn at about 20 Hz, with the history of fault changes.
//!
//! On a terminal it draws on the alternate screen with the cursor hidden, and restores both when it
//! ends (Ctrl-C, SIGTERM, `--for`, or an error), so the shell is left as it was. When stdout is not a
//! terminal it prints plain frames (no escape codes); with `--json` one JSON object per line.

use std::collections::VecDeque;
use std::io::{IsTerminal as _, Write as _};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use rtd_cli_support::{StdoutError, outln};
use rtd_ipc_types::{DaemonInfo, FaultBits, StateSample};
use serde_json::json;

use crate::cli::GlobalArgs;
use crate::session::Session;
use crate::{EXIT_OK, interrupt, render};

/// Frame interval (≈ 20 Hz).
pub const FRAME: Duration = Duration::from_millis(50);
/// Fault-history entries kept on screen.
pub const HISTORY: usize = 12;

/// One change of a joint's latched faults.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultEvent {
    /// Daemon time of the sample that showed the change, ns CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// Joint index.
    pub joint: u16,
    /// Faults before.
    pub from: FaultBits,
    /// Faults after.
    pub to: FaultBits,
}

/// Remembers each joint's faults and records changes.
#[derive(Debug, Default)]
pub struct FaultHistory {
    last: Vec<FaultBits>,
    events: VecDeque<FaultEvent>,
}

impl FaultHistory {
    /// Compare `s` with the previous sample; record a [`FaultEvent`] per joint whose faults changed
    /// (the first sample only sets the baseline, unless a joint is already faulted).
    pub fn observe(&mut self, s: &StateSample) {
        let first = self.last.is_empty();
        for (j, i) in s.joints().iter().zip(0u16..) {
            let prev = self.last.get(usize::from(i)).copied().unwrap_or_default();
            if j.faults != prev || (first && !j.faults.is_empty()) {
                self.events.push_back(FaultEvent {
                    t_ns: s.t_ns,
                    joint: i,
                    from: prev,
                    to: j.faults,
                });
                while self.events.len() > HISTORY {
                    self.events.pop_front();
                }
            }
        }
        self.last = s.joints().iter().map(|j| j.faults).collect();
    }

    /// The kept events, oldest first.
    pub fn events(&self) -> impl Iterator<Item = &FaultEvent> {
        self.events.iter()
    }
}

fn history_text(info: &DaemonInfo, h: &FaultHistory, start_ns: u64) -> String {
    let mut out = String::from("fault history:");
    if h.events.is_empty() {
        out.push_str(" none");
    }
    for e in h.events() {
        let t = e.t_ns.saturating_sub(start_ns) as f64 * 1e-9;
        out.push_str(&format!(
            "\n  t+{t:9.3} s  {}: {} -> {}",
            render::joint_name(info, e.joint),
            e.from,
            e.to
        ));
    }
    out
}

/// Puts the terminal back however `watch` ends.
struct Screen {
    active: bool,
}

impl Screen {
    fn enter(active: bool) -> Self {
        if active {
            // Alternate screen, cursor hidden.
            // A terminal that cannot take these will not take the frames either: draw says so.
            let _ = rtd_cli_support::with_stdout(|out| write!(out, "\x1b[?1049h\x1b[?25l"));
        }
        Self { active }
    }
    /// Draws one frame; a closed standard output ends `watch` (the error says so).
    fn draw(&self, frame: &str) -> Result<(), StdoutError> {
        rtd_cli_support::with_stdout(|out| {
            if self.active {
                // Home, each line cleared to its end, the rest of the screen cleared.
                let body = frame.replace('\n', "\x1b[K\n");
                write!(out, "\x1b[H{body}\x1b[K\n\x1b[J")
            } else {
                writeln!(out, "{frame}\n")
            }
        })
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        if self.active {
            // Best effort while unwinding or ending: never a panic in drop.
            let _ = rtd_cli_support::with_stdout(|out| write!(out, "\x1b[?25h\x1b[?1049l"));
        }
    }
}

/// `jog watch [--for S]`.
pub fn watch(g: &GlobalArgs, for_: Option<Duration>) -> anyhow::Result<ExitCode> {
    interrupt::install()?;
    // A viewer: `jog watch` takes no command slot.
    let session = Session::view(g)?;
    let states = session.subscribe_state()?;
    let stats_sub = session.subscribe_stats()?;
    let mut state = states.recv_timeout(g.timeout)?;
    let start_ns = state.t_ns;
    let mut stats = None;
    let mut history = FaultHistory::default();
    history.observe(&state);
    let screen = Screen::enter(!g.json && std::io::stdout().is_terminal());
    let began = Instant::now();
    let mut frames = 0u64;
    while !interrupt::interrupted() && for_.is_none_or(|d| began.elapsed() < d) {
        // Every sample is looked at (not only the newest) so that a fault lasting one cycle is seen.
        let frame_end = Instant::now() + FRAME;
        while Instant::now() < frame_end {
            while let Some(s) = states.try_recv()? {
                history.observe(&s);
                state = s;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Some(s) = stats_sub.latest()? {
            stats = Some(s);
        }
        frames += 1;
        if g.json {
            let mut v = render::status_json(&session.info, &state, stats.as_ref());
            if let Some(obj) = v.as_object_mut() {
                let events: Vec<_> = history
                    .events()
                    .map(|e| {
                        json!({
                            "t_ns": e.t_ns,
                            "joint": e.joint,
                            "from": render::fault_names(e.from),
                            "to": render::fault_names(e.to),
                        })
                    })
                    .collect();
                obj.insert("fault_history".into(), events.into());
            }
            outln!("{v}")?;
        } else {
            let frame = format!(
                "jog watch: instance {} (Ctrl-C ends)\n\n{}\n\n{}",
                g.instance,
                render::status_text(&session.info, &state, stats.as_ref()),
                history_text(&session.info, &history, start_ns)
            );
            screen.draw(&frame)?;
        }
    }
    drop(screen);
    if !g.json {
        outln!("jog watch: {frames} frames")?;
    }
    Ok(ExitCode::from(EXIT_OK))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_ns: u64, faults: &[FaultBits]) -> StateSample {
        let mut s = StateSample::ZERO;
        s.t_ns = t_ns;
        s.joint_count = faults.len() as u16;
        for (j, f) in s.joints_mut().iter_mut().zip(faults) {
            j.faults = *f;
        }
        s
    }

    #[test]
    fn history_records_changes_only_and_is_bounded() {
        let mut h = FaultHistory::default();
        h.observe(&sample(0, &[FaultBits::empty(), FaultBits::empty()]));
        assert_eq!(h.events().count(), 0);
        h.observe(&sample(1, &[FaultBits::empty(), FaultBits::WATCHDOG]));
        h.observe(&sample(2, &[FaultBits::empty(), FaultBits::WATCHDOG]));
        h.observe(&sample(3, &[FaultBits::empty(), FaultBits::empty()]));
        let ev: Vec<_> = h.events().cloned().collect();
        assert_eq!(ev.len(), 2);
        assert_eq!((ev[0].t_ns, ev[0].joint, ev[0].to), (1, 1, FaultBits::WATCHDOG));
        assert_eq!((ev[1].from, ev[1].to), (FaultBits::WATCHDOG, FaultBits::empty()));
        for t in 0..40 {
            let f = if t % 2 == 0 {
                FaultBits::BUS_OFF
            } else {
                FaultBits::empty()
            };
            h.observe(&sample(10 + t, &[f, FaultBits::empty()]));
        }
        assert_eq!(h.events().count(), HISTORY);
        assert_eq!(h.events().last().map(|e| e.t_ns), Some(49));
    }

    #[test]
    fn a_joint_faulted_at_start_is_in_the_history() {
        let mut h = FaultHistory::default();
        h.observe(&sample(5, &[FaultBits::BUS_OFF]));
        assert_eq!(h.events().count(), 1);
        let info = DaemonInfo::EMPTY;
        let text = history_text(&info, &h, 0);
        assert!(text.contains("#0: none -> bus-off"), "{text}");
    }
}
