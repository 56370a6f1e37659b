//! Property tests of the codec: round trips, saturation, NaN, and total decoding of arbitrary frames.
mod common;

use common::*;
use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_can::protocol::{
    self, DecodeError, EncodeError, Message, MessageKind, MotorCommand, MotorHealth, MotorStatus, NodeId,
    scaling,
};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(5000))]

    /// Every message whose values lie on the wire grid survives encode -> decode exactly.
    #[test]
    fn encode_then_decode_is_identity(msg in message()) {
        let frame = msg.encode().unwrap();
        prop_assert_eq!(protocol::decode(&frame), Ok(msg));
    }

    /// Decoding never panics, whatever the frame; unknown ids and wrong lengths get their own errors.
    #[test]
    fn decode_is_total(id in 0u16..=0x7FF, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let frame = CanFrame::new(id, &data).unwrap();
        match (protocol::decode(&frame), MessageKind::from_id(id)) {
            (Err(DecodeError::UnknownId(e)), None) => prop_assert_eq!(e, id),
            (Err(DecodeError::BadLength { expected, actual, .. }), Some((kind, _))) => {
                prop_assert_eq!(usize::from(expected), kind.dlc());
                prop_assert_eq!(usize::from(actual), data.len());
                prop_assert_ne!(data.len(), kind.dlc());
            }
            (Err(DecodeError::BadCrc { expected, actual, .. }), Some(_)) => prop_assert_ne!(expected, actual),
            (Err(DecodeError::BadMotorState { raw, .. }), Some((MessageKind::MotorStatus, _))) => {
                prop_assert!(raw > 2)
            }
            (Ok(msg), Some((kind, _))) => {
                prop_assert_eq!(msg.kind(), kind);
                prop_assert_eq!(reference_crc(id, &data[..data.len() - 1]), data[data.len() - 1]);
            }
            (other, k) => prop_assert!(false, "{frame}: {other:?} for {k:?}"),
        }
    }

    /// Any frame with a valid id, length and CRC (reserved bits clear) decodes and re-encodes to itself.
    #[test]
    fn valid_frames_reencode_byte_for_byte(msg in message(), noise in any::<[u8; 8]>()) {
        // Take a valid frame's id and DLC, fill the body with noise but keep the codec's reserved
        // bits (those it writes as zero for every message of the kind) clear, fix up the CRC.
        let base = msg.encode().unwrap();
        let len = base.len();
        let reserved: [u8; 8] = match msg.kind() {
            MessageKind::Sync => [0; 8],
            MessageKind::ResolverSample => [0, 0, 0, 0, 0, 0xFF, 0, 0],
            MessageKind::MotorStatus => [0; 8],
            MessageKind::MotorCommand => [0, 0, 0, 0, 0xFC, 0xFF, 0, 0],
            MessageKind::MotorHealth => [0, 0, 0, 0, 0xFF, 0xFF, 0, 0],
        };
        let mut d = [0u8; 8];
        for i in 0..len - 1 {
            d[i] = noise[i] & !reserved[i];
        }
        if msg.kind() == MessageKind::MotorStatus {
            d[4] %= 3; // a defined state
        }
        d[len - 1] = reference_crc(base.id(), &d[..len - 1]);
        let frame = CanFrame::from_array(base.id(), d, len).unwrap();
        let decoded = protocol::decode(&frame).unwrap();
        prop_assert_eq!(decoded.encode(), Ok(frame));
    }

    /// Arbitrary finite currents encode to the nearest wire value, saturating at ±32.767/32.768 A.
    #[test]
    fn currents_round_to_nearest_and_saturate(x in any::<f32>().prop_filter("not NaN", |x| !x.is_nan())) {
        let n = NodeId::new(1).unwrap();
        let cmd = MotorCommand { iq_a: x, enable: true, clear_faults: false, watchdog_ms: 5, counter: 1 };
        let Ok(Message::MotorCommand(_, back)) = protocol::decode(&cmd.encode(n).unwrap()) else {
            return Err(TestCaseError::fail("not a command"));
        };
        let lsb = scaling::CURRENT_A_PER_LSB;
        let clamped = f64::from(x).clamp(-32_768.0 * lsb, 32_767.0 * lsb);
        prop_assert!((f64::from(back.iq_a) - clamped).abs() <= lsb / 2.0 + 1e-6, "{x} -> {}", back.iq_a);
    }

    /// Voltage and temperature too, including infinities.
    #[test]
    fn health_rounds_and_saturates(v in any::<f32>().prop_filter("not NaN", |x| !x.is_nan()),
                                   t in any::<f32>().prop_filter("not NaN", |x| !x.is_nan())) {
        let n = NodeId::new(3).unwrap();
        let h = MotorHealth { vbus_v: v, temperature_c: t, counter: 9 };
        let Ok(Message::MotorHealth(_, back)) = protocol::decode(&h.encode(n).unwrap()) else {
            return Err(TestCaseError::fail("not health"));
        };
        let (vl, tl) = (scaling::VBUS_V_PER_LSB, scaling::TEMPERATURE_C_PER_LSB);
        let vc = f64::from(v).clamp(0.0, 65_535.0 * vl);
        let tc = f64::from(t).clamp(-32_768.0 * tl, 32_767.0 * tl);
        prop_assert!((f64::from(back.vbus_v) - vc).abs() <= vl / 2.0 + 1e-4);
        prop_assert!((f64::from(back.temperature_c) - tc).abs() <= tl / 2.0 + 1e-3);
    }

    /// Angles of any size wrap to the nearest count of one turn.
    #[test]
    fn angle_conversion_wraps_to_nearest_count(rad in -1e6f64..1e6) {
        let raw = scaling::angle_rad_to_raw(rad).unwrap();
        let back = scaling::angle_raw_to_rad(raw);
        let tau = core::f64::consts::TAU;
        let diff = (rad - back).rem_euclid(tau);
        let err = diff.min(tau - diff);
        prop_assert!(err <= scaling::ANGLE_RAD_PER_LSB / 2.0 + 1e-9, "{rad} -> {raw} ({back}), err {err}");
    }
}

#[test]
fn nan_anywhere_is_an_encode_error() {
    let n = NodeId::new(1).unwrap();
    let st = MotorStatus {
        iq_a: f32::NAN,
        id_a: 0.0,
        state: protocol::MotorState::Enabled,
        faults: protocol::MotorFaults::empty(),
        counter: 0,
    };
    assert_eq!(
        st.encode(n),
        Err(EncodeError::NotANumber(protocol::Signal::IqMeasured))
    );
    assert_eq!(
        Message::MotorStatus(n, st).encode(),
        Err(EncodeError::NotANumber(protocol::Signal::IqMeasured))
    );
    assert_eq!(scaling::velocity_rad_s_to_raw(f64::NAN), None);
}
