//! A CiA 402 drive's share of a bus cycle, worst case: its two TPDOs and its RPDO (rtd-canopen's
//! `cycle_bits_per_drive`, at the lengths of rtd's PDO map) and a heartbeat (each drive's may fall into the same
//! cycle); a bus with drives carries rtd's own heartbeat too ([`master_bits`]), and a bus of drives only CANopen's
//! SYNC (DLC 0) instead of the boards'. EMCY frames are not
//! counted: they come once per fault, not per cycle.

use rtd_can::protocol::frame_bits_worst_case;
use rtd_canopen::cia402::process;
use rtd_canopen::cob::NodeId;
use rtd_canopen::heartbeat;
use rtd_canopen::nmt::NmtState;

use super::settings::Cia402Mode;

fn heartbeat_bits() -> u32 {
    let any = NodeId::new(1).map_or(1, |n| heartbeat::encode(n, NmtState::Operational).len());
    frame_bits_worst_case(any)
}

/// Bits of one drive's frames in one cycle (TPDO1, TPDO2, RPDO1, a heartbeat).
#[must_use]
pub fn drive_bits(mode: Cia402Mode) -> u32 {
    process::cycle_bits_per_drive(mode.canopen()) + heartbeat_bits()
}

/// Bits of rtd's own heartbeat on a bus with drives (`super::master`), counted in every cycle's period (it goes
/// out after the cycle's commands, so not in the receive window).
#[must_use]
pub fn master_bits() -> u32 {
    heartbeat_bits()
}

/// Bits of one drive's RPDO1 in `mode`.
#[must_use]
pub fn rpdo_bits(mode: Cia402Mode) -> u32 {
    let [_, _, rpdo] = process::maps(mode.canopen());
    frame_bits_worst_case(rpdo.len_bytes())
}

/// Bits of CANopen's SYNC (no counter), sent on a bus of drives only.
#[must_use]
pub fn sync_bits() -> u32 {
    process::sync_bits()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drive_takes_400_bits_in_cst_and_420_in_csp() {
        // TPDO1 8 bytes (135 bits), TPDO2 5 bytes (105), heartbeat 1 byte (65), RPDO 4 bytes (95) or 6 (115).
        assert_eq!(drive_bits(Cia402Mode::Cst), 135 + 105 + 65 + 95);
        assert_eq!(drive_bits(Cia402Mode::Csp), 420);
        assert_eq!(
            (rpdo_bits(Cia402Mode::Cst), rpdo_bits(Cia402Mode::Csp)),
            (95, 115)
        );
        assert_eq!(sync_bits(), 55);
        assert_eq!(master_bits(), 65);
    }

    /// The table of docs/cia402.md: `cargo test -p rtd --lib cia402::budget -- --nocapture`.
    #[test]
    fn the_budget_per_joint_at_1_khz_and_500_hz() {
        use rtd_can::protocol::{BITRATE_BPS, bits_to_ns, cycle_bits};
        println!(
            "| mode | bits per drive | us at 1 Mbit/s | drives per bus at 1 kHz | at 500 Hz | beside the wrist's boards at 1 kHz | at 500 Hz |"
        );
        println!("|---|---|---|---|---|---|---|");
        for mode in [Cia402Mode::Cst, Cia402Mode::Csp] {
            let per = drive_bits(mode);
            let fit = |period_ns: u64, base: u32| {
                (0..64u32)
                    .take_while(|n| bits_to_ns(base + n * per, BITRATE_BPS) <= period_ns)
                    .last()
                    .unwrap_or(0)
            };
            println!(
                "| {} | {per} | {} | {} | {} | {} | {} |",
                mode.as_str(),
                bits_to_ns(per, BITRATE_BPS) / 1000,
                fit(1_000_000, sync_bits() + master_bits()),
                fit(2_000_000, sync_bits() + master_bits()),
                fit(1_000_000, cycle_bits(1) + master_bits()),
                fit(2_000_000, cycle_bits(1) + master_bits()),
            );
        }
        assert_eq!(drive_bits(Cia402Mode::Cst), 400);
    }
}
