//! A CiA 402 drive as a joint's feedback and output, beside the paper's two boards: its settings
//! ([`settings`]), the frames of the cycle in the PDO map rtd writes at boot and the power state machine's words
//! ([`wire`]), the joint's link to its drive ([`link`]), and rtd's own heartbeat as the bus's master
//! ([`master`]). The position loop, limits, streams, faults and the
//! published state are the engine's one code path (`super::runtime`, `super::cycle`); this module only says how
//! a drive's frames become feedback and how the loop's current becomes an RPDO.
//!
//! What it does not do: the boot (NMT, SDO configuration; `rtd::run`'s) or generic CANopen (rtd-canopen's).

pub mod budget;
mod detect;
pub mod link;
pub mod master;
pub mod settings;
pub mod wire;

pub use link::Cia402Link;
pub use settings::{Cia402Mode, Cia402Problem, Cia402Settings, DriveSettings};
