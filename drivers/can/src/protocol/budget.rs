//! The bus bit budget: how long frames and whole control cycles occupy the bus, worst case.
//!
//! Used by the daemon's configuration check ("does the period fit the bus?"), which asks this module and only
//! this module how many bits a cycle takes. Classic CAN 2.0A frame,
//! standard id, DLC `n`: 1 SOF + 11 id + RTR + IDE + r0 + 4 DLC + 8n data + 15 CRC = 34 + 8n bits are
//! subject to bit stuffing, which adds at most `floor((34 + 8n - 1) / 4)` bits (a stuff bit after every
//! 4 equal bits once the first 5 are equal: Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
//! schedulability analysis: refuted, revisited and revised", RTS 2007, eq. 4). Then CRC delimiter, ACK slot +
//! delimiter, 7 EOF and 3 intermission bits (13) are not stuffed. 8 bytes: 135 bits = 135 µs at 1 Mbit/s.
//!
//! What this module does not do: it knows nothing of other traffic on the bus, and it does not decide
//! how much load is acceptable; that margin is configuration.

use super::{FRAME_LEN, HEALTH_EVERY_SYNCS, NodeId, SYNC_LEN, health_slot};

/// The protocol's nominal bit rate, bit/s (classic CAN, 1 Mbit/s).
pub const BITRATE_BPS: u32 = 1_000_000;

/// Worst-case bits on the bus for one standard-id data frame with `len` data bytes (clamped to 8),
/// including worst-case stuffing and the 3-bit intermission: `55 + 10·len` for len 0..=8.
#[must_use]
pub const fn frame_bits_worst_case(len: usize) -> u32 {
    let len = if len > 8 { 8 } else { len };
    // len <= 8, lossless.
    #[allow(clippy::cast_possible_truncation)]
    let data_bits = 8 * len as u32;
    let stuffed_region = 34 + data_bits;
    stuffed_region + (stuffed_region - 1) / 4 + 13
}

/// Worst-case bits one control cycle puts on one bus with `n_joints` joints: one SYNC, and per joint a
/// motor command, a motor status and a resolver sample, plus the health frames of that cycle,
/// `ceil(n_joints / HEALTH_EVERY_SYNCS)`.
///
/// The health count is exact when the motor boards on the bus have pairwise different
/// [`super::health_slot`]s (a configuration can ensure it for up to [`HEALTH_EVERY_SYNCS`] joints, and
/// spread larger counts evenly); otherwise use [`peak_cycle_bits`].
#[must_use]
pub const fn cycle_bits(n_joints: usize) -> u32 {
    let health_frames = n_joints.div_ceil(HEALTH_EVERY_SYNCS as usize);
    cycle_bits_with_health(n_joints, health_frames)
}

/// Like [`cycle_bits`] but with every joint's health frame in the same cycle: the bound whatever the
/// node ids are.
#[must_use]
pub const fn peak_cycle_bits(n_joints: usize) -> u32 {
    cycle_bits_with_health(n_joints, n_joints)
}

const fn cycle_bits_with_health(n_joints: usize, health_frames: usize) -> u32 {
    let frame = frame_bits_worst_case(FRAME_LEN) as u64;
    let total = frame_bits_worst_case(SYNC_LEN) as u64 + (3 * n_joints as u64 + health_frames as u64) * frame;
    if total > u32::MAX as u64 {
        u32::MAX
    } else {
        total as u32
    }
}

/// Worst-case bits of one cycle on a bus with `n_joints` joints whose motor boards have the ids `motor_nodes`:
/// [`cycle_bits`] assumes the health frames spread evenly over the [`HEALTH_EVERY_SYNCS`] health slots; this
/// adds one frame for every motor board beyond that spread that shares the fullest slot.
#[must_use]
pub fn cycle_bits_for_nodes(n_joints: usize, motor_nodes: impl IntoIterator<Item = NodeId>) -> u32 {
    let mut per_slot = [0u32; HEALTH_EVERY_SYNCS as usize];
    for node in motor_nodes {
        if let Some(n) = per_slot.get_mut(usize::from(health_slot(node))) {
            *n += 1;
        }
    }
    let fullest = per_slot.iter().copied().max().unwrap_or(0);
    let spread = u32::try_from(n_joints.div_ceil(usize::from(HEALTH_EVERY_SYNCS))).unwrap_or(u32::MAX);
    let extra = fullest
        .saturating_sub(spread)
        .saturating_mul(frame_bits_worst_case(FRAME_LEN));
    cycle_bits(n_joints).saturating_add(extra)
}

