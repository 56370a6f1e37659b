//! The codec and `rtd_joint.dbc` agree: message list, every signal's layout, scaling and range, both
//! directions (codec frame decoded by the DBC definition; DBC-encoded frame decoded by the codec),
//! reserved bits, and the pinned golden frames.
mod common;

use common::dbc::{DbcMessage, DbcSignal};
use common::*;
use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_can::protocol::{self, Message, MessageKind, NodeId, scaling};
use std::collections::BTreeMap;

fn node1() -> NodeId {
    NodeId::new(1).unwrap()
}

fn assert_same_signals(
    what: &str,
    dbc: &DbcMessage,
    got: &BTreeMap<String, f64>,
    want: &BTreeMap<String, f64>,
) {
    let got_names: Vec<_> = got.keys().collect();
    let want_names: Vec<_> = want.keys().collect();
    assert_eq!(got_names, want_names, "{what}: signal names of {}", dbc.name);
    for (name, w) in want {
        let g = got[name];
        // Half a percent of one LSB: any layout or scale error (>= 1 LSB) fails; f32 rounding of the
        // codec's physical values (< 2e-6 A at full scale) does not.
        let tol = dbc.signal(name).factor * 5e-3;
        assert!(
            (g - w).abs() <= tol,
            "{what}: {}.{name} = {g}, expected {w}",
            dbc.name
        );
    }
}

#[test]
fn dbc_lists_exactly_the_protocol_messages() {
    let dbc = load_dbc();
    assert_eq!(dbc.nodes, ["Daemon", "ResolverBoard", "MotorBoard"]);
    let mut ids: Vec<u32> = dbc.messages.iter().map(|m| m.id).collect();
    ids.sort_unstable();
    let mut want: Vec<u32> = MessageKind::ALL
        .iter()
        .map(|k| u32::from(k.cob_id(node1())))
        .collect();
    want.sort_unstable();
    assert_eq!(ids, want);
    for kind in MessageKind::ALL {
        let m = dbc.message(u32::from(kind.cob_id(node1())));
        assert_eq!(m.dlc, kind.dlc(), "{}", m.name);
        let sender = match kind {
            MessageKind::Sync | MessageKind::MotorCommand => "Daemon",
            MessageKind::ResolverSample => "ResolverBoard",
            MessageKind::MotorStatus | MessageKind::MotorHealth => "MotorBoard",
        };
        assert_eq!(m.sender, sender, "{}", m.name);
    }
}

#[test]
fn counter_and_crc_are_the_last_two_bytes_of_every_message() {
    let dbc = load_dbc();
    for m in &dbc.messages {
        let counter = m.signal("Counter");
        let crc = m.signal("CRC");
        assert_eq!(
            (counter.start_bit, counter.length),
            ((m.dlc as u32 - 2) * 8, 8),
            "{}",
            m.name
        );
        assert_eq!(
            (crc.start_bit, crc.length),
            ((m.dlc as u32 - 1) * 8, 8),
            "{}",
            m.name
        );
    }
}

#[test]
fn every_signal_is_intel_unscaled_offset_free_and_spans_its_raw_range() {
    let dbc = load_dbc();
    for m in &dbc.messages {
        let mut seen = 0u64;
        for s in &m.signals {
            assert!(s.little_endian, "{}.{}: must be Intel byte order", m.name, s.name);
            assert_eq!(s.offset, 0.0, "{}.{}", m.name, s.name);
            assert!(
                s.start_bit + s.length <= 8 * m.dlc as u32,
                "{}.{} exceeds the DLC",
                m.name,
                s.name
            );
            assert_eq!(
                seen & s.bit_mask(),
                0,
                "{}.{} overlaps another signal",
                m.name,
                s.name
            );
            seen |= s.bit_mask();
            let (lo, hi) = s.raw_range();
            let (lo, hi) = match (m.values.get(&s.name), s.length) {
                // Enumerations span their defined values.
                (Some(table), _) => (*table.keys().next().unwrap(), *table.keys().last().unwrap()),
                _ => (lo, hi),
            };
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
            assert!(
                close(s.min, lo as f64 * s.factor),
                "{}.{} min {} vs raw {lo}",
                m.name,
                s.name,
                s.min
            );
            assert!(
                close(s.max, hi as f64 * s.factor),
                "{}.{} max {} vs raw {hi}",
                m.name,
                s.name,
                s.max
            );
            if !s.receivers.iter().all(|r| dbc.nodes.contains(r)) {
                panic!("{}.{}: unknown receiver in {:?}", m.name, s.name, s.receivers);
            }
        }
    }
}

