//! Shared support for the integration tests: the DBC reader, an independent CRC, proptest strategies
//! and the codec's view of every DBC signal.
#![allow(dead_code)]

pub mod dbc;

use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_can::protocol::{
    Message, MessageKind, MotorCommand, MotorFaults, MotorHealth, MotorState, MotorStatus, NodeId,
    ResolverFaults, ResolverSample, Sync,
};
use std::collections::BTreeMap;

pub const DBC_TEXT: &str = include_str!("../../rtd_joint.dbc");
pub const GOLDEN_TEXT: &str = include_str!("../golden_frames.txt");

pub fn load_dbc() -> dbc::Dbc {
    dbc::Dbc::parse(DBC_TEXT).expect("rtd_joint.dbc parses")
}

/// Bitwise CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF), independent of the crate's table.
pub fn reference_crc(id: u16, body: &[u8]) -> u8 {
    let mut c: u8 = 0xFF;
    for &b in id.to_le_bytes().iter().chain(body) {
        c ^= b;
        for _ in 0..8 {
            c = if c & 0x80 != 0 { (c << 1) ^ 0x1D } else { c << 1 };
        }
    }
    c ^ 0xFF
}

/// The id of the DBC message describing `id` (the DBC lists node 1; the documented rule shifts ids
/// by node id within each function base).
pub fn dbc_id_for(id: u16) -> u32 {
    if id == MessageKind::Sync.base_id() {
        u32::from(id)
    } else {
        u32::from((id & !0x7F) | 1)
    }
}

fn bit(set: bool) -> f64 {
    if set { 1.0 } else { 0.0 }
}

/// Every DBC signal's physical value, computed only with the codec's own API (fields, accessors and
/// constants), keyed by DBC signal name. The CRC comes from the frame's last byte.
pub fn codec_signals(msg: &Message, frame: &CanFrame) -> BTreeMap<String, f64> {
    let crc = f64::from(*frame.data().last().unwrap());
    let mut v: Vec<(&str, f64)> = vec![("Counter", f64::from(msg.counter())), ("CRC", crc)];
    match msg {
        Message::Sync(_) => {}
        Message::ResolverSample(_, s) => {
            v.push(("Angle", s.angle_rad()));
            v.push(("Velocity", s.velocity_rad_s()));
            let f = s.faults;
            v.extend([
                ("Fault_Parity", bit(f.contains(ResolverFaults::PARITY))),
                ("Fault_PhaseLock", bit(f.contains(ResolverFaults::PHASE_LOCK))),
                (
                    "Fault_VelocityOverrange",
                    bit(f.contains(ResolverFaults::VELOCITY_OVERRANGE)),
                ),
                ("Fault_LOT", bit(f.contains(ResolverFaults::LOT))),
                ("Fault_DOSMismatch", bit(f.contains(ResolverFaults::DOS_MISMATCH))),
                (
                    "Fault_DOSOverrange",
                    bit(f.contains(ResolverFaults::DOS_OVERRANGE)),
                ),
                ("Fault_LOS", bit(f.contains(ResolverFaults::LOS))),
                ("Fault_Clipped", bit(f.contains(ResolverFaults::CLIPPED))),
            ]);
        }
        Message::MotorStatus(_, s) => {
            v.push(("Iq", f64::from(s.iq_a)));
            v.push(("Id", f64::from(s.id_a)));
            v.push(("State", f64::from(s.state.raw())));
            let f = s.faults;
            v.extend([
                ("Fault_OverCurrent", bit(f.contains(MotorFaults::OVER_CURRENT))),
                ("Fault_OverVoltage", bit(f.contains(MotorFaults::OVER_VOLTAGE))),
                ("Fault_UnderVoltage", bit(f.contains(MotorFaults::UNDER_VOLTAGE))),
                (
                    "Fault_OverTemperature",
                    bit(f.contains(MotorFaults::OVER_TEMPERATURE)),
                ),
                (
                    "Fault_WatchdogExpired",
                    bit(f.contains(MotorFaults::WATCHDOG_EXPIRED)),
                ),
                ("Fault_Driver", bit(f.contains(MotorFaults::DRIVER_FAULT))),
                ("Fault_CommandError", bit(f.contains(MotorFaults::COMMAND_ERROR))),
                ("Fault_Internal", bit(f.contains(MotorFaults::INTERNAL))),
            ]);
        }
        Message::MotorCommand(_, c) => {
            v.push(("IqCommand", f64::from(c.iq_a)));
            v.push(("WatchdogTimeout", f64::from(c.watchdog_ms)));
            v.push(("Enable", bit(c.enable)));
            v.push(("ClearFaults", bit(c.clear_faults)));
        }
        Message::MotorHealth(_, h) => {
            v.push(("BusVoltage", f64::from(h.vbus_v)));
            v.push(("Temperature", f64::from(h.temperature_c)));
        }
    }
    v.into_iter().map(|(k, x)| (k.to_owned(), x)).collect()
}

