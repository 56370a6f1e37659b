//! rtd-can: the CAN side of rtd — the joint boards' protocol and the transports that carry it.
//!
//! Each oil-filled joint has two boards on a classic CAN 2.0A bus at 1 Mbit/s: a **resolver decoder
//! board** (AD2S1210: 16-bit motor-shaft angle, velocity, fault register) and a **motor control
//! board** (FOC current loops: takes an i_q command, reports currents, state, faults and health). The
//! daemon drives a SYNC cycle: once per period it sends SYNC, both boards answer, and the daemon sends
//! one command per motor board. Node ids (1..=127, one per board) let several joints share a bus.
//!
//! | module        | what                                                                           |
//! |---------------|--------------------------------------------------------------------------------|
//! | [`frame`]     | [`CanFrame`]: 11-bit id, 0..=8 bytes, `Copy`                                    |
//! | [`protocol`]  | sans-I/O codecs of the five messages, scaling, CRC-8, the bus bit budget         |
//! | [`bus`]       | [`bus::CanBus`] and its backends: SocketCAN, in-process loopback, CAN over UDP   |
//! | [`bus::udp`]  | cannelloni's UDP format: several frames per datagram, sequence checks, `flush`   |
//! | [`bus::tcp`]  | cannelloni's TCP mode (banner, then a frame stream): python-can's `can-cannelloni` |
//!
//! # The protocol at a glance
//! `COB-ID = function base + node id`; little-endian signals; in every frame the second-to-last byte
//! is a rolling counter and the last byte a CRC-8/SAE-J1850 over id and payload.
//!
//! | message                        | COB-ID        | DLC | signals (scaling)                                                   |
//! |--------------------------------|---------------|-----|---------------------------------------------------------------------|
//! | [`protocol::Sync`]             | `0x080`       | 2   | counter                                                             |
//! | [`protocol::ResolverSample`]   | `0x100 + n`   | 8   | angle u16 (2π/65536 rad), velocity i16 (2π·125/32768 rad/s), AD2S1210 faults |
//! | [`protocol::MotorStatus`]      | `0x180 + n`   | 8   | i_q, i_d i16 (0.001 A), state, fault bits                           |
//! | [`protocol::MotorCommand`]     | `0x200 + n`   | 8   | i_q i16 (0.001 A), watchdog u16 (ms), enable, clear faults          |
//! | [`protocol::MotorHealth`]      | `0x280 + n`   | 8   | V_bus u16 (0.01 V), temperature i16 (0.1 °C), every 8th SYNC         |
//!
//! The spec is the DBC file `drivers/can/rtd_joint.dbc` (cantools, SavvyCAN, Wireshark read it); the
//! crate's tests parse it and prove the codecs agree with it signal by signal, and pin golden frames.
//! [`protocol`] has the byte-level table and [`protocol::budget`] the worst-case bus time per cycle
//! (at 1 Mbit/s one joint takes 615 µs of worst-case bus time per cycle, so a 1 kHz loop fits one joint per bus
//! and a 500 Hz loop up to four joints with staggered health slots).
//!
//! # What this crate deliberately does not do
//! - No timing policy: it never decides when to send, how long to wait for a reply, or what a missed
//!   reply, a counter jump or a bad CRC means. It reports; the daemon (or the simulator) decides.
//! - No retries and no queueing beyond the transport's own: a full transmit queue is
//!   [`bus::BusError::TxFull`], returned immediately.
//! - No sleeping and no threads; [`bus::CanBus::wait_rx`] is the only call that blocks, bounded by
//!   its timeout, and is meant for non-RT callers.
//! - No physics: board behaviour is simulated in `rtd-joint-sim`, the plant in `rtd-model`.
//!
//! Everything on the per-cycle path (encode, decode, `send`, `flush`, `try_recv`) is allocation- and
//! lock-free; `tests/no_alloc.rs` and `tests/udp_no_alloc.rs` prove it with a counting allocator. Errors are typed and `Copy`.
//!
//! # Example
//! ```
//! use rtd_can::bus::{loopback, BusEvent, CanBus};
//! use rtd_can::protocol::{self, Message, MotorCommand, NodeId};
//!
//! let (mut daemon, mut board) = loopback::pair(16);
//! let motor = NodeId::new(2).ok_or("bad node id")?;
//! daemon.send(&protocol::Sync { counter: 0 }.encode())?;
//! let cmd = MotorCommand { iq_a: 0.5, enable: true, clear_faults: false, watchdog_ms: 20, counter: 0 };
//! daemon.send(&cmd.encode(motor)?)?;
//!
//! assert!(matches!(board.try_recv()?, Some(BusEvent::Frame(f)) if f.id() == 0x080));
//! let Some(BusEvent::Frame(frame)) = board.try_recv()? else { return Err("no frame".into()) };
//! assert_eq!(protocol::decode(&frame)?, Message::MotorCommand(motor, cmd));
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

pub mod bus;
pub mod frame;
pub mod protocol;

pub use frame::{CanFrame, FrameError};
