//! `jog stream FILE`: plays a trajectory file ([`trajectory`]: CSV, `t` and one position per joint) through
//! the daemon's setpoint service at the loop's rate.
//!
//! In order: read and parse the file, connect a command client and read the daemon's info, check every
//! position against each joint's soft limits and every segment's velocity against its limit (a bad file is
//! exit 2, naming line, column and value, before anything is sent), check that each joint is enabled and
//! homed and that the file starts at its setpoint (jog enables and homes nothing by itself: it says what to
//! run), claim each joint's stream (a refusal is printed with its typed reason, exit 1), then for each new
//! state `seq` publish the sample that answers it: each joint's position interpolated to that cycle's time and
//! the segment's velocity. At the end (or on Ctrl-C, or when a joint leaves enabled) the streams are released
//! and the count of samples sent is printed (`--json`: one object).
//!
//! Each sample carries the joint's own stream timeout (`command_timeout_ms`): if `jog` dies or stalls, the
//! joint ramps to rest within it, as a stopped jog does.
//!
//! What it does not do: plan (the file is the plan; velocities are finite differences, no acceleration is
//! sent), or retry a refused claim.

pub mod trajectory;

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use rtd_cli_support::outln;
use rtd_ipc_types::{
    CommandKind, JointCommand, JointMode, JointSetpoint, MotionKind, SetpointSample, StateSample,
};
use serde_json::json;

use crate::cli::{GlobalArgs, StreamArgs};
use crate::link::{Link, States};
use crate::session::Session;
use crate::{EXIT_FAILED, EXIT_OK, interrupt, render};
use trajectory::{Problem, Trajectory, TrajectoryError};

/// A trajectory file that cannot be played (exit 2, like other bad input on the command line).
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is read and wrong.
    #[error("{path}: {error}")]
    Bad {
        /// The file.
        path: String,
        /// Where and what.
        error: TrajectoryError,
    },
}

fn bad(path: &Path) -> impl FnOnce(TrajectoryError) -> FileError + '_ {
    move |error| FileError::Bad {
        path: path.display().to_string(),
        error,
    }
}

/// Cycles after the first sample within which every joint must be seen following the stream.
const NEVER_FOLLOWED: u64 = 100;

/// What a played stream did.
#[derive(Debug, Default)]
pub(crate) struct Played {
    /// Samples published.
    pub(crate) sent: u64,
    /// State samples from the first answered to the last (cycles the stream spanned).
    pub(crate) cycles: u64,
    /// Cycles whose state was not answered (this process was away; the daemon kept the previous setpoint).
    pub(crate) unanswered: u64,
    /// Why it ended early, if it did.
    pub(crate) ended_early: Option<String>,
}