#[test]
fn scaling_constants_equal_the_dbc_factors() {
    let dbc = load_dbc();
    let f = |id: u16, sig: &str| dbc.message(u32::from(id)).signal(sig).factor;
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    assert!(close(f(0x101, "Angle"), scaling::ANGLE_RAD_PER_LSB));
    assert!(close(f(0x101, "Velocity"), scaling::VELOCITY_RAD_S_PER_LSB));
    assert!(close(f(0x181, "Iq"), scaling::CURRENT_A_PER_LSB));
    assert!(close(f(0x181, "Id"), scaling::CURRENT_A_PER_LSB));
    assert!(close(f(0x201, "IqCommand"), scaling::CURRENT_A_PER_LSB));
    assert!(close(f(0x281, "BusVoltage"), scaling::VBUS_V_PER_LSB));
    assert!(close(f(0x281, "Temperature"), scaling::TEMPERATURE_C_PER_LSB));
}

#[test]
fn motor_state_value_table_matches_the_enum() {
    let dbc = load_dbc();
    let table = &dbc.message(0x181).values["State"];
    let want: BTreeMap<i64, String> = [(0, "Disabled"), (1, "Enabled"), (2, "Fault")]
        .into_iter()
        .map(|(k, v)| (k, v.to_owned()))
        .collect();
    assert_eq!(table, &want);
    for (raw, label) in table {
        let state = protocol::MotorState::from_raw(*raw as u8).unwrap();
        assert_eq!(format!("{state:?}"), *label);
    }
    assert_eq!(protocol::MotorState::from_raw(3), None);
}

#[test]
fn golden_frames_agree_with_codec_and_dbc() {
    let dbc = load_dbc();
    let golden = golden_frames();
    assert_eq!(
        golden.len(),
        MessageKind::ALL.len(),
        "one golden frame per message kind"
    );
    for g in golden {
        let m = dbc.message(dbc_id_for(g.frame.id()));
        assert_eq!(g.frame.len(), m.dlc);
        let msg = protocol::decode(&g.frame).unwrap_or_else(|e| panic!("{}: {e}", g.frame));
        assert_eq!(msg.encode(), Ok(g.frame), "re-encode {}", g.frame);
        assert_same_signals("codec vs golden", m, &codec_signals(&msg, &g.frame), &g.signals);
        assert_same_signals("DBC vs golden", m, &m.decode(g.frame.raw_data()), &g.signals);
        assert_eq!(
            reference_crc(g.frame.id(), &g.frame.data()[..g.frame.len() - 1]),
            *g.frame.data().last().unwrap()
        );
    }
}

/// Encode a frame the way a DBC tool does: every signal from its physical value, CRC computed last.
fn dbc_encode(m: &DbcMessage, id: u16, values: &BTreeMap<String, f64>) -> CanFrame {
    let mut data = [0u8; 8];
    for s in m.signals.iter().filter(|s| s.name != "CRC") {
        s.insert_raw(&mut data, s.to_raw(values[&s.name]));
    }
    let crc = reference_crc(id, &data[..m.dlc - 1]);
    m.signal("CRC").insert_raw(&mut data, i64::from(crc));
    CanFrame::from_array(id, data, m.dlc).unwrap()
}

