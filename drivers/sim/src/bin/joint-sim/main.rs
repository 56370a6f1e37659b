//! `joint-sim`: serve simulated joints (resolver + motor board each) on a CAN bus, so that the
//! simulator can stand in for the hardware: a SocketCAN interface (real or virtual), or CAN over UDP
//! in cannelloni's format (for `rtd` and `joint-sim` as two processes on a kernel without SocketCAN).
//!
//! ```text
//! joint-sim --iface vcan0 [--config sim.toml] [--joints N] [--seed S] [fault options]
//! joint-sim --udp-bind 127.0.0.1:20001 --udp-remote 127.0.0.1:20000 [--udp-batching until-flush] ...
//! joint-sim --protocol cia402 --udp-bind ... --udp-remote ...   # CiA 402 drives, CANopen nodes 5, 6, ...
//! ```
//! The TOML file ([`SimFileConfig`], annotated in `drivers/sim/joint-sim.example.toml`) holds a
//! `[joint]` template; joint `k` (0-based) gets the template's node ids plus `2k` (by default
//! resolver `2k+1`, motor `2k+2`) and seed `seed + k`. The fault options (`--drop-every`,
//! `--drop-probability`, `--corrupt-every`, `--reply-delay-us`, `--silent`) override the file's
//! `[joint.faults]` for every joint; `--control-stdin` changes them while running (see [`control`]).
//! The bus may also come from the file's `transport` key (the daemon's spelling, [`SimTransport`]);
//! `--iface` or `--udp-bind`/`--udp-remote` override it.
//!
//! Replies to a SYNC are sent as soon as they are due; over UDP with `until-flush` batching they leave
//! together in one datagram (flushed after each round of replies). `--udp-buffer-us T` instead holds them
//! as a cannelloni gateway with `-t T` would ([`gateway`]), to measure what its send buffer does to the
//! loop.
//!
//! A SocketCAN link that goes down (`ip link set can0 down`, an unplugged adapter) is waited for, as
//! powered boards on an unplugged bus would: the joints keep their state (and their command watchdogs
//! expire), and serving resumes when frames arrive again.
//!
//! Exit codes: 0 never (runs until killed), 1 runtime or bus error (interface missing or removed, UDP port
//! in use), 2 usage or configuration error (bad file, bad or unusable UDP addresses).

mod control;
mod device;
mod gateway;
mod transport;

use anyhow::Context;
use clap::Parser;
use control::ControlCommand;
use device::{Device, Protocol};
use gateway::SendBuffer;
use rtd_can::bus::udp::Batching;
use rtd_can::bus::{BusError, BusEvent};
use rtd_cli_support::escape_lines;
use rtd_joint_sim::{FaultKnobs, SimDrive, SimDriveConfig, SimFileConfig, SimJoint, SimTransport};
use rtd_time::{Clock, MonotonicClock};
use std::net::SocketAddr;
use std::process::ExitCode;
use std::sync::mpsc::Receiver;
use std::time::Duration;
use transport::{Transport, TransportSpec};

/// Longest wait for a frame before the joints' timers (and control commands) are serviced.
const IDLE_POLL: Duration = Duration::from_millis(1);

#[derive(Debug, Parser)]
#[command(
    name = "joint-sim",
    version,
    about = "Simulated oil-filled joints on a SocketCAN interface or CAN over UDP (cannelloni format)"
)]
struct Args {
    /// SocketCAN interface to serve (e.g. vcan0, can0).
    #[arg(long, conflicts_with_all = ["udp_bind", "udp_remote", "udp_batching", "udp_buffer_us"])]
    iface: Option<String>,
    /// CAN over UDP: local address to bind, IP:PORT (e.g. 127.0.0.1:20001).
    #[arg(long, value_name = "ADDR", requires = "udp_remote")]
    udp_bind: Option<SocketAddr>,
    /// CAN over UDP: the daemon's (or gateway's) address, IP:PORT; only its datagrams are accepted.
    #[arg(long, value_name = "ADDR", requires = "udp_bind")]
    udp_remote: Option<SocketAddr>,
    /// CAN over UDP: one datagram per frame, or one per round of replies (default per-frame).
    #[arg(long, value_name = "MODE", requires = "udp_bind", value_parser = transport::parse_batching)]
    udp_batching: Option<Batching>,
    /// CAN over UDP: hold replies as cannelloni's send buffer does with `-t US` (its default is
    /// 100000): sent when its periodic timer of US µs fires or the datagram is full (docs/socketcan.md).
    #[arg(long, value_name = "US", requires = "udp_bind", value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    udp_buffer_us: Option<u64>,
    /// TOML configuration file (format: drivers/sim/joint-sim.example.toml).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Number of joints to simulate (1..=63), overrides the file.
    #[arg(long)]
    joints: Option<u8>,
    /// Base seed of every random draw, overrides the file.
    #[arg(long)]
    seed: Option<u64>,
    /// Drop every N-th frame each joint sends (0 = off), overrides the file.
    #[arg(long, value_name = "N")]
    drop_every: Option<u32>,
    /// Drop each frame with probability P (0..=1, seeded), overrides the file.
    #[arg(long, value_name = "P")]
    drop_probability: Option<f64>,
    /// Corrupt the CRC of every N-th frame each joint sends (0 = off), overrides the file.
    #[arg(long, value_name = "N")]
    corrupt_every: Option<u32>,
    /// Delay every reply by this many microseconds (on top of `reply_latency_ns`), overrides the file.
    #[arg(long, value_name = "US")]
    reply_delay_us: Option<u64>,
    /// Start with both boards of every joint silent (they take commands but send nothing).
    #[arg(long)]
    silent: bool,
    /// Read fault commands from standard input while running (silent, drop-every N, normal, ...).
    #[arg(long)]
    control_stdin: bool,
    /// The protocol: the paper's boards (default), or one CiA 402 drive per joint (CANopen node ids
    /// 5, 6, ...; the drive's EDS is drivers/canopen/eds/rtd-sim-drive.eds).
    #[arg(long, value_enum, default_value = "paper")]
    protocol: Protocol,
}

