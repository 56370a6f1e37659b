//! Opening the configured buses: SocketCAN through rtd-can, or simulated joints through rtd-joint-sim.
//!
//! The engine takes one homogeneous `&mut [B: CanBus]`, so the transports are wrapped in [`AnyBus`], an
//! enum that forwards every call (a `match`, no allocation, no dynamic dispatch in the cycle), and hands
//! the statistics the transport's own counters ([`AnyBus::transport_counters`]). The RT loop waits for the
//! buses through their [`CanBus::poll_fd`] (`super::wait`); `wait_rx` is forwarded for the startup listen.

use core::time::Duration;
use std::sync::Arc;

use rtd_can::bus::socketcan::{OpenBusError, SocketCanBus};
use rtd_can::bus::tcp::TcpBus;
use rtd_can::bus::udp::{OpenUdpError, UdpBus};
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_can::frame::CanFrame;
use rtd_can::protocol::{self, Message};
use rtd_ipc_types::BusCounters;
use rtd_joint_sim::{SimBus, SimConfigError, SimDrive, SimDriveConfig, SimJoint, SimJointConfig};
use rtd_model::JointParams;
use rtd_model::resolver::ResolverConfig;
use rtd_time::Clock;
use std::net::TcpListener;

use crate::config::{
    Config, JointConfig, OilCase, SimJointConfig as SimPlant, TcpConfig, TcpRole, Transport,
};
use crate::engine::Cia402Settings;
use crate::engine::cia402::wire::master_sync;

/// One bus of the daemon, whatever its transport.
#[derive(Debug)]
pub enum AnyBus {
    /// A SocketCAN interface.
    SocketCan(SocketCanBus),
    /// CAN over UDP (cannelloni's format; boxed like `Sim`: its counters make it large).
    Udp(Box<UdpBus>),
    /// CAN over one TCP connection (cannelloni's TCP mode).
    Tcp(Box<TcpBus>),
    /// Simulated joints in-process (boxed: the simulator state is large and the variant sizes differ).
    Sim(Box<SimBus>),
}

impl CanBus for AnyBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        match self {
            Self::SocketCan(b) => b.send(frame),
            Self::Udp(b) => b.send(frame),
            Self::Tcp(b) => b.send(frame),
            Self::Sim(b) => b.send(frame),
        }
    }

    fn flush(&mut self) -> Result<(), BusError> {
        match self {
            Self::SocketCan(b) => b.flush(),
            Self::Udp(b) => b.flush(),
            Self::Tcp(b) => b.flush(),
            Self::Sim(b) => b.flush(),
        }
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        match self {
            Self::SocketCan(b) => b.try_recv(),
            Self::Udp(b) => b.try_recv(),
            Self::Tcp(b) => b.try_recv(),
            Self::Sim(b) => b.try_recv(),
        }
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        match self {
            Self::SocketCan(b) => b.wait_rx(timeout),
            Self::Udp(b) => b.wait_rx(timeout),
            Self::Tcp(b) => b.wait_rx(timeout),
            Self::Sim(b) => b.wait_rx(timeout),
        }
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        match self {
            Self::SocketCan(b) => b.poll_fd(),
            Self::Udp(b) => b.poll_fd(),
            Self::Tcp(b) => b.poll_fd(),
            Self::Sim(b) => b.poll_fd(),
        }
    }

    fn name(&self) -> &str {
        match self {
            Self::SocketCan(b) => b.name(),
            Self::Udp(b) => b.name(),
            Self::Tcp(b) => b.name(),
            Self::Sim(b) => b.name(),
        }
    }
}

impl AnyBus {
    /// Write the transport's own counters into `into` (CAN over UDP: malformed datagrams, sequence findings,
    /// skipped frames, dropped sends); the other transports have none and leave it alone. Allocation-free (the
    /// RT thread calls it for each statistics snapshot).
    pub fn transport_counters(&self, into: &mut BusCounters) {
        if let Self::Udp(b) = self {
            let s = b.stats();
            into.udp_malformed = s.malformed;
            into.udp_lost = s.sequence.lost();
            into.udp_late = s.sequence.late;
            into.udp_duplicates = s.sequence.duplicates;
            into.udp_resyncs = s.sequence.resyncs;
            into.udp_skipped_frames = s.foreign_frames;
            into.udp_tx_dropped = s.tx_dropped_datagrams;
        }
    }
}

