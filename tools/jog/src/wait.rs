//! `jog move --wait`: send the move, record the joint's state samples until it has settled, print
//! [`MoveMetrics`].
//!
//! Recording policy (the figures themselves are [`crate::metrics`]'s): the trace starts at the first
//! sample whose motion is `move` (the cycle the daemon started the profile); if none shows up within
//! [`START_GRACE`] after the reply, the move was empty or too short to be seen, and the trace starts at
//! the first sample after the reply. After the profile ends, recording goes on until the position has
//! stayed within the ±0.5 % band for [`SETTLED_HOLD`], or [`SETTLE_CAP`] has passed. The target is the
//! setpoint of the first sample after the profile (where the profile ended: the commanded target, or a
//! soft limit); the start is the setpoint when the command was sent (where the profile begins).
//! A fault, Ctrl-C (which quick-stops the joint) or the wait timeout end it early.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use rtd_cli_support::outln;
use rtd_ipc_types::{CommandKind, JointCommand, JointMode, MotionKind, StateSample};
use serde_json::json;

use crate::cli::GlobalArgs;
use crate::metrics::{MoveMetrics, SETTLING_BAND_REL, TracePoint};
use crate::session::Session;
use crate::{EXIT_FAILED, EXIT_OK, interrupt, render};

/// How long after the reply a moving sample may take to show up.
pub const START_GRACE: Duration = Duration::from_millis(200);
/// The position must stay in the band this long (joint time) after the profile to count as settled.
pub const SETTLED_HOLD: f64 = 0.2;
/// Recording stops this long (joint time, s) after the profile ended even if not settled.
pub const SETTLE_CAP: f64 = 2.0;
/// Poll interval of the state subscription (its queue holds 64 cycles).
const POLL: Duration = Duration::from_millis(1);

/// How the recording ended.
enum End {
    Settled,
    NotSettled,
    Faulted(rtd_ipc_types::FaultBits),
    Interrupted,
    TimedOut,
}

struct Recorder {
    index: usize,
    /// Setpoint when the command was sent, rad.
    start: f64,
    trace: Vec<TracePoint>,
    t0_ns: Option<u64>,
    started: bool,
    last_seq: Option<u64>,
    lost: u64,
    /// (time the profile ended, target) once it did.
    ended: Option<(f64, f64)>,
    /// Joint time since which the position has been inside the band.
    inside_since: Option<f64>,
}

impl Recorder {
    /// Feed one sample; `Some` when the recording is complete.
    fn push(&mut self, s: &StateSample, grace_over: bool) -> Option<End> {
        if let Some(prev) = self.last_seq {
            self.lost += s.seq.saturating_sub(prev + 1);
        }
        self.last_seq = Some(s.seq);
        let j = s.joint(self.index)?;
        if j.mode() == Ok(JointMode::Fault) {
            return Some(End::Faulted(j.faults));
        }
        let moving = j.motion() == Ok(MotionKind::Move);
        if !self.started {
            if moving {
                self.started = true;
                self.trace.clear();
                self.t0_ns = Some(s.t_ns);
            } else if grace_over {
                self.started = true;
                self.t0_ns.get_or_insert(s.t_ns);
            } else {
                return None;
            }
        }
        let t_s = s.t_ns.saturating_sub(self.t0_ns.unwrap_or(s.t_ns)) as f64 * 1e-9;
        self.trace.push(TracePoint {
            t_s,
            position_rad: j.position_rad,
            iq_a: j.iq_measured_a,
            moving,
        });
        if self.ended.is_none() && !moving {
            self.ended = Some((t_s, j.setpoint_position_rad));
        }
        let (t_end, target) = self.ended?;
        let band = SETTLING_BAND_REL * (target - self.start).abs();
        if (j.position_rad - target).abs() <= band {
            let since = *self.inside_since.get_or_insert(t_s);
            if t_s - since >= SETTLED_HOLD {
                return Some(End::Settled);
            }
        } else {
            self.inside_since = None;
        }
        (t_s - t_end >= SETTLE_CAP).then_some(End::NotSettled)
    }
}

