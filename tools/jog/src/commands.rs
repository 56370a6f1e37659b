//! The one-shot commands: `status`, `enable|disable|stop|clear`, `home`, `move` (without `--wait`),
//! and `jog` (a loop that feeds the deadman until Ctrl-C or `--for`).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use rtd_cli_support::{StdoutError, outln};
use rtd_ipc_types::{Command, CommandKind, JointCommand, MoveTarget, RejectReason, StateSample};
use serde_json::json;

use crate::cli::{GlobalArgs, JogArgs, JointArg, MoveArgs};
use crate::session::{Session, resolve_joints, resolve_single};
use crate::{EXIT_FAILED, EXIT_OK, interrupt, render, wait};

/// Deadman sent with every jog command, ms: how long the joint keeps going if `jog` dies.
pub const JOG_DEADMAN_MS: u32 = 300;
/// How often `jog jog` renews the deadman.
pub const JOG_RENEW: Duration = Duration::from_millis(100);

fn exit(ok: bool) -> ExitCode {
    ExitCode::from(if ok { EXIT_OK } else { EXIT_FAILED })
}

/// The newest state sample, waiting up to the session's timeout for the first.
pub(crate) fn latest_state(session: &Session) -> anyhow::Result<StateSample> {
    let sub = session.subscribe_state()?;
    let first = sub.recv_timeout(session.timeout)?;
    Ok(sub.latest()?.unwrap_or(first))
}

/// `jog status` (a viewer: no command slot).
pub fn status(g: &GlobalArgs) -> anyhow::Result<ExitCode> {
    let session = Session::view(g)?;
    let state = latest_state(&session)?;
    // Stats are published a few times a second with history 1: the latest arrives at once if there is one.
    let stats = session
        .subscribe_stats()?
        .recv_timeout(Duration::from_millis(500).min(g.timeout))
        .ok();
    if g.json {
        outln!("{}", render::status_json(&session.info, &state, stats.as_ref()))?;
    } else {
        outln!("{}", render::status_text(&session.info, &state, stats.as_ref()))?;
    }
    Ok(ExitCode::from(EXIT_OK))
}

fn print_outcome(
    session: &Session,
    g: &GlobalArgs,
    index: u16,
    kind: CommandKind,
    outcome: Result<(), RejectReason>,
) -> Result<(), StdoutError> {
    if g.json {
        outln!("{}", render::reply_json(&session.info, index, kind, outcome))?;
    } else if outcome.is_ok() {
        outln!("{}", render::reply_text(&session.info, index, kind, outcome))?;
    } else {
        rtd_cli_support::errln!("{}", render::reply_text(&session.info, index, kind, outcome));
    }
    Ok(())
}

/// `jog enable|disable|stop|clear [JOINT]`: one argument-less command (enable, disable, quick-stop,
/// clear-faults) to one joint, or to every joint. A stop or a disable that finds every command slot taken
/// goes by the stop event service instead ([`crate::stop`]).
pub fn simple(g: &GlobalArgs, joint: &JointArg, cmd: Command) -> anyhow::Result<ExitCode> {
    let session = match Session::connect(g) {
        Ok(session) => session,
        Err(e) => {
            let slots_taken = matches!(
                e.downcast_ref::<rtd_ipc::ClientError>(),
                Some(rtd_ipc::ClientError::CommandSlotsTaken { .. })
            );
            return if slots_taken && crate::stop::action(cmd).is_some() {
                crate::stop::by_event(g, joint, cmd)
            } else {
                Err(e)
            };
        }
    };
    let given = joint.joint.as_deref().or(g.joint.as_deref());
    let joints = resolve_joints(&session.info, given)?;
    let kind = cmd.kind();
    let cmd = JointCommand::from(cmd);
    let mut all_ok = true;
    let mut results = Vec::new();
    for index in joints {
        let outcome = session.command(index, cmd)?;
        all_ok &= outcome.is_ok();
        if g.json {
            results.push(render::reply_json(&session.info, index, kind, outcome));
        } else {
            print_outcome(&session, g, index, kind, outcome)?;
        }
    }
    if g.json {
        outln!(
            "{}",
            json!({ "command": kind.as_str(), "accepted": all_ok, "results": results })
        )?;
    }
    Ok(exit(all_ok))
}

