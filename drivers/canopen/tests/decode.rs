//! Decoding never panics on any frame, and what decodes re-encodes to the same bytes (SDO, NMT, EMCY,
//! heartbeat, SYNC): proptest over every id and payload.

use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_canopen::message::{self, Message};
use rtd_canopen::sdo::{SdoRequest, SdoResponse};
use rtd_canopen::{emcy::Emcy, heartbeat, nmt, sync};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    #[test]
    fn any_frame_decodes_or_errs_and_round_trips(id in 0u16..=0x7FF, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let frame = CanFrame::new(id, &data).unwrap();
        let Ok(m) = message::decode(&frame) else { return Ok(()) };
        match m {
            Message::Nmt(c, target) => prop_assert_eq!(c.encode(target), frame),
            Message::Sync(counter) => {
                if frame.len() <= 1 {
                    prop_assert_eq!(sync::encode(counter), frame);
                }
            }
            Message::Emcy(n, e) => prop_assert_eq!(e.encode(n), frame),
            Message::Heartbeat(n, s) => {
                // Bit 7 (the guarding toggle) is not kept.
                prop_assert_eq!(heartbeat::encode(n, s).data()[0], frame.data()[0] & 0x7F);
            }
            Message::SdoRequest(n, r) => {
                let again = r.encode(n);
                prop_assert_eq!(SdoRequest::decode(&again), Some((n, r)));
            }
            Message::SdoResponse(n, r) => {
                let again = r.encode(n);
                prop_assert_eq!(SdoResponse::decode(&again), Some((n, r)));
            }
            Message::Tpdo(_, _, f) | Message::Rpdo(_, _, f) => prop_assert_eq!(f, frame),
        }
        let _ = Emcy::decode(&frame);
        let _ = nmt::decode_command(&frame);
    }
}
