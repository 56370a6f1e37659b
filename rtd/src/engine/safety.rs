//! Typed faults of one joint, the latch that holds them, and the reaction policy.
//!
//! Detection (the engine notices a condition and produces a [`Fault`] with its values) is
//! separated from policy ([`FaultPolicy::decide`] says what to do about it) and from the latch ([`FaultLatch`]
//! keeps every fault until an explicit clear). The IPC representation is `rtd_ipc_types::FaultBits`; a
//! [`Fault`] maps to exactly one bit. Everything here is `Copy` and allocation-free: it runs in the RT cycle.

use rtd_ipc_types::FaultBits;
use rtd_time::Nanos;

use super::timing::OverrunWindow;

/// Which value turned out NaN or infinite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NonFiniteSource {
    /// A decoded resolver velocity or motor-board current.
    Measurement,
    /// The position/velocity setpoint (a streamed or commanded value slipped through, or the profile).
    Setpoint,
    /// The feedback controller's or the feedforward's output.
    ControllerOutput,
}

/// One detected fault, with the values that tripped it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// No resolver sample for longer than the feedback timeout.
    ResolverFeedbackLost {
        /// Time since the last sample (or since start), ns.
        silent_ns: u64,
    },
    /// No motor-board status for longer than the feedback timeout.
    MotorStatusLost {
        /// Time since the last status frame (or since start), ns.
        silent_ns: u64,
    },
    /// A CiA 402 drive's TPDO (1: statusword, position, torque; 2: velocity) not received for longer than the
    /// feedback timeout.
    DriveFeedbackLost {
        /// Which TPDO, 1 or 2.
        tpdo: u8,
        /// Time since it last arrived (or since start), ns.
        silent_ns: u64,
    },
    /// The resolver board reported an AD2S1210 fault-register bit that invalidates the angle (or a
    /// configuration parity error).
    ResolverBoard {
        /// The fault register bits as received.
        register: u8,
    },
    /// The motor board reported fault bits or its fault state.
    MotorBoard {
        /// The board's fault bits as received (0 if only the state said fault).
        bits: u8,
    },
    /// |setpoint − position| above the speed-scaled threshold.
    FollowingError {
        /// Following error, rad.
        error_rad: f64,
        /// Threshold at that moment, rad.
        threshold_rad: f64,
    },
    /// The measured position crossed a soft limit by more than the allowed overshoot.
    PositionLimit {
        /// Measured position, rad.
        position_rad: f64,
        /// The limit that was crossed, rad.
        limit_rad: f64,
    },
    /// The current command sat at the limit for longer than the saturation timeout.
    CurrentSaturation {
        /// How long it has been saturated, ns.
        saturated_ns: u64,
    },
    /// NaN or infinity.
    NonFinite {
        /// Where it appeared.
        source: NonFiniteSource,
    },
    /// The joint's bus went bus-off.
    BusOff,
    /// The joint's bus controller went error-passive.
    ErrorPassive,
    /// The joint's command frame could not be queued on its bus.
    TxFailed,
    /// The joint's frames fail their CRC too often: the [`FrameErrorScore`] reached its limit.
    FrameErrors {
        /// The score when it tripped.
        score: u16,
    },
    /// The motor board reports its command watchdog expired (the daemon's commands stopped reaching it).
    Watchdog,
    /// Another master's SYNC, or its command to this joint's motor board, was seen on the joint's bus.
    ForeignMaster {
        /// The identifier of the last such frame (0x080 for SYNC, 0x200 + node for a command).
        id: u16,
    },
    /// The motor board's reported state did not follow the commanded enable/disable for longer than the
    /// feedback timeout.
    MotorStateMismatch {
        /// What the daemon commanded: true = enabled.
        commanded_enable: bool,
        /// The state the board reports, raw `MotorState` value (0 disabled, 1 enabled).
        reported_state: u8,
        /// How long the mismatch has lasted, ns.
        for_ns: u64,
    },
    /// A CiA 402 drive's heartbeat was not seen for longer than its consumer timeout.
    DriveHeartbeatLost {
        /// Time since the last heartbeat (or since start), ns.
        silent_ns: u64,
    },
    /// A CiA 402 drive sent an EMCY message.
    DriveEmcy {
        /// The emergency error code (CiA 301/402, e.g. 0x2310 over-current).
        code: u16,
        /// The error register (0x1001).
        register: u8,
    },
    /// A CiA 402 drive reports fault, or is not in "operation enabled" while the joint is enabled (it dropped
    /// out, or did not get there within the feedback timeout).
    DriveState {
        /// The drive's statusword (0x6041).
        statusword: u16,
    },
    /// A CiA 402 drive's TPDO missed the receive window in consecutive cycles.
    PdoMissing {
        /// The TPDO (1 or 2) missing last.
        tpdo: u8,
        /// Consecutive cycles it has been missing.
        cycles: u8,
    },
    /// The control loop overran more often than its budget allows within the window.
    Timing {
        /// Overruns within the window.
        overruns: u32,
        /// The worst of them: how long after its due time the overrunning cycle finished, ns.
        worst_late_ns: u64,
        /// Their lateness summed: how long the loop stood still within the window, ns.
        stalled_ns: u64,
    },
}

