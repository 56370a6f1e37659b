//! The joint boards' CAN codecs (`rtd_can::protocol`): decoding is total and classifies every frame, a frame
//! that decodes re-encodes to the same bytes (reserved bits cleared, CRC recomputed), and encoding any
//! message gives a frame that decodes to the value rounded and saturated onto the wire grid.
//!
//! Input: a mode byte. Mode even: a frame (id 2 bytes, DLC 1 byte, 8 data bytes; an odd flag byte seals it
//! with the right CRC first, so that most inputs reach the message decoders). Mode odd: a message (kind,
//! node, then its fields from raw bits) to encode.

use rtd_can::CanFrame;
use rtd_can::protocol::{
    self, DecodeError, EncodeError, Message, MessageKind, MotorCommand, MotorFaults, MotorHealth, MotorState,
    MotorStatus, NodeId, ResolverFaults, ResolverSample, Signal, Sync, crc, scaling,
};

use crate::input::Input;

/// The fuzz target `can_frame`.
pub fn can_frame(data: &[u8]) {
    let mut input = Input::new(data);
    if input.u8().is_multiple_of(2) {
        decode_frame(&mut input);
    } else {
        encode_message(&mut input);
    }
}

/// Bits of each kind's payload that the codec writes as zero and ignores on receipt (the counter and the CRC
/// byte are not reserved).
fn reserved_mask(kind: MessageKind) -> [u8; 8] {
    match kind {
        MessageKind::Sync | MessageKind::MotorStatus => [0; 8],
        MessageKind::ResolverSample => [0, 0, 0, 0, 0, 0xFF, 0, 0],
        MessageKind::MotorCommand => [0, 0, 0, 0, 0xFC, 0xFF, 0, 0],
        MessageKind::MotorHealth => [0, 0, 0, 0, 0xFF, 0xFF, 0, 0],
    }
}

/// `frame` with the CRC byte (the last) recomputed.
fn sealed(id: u16, mut bytes: [u8; 8], len: usize) -> CanFrame {
    if let Some(last) = len.checked_sub(1) {
        bytes[last] = crc::frame_crc(id, &bytes[..last]);
    }
    CanFrame::from_array(id, bytes, len).expect("id masked to 11 bits and len <= 8")
}

fn decode_frame(input: &mut Input<'_>) {
    let id = input.u16() & 0x7FF;
    let len = usize::from(input.u8() % 9);
    let seal = input.u8() % 2 == 1;
    let mut bytes = input.bytes::<8>();
    bytes[len..].fill(0);
    let frame = if seal {
        sealed(id, bytes, len)
    } else {
        CanFrame::from_array(id, bytes, len).expect("id masked to 11 bits and len <= 8")
    };
    check_decode(&frame);
}

/// Every frame gets exactly the classification its id, length, CRC and state byte call for; a frame that
/// decodes round-trips.
pub fn check_decode(frame: &CanFrame) {
    let (id, data) = (frame.id(), frame.data());
    let result = protocol::decode(frame);
    let Some((kind, node)) = MessageKind::from_id(id) else {
        assert_eq!(
            result,
            Err(DecodeError::UnknownId(id)),
            "{frame}: an unknown id must be UnknownId"
        );
        return;
    };
    if data.len() != kind.dlc() {
        assert!(
            matches!(result, Err(DecodeError::BadLength { id: i, expected, actual })
                if i == id && usize::from(expected) == kind.dlc() && usize::from(actual) == data.len()),
            "{frame}: wrong DLC must be BadLength, got {result:?}"
        );
        return;
    }
    let (body, crc_byte) = data.split_at(data.len() - 1);
    let want_crc = crc::frame_crc(id, body);
    if crc_byte[0] != want_crc {
        assert_eq!(
            result,
            Err(DecodeError::BadCrc {
                id,
                expected: want_crc,
                actual: crc_byte[0]
            }),
            "{frame}: a CRC mismatch must be BadCrc"
        );
        return;
    }
    if kind == MessageKind::MotorStatus && MotorState::from_raw(data[4]).is_none() {
        assert_eq!(
            result,
            Err(DecodeError::BadMotorState { id, raw: data[4] }),
            "{frame}: an undefined state must be BadMotorState"
        );
        return;
    }
    let msg = match result {
        Ok(msg) => msg,
        Err(e) => panic!("{frame}: a frame with valid id, DLC, CRC and state was refused: {e}"),
    };
    assert_eq!(msg.kind(), kind, "{frame}: kind");
    assert_eq!(msg.node(), node, "{frame}: node");
    assert_eq!(
        msg.counter(),
        data[data.len() - 2],
        "{frame}: counter is the second-to-last byte"
    );
    check_physical(&msg);
    // Decode -> encode: the same bytes with the reserved bits cleared (and so the CRC recomputed).
    let mask = reserved_mask(kind);
    let mut expect = *frame.raw_data();
    for (b, m) in expect.iter_mut().zip(mask) {
        *b &= !m;
    }
    let expect = sealed(id, expect, data.len());
    let again = msg
        .encode()
        .unwrap_or_else(|e| panic!("{frame}: decoded {msg:?} does not re-encode: {e}"));
    assert_eq!(
        again, expect,
        "{frame}: decoded {msg:?} re-encodes to other bytes"
    );
    if mask.iter().zip(frame.raw_data()).all(|(m, b)| m & b == 0) {
        assert_eq!(
            again, *frame,
            "{frame}: a frame without reserved bits must re-encode byte for byte"
        );
    }
    assert_eq!(
        protocol::decode(&again),
        Ok(msg),
        "{frame}: the re-encoded frame decodes to another message"
    );
}

