//! Golden frames and codec behaviour. The golden bytes were computed independently (a bitwise CRC-8 in
//! Python with `struct.pack('<...')`); `tests/cantools_check.py` decodes the same frames with the DBC.
//! Round trips with proptest are in `tests/roundtrip.rs`.
use super::*;

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).unwrap()
}

/// Every golden frame with the message it encodes (shared with the DBC and cantools tests, which
/// re-type these bytes on purpose: they are the pinned wire format).
pub(crate) fn golden() -> [(CanFrame, Message); 5] {
    [
        (frame(0x080, &[0x2A, 0x64]), Message::Sync(Sync { counter: 0x2A })),
        (
            frame(0x202, &[0xDC, 0x05, 0x14, 0x00, 0x01, 0x00, 0x11, 0x32]),
            Message::MotorCommand(
                node(2),
                MotorCommand {
                    iq_a: 1.5,
                    enable: true,
                    clear_faults: false,
                    watchdog_ms: 20,
                    counter: 0x11,
                },
            ),
        ),
        (
            frame(0x182, &[0xD7, 0xF6, 0x0C, 0x00, 0x02, 0x11, 0xFE, 0xF4]),
            Message::MotorStatus(
                node(2),
                MotorStatus {
                    iq_a: -2.345,
                    id_a: 0.012,
                    state: MotorState::Fault,
                    faults: MotorFaults::OVER_CURRENT | MotorFaults::WATCHDOG_EXPIRED,
                    counter: 0xFE,
                },
            ),
        ),
        (
            frame(0x282, &[0xC0, 0x12, 0x6D, 0x01, 0x00, 0x00, 0x03, 0x53]),
            Message::MotorHealth(
                node(2),
                MotorHealth {
                    vbus_v: 48.0,
                    temperature_c: 36.5,
                    counter: 3,
                },
            ),
        ),
        (
            frame(0x101, &[0x00, 0xC0, 0x18, 0xFC, 0x50, 0x00, 0x80, 0x6D]),
            Message::ResolverSample(
                node(1),
                ResolverSample {
                    angle_raw: 0xC000,
                    velocity_raw: -1000,
                    faults: ResolverFaults::LOS | ResolverFaults::DOS_MISMATCH,
                    counter: 0x80,
                },
            ),
        ),
    ]
}

#[test]
fn golden_frames_encode_exactly() {
    for (frame, msg) in golden() {
        assert_eq!(msg.encode(), Ok(frame), "{msg:?}");
    }
}

#[test]
fn golden_frames_decode_exactly() {
    for (frame, msg) in golden() {
        assert_eq!(decode(&frame), Ok(msg), "{frame}");
    }
}

#[test]
fn message_accessors() {
    let [(_, sync), (_, cmd), ..] = golden();
    assert_eq!(
        (sync.kind(), sync.node(), sync.counter()),
        (MessageKind::Sync, None, 0x2A)
    );
    assert_eq!(
        (cmd.kind(), cmd.node(), cmd.counter()),
        (MessageKind::MotorCommand, Some(node(2)), 0x11)
    );
}

#[test]
fn clear_faults_flag_is_bit_1() {
    let cmd = MotorCommand {
        iq_a: 0.0,
        enable: false,
        clear_faults: true,
        watchdog_ms: 0,
        counter: 0,
    };
    let f = cmd.encode(node(5)).unwrap();
    assert_eq!(f.id(), 0x205);
    assert_eq!(f.data()[4], CMD_FLAG_CLEAR_FAULTS);
    assert_eq!(decode(&f), Ok(Message::MotorCommand(node(5), cmd)));
}

#[test]
fn unknown_ids_are_typed_errors() {
    for id in [
        0x000, 0x081, 0x100, 0x180, 0x200, 0x280, 0x300, 0x301, 0x581, 0x7FF,
    ] {
        assert_eq!(
            decode(&frame(id, &[0; 8])),
            Err(DecodeError::UnknownId(id)),
            "{id:#x}"
        );
    }
}

#[test]
fn wrong_length_is_reported_before_the_crc() {
    assert_eq!(
        decode(&frame(0x080, &[0x2A, 0x64, 0x00])),
        Err(DecodeError::BadLength {
            id: 0x080,
            expected: 2,
            actual: 3
        })
    );
    assert_eq!(
        decode(&frame(0x181, &[])),
        Err(DecodeError::BadLength {
            id: 0x181,
            expected: 8,
            actual: 0
        })
    );
    assert_eq!(
        decode(&frame(0x101, &[0; 7])),
        Err(DecodeError::BadLength {
            id: 0x101,
            expected: 8,
            actual: 7
        })
    );
}

#[test]
fn any_single_bit_flip_is_caught_by_the_crc() {
    for (good, _) in golden() {
        for byte in 0..good.len() {
            for bit in 0..8 {
                let mut d = *good.raw_data();
                d[byte] ^= 1 << bit;
                let bad = CanFrame::from_array(good.id(), d, good.len()).unwrap();
                assert!(
                    matches!(decode(&bad), Err(DecodeError::BadCrc { id, .. }) if id == good.id()),
                    "{bad} decoded as {:?}",
                    decode(&bad)
                );
            }
        }
    }
}