/// `jog stream FILE` (see the module doc).
///
/// # Errors
/// [`FileError`]s (exit 2), usage errors, IPC failures, a joint that is not enabled or not homed.
pub fn stream(g: &GlobalArgs, args: &StreamArgs) -> anyhow::Result<ExitCode> {
    let path = args.file.as_path();
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: path.display().to_string(),
        source,
    })?;
    let trajectory = Trajectory::parse(&text).map_err(bad(path))?;
    let session = Session::connect(g)?;
    let info = &session.info;
    let joints = trajectory.check(info).map_err(bad(path))?;
    let client = &session.link;
    let states = session.subscribe_state()?;
    let first = states.recv_timeout(session.timeout)?;
    let now = states.latest()?.unwrap_or(first);
    for (column, &j) in joints.iter().enumerate() {
        let name = render::joint_name(info, j);
        let state = now
            .joint(usize::from(j))
            .ok_or_else(|| anyhow::anyhow!("the state has no joint {j}"))?;
        match state.mode() {
            Ok(JointMode::Enabled) => {}
            Ok(mode) => anyhow::bail!(
                "{name} ({j}) is {}: enable it first (`jog enable {name}`); jog stream enables nothing by itself",
                mode.as_str()
            ),
            Err(e) => anyhow::bail!("{name} ({j}) is in an unknown mode: {e}"),
        }
        if !state.homed() {
            anyhow::bail!(
                "{name} ({j}) is not homed: home it first (`jog home`); a stream needs a homed joint"
            );
        }
        let (line, value) = trajectory.start(column);
        let floor = info.joints()[usize::from(j)].following_error_min_rad;
        let distance = (value - state.setpoint_position_rad).abs();
        if distance > floor {
            return Err(bad(path)(TrajectoryError {
                line,
                column: column + 2,
                problem: Problem::FarFromJoint {
                    value,
                    distance,
                    joint: name,
                    setpoint: state.setpoint_position_rad,
                    floor,
                },
            })
            .into());
        }
    }

    let mut claimed = Vec::with_capacity(joints.len());
    for &j in &joints {
        let outcome = client
            .command(j, JointCommand::stream_claim(false), session.timeout)?
            .outcome();
        if outcome.is_err() {
            print_refusal(&session, g, j, outcome)?;
            release(client, &claimed, &session);
            return Ok(ExitCode::from(EXIT_FAILED));
        }
        claimed.push(j);
    }
    interrupt::install()?;
    let started = Instant::now();
    let played = play(client, &states, &trajectory, &joints, &session);
    // Release even when playing failed: another planner must not find the joints held.
    release(client, &claimed, &session);
    let played = played?;
    let wall = started.elapsed().as_secs_f64();

    let names: Vec<String> = joints.iter().map(|&j| render::joint_name(info, j)).collect();
    let ok = played.ended_early.is_none();
    if g.json {
        outln!(
            "{}",
            json!({
                "command": "stream",
                "file": path.display().to_string(),
                "joints": joints,
                "names": names,
                "accepted": ok,
                "samples": played.sent,
                "cycles": played.cycles,
                "unanswered": played.unanswered,
                "duration_s": trajectory.duration_s(),
                "wall_s": wall,
                "ended_early": played.ended_early,
            })
        )?;
    } else {
        outln!(
            "streamed {} samples to {} over {} cycles ({:.3} s of trajectory in {wall:.3} s; {} cycles not \
             answered); streams released",
            played.sent,
            names.join(", "),
            played.cycles,
            trajectory.duration_s(),
            played.unanswered
        )?;
        if let Some(why) = &played.ended_early {
            rtd_cli_support::errln!("jog: the stream ended early: {why}");
        }
    }
    Ok(ExitCode::from(if ok { EXIT_OK } else { EXIT_FAILED }))
}

pub(crate) fn print_refusal(
    session: &Session,
    g: &GlobalArgs,
    j: u16,
    outcome: Result<(), rtd_ipc_types::RejectReason>,
) -> anyhow::Result<()> {
    let kind = CommandKind::StreamClaim;
    if g.json {
        outln!("{}", render::reply_json(&session.info, j, kind, outcome))?;
    } else {
        rtd_cli_support::errln!("{}", render::reply_text(&session.info, j, kind, outcome));
    }
    Ok(())
}

/// Gives back every stream in `joints` (errors are ignored: a lapsed claim is given back already).
pub(crate) fn release(client: &Link, joints: &[u16], session: &Session) {
    for &j in joints {
        let _ = client.command(j, JointCommand::stream_release(), session.timeout);
    }
}

/// The next state after `after`, polling briefly (a cycle is one period).
fn next_state(states: &States, after: u64, session: &Session) -> anyhow::Result<StateSample> {
    let deadline = Instant::now() + session.timeout;
    loop {
        if let Some(s) = states.latest()?
            && s.seq > after
        {
            return Ok(s);
        }
        if Instant::now() >= deadline {
            anyhow::bail!("no state from the daemon within {:?}", session.timeout);
        }
        std::thread::sleep(std::time::Duration::from_micros(20));
    }
}

/// What [`play`] streams: a setpoint per column at each time from the start, until its end.
pub(crate) trait Source {
    /// The time of the last sample, s from the start (it may move when [`Source::interrupt`] brakes).
    fn end_s(&self) -> f64;
    /// Column `column`'s setpoint at `t` s from the start (times do not decrease between calls).
    fn setpoint(&mut self, t: f64, column: usize) -> JointSetpoint;
    /// Ctrl-C at `t`: true to keep streaming until the (new) end, false to end now.
    fn interrupt(&mut self, t: f64) -> bool;
}

/// A trajectory file as a [`Source`]: ends at once on Ctrl-C (the joint ramps to rest on the release).
struct FileSource<'a> {
    sampler: trajectory::Sampler<'a>,
    end: f64,
}

