//! `joint-sim`: serve simulated joints (resolver + motor board each) on a SocketCAN interface, so that
//! the simulator can stand in for the hardware on a real or virtual bus.
//!
//! ```text
//! joint-sim --iface vcan0 [--config sim.toml] [--joints N] [--seed S]
//! ```
//! The TOML file ([`SimFileConfig`], annotated in `drivers/sim/joint-sim.example.toml`) holds a
//! `[joint]` template; joint `k` (0-based) gets the template's node ids plus `2k` (by default
//! resolver `2k+1`, motor `2k+2`) and seed `seed + k`.
//! Exit codes: 0 never (runs until killed), 1 runtime or bus error, 2 usage or configuration error.

use anyhow::Context;
use clap::Parser;
use rtd_can::bus::socketcan::SocketCanBus;
use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::time::{Clock, MonotonicClock};
use rtd_joint_sim::{SimFileConfig, SimJoint};
use std::process::ExitCode;
use std::time::Duration;

/// Longest wait for a frame before the joints' timers are serviced.
const IDLE_POLL: Duration = Duration::from_millis(1);

#[derive(Debug, Parser)]
#[command(
    name = "joint-sim",
    version,
    about = "Simulated oil-filled joints on a SocketCAN interface"
)]
struct Args {
    /// SocketCAN interface to serve (e.g. vcan0, can0).
    #[arg(long)]
    iface: String,
    /// TOML configuration file (format: drivers/sim/joint-sim.example.toml).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Number of joints to simulate (1..=63), overrides the file.
    #[arg(long)]
    joints: Option<u8>,
    /// Base seed of every random draw, overrides the file.
    #[arg(long)]
    seed: Option<u64>,
}

fn build_joints(args: &Args) -> anyhow::Result<Vec<SimJoint>> {
    let file = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
            SimFileConfig::from_toml(&text).with_context(|| format!("parse {}", path.display()))?
        }
        None => SimFileConfig::default(),
    };
    let mut file = file;
    if let Some(seed) = args.seed {
        file.joint.seed = seed;
    }
    let configs = file.joint_configs(args.joints)?;
    Ok(configs.into_iter().map(SimJoint::new).collect::<Result<_, _>>()?)
}

fn serve(bus: &mut SocketCanBus, joints: &mut [SimJoint]) -> anyhow::Result<()> {
    let clock = MonotonicClock;
    loop {
        bus.wait_rx(IDLE_POLL).context("wait for frames")?;
        while let Some(event) = bus.try_recv().context("receive")? {
            let now = clock.now();
            match event {
                BusEvent::Frame(frame) => joints.iter_mut().for_each(|j| j.handle_frame(now, &frame)),
                BusEvent::Error(e) => eprintln!("joint-sim: bus reports {e}"),
            }
            flush(bus, joints)?;
        }
        let now = clock.now();
        for j in joints.iter_mut() {
            if j.poll_deadline().is_some_and(|d| d <= now) {
                j.advance_to(now);
            }
        }
        flush(bus, joints)?;
    }
}

fn flush(bus: &mut SocketCanBus, joints: &mut [SimJoint]) -> anyhow::Result<()> {
    for j in joints.iter_mut() {
        while let Some(frame) = j.poll_transmit() {
            match bus.send(&frame) {
                Ok(()) => {}
                // A full queue or a bus-off controller loses the frame, as a real board's would; the
                // daemon sees the gap. The controller recovers by itself (or by `ip link ... restart`).
                Err(rtd_can::bus::BusError::TxFull | rtd_can::bus::BusError::BusOff) => {}
                Err(e) => return Err(e).context("send"),
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    let mut joints = match build_joints(&args) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("joint-sim: {e:#}");
            return ExitCode::from(2);
        }
    };
    let mut bus = match SocketCanBus::open(&args.iface) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("joint-sim: {e}");
            return ExitCode::from(1);
        }
    };
    eprintln!("joint-sim: serving {} joint(s) on {}", joints.len(), bus.name());
    match serve(&mut bus, &mut joints) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("joint-sim: {e:#}");
            ExitCode::from(1)
        }
    }
}