#[test]
fn a_frame_moved_to_another_node_fails_the_crc() {
    let (good, _) = golden()[2];
    let moved = CanFrame::new(0x183, good.data()).unwrap();
    assert!(matches!(
        decode(&moved),
        Err(DecodeError::BadCrc { id: 0x183, .. })
    ));
}

#[test]
fn undefined_motor_state_is_rejected() {
    let mut d = [0u8; 8];
    d[4] = 3;
    d[7] = crc::frame_crc(0x181, &d[..7]);
    assert_eq!(
        decode(&frame(0x181, &d)),
        Err(DecodeError::BadMotorState { id: 0x181, raw: 3 })
    );
}

#[test]
fn reserved_bits_are_ignored_on_receipt() {
    // Flags byte with reserved bits 2..7 set and reserved byte 5 non-zero still decode.
    let mut d = [0u8; 8];
    d[4] = 0xFD;
    d[5] = 0xAA;
    d[7] = crc::frame_crc(0x201, &d[..7]);
    let Ok(Message::MotorCommand(_, cmd)) = decode(&frame(0x201, &d)) else {
        panic!("not a command")
    };
    assert!(cmd.enable && !cmd.clear_faults);
}

#[test]
fn nan_is_rejected_and_names_the_signal() {
    let n = node(1);
    let cmd = MotorCommand {
        iq_a: f32::NAN,
        enable: true,
        clear_faults: false,
        watchdog_ms: 10,
        counter: 0,
    };
    assert_eq!(cmd.encode(n), Err(EncodeError::NotANumber(Signal::IqCommand)));
    let st = MotorStatus {
        iq_a: 0.0,
        id_a: f32::NAN,
        state: MotorState::Enabled,
        faults: MotorFaults::empty(),
        counter: 0,
    };
    assert_eq!(st.encode(n), Err(EncodeError::NotANumber(Signal::IdMeasured)));
    let h = MotorHealth {
        vbus_v: f32::NAN,
        temperature_c: 20.0,
        counter: 0,
    };
    assert_eq!(h.encode(n), Err(EncodeError::NotANumber(Signal::BusVoltage)));
    let h = MotorHealth {
        vbus_v: 48.0,
        temperature_c: f32::NAN,
        counter: 0,
    };
    assert_eq!(h.encode(n), Err(EncodeError::NotANumber(Signal::Temperature)));
    assert_eq!(
        EncodeError::NotANumber(Signal::IqCommand).to_string(),
        "cannot encode i_q command: value is NaN"
    );
}

#[test]
fn out_of_range_values_saturate() {
    let cmd = MotorCommand {
        iq_a: 1e9,
        enable: true,
        clear_faults: false,
        watchdog_ms: 10,
        counter: 0,
    };
    let Ok(Message::MotorCommand(_, back)) = decode(&cmd.encode(node(1)).unwrap()) else {
        panic!()
    };
    assert_eq!(back.iq_a, 32.767);
    let h = MotorHealth {
        vbus_v: -3.0,
        temperature_c: f32::NEG_INFINITY,
        counter: 0,
    };
    let Ok(Message::MotorHealth(_, back)) = decode(&h.encode(node(1)).unwrap()) else {
        panic!()
    };
    assert_eq!((back.vbus_v, back.temperature_c), (0.0, -3276.8));
}

#[test]
fn health_schedule_staggers_by_node() {
    let n9 = node(9);
    let due: Vec<u8> = (0..=255u8).filter(|&c| health_due(c, n9)).collect();
    assert_eq!(due.len(), 32);
    assert!(due.iter().all(|c| c % 8 == 1));
    assert_ne!(health_slot(node(2)), health_slot(node(3)));
}

#[test]
fn fault_sets_display_their_names() {
    let f = MotorFaults::OVER_VOLTAGE | MotorFaults::DRIVER_FAULT;
    assert_eq!(f.to_string(), "over-voltage | driver fault");
    assert_eq!(format!("{:?}", MotorFaults::empty()), "MotorFaults(empty)");
    assert!(f.contains(MotorFaults::DRIVER_FAULT) && !f.contains(MotorFaults::INTERNAL));
    let mut r = ResolverFaults::LOT;
    assert!(r.intersects(ResolverFaults::ANGLE_INVALID));
    r.remove(ResolverFaults::LOT);
    r.insert(ResolverFaults::VELOCITY_OVERRANGE);
    assert!(!r.intersects(ResolverFaults::ANGLE_INVALID));
    assert_eq!(ResolverFaults::NAMED.len(), 8);
    assert_eq!(ResolverFaults::CLIPPED.bits(), 0x80);
    assert_eq!(ResolverFaults::PARITY.bits(), 0x01);
}

#[test]
fn decode_error_display_names_the_id() {
    let e = DecodeError::BadCrc {
        id: 0x181,
        expected: 0x12,
        actual: 0x34,
    };
    assert_eq!(e.to_string(), "CAN id 0x181: CRC 0x34, expected 0x12");
    assert_eq!(
        DecodeError::UnknownId(0x7FF).to_string(),
        "CAN id 0x7ff is not a joint-board protocol id"
    );
}
