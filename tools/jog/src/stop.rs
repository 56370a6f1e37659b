//! `jog stop` / `jog disable` when every command slot of the daemon is taken: the stop goes on the stop event
//! service (`rtd_ipc::stop`), which no client limit closes, and its effect is read from the state stream.
//!
//! An event carries no reply, so the verdict comes from the state: a disable has reached a joint when its
//! mode is disabled (or fault) and its current command is zero; a quick-stop when its mode is no longer
//! enabled. The exit codes are the command path's: 0 when every joint shows it within `--timeout`, 1 if not.
//!
//! What it does not do: anything but quick-stop and disable (other commands need a slot).

use std::process::ExitCode;
use std::time::Instant;

use rtd_cli_support::outln;
use rtd_ipc_types::{Command, JointMode, JointState, StopAction, StopEvent, StopTarget};
use serde_json::json;

use crate::cli::{GlobalArgs, JointArg};
use crate::session::{Session, resolve_joints};
use crate::{EXIT_FAILED, EXIT_OK, render};

/// The stop event of a command, if it has one.
pub fn action(cmd: Command) -> Option<StopAction> {
    match cmd {
        Command::QuickStop => Some(StopAction::QuickStop),
        Command::Disable => Some(StopAction::Disable),
        _ => None,
    }
}

/// Whether `state` shows `action` done.
pub fn shows(action: StopAction, state: &JointState) -> bool {
    match (action, state.mode()) {
        (StopAction::Disable, Ok(JointMode::Disabled | JointMode::Fault)) => state.iq_command_a == 0.0,
        (StopAction::QuickStop, Ok(mode)) => mode != JointMode::Enabled,
        _ => false,
    }
}

/// Sends `action` on the stop event service and waits for the state to show it on every addressed joint.
///
/// # Errors
/// IPC failures (no daemon, no state within the timeout), usage errors (an unknown joint).
pub fn by_event(g: &GlobalArgs, joint: &JointArg, cmd: Command) -> anyhow::Result<ExitCode> {
    let action = action(cmd).ok_or_else(|| anyhow::anyhow!("internal: {cmd:?} has no stop event"))?;
    let session = Session::view(g)?;
    let given = joint.joint.as_deref().or(g.joint.as_deref());
    let joints = resolve_joints(&session.info, given)?;
    let target = match (given, joints.first()) {
        (Some(_), Some(&j)) => StopTarget::Joint(u8::try_from(j)?),
        _ => StopTarget::All,
    };
    let states = session.subscribe_state()?;
    let first = states.recv_timeout(session.timeout)?;
    let sent_after = states.latest()?.unwrap_or(first).seq;
    session.send_stop(StopEvent { target, action })?;
    let deadline = Instant::now() + session.timeout;
    let mut shown_at = None;
    let mut last = None;
    while shown_at.is_none() && Instant::now() < deadline {
        let Ok(state) = states.recv_timeout(deadline.saturating_duration_since(Instant::now())) else {
            break;
        };
        if state.seq <= sent_after {
            continue;
        }
        let done = joints
            .iter()
            .all(|&j| state.joints.get(usize::from(j)).is_some_and(|s| shows(action, s)));
        if done {
            shown_at = Some(state.seq);
        }
        last = Some(state);
    }
    let kind = cmd.kind();
    let ok = shown_at.is_some();
    let results: Vec<_> = joints
        .iter()
        .map(|&j| {
            let mut v = render::reply_json(&session.info, j, kind, Ok(()));
            let shown = last
                .as_ref()
                .and_then(|s| s.joints.get(usize::from(j)))
                .is_some_and(|s| shows(action, s));
            if let Some(obj) = v.as_object_mut() {
                obj.insert("accepted".into(), shown.into());
            }
            v
        })
        .collect();
    if g.json {
        outln!(
            "{}",
            json!({
                "command": kind.as_str(),
                "accepted": ok,
                "via": "stop-event",
                "shown_at_seq": shown_at,
                "results": results,
            })
        )?;
    } else {
        for &j in &joints {
            let name = render::joint_name(&session.info, j);
            match shown_at {
                Some(seq) => outln!(
                    "{name} ({j}): {kind} reached the joint by the stop event service (every command slot is \
                     taken); the state shows it at seq {seq}"
                )?,
                None => eprintln!(
                    "{name} ({j}): {kind} sent by the stop event service (every command slot is taken), but the \
                     state did not show it within {:?}",
                    session.timeout
                ),
            }
        }
    }
    Ok(ExitCode::from(if ok { EXIT_OK } else { EXIT_FAILED }))
}
