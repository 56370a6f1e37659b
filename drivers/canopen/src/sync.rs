//! SYNC (id 0x080): the master's cycle start. Without a counter it has no data (DLC 0); with the
//! synchronous counter overflow value (0x1019) set, one byte counting 1..=overflow.
//!
//! rtd's master sends the plain SYNC (DLC 0). The paper's boards use id 0x080 too, with DLC 2 and a
//! CRC: [`decode`] accepts any length as a SYNC and reports the counter only for DLC 1, so a drive on a
//! bus shared with the paper's boards still sees its cycle (a strict CiA 301 drive may answer such a
//! SYNC with EMCY 0x8240, "unexpected SYNC data length"; see `docs/cia402.md`).

use crate::cob::{SYNC_ID, frame};
use rtd_can::CanFrame;

/// The SYNC frame: DLC 0 without a counter, DLC 1 with one.
#[must_use]
pub fn encode(counter: Option<u8>) -> CanFrame {
    match counter {
        None => frame(SYNC_ID, [0; 8], 0),
        Some(c) => frame(SYNC_ID, [c, 0, 0, 0, 0, 0, 0, 0], 1),
    }
}

/// `Some(counter)` for a SYNC (the counter only when DLC is 1), `None` for another id.
#[must_use]
pub fn decode(frame: &CanFrame) -> Option<Option<u8>> {
    if frame.id() != SYNC_ID {
        return None;
    }
    Some(match frame.data() {
        [c] => Some(*c),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sync_with_and_without_counter() {
        assert_eq!(encode(None).to_string(), "080#");
        assert_eq!(decode(&encode(None)), Some(None));
        assert_eq!(decode(&encode(Some(7))), Some(Some(7)));
        assert_eq!(decode(&CanFrame::new(0x80, &[1, 2]).unwrap()), Some(None));
        assert_eq!(decode(&CanFrame::new(0x81, &[]).unwrap()), None);
    }
}