impl Args {
    /// The bus: the command line's if it names one, else the file's `transport`.
    fn transport(&self, file: Option<&SimTransport>) -> anyhow::Result<TransportSpec> {
        if let Some(iface) = &self.iface {
            return Ok(TransportSpec::SocketCan(iface.clone()));
        }
        if let (Some(bind), Some(remote)) = (self.udp_bind, self.udp_remote) {
            return Ok(transport::udp_spec(bind, remote, self.udp_batching));
        }
        match file {
            Some(SimTransport::Socketcan { interface }) => Ok(TransportSpec::SocketCan(interface.clone())),
            Some(SimTransport::Udp {
                bind,
                remote,
                batching,
            }) => {
                let batching = batching
                    .as_deref()
                    .map(transport::parse_batching)
                    .transpose()
                    .map_err(|e| anyhow::anyhow!("transport.batching: {e}"))?;
                Ok(transport::udp_spec(*bind, *remote, batching))
            }
            None => anyhow::bail!(
                "no bus to serve: give --iface IFACE, --udp-bind ADDR --udp-remote ADDR, or `transport` in --config"
            ),
        }
    }

    /// The file's fault knobs with the command-line overrides.
    fn faults(&self, file: FaultKnobs) -> FaultKnobs {
        FaultKnobs {
            drop_every_nth: self.drop_every.unwrap_or(file.drop_every_nth),
            drop_probability: self.drop_probability.unwrap_or(file.drop_probability),
            corrupt_every_nth: self.corrupt_every.unwrap_or(file.corrupt_every_nth),
            reply_delay_ns: self
                .reply_delay_us
                .map_or(file.reply_delay_ns, |us| us.saturating_mul(1000)),
            resolver_silent: file.resolver_silent || self.silent,
            motor_silent: file.motor_silent || self.silent,
            ..file
        }
    }
}

/// The devices and the bus to serve them on, from the file and the command line.
fn build(args: &Args) -> anyhow::Result<(Vec<Device>, TransportSpec)> {
    let mut file = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
            SimFileConfig::from_toml(&text).with_context(|| format!("parse {}", path.display()))?
        }
        None => SimFileConfig::default(),
    };
    if let Some(seed) = args.seed {
        file.joint.seed = seed;
    }
    file.joint.faults = args.faults(file.joint.faults);
    let configs = file.joint_configs(args.joints)?;
    let devices = match args.protocol {
        Protocol::Paper => configs
            .into_iter()
            .map(|c| SimJoint::new(c).map(|j| Device::Joint(Box::new(j))))
            .collect::<Result<_, _>>()?,
        // One drive per joint, on the joint's physics; node ids 5, 6, ...
        Protocol::Cia402 => (0u8..)
            .zip(configs)
            .map(|(k, c)| {
                let drive = SimDriveConfig {
                    node: 5 + k,
                    params: c.effective_params(),
                    current_loop: c.current_loop,
                    initial_position_rad: c.initial_position_rad,
                    disturbance: c.disturbance,
                    ..SimDriveConfig::default()
                };
                SimDrive::new(drive).map(|d| Device::Drive(Box::new(d)))
            })
            .collect::<Result<_, _>>()?,
    };
    Ok((devices, args.transport(file.transport.as_ref())?))
}

