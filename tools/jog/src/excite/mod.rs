//! `jog excite`: a bounded excitation of one joint for `joint-design identify`, through the daemon's setpoint
//! stream with every safety active (claim, one setpoint per state `seq`, release; the daemon's limits, following
//! error, current limit and faults all apply as for any stream).
//!
//! The signal is rtd-control's [`ExcitationPlan`] (the same generator the identification's tests drive the
//! simulated joint with): a Schroeder multisine in **position**, then constant-velocity sweeps out and back at
//! two speeds (for Coulomb friction against viscous). Each setpoint carries the plan's velocity and acceleration,
//! so the daemon's model feedforward makes most of the current and the loop corrects the rest. Why position and
//! not a current (torque feedforward) excitation: with the loop closed, a torque that the position reference does
//! not account for is a disturbance to the loop, which rejects it (K_r acts almost as an integrator below its
//! bandwidth), so the joint barely moves at the low frequencies that carry the viscous term, and the following
//! error grows with the model's mismatch; in position the excitation's motion is what the options say and the
//! limits can be checked before anything moves. The identification uses the measured current and position, so
//! the closed loop does not bias it.
//!
//! In order: build the plan from the options (a bad option is exit 2 naming it), connect and read the joint's
//! limits from the info service, check the plan's position range (about the joint's setpoint), peak velocity and
//! acceleration against them (exit 2 naming the option, its value and the limit), require the joint enabled and
//! homed, claim the stream (a refusal prints its reason, exit 1), stream, release. Ctrl-C brakes to rest at the
//! joint's acceleration limit through the stream, then releases: the joint holds where it stopped (exit 1,
//! "interrupted").
//!
//! What it does not do: record (run `rtd-log record` beside it) or identify (`joint-design identify`).

pub mod limits;

use std::process::ExitCode;

use rtd_cli_support::outln;
use rtd_control::excitation::{ExcitationOptions, ExcitationPlan, Sample};
use rtd_ipc_types::{JointCommand, JointMode, JointSetpoint};
use serde_json::json;

use crate::cli::{ExciteArgs, GlobalArgs};
use crate::session::{Session, resolve_single};
use crate::stream::{Source, play_source, print_refusal, release};
use crate::{EXIT_FAILED, EXIT_OK, interrupt, render};

/// An option out of range or past a limit of the joint (exit 2, like other bad input on the command line).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct OptionError(pub String);

impl ExciteArgs {
    fn options(&self) -> ExcitationOptions {
        ExcitationOptions {
            amplitude_rad: self.amplitude,
            band_low_hz: self.band.0,
            band_high_hz: self.band.1,
            duration_s: self.duration,
            components: self.components,
            sweep_velocity_rad_s: self.sweep_velocity,
            sweep_distance_rad: self.sweep_distance,
            sweep_acceleration_rad_s2: self.sweep_acceleration,
        }
    }
}

/// The plan about the joint's start, braking to rest on Ctrl-C.
struct PlanSource {
    plan: ExcitationPlan,
    start: f64,
    /// Braking: (from t, position, velocity) and the deceleration.
    brake: Option<(f64, f64, f64)>,
    decel: f64,
    end: f64,
}

impl PlanSource {
    fn sample(&self, t: f64) -> Sample {
        let Some((t0, p0, v0)) = self.brake else {
            let s = self.plan.at(t);
            return Sample {
                pos: self.start + s.pos,
                ..s
            };
        };
        let stop = v0.abs() / self.decel;
        let u = (t - t0).clamp(0.0, stop);
        let a = -v0.signum() * self.decel;
        Sample {
            pos: p0 + v0 * u + 0.5 * a * u * u,
            vel: v0 + a * u,
            acc: if t - t0 < stop { a } else { 0.0 },
        }
    }
}

impl Source for PlanSource {
    fn end_s(&self) -> f64 {
        self.end
    }

    fn setpoint(&mut self, t: f64, _column: usize) -> JointSetpoint {
        let s = self.sample(t);
        JointSetpoint {
            acceleration_rad_s2: s.acc,
            ..JointSetpoint::new(s.pos, s.vel)
        }
    }

    fn interrupt(&mut self, t: f64) -> bool {
        let s = self.sample(t);
        self.brake = Some((t, s.pos, s.vel));
        self.end = t + s.vel.abs() / self.decel + 0.05;
        true
    }
}

/// `jog excite` (see the module doc).
///
/// # Errors
/// Usage errors (a bad option, a limit broken: exit 2), IPC failures, a joint that is not enabled or homed.
pub fn excite(g: &GlobalArgs, args: &ExciteArgs) -> anyhow::Result<ExitCode> {
    let plan = ExcitationPlan::new(args.options()).map_err(|e| OptionError(format!("jog excite: {e}")))?;
    let session = Session::connect(g)?;
    let info = &session.info;
    let j = resolve_single(info, args.joint.as_deref().or(g.joint.as_deref()))?;
    let name = render::joint_name(info, j);
    let joint_info = info.joints()[usize::from(j)];
    let client = &session.link;
    let states = client.subscribe_state()?;
    let first = states.recv_timeout(session.timeout)?;
    let now = states.latest()?.unwrap_or(first);
    let state = now
        .joint(usize::from(j))
        .ok_or_else(|| anyhow::anyhow!("the state has no joint {j}"))?;
    let start = state.setpoint_position_rad;
    limits::check(&plan, start, &joint_info)
        .map_err(|e| OptionError(format!("jog excite {name}: {e} (start {start:.4} rad)")))?;
    match state.mode() {
        Ok(JointMode::Enabled) => {}
        Ok(mode) => anyhow::bail!(
            "{name} ({j}) is {}: enable it first (`jog enable {name}`); jog excite enables nothing by itself",
            mode.as_str()
        ),
        Err(e) => anyhow::bail!("{name} ({j}) is in an unknown mode: {e}"),
    }
    if !state.homed() {
        anyhow::bail!(
            "{name} ({j}) is not homed: home it first (`jog home`); an excitation needs a homed joint"
        );
    }
    let outcome = client
        .command(j, JointCommand::stream_claim(false), session.timeout)?
        .outcome();
    if outcome.is_err() {
        print_refusal(&session, g, j, outcome)?;
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    interrupt::install()?;
    let mut source = PlanSource {
        end: plan.duration_s(),
        plan,
        start,
        brake: None,
        decel: joint_info.acceleration_max_rad_s2,
    };
    let played = play_source(client, &states, &mut source, &[j], &session);
    release(client, &[j], &session);
    let played = played?;
    let ok = played.ended_early.is_none();
    if g.json {
        outln!(
            "{}",
            json!({
                "command": "excite",
                "joint": j,
                "name": name,
                "accepted": ok,
                "start_rad": start,
                "samples": played.sent,
                "cycles": played.cycles,
                "unanswered": played.unanswered,
                "duration_s": source.end,
                "ended_early": played.ended_early,
            })
        )?;
    } else {
        outln!(
            "excited {name} from {start:.4} rad: {} samples over {} cycles ({} not answered); stream released",
            played.sent,
            played.cycles,
            played.unanswered
        )?;
        if let Some(why) = &played.ended_early {
            rtd_cli_support::errln!(
                "jog: the excitation ended early: {why} (braked to rest; the joint holds)"
            );
        }
    }
    Ok(ExitCode::from(if ok { EXIT_OK } else { EXIT_FAILED }))
}