/// Decoded physical values lie in the ranges the protocol documents.
fn check_physical(msg: &Message) {
    let tau = core::f64::consts::TAU;
    match msg {
        Message::ResolverSample(_, s) => {
            assert!(
                (0.0..tau).contains(&s.angle_rad()),
                "{msg:?}: angle outside [0, 2π)"
            );
            let full = tau * scaling::VELOCITY_FULL_SCALE_REV_S;
            assert!(
                s.velocity_rad_s().abs() <= full,
                "{msg:?}: velocity beyond full scale"
            );
        }
        Message::MotorStatus(_, s) => {
            assert!(
                s.iq_a.abs() <= 32.768 && s.id_a.abs() <= 32.768,
                "{msg:?}: current beyond the i16 range"
            );
        }
        Message::MotorCommand(_, c) => {
            assert!(c.iq_a.abs() <= 32.768, "{msg:?}: current beyond the i16 range")
        }
        Message::MotorHealth(_, h) => {
            assert!(
                (0.0..=655.35).contains(&h.vbus_v),
                "{msg:?}: bus voltage outside 0..=655.35 V"
            );
            assert!(
                h.temperature_c.abs() <= 3276.8,
                "{msg:?}: temperature beyond the i16 range"
            );
        }
        Message::Sync(_) => {}
    }
}

/// The value a scaled `f32` signal must decode to: rounded to the grid of `lsb` and saturated at `lo..=hi`
/// raw steps; `None` for NaN.
fn on_grid(v: f32, lsb: f64, lo: f64, hi: f64) -> Option<f64> {
    if v.is_nan() {
        return None;
    }
    Some((f64::from(v) / lsb).round().clamp(lo, hi) * lsb)
}

/// `got` (decoded, f32) equals the grid value `want` to f32 precision.
fn same_value(got: f32, want: f64) -> bool {
    (f64::from(got) - want).abs() <= want.abs() * 1e-6 + 1e-9
}