impl Fault {
    /// The timing fault of an overrun window over its budget.
    #[must_use]
    pub fn timing(window: OverrunWindow) -> Self {
        Self::Timing {
            overruns: window.overruns,
            worst_late_ns: window.worst_late_ns,
            stalled_ns: window.stalled_ns,
        }
    }

    /// The IPC fault bit this fault sets.
    #[must_use]
    pub fn bit(&self) -> FaultBits {
        match self {
            Self::ResolverFeedbackLost { .. } => FaultBits::RESOLVER_FEEDBACK_LOST,
            Self::MotorStatusLost { .. } => FaultBits::MOTOR_STATUS_LOST,
            Self::DriveFeedbackLost { .. } => FaultBits::DRIVE_FEEDBACK_LOST,
            Self::ResolverBoard { .. } => FaultBits::RESOLVER_BOARD_FAULT,
            Self::MotorBoard { .. } => FaultBits::MOTOR_BOARD_FAULT,
            Self::FollowingError { .. } => FaultBits::FOLLOWING_ERROR,
            Self::PositionLimit { .. } => FaultBits::POSITION_LIMIT,
            Self::CurrentSaturation { .. } => FaultBits::CURRENT_SATURATION,
            Self::NonFinite { .. } => FaultBits::NON_FINITE,
            Self::BusOff => FaultBits::BUS_OFF,
            Self::ErrorPassive => FaultBits::ERROR_PASSIVE,
            Self::TxFailed => FaultBits::TX_FAILED,
            Self::FrameErrors { .. } => FaultBits::FRAME_ERRORS,
            Self::Watchdog => FaultBits::WATCHDOG,
            Self::MotorStateMismatch { .. } => FaultBits::MOTOR_STATE_MISMATCH,
            Self::Timing { .. } => FaultBits::TIMING,
            Self::ForeignMaster { .. } => FaultBits::FOREIGN_MASTER,
            Self::DriveHeartbeatLost { .. } => FaultBits::DRIVE_HEARTBEAT_LOST,
            Self::DriveEmcy { .. } => FaultBits::DRIVE_EMCY,
            Self::DriveState { .. } => FaultBits::DRIVE_STATE,
            Self::PdoMissing { .. } => FaultBits::PDO_MISSING,
        }
    }
}

/// What to do about a fault, ordered from the mildest to the strictest (a cycle with several faults gets the
/// strictest, [`FaultPolicy::decide_all`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reaction {
    /// Latch, command zero current and disable the motor board in the same cycle (→ `Fault` state).
    Disable,
}

/// The reaction policy: which [`Reaction`] each [`Fault`] gets.
///
/// Today every fault disables the joint (issue 3); the policy is its own type so that a softer reaction for
/// some faults (e.g. hold position on a single late frame) changes this function and not the detectors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultPolicy;

