//! The resolver decoder board's message: one AD2S1210 sample per SYNC.
//!
//! The board latches the AD2S1210 position and velocity registers on SYNC reception (SAMPLE pulse), reads
//! the fault register, and answers with [`ResolverSample`]. Angle and velocity are on the **motor shaft**;
//! the gear ratio to the joint side is the daemon's business.

use super::bits::bit_set;
use super::scaling::{angle_raw_to_rad, velocity_raw_to_rad_s};
use super::{FRAME_LEN, MessageKind, NodeId, seal};
use crate::frame::CanFrame;

bit_set! {
    /// The AD2S1210 fault register (address 0xFF), bit for bit as the datasheet defines it
    /// (AD2S1210 data sheet, "Fault Register" table, D7..D0; the Linux IIO `ad2s1210` driver uses the
    /// same assignment). The bits latch in the converter until
    /// the board clears them (it reads and clears once per sample, so a set bit means "seen since the
    /// last sample").
    pub struct ResolverFaults;
    /// D0: configuration parity error.
    PARITY = 0, "configuration parity";
    /// D1: phase error exceeds the phase lock range.
    PHASE_LOCK = 1, "phase lock";
    /// D2: velocity exceeds the maximum tracking rate.
    VELOCITY_OVERRANGE = 2, "velocity over-range";
    /// D3: tracking error exceeds the LOT (loss of tracking) threshold.
    LOT = 3, "loss of tracking";
    /// D4: sine/cosine inputs exceed the DOS (degradation of signal) mismatch threshold.
    DOS_MISMATCH = 4, "DOS mismatch";
    /// D5: sine/cosine inputs exceed the DOS over-range threshold.
    DOS_OVERRANGE = 5, "DOS over-range";
    /// D6: sine/cosine inputs below the LOS (loss of signal) threshold.
    LOS = 6, "loss of signal";
    /// D7: sine/cosine inputs clipped.
    CLIPPED = 7, "sin/cos clipped";
}

impl ResolverFaults {
    /// Faults after which the angle must not be trusted (everything but a velocity over-range, which
    /// only invalidates the velocity word, and a parity error, which concerns the configuration).
    pub const ANGLE_INVALID: ResolverFaults = ResolverFaults::from_bits(
        ResolverFaults::CLIPPED.bits()
            | ResolverFaults::LOS.bits()
            | ResolverFaults::DOS_OVERRANGE.bits()
            | ResolverFaults::DOS_MISMATCH.bits()
            | ResolverFaults::LOT.bits()
            | ResolverFaults::PHASE_LOCK.bits(),
    );
}

/// One sample of the resolver board, taken at the SYNC it answers.
///
/// Wire layout (DLC 8, little-endian): bytes 0-1 angle (u16, one motor turn = 65536), bytes 2-3
/// velocity (i16, full scale ±125 rev/s), byte 4 AD2S1210 fault register, byte 5 reserved 0,
/// byte 6 counter, byte 7 CRC-8.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct ResolverSample {
    /// Motor-shaft angle, counts, 0..=65535 = [0, 2π) rad (see [`Self::angle_rad`]).
    pub angle_raw: u16,
    /// Motor-shaft velocity, two's complement fraction of ±125 rev/s (see [`Self::velocity_rad_s`]).
    pub velocity_raw: i16,
    /// AD2S1210 fault register.
    pub faults: ResolverFaults,
    /// Rolling counter, incremented by one (wrapping) per sample.
    pub counter: u8,
}

impl ResolverSample {
    /// The frame resolver board `node` sends. Infallible: every field is already raw.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let [a0, a1] = self.angle_raw.to_le_bytes();
        let [v0, v1] = self.velocity_raw.to_le_bytes();
        let data = [a0, a1, v0, v1, self.faults.bits(), 0, self.counter, 0];
        seal(MessageKind::ResolverSample.cob_id(node), data, FRAME_LEN)
    }

    /// Motor-shaft angle, rad, in [0, 2π).
    #[must_use]
    pub fn angle_rad(&self) -> f64 {
        angle_raw_to_rad(self.angle_raw)
    }

    /// Motor-shaft velocity, rad/s, ±785.4.
    #[must_use]
    pub fn velocity_rad_s(&self) -> f64 {
        velocity_raw_to_rad_s(self.velocity_raw)
    }

    pub(crate) fn decode_body(d: &[u8; 8]) -> ResolverSample {
        let [a0, a1, v0, v1, faults, _, counter, _] = *d;
        ResolverSample {
            angle_raw: u16::from_le_bytes([a0, a1]),
            velocity_raw: i16::from_le_bytes([v0, v1]),
            faults: ResolverFaults::from_bits(faults),
            counter,
        }
    }
}