fn encode_message(input: &mut Input<'_>) {
    let kind = MessageKind::ALL[usize::from(input.u8()) % MessageKind::ALL.len()];
    let node = NodeId::new(input.u8() % 127 + 1).expect("1..=127");
    let counter = input.u8();
    let i16_range = (f64::from(i16::MIN), f64::from(i16::MAX));
    let msg = match kind {
        MessageKind::Sync => Message::Sync(Sync { counter }),
        MessageKind::ResolverSample => Message::ResolverSample(
            node,
            ResolverSample {
                angle_raw: input.u16(),
                velocity_raw: input.u16().cast_signed(),
                faults: ResolverFaults::from_bits(input.u8()),
                counter,
            },
        ),
        MessageKind::MotorCommand => {
            let flags = input.u8();
            Message::MotorCommand(
                node,
                MotorCommand {
                    iq_a: input.f32(),
                    enable: flags & 1 != 0,
                    clear_faults: flags & 2 != 0,
                    watchdog_ms: input.u16(),
                    counter,
                },
            )
        }
        MessageKind::MotorStatus => Message::MotorStatus(
            node,
            MotorStatus {
                iq_a: input.f32(),
                id_a: input.f32(),
                state: MotorState::from_raw(input.u8() % 3).expect("0..=2"),
                faults: MotorFaults::from_bits(input.u8()),
                counter,
            },
        ),
        MessageKind::MotorHealth => Message::MotorHealth(
            node,
            MotorHealth {
                vbus_v: input.f32(),
                temperature_c: input.f32(),
                counter,
            },
        ),
    };
    let encoded = msg.encode();
    // NaN is the only encode error, and it names the first NaN signal.
    let nan_signal = match msg {
        Message::MotorCommand(_, c) if c.iq_a.is_nan() => Some(Signal::IqCommand),
        Message::MotorStatus(_, s) if s.iq_a.is_nan() => Some(Signal::IqMeasured),
        Message::MotorStatus(_, s) if s.id_a.is_nan() => Some(Signal::IdMeasured),
        Message::MotorHealth(_, h) if h.vbus_v.is_nan() => Some(Signal::BusVoltage),
        Message::MotorHealth(_, h) if h.temperature_c.is_nan() => Some(Signal::Temperature),
        _ => None,
    };
    let frame = match (encoded, nan_signal) {
        (Err(EncodeError::NotANumber(s)), Some(want)) => {
            assert_eq!(s, want, "{msg:?}: the encode error names another signal");
            return;
        }
        (Ok(frame), None) => frame,
        (other, want) => panic!("{msg:?}: encode gave {other:?}, expected a NaN error for {want:?}"),
    };
    assert_eq!(frame.len(), kind.dlc(), "{msg:?}: DLC");
    assert_eq!(frame.id(), kind.cob_id(node), "{msg:?}: COB-ID");
    let decoded =
        protocol::decode(&frame).unwrap_or_else(|e| panic!("{msg:?}: own frame {frame} refused: {e}"));
    check_decode(&frame);
    let cur = scaling::CURRENT_A_PER_LSB;
    match (msg, decoded) {
        (Message::MotorCommand(_, a), Message::MotorCommand(_, b)) => {
            let want = on_grid(a.iq_a, cur, i16_range.0, i16_range.1).expect("not NaN");
            assert!(
                same_value(b.iq_a, want),
                "{msg:?}: i_q decodes to {}, expected {want}",
                b.iq_a
            );
            assert_eq!(
                (a.enable, a.clear_faults, a.watchdog_ms),
                (b.enable, b.clear_faults, b.watchdog_ms)
            );
        }
        (Message::MotorStatus(_, a), Message::MotorStatus(_, b)) => {
            for (x, y) in [(a.iq_a, b.iq_a), (a.id_a, b.id_a)] {
                let want = on_grid(x, cur, i16_range.0, i16_range.1).expect("not NaN");
                assert!(
                    same_value(y, want),
                    "{msg:?}: current decodes to {y}, expected {want}"
                );
            }
            assert_eq!((a.state, a.faults), (b.state, b.faults));
        }
        (Message::MotorHealth(_, a), Message::MotorHealth(_, b)) => {
            let v = on_grid(a.vbus_v, scaling::VBUS_V_PER_LSB, 0.0, f64::from(u16::MAX)).expect("not NaN");
            assert!(
                same_value(b.vbus_v, v),
                "{msg:?}: V_bus decodes to {}, expected {v}",
                b.vbus_v
            );
            let t = on_grid(
                a.temperature_c,
                scaling::TEMPERATURE_C_PER_LSB,
                i16_range.0,
                i16_range.1,
            )
            .expect("not NaN");
            assert!(
                same_value(b.temperature_c, t),
                "{msg:?}: temperature {}, expected {t}",
                b.temperature_c
            );
        }
        (a, b) => assert_eq!(a, b, "raw-only messages decode to themselves"),
    }
    assert_eq!(decoded.counter(), counter, "{msg:?}: counter");
}