impl FaultPolicy {
    /// The reaction to `fault`.
    #[must_use]
    pub fn decide(&self, fault: &Fault) -> Reaction {
        match fault {
            Fault::ResolverFeedbackLost { .. }
            | Fault::MotorStatusLost { .. }
            | Fault::DriveFeedbackLost { .. }
            | Fault::ResolverBoard { .. }
            | Fault::MotorBoard { .. }
            | Fault::FollowingError { .. }
            | Fault::PositionLimit { .. }
            | Fault::CurrentSaturation { .. }
            | Fault::NonFinite { .. }
            | Fault::BusOff
            | Fault::ErrorPassive
            | Fault::TxFailed
            | Fault::FrameErrors { .. }
            | Fault::Watchdog
            | Fault::MotorStateMismatch { .. }
            | Fault::Timing { .. }
            | Fault::ForeignMaster { .. }
            | Fault::DriveHeartbeatLost { .. }
            | Fault::DriveEmcy { .. }
            | Fault::DriveState { .. }
            | Fault::PdoMissing { .. } => Reaction::Disable,
        }
    }
}

impl FaultPolicy {
    /// The one reaction to a cycle's faults: the strictest of their reactions (`None` for no fault).
    pub fn decide_all(&self, faults: impl IntoIterator<Item = Fault>) -> Option<Reaction> {
        faults.into_iter().map(|f| self.decide(&f)).max()
    }
}

/// Latched faults of one joint: every fault stays until [`FaultLatch::clear`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaultLatch {
    bits: FaultBits,
    first: Option<Fault>,
    /// The loop's overruns in the window when the first fault latched, if there were any.
    overruns_before_first: Option<OverrunWindow>,
    /// The cycle in which the first fault latched.
    first_at: Option<Nanos>,
}

impl FaultLatch {
    /// Latch `fault` in the cycle at `at`; returns true if its bit was not latched before. `overruns` is the
    /// loop's overrun window of this cycle: kept with the first fault when it holds any, so that a stall that
    /// ends in another fault (following error, the board's watchdog) still shows as the cause.
    pub fn latch(&mut self, fault: Fault, at: Nanos, overruns: OverrunWindow) -> bool {
        let bit = fault.bit();
        let new = !self.bits.contains(bit);
        self.bits.insert(bit);
        if self.first.is_none() {
            self.first = Some(fault);
            self.first_at = Some(at);
            self.overruns_before_first = (overruns.overruns > 0).then_some(overruns);
        }
        new
    }

    /// The cycle at `at` overran (reported after it ran; `window` includes it): if that cycle latched the first
    /// fault, the stall is part of its record too (the late cycle is the one that sees its consequences).
    pub fn overrun_in_cycle(&mut self, at: Nanos, window: OverrunWindow) {
        if self.first_at == Some(at) && window.overruns > 0 {
            self.overruns_before_first = Some(window);
        }
    }

    /// The loop's overruns within the window when the first fault latched (`None`: there were none).
    #[must_use]
    pub fn overruns_before_first(&self) -> Option<OverrunWindow> {
        self.overruns_before_first
    }

    /// The latched bits.
    #[must_use]
    pub fn bits(&self) -> FaultBits {
        self.bits
    }

    /// The first fault latched since the last clear, with its values (the root cause, usually).
    #[must_use]
    pub fn first(&self) -> Option<Fault> {
        self.first
    }

    /// True if nothing is latched.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.bits.is_empty()
    }

    /// Forget every latched fault. A condition that still holds latches again on the next detection.
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

/// Following-error threshold: `floor + per_speed · speed`, where `speed` is [`SpeedEnvelope`]'s value.
#[must_use]
pub fn following_error_threshold(floor_rad: f64, per_speed_s: f64, speed_rad_s: f64) -> f64 {
    floor_rad + per_speed_s * speed_rad_s.abs()
}

