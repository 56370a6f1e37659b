//! Latched fault and warning bit sets of a joint (`u32`, one named bit per condition).
//!
//! Unknown bits from another build are kept (`from_bits_retain`) and shown as `0x…` by `Display`, so a
//! newer daemon's bits never vanish in an older tool. The bits are values, not policy: which condition
//! latches and what the reaction is belongs to the daemon's engine.

use iceoryx2::prelude::ZeroCopySend;

/// A named bit set over an unsigned integer: the one definition behind the joints' fault and warning bits here
/// and the boards' wire fault bytes in rtd-can (`MotorFaults`, `ResolverFaults`).
///
/// Generates the struct (`Clone, Copy, Default, PartialEq, Eq, Hash`; the caller adds any other derive and
/// attribute, e.g. `Debug` and iceoryx2's `ZeroCopySend`), a constant per bit, `NAMED` (every bit with its
/// text, in bit order), `empty`/`all`/`bits`/`from_bits_retain`, the set operations and `|`, and `Display`:
/// the set bits' texts joined by `separator`, unknown bits as hex, `none` for the empty set.
#[macro_export]
macro_rules! bit_set {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident($repr:ty) { none: $none:literal, separator: $sep:literal }
        $( $(#[$bmeta:meta])* $bit:ident = $shift:literal, $text:literal; )*
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
        $vis struct $name($repr);

        impl $name {
            $( $(#[$bmeta])* pub const $bit: Self = Self(1 << $shift); )*

            /// Every named bit, with its short text, in bit order.
            pub const NAMED: &'static [(Self, &'static str)] = &[ $( (Self::$bit, $text), )* ];

            /// No bit set.
            #[must_use]
            pub const fn empty() -> Self { Self(0) }
            /// All named bits set.
            #[must_use]
            pub const fn all() -> Self { Self(0 $( | (1 << $shift) )*) }
            /// The raw bits.
            #[must_use]
            pub const fn bits(self) -> $repr { self.0 }
            /// From raw bits, keeping unknown ones (a newer peer's bits are not lost).
            #[must_use]
            pub const fn from_bits_retain(bits: $repr) -> Self { Self(bits) }
            /// True if no bit is set.
            #[must_use]
            pub const fn is_empty(self) -> bool { self.0 == 0 }
            /// True if every bit of `other` is set in `self`.
            #[must_use]
            pub const fn contains(self, other: Self) -> bool { self.0 & other.0 == other.0 }
            /// True if any bit of `other` is set in `self`.
            #[must_use]
            pub const fn intersects(self, other: Self) -> bool { self.0 & other.0 != 0 }
            /// Set the bits of `other`.
            pub fn insert(&mut self, other: Self) { self.0 |= other.0; }
            /// Clear the bits of `other`.
            pub fn remove(&mut self, other: Self) { self.0 &= !other.0; }
            /// Bits of either.
            #[must_use]
            pub const fn union(self, other: Self) -> Self { Self(self.0 | other.0) }
            /// Bits set that no named constant describes (from a newer peer, or garbage).
            #[must_use]
            pub const fn unknown_bits(self) -> $repr { self.0 & !Self::all().0 }
        }

        impl core::ops::BitOr for $name {
            type Output = Self;
            fn bitor(self, rhs: Self) -> Self { self.union(rhs) }
        }

        impl core::ops::BitOrAssign for $name {
            fn bitor_assign(&mut self, rhs: Self) { self.insert(rhs); }
        }

        /// The set bits' texts joined by the separator, unknown bits as hex; the empty set by its own word.
        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                if self.is_empty() {
                    return f.write_str($none);
                }
                let mut first = true;
                for (bit, text) in Self::NAMED {
                    if self.contains(*bit) {
                        if !first { f.write_str($sep)?; }
                        f.write_str(text)?;
                        first = false;
                    }
                }
                if self.unknown_bits() != 0 {
                    if !first { f.write_str($sep)?; }
                    write!(f, "{:#x}", self.unknown_bits())?;
                }
                Ok(())
            }
        }
    };
}