/// Why a bus could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The SocketCAN interface could not be opened (rtd-can's message names the way out).
    #[error("bus {bus}: {source}")]
    SocketCan {
        /// The bus name from the config.
        bus: String,
        /// rtd-can's error.
        source: OpenBusError,
    },
    /// The UDP socket could not be set up.
    #[error("bus {bus}: CAN over UDP: {source}")]
    Udp {
        /// The bus name from the config.
        bus: String,
        /// rtd-can's error.
        source: OpenUdpError,
    },
    /// The TCP peer did not connect or shake hands (cannelloni's banner) in time.
    #[error("bus {bus}: CAN over TCP (cannelloni), {what} {addr}: {source}")]
    Tcp {
        /// The bus name from the config.
        bus: String,
        /// `listening on` or `connecting to`.
        what: &'static str,
        /// The address.
        addr: std::net::SocketAddr,
        /// The socket's error.
        source: std::io::Error,
    },
    /// Another master's SYNC, or its command to one of this daemon's motor boards, arrived while the daemon
    /// listened before its first SYNC ([`listen_for_other_master`]).
    #[error(
        "bus {bus}: another master is driving it: a {what} (CAN id {id:#05x}) arrived in the {listen_ms} ms this \
         daemon listened before its first SYNC. Stop the other rtd instance or controller on this bus, or give \
         this daemon a bus of its own"
    )]
    ForeignMaster {
        /// The bus name from the config.
        bus: String,
        /// The frame's identifier.
        id: u16,
        /// `SYNC` or `motor command to node N`.
        what: String,
        /// How long the daemon listened, ms.
        listen_ms: u64,
    },
    /// A simulated joint's configuration was refused by the simulator.
    #[error("bus {bus}, joint {joint}: simulated joint refused: {source}")]
    Sim {
        /// The bus name.
        bus: String,
        /// The joint name.
        joint: String,
        /// rtd-joint-sim's error.
        source: SimConfigError,
    },
}

/// How long the daemon listens on its buses for another master before its first SYNC (all buses together):
/// several periods of any master running at 100 Hz or faster.
pub const FOREIGN_MASTER_LISTEN: Duration = Duration::from_millis(50);

/// Listen on every bus for `listen` before the first SYNC and refuse to start if another master is there: a
/// SYNC, or a motor command to one of the motor nodes `cfg` puts on that bus. Frames received meanwhile are
/// dropped (nobody asked for them). At startup only: not for the RT thread (it allocates the error message).
///
/// # Errors
/// [`OpenError::ForeignMaster`] for the first such frame.
pub fn listen_for_other_master(
    cfg: &Config,
    buses: &mut [AnyBus],
    listen: Duration,
) -> Result<(), OpenError> {
    let ours = |bus: usize, node: u8| {
        cfg.joints()
            .iter()
            .any(|j| j.settings.bus == bus && j.settings.motor_node == node)
    };
    let deadline = std::time::Instant::now() + listen;
    loop {
        for (index, bus) in buses.iter_mut().enumerate() {
            while let Ok(Some(event)) = bus.try_recv() {
                let BusEvent::Frame(frame) = event else { continue };
                // What the boards or a drive would obey: a SYNC of either protocol, or a command that decodes
                // (length, CRC), as the engine detects them.
                let what = match (master_sync(&frame), protocol::decode(&frame)) {
                    (Some(sync), _) => sync.to_owned(),
                    (None, Ok(Message::MotorCommand(node, _))) if ours(index, node.get()) => {
                        format!("motor command to node {node}")
                    }
                    _ => continue,
                };
                return Err(OpenError::ForeignMaster {
                    bus: cfg
                        .buses()
                        .get(index)
                        .map_or_else(|| index.to_string(), |b| b.name.clone()),
                    id: frame.id(),
                    what,
                    listen_ms: u64::try_from(listen.as_millis()).unwrap_or(u64::MAX),
                });
            }
        }
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            return Ok(());
        }
        // Wait on each bus in turn for at most a millisecond, so no bus waits long for another.
        let step = left.min(Duration::from_millis(1));
        let each = step / u32::try_from(buses.len().max(1)).unwrap_or(1);
        let mut ready = false;
        for bus in buses.iter_mut() {
            ready |= bus.wait_rx(each).unwrap_or(false);
        }
        if !ready {
            std::thread::sleep(step / 4);
        }
    }
}