// ---- proptest strategies: messages whose scaled fields are exactly representable on the wire ----

pub fn node() -> impl Strategy<Value = NodeId> {
    (1u8..=127).prop_map(|n| NodeId::new(n).unwrap())
}

/// An f32 that is exactly `raw * lsb` for some raw value (as the codec decodes it).
fn on_grid_i16(lsb: f64) -> impl Strategy<Value = f32> {
    any::<i16>().prop_map(move |r| (f64::from(r) * lsb) as f32)
}

fn on_grid_u16(lsb: f64) -> impl Strategy<Value = f32> {
    any::<u16>().prop_map(move |r| (f64::from(r) * lsb) as f32)
}

pub fn motor_state() -> impl Strategy<Value = MotorState> {
    prop_oneof![
        Just(MotorState::Disabled),
        Just(MotorState::Enabled),
        Just(MotorState::Fault)
    ]
}

pub fn message() -> impl Strategy<Value = Message> {
    use rtd_can::protocol::scaling::{CURRENT_A_PER_LSB, TEMPERATURE_C_PER_LSB, VBUS_V_PER_LSB};
    prop_oneof![
        any::<u8>().prop_map(|counter| Message::Sync(Sync { counter })),
        (
            node(),
            on_grid_i16(CURRENT_A_PER_LSB),
            any::<bool>(),
            any::<bool>(),
            any::<u16>(),
            any::<u8>()
        )
            .prop_map(|(n, iq_a, enable, clear_faults, watchdog_ms, counter)| {
                Message::MotorCommand(
                    n,
                    MotorCommand {
                        iq_a,
                        enable,
                        clear_faults,
                        watchdog_ms,
                        counter,
                    },
                )
            }),
        (
            node(),
            on_grid_i16(CURRENT_A_PER_LSB),
            on_grid_i16(CURRENT_A_PER_LSB),
            motor_state(),
            any::<u8>(),
            any::<u8>()
        )
            .prop_map(|(n, iq_a, id_a, state, faults, counter)| {
                Message::MotorStatus(
                    n,
                    MotorStatus {
                        iq_a,
                        id_a,
                        state,
                        faults: MotorFaults::from_bits(faults),
                        counter,
                    },
                )
            }),
        (
            node(),
            on_grid_u16(VBUS_V_PER_LSB),
            on_grid_i16(TEMPERATURE_C_PER_LSB),
            any::<u8>()
        )
            .prop_map(|(n, vbus_v, temperature_c, counter)| {
                Message::MotorHealth(
                    n,
                    MotorHealth {
                        vbus_v,
                        temperature_c,
                        counter,
                    },
                )
            }),
        (node(), any::<u16>(), any::<i16>(), any::<u8>(), any::<u8>()).prop_map(
            |(n, angle_raw, velocity_raw, faults, counter)| {
                Message::ResolverSample(
                    n,
                    ResolverSample {
                        angle_raw,
                        velocity_raw,
                        faults: ResolverFaults::from_bits(faults),
                        counter,
                    },
                )
            }
        ),
    ]
}

// ---- golden frames file ----

/// One line of `golden_frames.txt`: the frame and the expected physical value of every signal.
#[derive(Debug)]
pub struct Golden {
    pub frame: CanFrame,
    pub signals: BTreeMap<String, f64>,
}

pub fn golden_frames() -> Vec<Golden> {
    GOLDEN_TEXT
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|line| {
            let mut words = line.split_whitespace();
            let frame = words.next().unwrap();
            let (id, hex) = frame.split_once('#').unwrap();
            let id = u16::from_str_radix(id, 16).unwrap();
            let bytes: Vec<u8> = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            let signals = words
                .map(|w| {
                    let (k, v) = w.split_once('=').unwrap();
                    (k.to_owned(), v.parse::<f64>().unwrap())
                })
                .collect();
            Golden {
                frame: CanFrame::new(id, &bytes).unwrap(),
                signals,
            }
        })
        .collect()
}
