//! Example: a planner that streams a smooth trajectory to one joint and reads the state back.
//!
//! The pattern a motion planner on top of rtd follows: connect, read the joint's limits from
//! `DaemonInfo`, enable the joint if it is disabled, then for each new state sample (one per control
//! cycle) compute the next setpoint — here a sine sweep (chirp) around the current position — and publish
//! it on the setpoint service with its velocity and acceleration (the daemon's feedforward uses them),
//! tagged with the state `seq` it answers. The planner holds the joint's stream first (a stream claim;
//! a second planner is refused with `StreamHeld`) and gives it back at the end. The daemon decelerates
//! the joint to rest and holds it if the stream stops for longer than its timeout.
//!
//! The sweep `p(t) = p0 + A·(1 − cos φ(t))/2`, `φ(t) = 2π(f0·t + (f1 − f0)·t²/(2T))`, starts at rest
//! (zero velocity), and `T` is rounded so that `φ(T)` is a whole number of turns: it also ends at p0
//! with zero velocity.
//!
//! A setpoint sample is one publish, no round trip: the daemon's RT cycle takes it in the cycle after the
//! state it answers, so the planner streams at the loop's rate and reports the achieved rate.
//!
//! ```text
//! rtd --sim &
//! jog home
//! cargo run -p rtd-jog --example planner -- --amplitude 0.2 --seconds 3
//! ```

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use rtd_ipc::{Client, IpcConfig};
use rtd_ipc_types::{CommandRequest, JointCommand, JointMode, JointSetpoint, SetpointSample};

/// Stream a sine sweep to one joint.
#[derive(Debug, Parser)]
struct Args {
    /// Daemon instance (as given to `rtd --instance`).
    #[arg(long, env = "RTD_INSTANCE", default_value = "default")]
    instance: String,
    /// Joint index.
    #[arg(long, default_value_t = 0)]
    joint: u16,
    /// Peak-to-peak amplitude of the sweep, rad.
    #[arg(long, default_value_t = 0.2)]
    amplitude: f64,
    /// Start frequency, Hz.
    #[arg(long, default_value_t = 0.5)]
    f0: f64,
    /// End frequency, Hz.
    #[arg(long, default_value_t = 2.0)]
    f1: f64,
    /// Approximate length of the sweep, s (rounded to whole turns).
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
}

/// The sweep: position, velocity, acceleration at time `t`.
struct Sweep {
    p0: f64,
    half_amp: f64,
    f0: f64,
    f1: f64,
    duration: f64,
}

impl Sweep {
    fn new(p0: f64, amplitude: f64, f0: f64, f1: f64, seconds: f64) -> Self {
        // φ(T) = 2π·T·(f0 + f1)/2: pick T so that it is a whole number (≥ 1) of turns.
        let mean = 0.5 * (f0 + f1);
        let turns = (seconds * mean).round().max(1.0);
        Self {
            p0,
            half_amp: 0.5 * amplitude,
            f0,
            f1,
            duration: turns / mean,
        }
    }

    fn sample(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(0.0, self.duration);
        let tau = core::f64::consts::TAU;
        let rate = (self.f1 - self.f0) / self.duration;
        let phase = tau * (self.f0 * t + 0.5 * rate * t * t);
        let omega = tau * (self.f0 + rate * t);
        let alpha = tau * rate;
        let p = self.p0 + self.half_amp * (1.0 - phase.cos());
        let v = self.half_amp * phase.sin() * omega;
        let a = self.half_amp * (phase.cos() * omega * omega + phase.sin() * alpha);
        (p, v, a)
    }
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("planner: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<bool, Box<dyn std::error::Error>> {
    let timeout = Duration::from_secs(2);
    let client = Client::connect(&IpcConfig::new(&args.instance)?)?;
    let info = client.info(timeout)?;
    let joint = info
        .joints()
        .get(usize::from(args.joint))
        .ok_or_else(|| format!("the daemon has no joint {}", args.joint))?;
    let states = client.subscribe_state()?;
    let first = states.recv_timeout(timeout)?;
    let state = states.latest()?.unwrap_or(first);
    let now = state
        .joint(usize::from(args.joint))
        .ok_or("the state has no such joint")?;
    if now.mode() == Ok(JointMode::Disabled) {
        let reply = client.command(&CommandRequest::new(args.joint, JointCommand::enable()), timeout)?;
        reply.outcome().map_err(|r| format!("enable rejected: {r}"))?;
        println!("enabled {}", joint.name);
    }
    let p0 = now.setpoint_position_rad;
    if p0 + args.amplitude > joint.position_max_rad || p0 < joint.position_min_rad {
        return Err(format!(
            "the sweep from {p0} rad by {} rad leaves the soft limits",
            args.amplitude
        )
        .into());
    }
    client
        .claim_stream(args.joint, false, timeout)?
        .outcome()
        .map_err(|r| format!("stream claim refused: {r}"))?;
    let mut setpoints = client.setpoint_publisher()?;
    let sweep = Sweep::new(p0, args.amplitude, args.f0, args.f1, args.seconds);
    println!(
        "streaming a {:.3} s sweep {} -> {} Hz, {} rad peak-to-peak, to {}",
        sweep.duration, args.f0, args.f1, args.amplitude, joint.name
    );

    let (mut sent, mut max_err, mut sum_sq, mut n_err) = (0u64, 0.0_f64, 0.0_f64, 0u64);
    let mut t0_ns = None;
    let mut last_answered;
    let started = Instant::now();
    loop {
        // Wait for the next cycle's state, then plan the setpoint for daemon time t.
        let s = states.recv_timeout(timeout)?;
        let s = states.latest()?.unwrap_or(s);
        let Some(j) = s.joint(usize::from(args.joint)) else {
            return Err("the state has no such joint".into());
        };
        if sent > 0 {
            max_err = max_err.max(j.following_error_rad.abs());
            sum_sq += j.following_error_rad * j.following_error_rad;
            n_err += 1;
        }
        let t = s.t_ns.saturating_sub(*t0_ns.get_or_insert(s.t_ns)) as f64 * 1e-9;
        let (p, v, a) = sweep.sample(t);
        last_answered = s.seq;
        let mut sample = SetpointSample::new(client.id(), s.seq);
        sample.set(
            usize::from(args.joint),
            JointSetpoint {
                acceleration_rad_s2: a,
                ..JointSetpoint::new(p, v)
            },
        );
        setpoints.publish(&sample)?;
        sent += 1;
        if t >= sweep.duration {
            break;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    // The daemon takes commands before setpoints in a cycle: wait for the state after the last sample's cycle
    // so that the release does not overtake it.
    while states.recv_timeout(timeout)?.seq <= last_answered + 1 {}
    let _ = client.release_stream(args.joint, timeout);
    let rms = if n_err > 0 {
        (sum_sq / n_err as f64).sqrt()
    } else {
        0.0
    };
    println!(
        "streamed {sent} setpoints in {wall:.3} s ({:.0} Hz); following error max {max_err:.3e} rad, rms {rms:.3e} rad",
        sent as f64 / wall
    );
    Ok(true)
}
