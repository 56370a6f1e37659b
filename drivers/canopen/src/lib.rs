//! rtd-canopen: sans-I/O CANopen (CiA 301) and the CiA 402 drive profile, for rtd's off-the-shelf
//! drives (Maxon EPOS4, Elmo, Copley, Nanotec, ...) in the cyclic synchronous modes.
//!
//! Pure functions of bytes and small state machines driven by frames and a time argument
//! ([`rtd_time::Nanos`]): no clock, no I/O, no threads, and no allocation in the cyclic parts (the
//! boot's plan is the one `Vec`, built at startup). The frame type is `rtd_can::CanFrame`, so the same
//! code runs on every `rtd_can::bus::CanBus` transport.
//!
//! # The public API (stable: the daemon's CiA 402 joint is built on it)
//!
//! | module | what | the daemon uses |
//! |---|---|---|
//! | [`cob`] | [`NodeId`], [`cob::Function`], `classify(id)`: the predefined connection set | dispatch of received frames |
//! | [`nmt`] | [`nmt::NmtCommand`] (`encode(Some(node))`), [`nmt::NmtState`], [`nmt::NmtSlave`] (node side) | via [`boot`] |
//! | [`sync`] | `sync::encode(None)`: SYNC, DLC 0 | each cycle |
//! | [`sdo`] | [`sdo::Addr`], [`sdo::AbortCode`] (named), [`sdo::SdoRequest`]/[`sdo::SdoResponse`] codecs, [`sdo::client::SdoClient`], [`sdo::server::SdoServer`] over [`sdo::server::ObjectDictionary`] | via [`boot`] |
//! | [`pdo`] | [`pdo::MapEntry`], [`pdo::PdoMap`], COB-ID bits, transmission types | via [`boot`] |
//! | [`emcy`] | [`emcy::Emcy`] `{ error_code, error_register, manufacturer }`, `decode`, `class_name()` | typed faults |
//! | [`heartbeat`] | `heartbeat::encode/decode`, [`heartbeat::HeartbeatConsumer`] (`handle_frame(now, f)`, `check(now)` → `Lost` latched, `reset()`) | lost heartbeat fault |
//! | [`cia402`] | [`cia402::Command`], [`cia402::State::from_statusword`], [`cia402::Mode`] (CST 10, CSP 8, CSV 9), [`cia402::master::PowerMaster`] (`next(state, Want) -> controlword`), [`cia402::drive::PowerStateMachine`] (drive side) | each cycle |
//! | [`cia402::process`] | rtd's PDO map: [`cia402::process::Tpdo1`] (statusword, position, torque), [`cia402::process::Tpdo2`] (velocity, mode display), [`cia402::process::Rpdo1`] (controlword, [`cia402::process::Target`]), `cycle_bits_per_drive(mode)` | each cycle, bus budget |
//! | [`cia402::scaling`] | [`cia402::scaling::Scaling`]: increments ↔ rad, per mille ↔ N·m | each cycle |
//! | [`boot`] | [`boot::Boot`]: `new(BootConfig)`, loop `poll(now)` → `Send(frame)` / `Wait(deadline)` / `Done` / `Failed(BootError)`, `handle_frame(now, f)` | startup |
//! | [`eds`] | [`eds::Eds::parse`] a drive's EDS, [`eds::Eds::check`]`(&BootConfig)` → every [`eds::EdsProblem`] (missing, wrong type, not mappable, not writable), named | config validation |
//! | [`od`] | the objects rtd uses (index, name, data type, mapping), [`od::Described`] for messages | errors, EDS check |
//! | [`message`] | `message::decode(frame)` → [`message::Message`] for any CANopen frame (never panics) | traces, fuzzing |
//!
//! A cycle of one drive in CST: the master sends `sync::encode(None)`; the drive answers with TPDO1
//! (`0x180 + n`) and TPDO2 (`0x280 + n`); the master decodes them ([`cia402::process::Tpdo1::decode`]),
//! reads the state ([`cia402::State::from_statusword`]), and sends RPDO1 (`0x200 + n`) with
//! [`cia402::master::PowerMaster::next`]'s controlword and the target torque in per mille.
//!
//! # What this crate deliberately does not do
//! - No timing policy beyond each state machine's own timeout: when to send SYNC, how long the receive
//!   window is, and what a missed PDO means are the daemon's.
//! - No LSS, no SDO block transfer, no node guarding, no remapped SDO/EMCY COB-IDs, no TIME, no
//!   multiplexed PDOs, no CANopen FD. PDOs stay on the predefined COB-IDs.
//! - No physics: the simulated drive (`rtd-joint-sim`) takes it from `rtd-model`.
//!
//! ```
//! use rtd_canopen::{NodeId, cia402::{State, master::{PowerMaster, Want}}, cia402::process::{Rpdo1, Target}};
//! let node = NodeId::new(5).ok_or("bad node")?;
//! let mut power = PowerMaster::new();
//! let state = State::from_statusword(0x0240).ok_or("bad statusword")?; // switch on disabled
//! let rpdo = Rpdo1 { controlword: power.next(state, Want::Enabled), target: Target::Torque(0) };
//! assert_eq!(rpdo.encode(node).to_string(), "205#06000000"); // shutdown, 0 ‰
//! # Ok::<(), Box<dyn std::error::Error>>(())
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

pub mod boot;
pub mod cia402;
pub mod cob;
pub mod eds;
pub mod emcy;
pub mod heartbeat;
pub mod message;
pub mod nmt;
pub mod od;
pub mod pdo;
pub mod sdo;
pub mod sync;

pub use cob::NodeId;