/// `jog home [--at POS]`.
pub fn home(g: &GlobalArgs, at: f64) -> anyhow::Result<ExitCode> {
    let session = Session::connect(g)?;
    let index = resolve_single(&session.info, g.joint.as_deref())?;
    let outcome = session.command(index, JointCommand::set_zero(at))?;
    print_outcome(&session, g, index, CommandKind::SetZero, outcome)?;
    Ok(exit(outcome.is_ok()))
}

/// `jog move POS [--rel] [--vel V] [--acc A] [--wait]`.
pub fn move_to(g: &GlobalArgs, m: &MoveArgs) -> anyhow::Result<ExitCode> {
    let session = Session::connect(g)?;
    let index = resolve_single(&session.info, g.joint.as_deref())?;
    let target = if m.rel {
        MoveTarget::Relative(m.position)
    } else {
        MoveTarget::Absolute(m.position)
    };
    let cmd = JointCommand::move_to(target, m.vel.unwrap_or(0.0), m.acc.unwrap_or(0.0));
    if m.wait {
        return wait::move_and_wait(&session, g, index, cmd, m.wait_timeout);
    }
    let outcome = session.command(index, cmd)?;
    print_outcome(&session, g, index, CommandKind::MoveTo, outcome)?;
    Ok(exit(outcome.is_ok()))
}

/// `jog jog VEL [--acc A] [--for S]`: renews the jog every [`JOG_RENEW`] with a [`JOG_DEADMAN_MS`]
/// deadman; on Ctrl-C, SIGTERM or the end of `--for` it commands velocity 0 (the joint decelerates at
/// its limit and holds, still enabled). If `jog` is killed outright the daemon's deadman stops the
/// joint within [`JOG_DEADMAN_MS`].
pub fn jog(g: &GlobalArgs, a: &JogArgs) -> anyhow::Result<ExitCode> {
    interrupt::install()?;
    let session = Session::connect(g)?;
    let index = resolve_single(&session.info, g.joint.as_deref())?;
    let acc = a.acc.unwrap_or(0.0);
    let run = JointCommand::jog(a.velocity, acc, JOG_DEADMAN_MS);
    let name = render::joint_name(&session.info, index);
    let start = Instant::now();
    let mut renewals = 0u64;
    let mut rejected = None;
    if !g.json {
        outln!("jogging {name} ({index}) at {} rad/s; Ctrl-C stops", a.velocity)?;
    }
    loop {
        if interrupt::interrupted() || a.for_.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        match session.command(index, run) {
            Ok(Ok(())) => renewals += 1,
            Ok(Err(r)) => {
                rejected = Some(r);
                break;
            }
            Err(e) => {
                // No verdict (daemon gone or slow): try to stop once; the deadman stops it otherwise.
                let _ = session.command(index, JointCommand::jog(0.0, acc, JOG_DEADMAN_MS));
                return Err(e.context(format!("jog of {name} ({index}) interrupted")));
            }
        }
        std::thread::sleep(JOG_RENEW);
    }
    if let Some(r) = rejected {
        print_outcome(&session, g, index, CommandKind::Jog, Err(r))?;
        return Ok(exit(false));
    }
    let stop = session.command(index, JointCommand::jog(0.0, acc, JOG_DEADMAN_MS))?;
    let position = latest_state(&session)
        .ok()
        .and_then(|s| s.joint(usize::from(index)).map(|j| j.position_rad));
    if g.json {
        let mut v = render::reply_json(&session.info, index, CommandKind::Jog, stop);
        if let Some(obj) = v.as_object_mut() {
            obj.insert("velocity_rad_s".into(), a.velocity.into());
            obj.insert("renewals".into(), renewals.into());
            obj.insert("jogged_s".into(), start.elapsed().as_secs_f64().into());
            obj.insert("position_rad".into(), position.into());
        }
        outln!("{v}")?;
    } else {
        match stop {
            Ok(()) => outln!(
                "stopped {name} ({index}) after {:.2} s{}",
                start.elapsed().as_secs_f64(),
                position.map_or_else(String::new, |p| format!(", position {p:.5} rad"))
            )?,
            Err(r) => {
                rtd_cli_support::errln!("{name} ({index}): stop rejected: {r} (the deadman stops the joint)")
            }
        }
    }
    Ok(exit(stop.is_ok()))
}