/// The part of a cycle's `cycle_bits` (from [`cycle_bits_for_nodes`]) that are not the `n_joints` motor
/// commands: SYNC and the boards' replies, which must arrive within the receive window.
#[must_use]
pub fn reply_bits(cycle_bits: u32, n_joints: usize) -> u32 {
    let command_bits = u32::try_from(n_joints)
        .unwrap_or(u32::MAX)
        .saturating_mul(frame_bits_worst_case(FRAME_LEN));
    cycle_bits.saturating_sub(command_bits)
}

/// How long `bits` occupy a bus running at `bitrate_bps`, ns (rounded up; 0 bit/s gives `u64::MAX`).
#[must_use]
pub const fn bits_to_ns(bits: u32, bitrate_bps: u32) -> u64 {
    if bitrate_bps == 0 {
        return u64::MAX;
    }
    (bits as u64 * 1_000_000_000).div_ceil(bitrate_bps as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_bits_match_the_davis_bound() {
        // Davis et al.: C = (55 + 10 s) tau_bit for 11-bit ids.
        for len in 0..=8 {
            assert_eq!(frame_bits_worst_case(len), 55 + 10 * len as u32, "len {len}");
        }
        assert_eq!(frame_bits_worst_case(9), 135);
    }

    #[test]
    fn cycle_bits_for_a_few_joint_counts() {
        // SYNC (DLC 2) = 75 bits; each joint 3 x 135; health: ceil(n/8) x 135.
        assert_eq!(cycle_bits(0), 75);
        assert_eq!(cycle_bits(1), 75 + 405 + 135);
        assert_eq!(cycle_bits(2), 75 + 810 + 135);
        assert_eq!(cycle_bits(8), 75 + 8 * 405 + 135);
        assert_eq!(cycle_bits(9), 75 + 9 * 405 + 270);
        assert_eq!(peak_cycle_bits(2), 75 + 2 * 540);
        // At 1 Mbit/s one joint takes 615 us of a 1 ms period; two joints (1020 us) do not fit 1 kHz.
        assert_eq!(bits_to_ns(cycle_bits(1), BITRATE_BPS), 615_000);
        assert_eq!(bits_to_ns(cycle_bits(2), BITRATE_BPS), 1_020_000);
        assert_eq!(bits_to_ns(peak_cycle_bits(2), BITRATE_BPS), 1_155_000);
        // At 500 Hz (2 ms) four staggered joints fit (1830 us), five do not (2235 us).
        assert_eq!(bits_to_ns(cycle_bits(4), BITRATE_BPS), 1_830_000);
        assert_eq!(bits_to_ns(cycle_bits(5), BITRATE_BPS), 2_235_000);
    }

    #[test]
    fn boards_sharing_a_health_slot_add_a_frame_each() {
        let node = |n| NodeId::new(n).unwrap();
        // Two joints, motor boards in different slots (2, 4): the even spread, one health frame.
        assert_eq!(cycle_bits_for_nodes(2, [node(2), node(4)]), cycle_bits(2));
        // Both in slot 2 (2 and 10): both health frames in one cycle.
        assert_eq!(cycle_bits_for_nodes(2, [node(2), node(10)]), cycle_bits(2) + 135);
        assert_eq!(cycle_bits_for_nodes(2, [node(2), node(10)]), peak_cycle_bits(2));
        assert_eq!(reply_bits(cycle_bits(1), 1), cycle_bits(1) - 135);
    }

    #[test]
    fn bits_to_ns_rounds_up() {
        assert_eq!(bits_to_ns(135, BITRATE_BPS), 135_000);
        assert_eq!(bits_to_ns(1, 3), 333_333_334);
        assert_eq!(bits_to_ns(1, 0), u64::MAX);
    }
}