/// Time constant with which the following-error threshold relaxes from a move's speed back to its floor, s.
///
/// After a move the error of a mismatched plant does not vanish with the reference velocity: K_r's zeros near
/// two closed-loop poles leave a tail that decays with a time constant of about 3 s on the ±20 % ensemble
/// (`docs/robustness.md`). A threshold that dropped to its floor at the end of the profile would fault those
/// healthy joints, so the speed term is a peak that decays with this time constant instead.
pub const SPEED_ENVELOPE_DECAY_S: f64 = 3.0;

/// Peak-hold of |reference velocity| that decays exponentially (time constant [`SPEED_ENVELOPE_DECAY_S`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedEnvelope {
    value: f64,
    decay_per_cycle: f64,
}

impl SpeedEnvelope {
    /// An envelope updated once per `period_s`.
    #[must_use]
    pub fn new(period_s: f64) -> Self {
        Self {
            value: 0.0,
            decay_per_cycle: (-period_s / SPEED_ENVELOPE_DECAY_S).exp(),
        }
    }

    /// Feed this cycle's reference velocity; returns the envelope, rad/s (NaN is ignored).
    pub fn update(&mut self, velocity_rad_s: f64) -> f64 {
        self.value = (self.value * self.decay_per_cycle).max(velocity_rad_s.abs());
        self.value
    }

    /// Back to zero (disabled, cleared).
    pub fn reset(&mut self) {
        self.value = 0.0;
    }
}

/// Times how long a condition has held continuously (for current saturation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HoldTimer {
    since: Option<Nanos>,
}

impl HoldTimer {
    /// Record the condition at `now`; returns how long it has held (0 on its first cycle), or `None` if it
    /// does not hold (the timer restarts).
    pub fn update(&mut self, now: Nanos, holds: bool) -> Option<u64> {
        if holds {
            let since = *self.since.get_or_insert(now);
            Some(now.saturating_sub(since).as_nanos())
        } else {
            self.since = None;
            None
        }
    }
}

/// A leaky bucket of a joint's CRC errors, like a CAN controller's error counter: each frame that fails its
/// CRC adds [`FrameErrorScore::PER_ERROR`], each good frame takes one away, and the joint faults at
/// [`FrameErrorScore::LIMIT`].
///
/// So a burst of 16 consecutive bad frames (8 cycles of a joint's two frames) faults, and so does any
/// sustained CRC-error rate above 1 / (1 + `PER_ERROR`) = 25 %, while sparse errors (a noisy cable at a few
/// percent) are counted and warned about but never stop the joint. The limit matters because CRC-8 passes about
/// 1 in 256 corrupted frames: a bus that corrupts a quarter of them delivers a wrong, trusted position about once
/// a second at 1 kHz. A corrupted frame is also a missing frame of its cycle, so the feedback timeout catches a
/// bus that corrupts everything first; this catches the partial corruption timeouts do not see.
/// Rolling-counter jumps are not scored: they mean lost frames, which the miss counters and timeouts handle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameErrorScore {
    score: u16,
}

impl FrameErrorScore {
    /// Added per frame that fails its CRC.
    pub const PER_ERROR: u16 = 3;
    /// The score at which the joint faults.
    pub const LIMIT: u16 = 48;

    /// A frame failed its CRC.
    pub fn on_error(&mut self) {
        self.score = self.score.saturating_add(Self::PER_ERROR).min(2 * Self::LIMIT);
    }

    /// A frame passed its CRC.
    pub fn on_good(&mut self) {
        self.score = self.score.saturating_sub(1);
    }

    /// The current score.
    #[must_use]
    pub fn score(&self) -> u16 {
        self.score
    }

    /// At or above the limit: the fault condition holds.
    #[must_use]
    pub fn tripped(&self) -> bool {
        self.score >= Self::LIMIT
    }
}

/// How far the measured position may pass a soft limit before [`Fault::PositionLimit`] latches: half the
/// following-error floor. The reference itself stops at the limit, so passing it means the joint did not
/// follow; half the floor keeps the limit fault distinct from (and earlier than) a following-error fault for a
/// joint dragged out while holding near its limit.
#[must_use]
pub fn limit_allowance(following_error_floor_rad: f64) -> f64 {
    0.5 * following_error_floor_rad
}