/// Opens every bus of `cfg` in order; simulated buses step their physics on `clock`.
///
/// # Errors
/// The first bus that fails to open.
pub fn open_buses(cfg: &Config, clock: &Arc<dyn Clock>) -> Result<Vec<AnyBus>, OpenError> {
    let mut out = Vec::with_capacity(cfg.buses().len());
    for (index, bus) in cfg.buses().iter().enumerate() {
        match &bus.transport {
            Transport::SocketCan { interface } => {
                let b = SocketCanBus::open(interface).map_err(|source| OpenError::SocketCan {
                    bus: bus.name.clone(),
                    source,
                })?;
                out.push(AnyBus::SocketCan(b));
            }
            Transport::Udp(udp) => {
                let b = UdpBus::open(udp).map_err(|source| OpenError::Udp {
                    bus: bus.name.clone(),
                    source,
                })?;
                out.push(AnyBus::Udp(Box::new(b)));
            }
            Transport::Tcp(t) => out.push(AnyBus::Tcp(Box::new(open_tcp(&bus.name, t)?))),
            Transport::Sim {
                seed,
                resolver_noise_rad,
            } => {
                let mut joints = Vec::new();
                let mut drives = Vec::new();
                for (i, j) in cfg
                    .joints()
                    .iter()
                    .enumerate()
                    .filter(|(_, j)| j.settings.bus == index)
                {
                    let sim_error = |source| OpenError::Sim {
                        bus: bus.name.clone(),
                        joint: j.settings.name.clone(),
                        source,
                    };
                    // A CiA 402 joint gets a simulated CiA 402 drive on the same physics; the boards' joints
                    // their two boards.
                    if let Some(d) = j.settings.drive.cia402() {
                        drives.push(SimDrive::new(sim_drive_config(j, d)).map_err(sim_error)?);
                        continue;
                    }
                    let sim_cfg = sim_joint_config(j, seed.wrapping_add(i as u64), *resolver_noise_rad);
                    joints.push(SimJoint::new(sim_cfg).map_err(sim_error)?);
                }
                let mut sim = SimBus::with_name(&bus.name, Arc::clone(clock), joints);
                for drive in drives {
                    sim.add_drive(drive);
                }
                out.push(AnyBus::Sim(Box::new(sim)));
            }
        }
    }
    Ok(out)
}

/// A `tcp` bus: listen and accept the one peer, or connect to it; either end within `t.timeout`.
fn open_tcp(bus: &str, t: &TcpConfig) -> Result<TcpBus, OpenError> {
    let (what, addr, opened) = match t.role {
        TcpRole::Listen(addr) => (
            "listening on",
            addr,
            TcpListener::bind(addr).and_then(|l| TcpBus::accept(&l, t.timeout)),
        ),
        TcpRole::Connect(addr) => ("connecting to", addr, TcpBus::connect(addr, t.timeout)),
    };
    opened.map_err(|source| OpenError::Tcp {
        bus: bus.to_owned(),
        what,
        addr,
        source,
    })
}

/// The physical parameters of a simulated joint: the paper's nominal plant or a seeded draw within
/// ±rel, plus the oil-stirring loss of the chosen case (both from rtd-model).
#[must_use]
pub fn sim_params(plant: &SimPlant, gear_ratio: f64) -> JointParams {
    let base = match plant.uncertainty {
        None => JointParams::paper_nominal(),
        Some((seed, index, rel)) => JointParams::sample(seed, index, rel),
    };
    let base = JointParams { gear_ratio, ..base };
    base.with_oil_damping(plant.oil_loss.oil_damping(gear_ratio))
}

fn sim_plant(j: &JointConfig) -> SimPlant {
    j.sim.unwrap_or(SimPlant {
        oil_loss: OilCase::Dry,
        uncertainty: None,
        initial_position_rad: 0.0,
    })
}

/// The simulated CiA 402 drive of joint `j` with drive settings `d`: its node, encoder, rated torque and plant.
fn sim_drive_config(j: &JointConfig, d: &Cia402Settings) -> SimDriveConfig {
    let plant = sim_plant(j);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // validated: 0 < rated <= 1e4 N·m
    let rated_torque_mnm = (d.rated_torque_nm * 1000.0).round() as u32;
    SimDriveConfig {
        node: d.node,
        params: sim_params(&plant, j.settings.model.gear_ratio),
        initial_position_rad: plant.initial_position_rad,
        increments_per_motor_rev: d.counts_per_turn,
        rated_torque_mnm,
        ..SimDriveConfig::default()
    }
}

fn sim_joint_config(j: &JointConfig, seed: u64, resolver_noise_rad: f64) -> SimJointConfig {
    let s = &j.settings;
    let plant = sim_plant(j);
    SimJointConfig {
        params: sim_params(&plant, s.model.gear_ratio),
        resolver_node: s.resolver_node,
        motor_node: s.motor_node,
        resolver: ResolverConfig {
            angle_noise_rad: resolver_noise_rad,
            ..ResolverConfig::default()
        },
        seed,
        initial_position_rad: plant.initial_position_rad,
        ..SimJointConfig::default()
    }
}
