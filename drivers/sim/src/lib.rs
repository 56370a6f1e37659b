//! rtd-joint-sim: the simulated oil-filled joint, device side.
//!
//! The mirror of the daemon: where the daemon sends SYNCs and motor commands and reads resolver
//! samples and motor status, the simulator *is* the two boards of each joint (resolver decoder board,
//! motor control board), speaking the same `rtd-can` protocol on top of the `rtd-model` physics.
//!
//! - [`SimJoint`]: one joint's boards as a sans-I/O state machine (`handle_frame(now, &frame)`,
//!   `advance_to(now)`, `poll_transmit()`), with [`FaultKnobs`] for tests (drop, delay, corrupt,
//!   silence, board faults).
//! - [`SimDrive`] (module [`cia402`]): a CiA 402 servo drive on the same physics, speaking CANopen
//!   (`rtd-canopen`): object dictionary, SDO server, PDOs on SYNC, heartbeat, EMCY, fault knobs.
//! - [`SimBus`]: an in-process [`rtd_can::bus::CanBus`] carrying several joints, driven by an injected
//!   clock; bus-off injection.
//! - the `joint-sim` binary serves the same boards on a SocketCAN interface or over CAN-over-UDP
//!   (cannelloni format, rtd-can's `UdpBus`), with loss/delay injection at start and at run time.
//!
//! What it deliberately does not do: no physics of its own (all of it is `rtd-model`), no scaling or
//! ids of its own (all of it is `rtd-can`), no control (tests bring `rtd-control`), no sleeping or
//! clock reading inside [`SimJoint`]. Every random draw is seeded from the configuration, so the same
//! seed and the same inputs give byte-identical frames.
//!
//! ```
//! use std::sync::Arc;
//! use rtd_can::bus::{BusEvent, CanBus};
//! use rtd_can::protocol::{self, Message};
//! use rtd_time::{ManualClock, Nanos};
//! use rtd_joint_sim::{SimBus, SimJoint, SimJointConfig};
//!
//! let clock = Arc::new(ManualClock::new(Nanos::ZERO));
//! let joint = SimJoint::new(SimJointConfig::default())?;
//! let mut bus = SimBus::new(clock.clone(), vec![joint]);
//! bus.send(&protocol::Sync { counter: 0 }.encode()).ok();
//! let Ok(Some(BusEvent::Frame(f))) = bus.try_recv() else { panic!("no reply") };
//! assert!(matches!(protocol::decode(&f), Ok(Message::ResolverSample(..))));
//! # Ok::<(), rtd_joint_sim::SimConfigError>(())
//! ```
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]
#![deny(missing_docs)]

pub mod bus;
pub mod cia402;
pub mod config;
pub mod joint;
mod outbox;

pub use bus::{SimBus, SimBusStats};
pub use cia402::{DriveFaultKnobs, SimDrive, SimDriveConfig, SimDriveStats};
pub use config::{
    DisturbanceConfig, FaultKnobs, SimConfigError, SimFileConfig, SimFileError, SimJointConfig, SimTransport,
};
pub use joint::{SimJoint, SimJointStats};