/// Edge detector for soft-limit crossings: a fault is raised when the position goes from within the limits
/// (plus the overshoot allowance) to beyond them. Starting, or being cleared, outside the limits raises
/// nothing, so a joint that was cleared out there can be jogged back in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LimitCrossing {
    was_inside: bool,
}

impl LimitCrossing {
    /// Check the position; `Some(Fault::PositionLimit)` on a crossing.
    pub fn update(
        &mut self,
        position_rad: f64,
        min_rad: f64,
        max_rad: f64,
        allowance_rad: f64,
    ) -> Option<Fault> {
        let lo = min_rad - allowance_rad;
        let hi = max_rad + allowance_rad;
        let inside = (lo..=hi).contains(&position_rad);
        let fault = if self.was_inside && !inside {
            let limit_rad = if position_rad < lo { min_rad } else { max_rad };
            Some(Fault::PositionLimit {
                position_rad,
                limit_rad,
            })
        } else {
            None
        };
        self.was_inside = inside;
        fault
    }

    /// Forget history (after a clear or a re-home): the next check only arms the detector.
    pub fn reset(&mut self) {
        self.was_inside = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latch_keeps_every_fault_and_the_first_until_clear() {
        let mut l = FaultLatch::default();
        let none = OverrunWindow::default();
        let stalled = OverrunWindow {
            overruns: 2,
            worst_late_ns: 3_000_000,
            skipped_periods: 5,
            stalled_ns: 5_000_000,
            over_budget: false,
            recent: true,
        };
        assert!(l.is_empty());
        assert!(l.latch(Fault::BusOff, Nanos(1), none));
        assert!(!l.latch(Fault::BusOff, Nanos(2), stalled));
        assert!(l.latch(
            Fault::FollowingError {
                error_rad: 0.2,
                threshold_rad: 0.1
            },
            Nanos(2),
            stalled
        ));
        assert_eq!(l.bits(), FaultBits::BUS_OFF | FaultBits::FOLLOWING_ERROR);
        assert_eq!(l.first(), Some(Fault::BusOff));
        assert_eq!(
            l.overruns_before_first(),
            None,
            "only the first fault's window is kept"
        );
        l.overrun_in_cycle(Nanos(2), stalled);
        assert_eq!(l.overruns_before_first(), None, "not the first fault's cycle");
        l.overrun_in_cycle(Nanos(1), stalled);
        assert_eq!(
            l.overruns_before_first(),
            Some(stalled),
            "the cycle that latched it ran late"
        );
        l.clear();
        assert!(l.is_empty());
        assert_eq!(l.first(), None);
        l.latch(Fault::Watchdog, Nanos(3), stalled);
        assert_eq!(l.overruns_before_first(), Some(stalled));
    }

    #[test]
    fn every_fault_has_a_distinct_bit_and_disables() {
        let all = [
            Fault::ResolverFeedbackLost { silent_ns: 1 },
            Fault::MotorStatusLost { silent_ns: 1 },
            Fault::DriveFeedbackLost {
                tpdo: 1,
                silent_ns: 1,
            },
            Fault::ResolverBoard { register: 1 },
            Fault::MotorBoard { bits: 1 },
            Fault::FollowingError {
                error_rad: 1.0,
                threshold_rad: 0.5,
            },
            Fault::PositionLimit {
                position_rad: 2.0,
                limit_rad: 1.0,
            },
            Fault::CurrentSaturation { saturated_ns: 1 },
            Fault::NonFinite {
                source: NonFiniteSource::Setpoint,
            },
            Fault::BusOff,
            Fault::ErrorPassive,
            Fault::TxFailed,
            Fault::FrameErrors { score: 48 },
            Fault::Watchdog,
            Fault::MotorStateMismatch {
                commanded_enable: true,
                reported_state: 0,
                for_ns: 1,
            },
            Fault::Timing {
                overruns: 4,
                worst_late_ns: 3_000_000,
                stalled_ns: 9_000_000,
            },
        ];
        let mut acc = FaultBits::empty();
        for f in all {
            assert!(!acc.intersects(f.bit()), "{f:?} shares a bit");
            acc.insert(f.bit());
            assert_eq!(FaultPolicy.decide(&f), Reaction::Disable);
        }
    }

    #[test]
    fn frame_error_score_trips_on_a_burst_or_a_high_rate_only() {
        let mut burst = FrameErrorScore::default();
        for _ in 0..15 {
            burst.on_error();
        }
        assert!(!burst.tripped(), "15 bad frames: {}", burst.score());
        burst.on_error();
        assert!(burst.tripped());

        // One bad frame in seven (14 %) never trips, one in three (33 %) does.
        for (every, trips) in [(7, false), (3, true)] {
            let mut s = FrameErrorScore::default();
            let mut tripped = false;
            for i in 0..10_000 {
                if i % every == 0 {
                    s.on_error()
                } else {
                    s.on_good()
                }
                tripped |= s.tripped();
            }
            assert_eq!(tripped, trips, "one in {every}: score {}", s.score());
        }
        // It recovers on good frames, and is bounded so recovery takes bounded time.
        for _ in 0..1000 {
            burst.on_error();
        }
        for _ in 0..(2 * FrameErrorScore::LIMIT) {
            burst.on_good();
        }
        assert_eq!(burst.score(), 0);
    }

    #[test]
    fn hold_timer_measures_continuous_time() {
        let mut t = HoldTimer::default();
        assert_eq!(t.update(Nanos(100), true), Some(0));
        assert_eq!(t.update(Nanos(350), true), Some(250));
        assert_eq!(t.update(Nanos(400), false), None);
        assert_eq!(t.update(Nanos(500), true), Some(0));
    }

    #[test]
    fn limit_crossing_is_an_edge_and_spares_a_joint_cleared_outside() {
        let mut c = LimitCrossing::default();
        assert_eq!(c.update(0.0, -1.0, 1.0, 0.1), None);
        assert_eq!(c.update(1.05, -1.0, 1.0, 0.1), None);
        assert_eq!(
            c.update(1.2, -1.0, 1.0, 0.1),
            Some(Fault::PositionLimit {
                position_rad: 1.2,
                limit_rad: 1.0
            })
        );
        assert_eq!(c.update(1.3, -1.0, 1.0, 0.1), None);
        c.reset();
        assert_eq!(c.update(1.3, -1.0, 1.0, 0.1), None);
        assert_eq!(
            c.update(-1.5, -1.0, 1.0, 0.1).map(|f| f.bit()),
            None,
            "a jump from outside to outside is not an edge"
        );
        assert_eq!(c.update(-0.5, -1.0, 1.0, 0.1), None);
        assert!(c.update(-1.2, -1.0, 1.0, 0.1).is_some());
    }

    #[test]
    fn envelope_holds_the_peak_and_decays_with_its_time_constant() {
        let mut e = SpeedEnvelope::new(1e-3);
        assert_eq!(e.update(-8.0), 8.0);
        assert_eq!(e.update(2.0), 8.0 * (-1e-3 / SPEED_ENVELOPE_DECAY_S).exp());
        let mut v = 0.0;
        for _ in 0..3000 {
            v = e.update(0.0);
        }
        assert!(
            (v - 8.0 * (-1.0_f64 - 1e-3 / SPEED_ENVELOPE_DECAY_S).exp()).abs() < 1e-2,
            "{v}"
        );
        assert_eq!(e.update(f64::NAN), v * (-1e-3 / SPEED_ENVELOPE_DECAY_S).exp());
        e.reset();
        assert_eq!(e.update(0.0), 0.0);
    }

    #[test]
    fn threshold_scales_with_speed() {
        assert_eq!(following_error_threshold(0.05, 0.02, 0.0), 0.05);
        assert!((following_error_threshold(0.05, 0.02, -5.0) - 0.15).abs() < 1e-12);
    }
}
