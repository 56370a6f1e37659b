//! The per-cycle payload of [`crate::service::STATE`]: every joint of one cycle in one sample.
//!
//! One sample per cycle (rather than one per joint) so that a subscriber always sees all joints of the
//! same cycle together, a gap in `seq` is a lost cycle, and the publisher does one loan per cycle
//! whatever the joint count. The cost is a fixed 5.6 KiB payload (`MAX_JOINTS` slots) even for one
//! joint; a memcpy of that size is far below a microsecond and it happens in the daemon's non-RT
//! publisher thread.

use iceoryx2::prelude::ZeroCopySend;

use crate::{JointState, MAX_JOINTS};

/// All joints of one control cycle plus that cycle's timing.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.StateSample.v1")]
#[repr(C)]
pub struct StateSample {
    /// Control cycle counter, +1 per executed cycle; a gap seen by a subscriber is a lost sample.
    pub seq: u64,
    /// Time the cycle started (the wake-up), ns on CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// How late the RT thread woke after its deadline this cycle, ns.
    pub lateness_ns: u64,
    /// Time from wake-up to the end of this cycle's work, ns.
    pub busy_ns: u64,
    /// Overruns since start (cycles that missed their period; whole periods are skipped).
    pub overruns: u64,
    /// Number of valid entries at the front of `joints`, `0..=MAX_JOINTS`.
    pub joint_count: u16,
    _reserved: [u8; 6],
    /// Joint states; only `joints[..joint_count]` are meaningful, the rest are [`JointState::ZERO`].
    pub joints: [JointState; MAX_JOINTS],
}

const _: () = assert!(core::mem::size_of::<StateSample>() == 48 + 88 * MAX_JOINTS);
const _: () = assert!(core::mem::align_of::<StateSample>() == 8);

impl StateSample {
    /// Seq 0, no joints.
    pub const ZERO: Self = Self {
        seq: 0,
        t_ns: 0,
        lateness_ns: 0,
        busy_ns: 0,
        overruns: 0,
        joint_count: 0,
        _reserved: [0; 6],
        joints: [JointState::ZERO; MAX_JOINTS],
    };

    /// The valid joints, `joints[..joint_count]`; a `joint_count` above `MAX_JOINTS` (corrupt writer)
    /// is clamped to `MAX_JOINTS`.
    pub fn joints(&self) -> &[JointState] {
        let n = usize::from(self.joint_count).min(MAX_JOINTS);
        self.joints.get(..n).unwrap_or(&[])
    }

    /// The valid joints, mutable (see [`StateSample::joints`]).
    pub fn joints_mut(&mut self) -> &mut [JointState] {
        let n = usize::from(self.joint_count).min(MAX_JOINTS);
        self.joints.get_mut(..n).unwrap_or(&mut [])
    }

    /// One valid joint by index, `None` past `joint_count`.
    pub fn joint(&self, index: usize) -> Option<&JointState> {
        self.joints().get(index)
    }
}

impl Default for StateSample {
    fn default() -> Self {
        Self::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_is_clamped_to_count_and_capacity() {
        let mut s = StateSample::ZERO;
        assert!(s.joints().is_empty());
        s.joint_count = 3;
        s.joints_mut()[2].position_rad = 1.5;
        assert_eq!(s.joints().len(), 3);
        assert_eq!(s.joint(2).map(|j| j.position_rad), Some(1.5));
        assert!(s.joint(3).is_none());
        s.joint_count = u16::MAX;
        assert_eq!(s.joints().len(), MAX_JOINTS);
    }
}
