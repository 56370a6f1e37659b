//! A CiA 402 drive's share of a bus cycle, worst case: its two TPDOs, its RPDO and a heartbeat (each drive's
//! heartbeat may fall into the same cycle), at the lengths of the PDO map rtd writes ([`super::wire`]), in
//! rtd-can's worst-case frame bits; a bus of drives only carries CANopen's SYNC (DLC 0) instead of the boards'.
//! EMCY frames are not counted: they come once per fault, not per cycle.

use rtd_can::protocol::frame_bits_worst_case;

use super::settings::Cia402Mode;
use super::wire;

/// Bits of one drive's frames in one cycle (TPDO1, TPDO2, RPDO1, a heartbeat).
#[must_use]
pub const fn drive_bits(mode: Cia402Mode) -> u32 {
    drive_reply_bits() + rpdo_bits(mode)
}

/// Bits of one drive's RPDO1 in `mode`.
#[must_use]
pub const fn rpdo_bits(mode: Cia402Mode) -> u32 {
    frame_bits_worst_case(match mode {
        Cia402Mode::Cst => wire::pdo_len(&wire::RPDO1_MAP_CST),
        Cia402Mode::Csp => wire::pdo_len(&wire::RPDO1_MAP_CSP),
    })
}

/// Bits of what one drive sends in a cycle (the two TPDOs and a heartbeat): the receive window's share.
#[must_use]
pub const fn drive_reply_bits() -> u32 {
    frame_bits_worst_case(wire::pdo_len(&wire::TPDO1_MAP))
        + frame_bits_worst_case(wire::pdo_len(&wire::TPDO2_MAP))
        + frame_bits_worst_case(wire::HEARTBEAT_LEN)
}

/// Bits of CANopen's SYNC (no counter), sent on a bus of drives only.
#[must_use]
pub const fn sync_bits() -> u32 {
    frame_bits_worst_case(wire::SYNC_LEN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drive_takes_390_bits_in_cst_and_410_in_csp() {
        // TPDO1 and TPDO2 6 bytes (115 bits each), heartbeat 1 byte (65), RPDO 4 bytes (95) or 6 (115).
        assert_eq!(drive_reply_bits(), 115 + 115 + 65);
        assert_eq!(drive_bits(Cia402Mode::Cst), 390);
        assert_eq!(drive_bits(Cia402Mode::Csp), 410);
        assert_eq!(sync_bits(), 55);
    }
}
