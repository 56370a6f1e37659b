//! The state of one joint's fault detection that lasts between cycles ([`Detectors`]) and the fixed set of
//! faults one cycle found ([`FaultSet`]). The checks that use them are `super::detect`'s; the decision and the
//! action `super::cycle`'s.

use rtd_time::Nanos;

use super::safety::{Fault, FrameErrorScore, HoldTimer, LimitCrossing, SpeedEnvelope};

/// The faults one cycle detected, in the order found (the first is the record's root cause). Fixed capacity:
/// every check adds at most one, and there are fewer checks than this.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct FaultSet {
    faults: [Option<Fault>; Self::CAPACITY],
    len: usize,
}

impl FaultSet {
    const CAPACITY: usize = 16;

    /// A set of one fault.
    pub(super) fn one(fault: Fault) -> Self {
        let mut set = Self::default();
        set.push(fault);
        set
    }

    pub(super) fn push(&mut self, fault: Fault) {
        if let Some(slot) = self.faults.get_mut(self.len) {
            *slot = Some(fault);
            self.len += 1;
        }
    }

    /// Empties the set for the next step; the slots keep their old faults, unread (only the first `len` are; so
    /// the set has no derived `PartialEq`, which would compare them).
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    pub(super) fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub(super) fn iter(&self) -> impl Iterator<Item = Fault> + '_ {
        self.faults.iter().take(self.len).flatten().copied()
    }
}

/// The detectors that keep state between cycles.
#[derive(Clone, Copy, Debug)]
pub(super) struct Detectors {
    /// How long the current has been saturated.
    pub saturation: HoldTimer,
    /// CRC errors against good frames.
    pub frame_errors: FrameErrorScore,
    /// How long the motor board's reported state has disagreed with the command.
    pub state_mismatch: HoldTimer,
    /// The soft limits' crossing, with its allowance.
    pub limit_crossing: LimitCrossing,
    /// The reference speed the following-error threshold scales with.
    pub speed: SpeedEnvelope,
}

impl Detectors {
    pub(super) fn new(period_s: f64) -> Self {
        Self {
            saturation: HoldTimer::default(),
            frame_errors: FrameErrorScore::default(),
            state_mismatch: HoldTimer::default(),
            limit_crossing: LimitCrossing::default(),
            speed: SpeedEnvelope::new(period_s),
        }
    }

    /// The loop is open (disabled, faulted): the loop checks' history restarts.
    pub(super) fn restart_loop_checks(&mut self, now: Nanos) {
        self.saturation.update(now, false);
        self.limit_crossing.reset();
        self.speed.reset();
    }
}