/// Send `cmd` (a move-to for joint `index`) and wait as described in the module docs.
pub fn move_and_wait(
    session: &Session,
    g: &GlobalArgs,
    index: u16,
    cmd: JointCommand,
    wait_timeout: Duration,
) -> anyhow::Result<ExitCode> {
    interrupt::install()?;
    let sub = session.subscribe_state()?;
    let first = sub.recv_timeout(session.timeout)?;
    let before = sub.latest()?.unwrap_or(first);
    let outcome = session.command(index, cmd)?;
    if let Err(r) = outcome {
        if g.json {
            outln!(
                "{}",
                render::reply_json(&session.info, index, CommandKind::MoveTo, outcome)
            )?;
        } else {
            rtd_cli_support::errln!(
                "{}",
                render::reply_text(&session.info, index, CommandKind::MoveTo, Err(r))
            );
        }
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    let replied = Instant::now();
    let deadline = replied + wait_timeout;
    let start = before
        .joint(usize::from(index))
        .map_or(f64::NAN, |j| j.setpoint_position_rad);
    let mut rec = Recorder {
        index: usize::from(index),
        start,
        trace: Vec::with_capacity(8192),
        t0_ns: None,
        started: false,
        // Gaps are counted between samples after the command only: a new subscriber's history
        // sample may be followed by a jump (iceoryx2's late-joiner window), which is not a loss.
        last_seq: None,
        lost: 0,
        ended: None,
        inside_since: None,
    };
    let end = 'outer: loop {
        while let Some(s) = sub.try_recv()? {
            if s.seq <= before.seq {
                continue;
            }
            if let Some(end) = rec.push(&s, replied.elapsed() >= START_GRACE) {
                break 'outer end;
            }
        }
        if interrupt::interrupted() {
            // Best effort: the operator wants the joint stopped; report the stop's outcome below.
            let _ = session.command(index, JointCommand::quick_stop());
            break End::Interrupted;
        }
        if Instant::now() >= deadline {
            break End::TimedOut;
        }
        std::thread::sleep(POLL);
    };
    let name = render::joint_name(&session.info, index);
    let target = rec
        .ended
        .map_or_else(|| cmd_target(&cmd, start), |(_, target)| target);
    let metrics = MoveMetrics::from_trace(start, target, &rec.trace).ok();
    let (status, ok) = match end {
        End::Settled => ("settled", true),
        End::NotSettled => ("not-settled", true),
        End::Faulted(_) => ("faulted", false),
        End::Interrupted => ("interrupted", false),
        End::TimedOut => ("timed-out", false),
    };
    if g.json {
        let mut v = metrics.map_or_else(|| json!({}), |m| m.to_json());
        if let Some(obj) = v.as_object_mut() {
            obj.insert("command".into(), "move-to".into());
            obj.insert("joint".into(), index.into());
            obj.insert("name".into(), name.into());
            obj.insert("accepted".into(), true.into());
            obj.insert("status".into(), status.into());
            obj.insert("samples".into(), rec.trace.len().into());
            obj.insert("lost_samples".into(), rec.lost.into());
            if let End::Faulted(f) = end {
                obj.insert("faults".into(), render::fault_names(f).into());
            }
        }
        outln!("{v}")?;
    } else {
        if let Some(m) = &metrics {
            outln!("{name} ({index}): {m}")?;
        }
        match end {
            End::Settled => {}
            End::NotSettled => outln!("  (not settled within {SETTLE_CAP} s after the profile)")?,
            End::Faulted(f) => rtd_cli_support::errln!("{name} ({index}): faulted during the move: {f}"),
            End::Interrupted => rtd_cli_support::errln!("{name} ({index}): interrupted: quick-stop sent"),
            End::TimedOut => {
                rtd_cli_support::errln!("{name} ({index}): the move did not end within {wait_timeout:?}")
            }
        }
        if rec.lost > 0 {
            outln!("  ({} state samples lost while recording)", rec.lost)?;
        }
    }
    Ok(ExitCode::from(if ok { EXIT_OK } else { EXIT_FAILED }))
}

/// The commanded target when the profile's end was never seen (absolute, or relative to `from`, the
/// setpoint when the command was sent).
fn cmd_target(cmd: &JointCommand, from: f64) -> f64 {
    if cmd.flags & JointCommand::FLAG_RELATIVE != 0 {
        from + cmd.position_rad
    } else {
        cmd.position_rad
    }
}