bit_set! {
    /// Latched faults of one joint. Any bit set puts the joint in [`crate::JointMode::Fault`]; the bits stay
    /// set until an explicit clear-faults command succeeds (the condition must be gone by then).
    #[derive(Debug, ZeroCopySend)]
    #[type_name("rtd.FaultBits.v1")]
    #[repr(C)]
    pub struct FaultBits(u32) { none: "none", separator: "|" }
        /// No resolver frame within the feedback timeout.
        RESOLVER_FEEDBACK_LOST = 0, "resolver-feedback-lost";
        /// No motor-board status frame within the feedback timeout.
        MOTOR_STATUS_LOST = 1, "motor-status-lost";
        /// The resolver board reported a fault (AD2S1210 fault register not empty).
        RESOLVER_BOARD_FAULT = 2, "resolver-board-fault";
        /// The motor board reported a fault or entered its fault state.
        MOTOR_BOARD_FAULT = 3, "motor-board-fault";
        /// Following error above the speed-scaled threshold (with its floor).
        FOLLOWING_ERROR = 4, "following-error";
        /// Position outside the soft limits beyond the allowed overshoot while not moving back.
        POSITION_LIMIT = 5, "position-limit";
        /// Current command saturated at the joint's limit for longer than allowed.
        CURRENT_SATURATION = 6, "current-saturation";
        /// A NaN or infinity in a measurement, setpoint or controller output.
        NON_FINITE = 7, "non-finite";
        /// The joint's bus went bus-off.
        BUS_OFF = 8, "bus-off";
        /// The joint's bus controller went error-passive.
        ERROR_PASSIVE = 9, "error-passive";
        /// Too many CRC or rolling-counter errors in the joint's frames.
        FRAME_ERRORS = 10, "frame-errors";
        /// A command watchdog expired: the motor board's own (reported) or the daemon's.
        WATCHDOG = 11, "watchdog";
        /// The motor board rejected or did not follow an enable/disable command.
        MOTOR_STATE_MISMATCH = 12, "motor-state-mismatch";
        /// The bus could not accept the joint's command frames (transmit queue full) for too long.
        TX_FAILED = 13, "tx-failed";
        /// The control loop overran more often than its budget allows (`[rt]` `overrun_budget` overruns within
        /// `overrun_window_ms`): the loop did not run when it should have.
        TIMING = 14, "timing";
        /// Another master drives the joint's bus: a SYNC or a command to its motor board that this daemon
        /// did not send.
        FOREIGN_MASTER = 15, "foreign-master";
        /// A CiA 402 drive's heartbeat was not seen within its consumer timeout.
        DRIVE_HEARTBEAT_LOST = 16, "drive-heartbeat-lost";
        /// A CiA 402 drive sent an EMCY message (its error code and register are in the fault record).
        DRIVE_EMCY = 17, "drive-emcy";
        /// A CiA 402 drive reports its fault state, or is not in "operation enabled" while the joint is.
        DRIVE_STATE = 18, "drive-state";
        /// A CiA 402 drive's TPDO did not arrive in the cycle's receive window.
        PDO_MISSING = 19, "pdo-missing";
        /// A CiA 402 drive sent no TPDO1 (statusword, position, torque) or no TPDO2 (velocity) within the feedback
        /// timeout: the drive's counterpart of the boards' two feedback-lost bits.
        DRIVE_FEEDBACK_LOST = 20, "drive-feedback-lost";
}

bit_set! {
    /// Warnings of one joint: conditions worth showing that do not (yet) stop it. Not latched: the
    /// daemon sets them in the cycle in which the condition holds.
    #[derive(Debug, ZeroCopySend)]
    #[type_name("rtd.WarningBits.v1")]
    #[repr(C)]
    pub struct WarningBits(u32) { none: "none", separator: "|" }
        /// The setpoint is clamped at a soft position limit.
        AT_POSITION_LIMIT = 0, "at-position-limit";
        /// The current command is saturated this cycle (not yet long enough to fault).
        CURRENT_SATURATED = 1, "current-saturated";
        /// Following error above half its fault threshold.
        FOLLOWING_ERROR_HIGH = 2, "following-error-high";
        /// A board frame missed this cycle's deadline (not yet past the timeout).
        FRAME_LATE = 3, "frame-late";
        /// CRC or counter errors seen recently (below the fault threshold).
        FRAME_ERRORS = 4, "frame-errors";
        /// The bus controller is in error-warning state.
        BUS_ERROR_WARNING = 5, "bus-error-warning";
        /// The setpoint stream stopped past its timeout; the joint decelerates and holds.
        STREAM_TIMEOUT = 6, "stream-timeout";
        /// The jog deadman expired; the joint decelerates and holds.
        JOG_DEADMAN = 7, "jog-deadman";
        /// Motor board temperature high (reported by the board's health frame).
        MOTOR_TEMPERATURE_HIGH = 8, "motor-temperature-high";
        /// Motor board DC bus voltage out of its nominal range.
        BUS_VOLTAGE = 9, "bus-voltage";
        /// The joint is not homed (absolute moves are rejected).
        NOT_HOMED = 10, "not-homed";
        /// The control loop overran (skipped at least one period) within the last overrun window.
        OVERRUN = 11, "overrun";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_lists_named_and_unknown_bits() {
        let f = FaultBits::BUS_OFF | FaultBits::NON_FINITE | FaultBits::from_bits_retain(1 << 31);
        assert_eq!(f.to_string(), "non-finite|bus-off|0x80000000");
        assert_eq!(FaultBits::empty().to_string(), "none");
    }

    #[test]
    fn named_bits_are_distinct_and_cover_all() {
        let mut acc = 0u32;
        for (bit, _) in FaultBits::NAMED {
            assert_eq!(bit.bits().count_ones(), 1);
            assert_eq!(acc & bit.bits(), 0, "duplicate bit");
            acc |= bit.bits();
        }
        assert_eq!(acc, FaultBits::all().bits());
        assert_eq!(FaultBits::all().unknown_bits(), 0);
    }

    #[test]
    fn insert_remove_contains() {
        let mut w = WarningBits::empty();
        w.insert(WarningBits::FRAME_LATE);
        assert!(w.contains(WarningBits::FRAME_LATE));
        assert!(!w.intersects(WarningBits::JOG_DEADMAN));
        w.remove(WarningBits::FRAME_LATE);
        assert!(w.is_empty());
    }
}