/// Serves the joints until a bus error (a link that goes down is waited for, not an error); `control`
/// delivers run-time fault commands; `buffer` holds the replies as a cannelloni gateway would.
fn serve(
    transport: &mut Transport,
    joints: &mut [Device],
    control: Option<&Receiver<ControlCommand>>,
    mut buffer: Option<SendBuffer>,
) -> anyhow::Result<()> {
    let clock = MonotonicClock;
    let start: Vec<FaultKnobs> = joints.iter().map(Device::start_faults).collect();
    let mut link = LinkNotice::default();
    loop {
        if let Some(rx) = control {
            for cmd in rx.try_iter() {
                for (j, start) in joints.iter_mut().zip(&start) {
                    if let Some(knobs) = j.joint_faults() {
                        *knobs = cmd.apply(*knobs, *start);
                    }
                }
            }
        }
        let wait = buffer
            .as_ref()
            .and_then(|b| b.until_due(clock.now()))
            .map_or(IDLE_POLL, |d| d.min(IDLE_POLL));
        match transport.bus().wait_rx(wait) {
            Ok(_) => {}
            Err(BusError::InterfaceDown) => {
                // Like powered boards on an unplugged bus: keep the joints' state, wait for the link.
                link.down(transport.bus().name());
                std::thread::sleep(IDLE_POLL);
                continue;
            }
            Err(e) => return Err(e).context("wait for frames"),
        }
        loop {
            let event = match transport.bus().try_recv() {
                Ok(Some(event)) => {
                    link.up();
                    event
                }
                Ok(None) => break,
                Err(BusError::InterfaceDown) => {
                    link.down(transport.bus().name());
                    break;
                }
                Err(e) => return Err(e).context("receive"),
            };
            let now = clock.now();
            match event {
                BusEvent::Frame(frame) => joints.iter_mut().for_each(|j| j.handle_frame(now, &frame)),
                BusEvent::Error(e) => rtd_cli_support::errln!("joint-sim: bus reports {e}"),
            }
            transmit(transport, joints, buffer.as_mut(), now)?;
        }
        let now = clock.now();
        for j in joints.iter_mut() {
            if j.poll_deadline().is_some_and(|d| d <= now) {
                j.advance_to(now);
            }
        }
        transmit(transport, joints, buffer.as_mut(), now)?;
    }
}

/// Says once when the link goes down and once when frames arrive again (not on every poll).
#[derive(Default)]
struct LinkNotice {
    down: bool,
}

impl LinkNotice {
    fn down(&mut self, bus: &str) {
        if !self.down {
            rtd_cli_support::errln!("joint-sim: {bus} is down; the boards wait for it to come back up");
            self.down = true;
        }
    }

    fn up(&mut self) {
        if self.down {
            rtd_cli_support::errln!("joint-sim: frames arrive again; serving");
            self.down = false;
        }
    }
}

/// Sends every due reply, then flushes (one datagram per round under `until-flush`); with a `buffer`,
/// the replies wait there and only what its timer releases is sent.
fn transmit(
    transport: &mut Transport,
    joints: &mut [Device],
    mut buffer: Option<&mut SendBuffer>,
    now: rtd_time::Nanos,
) -> anyhow::Result<()> {
    let mut sent = false;
    let mut send =
        |transport: &mut Transport, frame: &rtd_can::frame::CanFrame| match transport.bus().send(frame) {
            Ok(()) => {
                sent = true;
                Ok(())
            }
            Err(e) if transport.loses_only_the_frame(e) => Ok(()),
            Err(e) => Err(e).context("send"),
        };
    for j in joints.iter_mut() {
        while let Some(frame) = j.poll_transmit() {
            match buffer.as_deref_mut() {
                Some(b) => b.push(now, frame),
                None => send(transport, &frame)?,
            }
        }
    }
    if let Some(frames) = buffer.and_then(|b| b.due(now)) {
        for frame in frames {
            send(transport, &frame)?;
        }
    }
    if sent {
        match transport.bus().flush() {
            Ok(()) => {}
            Err(e) if transport.loses_only_the_frame(e) => {}
            Err(e) => return Err(e).context("flush"),
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Args = rtd_cli_support::parse();
    let (mut joints, spec) = match build(&args) {
        Ok(built) => built,
        Err(e) => {
            rtd_cli_support::errln!("joint-sim: {}", escape_lines(&format!("{e:#}")));
            return ExitCode::from(2);
        }
    };
    let mut transport = match spec.open() {
        Ok(t) => t,
        Err(e) => {
            match e.os_reason() {
                Some(reason) => {
                    rtd_cli_support::errln!("joint-sim: {} ({reason})", escape_lines(&e.to_string()))
                }
                None => rtd_cli_support::errln!("joint-sim: {}", escape_lines(&e.to_string())),
            }
            return ExitCode::from(e.exit_code());
        }
    };
    let control = if args.control_stdin {
        match control::spawn_stdin_reader() {
            Ok(rx) => Some(rx),
            Err(e) => {
                rtd_cli_support::errln!("joint-sim: cannot start the control reader: {e}");
                return ExitCode::from(1);
            }
        }
    } else {
        None
    };
    rtd_cli_support::errln!(
        "joint-sim: serving {} joint(s) ({:?} protocol) on {}",
        joints.len(),
        args.protocol,
        transport.bus().name()
    );
    let buffer = args.udp_buffer_us.map(|us| {
        SendBuffer::new(
            Duration::from_micros(us),
            rtd_can::bus::udp::wire::CANNELLONI_PAYLOAD,
        )
    });
    let result = serve(&mut transport, &mut joints, control.as_ref(), buffer);
    if let Some(summary) = transport.summary() {
        rtd_cli_support::errln!("joint-sim: {summary}");
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            rtd_cli_support::errln!("joint-sim: {}", escape_lines(&format!("{e:#}")));
            ExitCode::from(1)
        }
    }
}