/// A random raw value for a DBC signal, within its range (enumerations: their defined values).
fn raw_for(m: &DbcMessage, s: &DbcSignal, seed: u64) -> i64 {
    let (lo, hi) = match m.values.get(&s.name) {
        Some(t) => (*t.keys().next().unwrap(), *t.keys().last().unwrap()),
        None => s.raw_range(),
    };
    let span = (hi - lo + 1) as u64;
    lo + (seed % span) as i64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Codec -> DBC: the DBC's reading of a codec frame is what the codec meant, and the codec leaves
    /// every bit no DBC signal covers at zero.
    #[test]
    fn codec_frames_read_back_through_the_dbc(msg in message()) {
        let dbc = load_dbc();
        let frame = msg.encode().unwrap();
        let m = dbc.message(dbc_id_for(frame.id()));
        prop_assert_eq!(frame.len(), m.dlc);
        let word = u64::from_le_bytes(*frame.raw_data());
        prop_assert_eq!(word & !m.covered_bits(), 0, "reserved bits set in {}", frame);
        assert_same_signals("codec -> DBC", m, &m.decode(frame.raw_data()), &codec_signals(&msg, &frame));
    }

    /// DBC -> codec: a frame built from the DBC definition (random raw value for every signal) decodes
    /// in the codec to the same physical values, and the codec re-encodes it byte for byte.
    #[test]
    fn dbc_frames_read_back_through_the_codec(
        kind_idx in 0usize..5, node in 1u8..=127, seeds in proptest::collection::vec(any::<u64>(), 16)
    ) {
        let dbc = load_dbc();
        let kind = MessageKind::ALL[kind_idx];
        let id = kind.cob_id(NodeId::new(node).unwrap());
        let m = dbc.message(dbc_id_for(id));
        let values: BTreeMap<String, f64> = m.signals.iter().zip(&seeds)
            .map(|(s, seed)| (s.name.clone(), raw_for(m, s, *seed) as f64 * s.factor + s.offset))
            .collect();
        let frame = dbc_encode(m, id, &values);
        let msg = protocol::decode(&frame).map_err(|e| TestCaseError::fail(format!("{frame}: {e}")))?;
        prop_assert_eq!(msg.kind(), kind);
        let mut want = values.clone();
        want.insert("CRC".into(), f64::from(*frame.data().last().unwrap()));
        assert_same_signals("DBC -> codec", m, &codec_signals(&msg, &frame), &want);
        prop_assert_eq!(msg.encode(), Ok(frame));
    }

    /// Saturation happens exactly at the DBC's min/max.
    #[test]
    fn codec_saturates_at_the_dbc_range(big in 1e5f32..1e30, negative in any::<bool>()) {
        let dbc = load_dbc();
        let x = if negative { -big } else { big };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        let cmd = protocol::MotorCommand { iq_a: x, enable: true, clear_faults: false, watchdog_ms: 1, counter: 0 };
        let f = cmd.encode(node1()).unwrap();
        let s = dbc.message(0x201).signal("IqCommand");
        let want = if negative { s.min } else { s.max };
        prop_assert!(close(s.decode(f.raw_data()), want), "{} saturates at {}", s.name, want);
        let h = protocol::MotorHealth { vbus_v: x, temperature_c: x, counter: 0 };
        let f = h.encode(node1()).unwrap();
        let m = dbc.message(0x281);
        let (v, t) = (m.signal("BusVoltage"), m.signal("Temperature"));
        let want = if negative { v.min } else { v.max };
        prop_assert!(close(v.decode(f.raw_data()), want), "{} saturates at {}", v.name, want);
        let want = if negative { t.min } else { t.max };
        prop_assert!(close(t.decode(f.raw_data()), want), "{} saturates at {}", t.name, want);
    }
}

#[test]
fn codec_message_kinds_cover_the_dbc_once_each() {
    // Guard against a DBC message the codec cannot produce: decode a codec frame of each kind at
    // node 1 and check it maps to a distinct DBC message.
    let dbc = load_dbc();
    let mut names: Vec<&str> = MessageKind::ALL
        .iter()
        .map(|k| dbc.message(dbc_id_for(k.cob_id(node1()))).name.as_str())
        .collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), dbc.messages.len());
    let _ = Message::Sync(protocol::Sync { counter: 0 });
}