impl Source for FileSource<'_> {
    fn end_s(&self) -> f64 {
        self.end
    }

    fn setpoint(&mut self, t: f64, column: usize) -> JointSetpoint {
        let (p, v) = self.sampler.at(t, column);
        JointSetpoint::new(p, v)
    }

    fn interrupt(&mut self, _t: f64) -> bool {
        false
    }
}

/// Plays `trajectory` (see [`play_source`]).
fn play(
    client: &Link,
    states: &States,
    trajectory: &Trajectory,
    joints: &[u16],
    session: &Session,
) -> anyhow::Result<Played> {
    let mut source = FileSource {
        sampler: trajectory.sampler(),
        end: trajectory.duration_s(),
    };
    play_source(client, states, &mut source, joints, session)
}

/// Publishes one sample per new state until the source's end, then waits for the cycle that takes the last.
pub(crate) fn play_source(
    client: &Link,
    states: &States,
    source: &mut dyn Source,
    joints: &[u16],
    session: &Session,
) -> anyhow::Result<Played> {
    let mut publisher = client.setpoint_publisher()?;
    let mut played = Played::default();
    let mut braking = false;
    let mut last = states.latest()?.map_or(0, |s| s.seq);
    let mut first: Option<StateSample> = None;
    let mut following = vec![false; joints.len()];
    loop {
        let s = next_state(states, last, session)?;
        if first.is_some() {
            played.unanswered += s.seq - last - 1;
        }
        last = s.seq;
        let t0 = first.get_or_insert(s);
        played.cycles = s.seq - t0.seq + 1;
        if let Some(&j) = joints.iter().find(|&&j| {
            s.joint(usize::from(j))
                .is_none_or(|js| js.mode() != Ok(JointMode::Enabled))
        }) {
            let mode = s
                .joint(usize::from(j))
                .and_then(|js| js.mode().ok())
                .map_or("unknown", JointMode::as_str);
            played.ended_early = Some(format!(
                "{} ({j}) left enabled: {mode} at seq {}",
                render::joint_name(&session.info, j),
                s.seq
            ));
            return Ok(played);
        }
        // Once a joint follows the stream, anything else means the daemon stopped taking the samples (this
        // process was away longer than the stream timeout and the joint ramped to rest, or a sample was refused
        // as a jump from the joint's reference); one that never follows within `NEVER_FOLLOWED` cycles refuses them.
        for (column, &j) in joints.iter().enumerate() {
            let streaming = s
                .joint(usize::from(j))
                .is_some_and(|js| js.motion() == Ok(MotionKind::Stream));
            following[column] |= streaming;
            if streaming || (!following[column] && s.seq - t0.seq < NEVER_FOLLOWED) {
                continue;
            }
            let motion = s
                .joint(usize::from(j))
                .and_then(|js| js.motion().ok())
                .map_or("unknown", MotionKind::as_str);
            played.ended_early = Some(format!(
                "{} ({j}) does not follow the stream: motion {motion} at seq {} (jog was away longer than the \
                 stream timeout, or a sample was refused: see setpoints_refused in `jog status --json`)",
                render::joint_name(&session.info, j),
                s.seq
            ));
            return Ok(played);
        }
        // The sample answering state `s` is the setpoint of the cycle after it; the trajectory's time runs from
        // the first state answered (its first row is where the joint's setpoint is).
        let t = s.t_ns.saturating_sub(t0.t_ns) as f64 * 1e-9;
        if interrupt::interrupted() && !braking {
            played.ended_early = Some(format!("interrupted at seq {}", s.seq));
            braking = source.interrupt(t);
            if !braking {
                return Ok(played);
            }
        }
        let mut sample = SetpointSample::new(client.client_id().unwrap_or(0), s.seq);
        for (column, &j) in joints.iter().enumerate() {
            sample.set(usize::from(j), source.setpoint(t, column));
        }
        publisher.publish(&sample)?;
        played.sent += 1;
        if t >= source.end_s() {
            break;
        }
    }
    // Commands are taken before setpoints in a cycle: wait for the cycle that took the last sample, so that
    // the release does not overtake it.
    next_state(states, last + 1, session)?;
    Ok(played)
}
