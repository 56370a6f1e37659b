//! Per-joint drive state machine, modelled on CiA 402's power state machine.
//!
//! ```text
//!             enable                 quick_stop
//!  Disabled ─────────▶ Enabled ◀──────────────▶ QuickStop
//!     ▲  ◀──────────────  │   ──── enable ────▶     │
//!     │      disable      │                         │ disable
//!     │                   ▼ fault (any state)       ▼
//!     └──── clear ──── Fault ◀──────────────────────┘
//! ```
//!
//! CiA 402's "switch on disabled / ready to switch on / switched on" collapse into [`DriveState::Disabled`]
//! (the motor board has no separate power stage to pre-charge), and "fault reaction active" collapses into
//! the transition to [`DriveState::Fault`]: the reaction (zero current and a disable command) is applied in
//! the same cycle the fault is detected, so there is no cycle in which the reaction is still running.
//! The machine only decides transitions; what each state commands (current, motion) is the joint's business.

/// The drive state of one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum DriveState {
    /// Power stage off: zero current, motor board commanded disabled. Start state.
    #[default]
    Disabled,
    /// Closed loop: holding, moving, jogging or following a stream.
    Enabled,
    /// Closed loop, decelerating to rest and holding there; new motion is refused until `enable`.
    QuickStop,
    /// A latched fault: zero current, motor board commanded disabled, left only by `clear`.
    Fault,
}

/// Why a transition was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, thiserror::Error)]
pub enum TransitionError {
    /// The joint is in [`DriveState::Fault`]; clear the faults first.
    #[error("the joint is faulted; clear the faults first")]
    Faulted,
    /// `clear` with faults still latched by a condition that has not gone (the caller decides that).
    #[error("the fault condition is still present")]
    FaultPersists,
    /// The transition does not start from this state (e.g. `quick_stop` while disabled).
    #[error("not allowed in state {0:?}")]
    WrongState(DriveState),
}

impl DriveState {
    /// `enable`: Disabled or QuickStop → Enabled. Enabled → Enabled is accepted (idempotent).
    ///
    /// # Errors
    /// [`TransitionError::Faulted`] from [`DriveState::Fault`].
    pub fn enable(self) -> Result<Self, TransitionError> {
        match self {
            Self::Disabled | Self::Enabled | Self::QuickStop => Ok(Self::Enabled),
            Self::Fault => Err(TransitionError::Faulted),
        }
    }

    /// `disable`: any state but Fault → Disabled (idempotent).
    ///
    /// # Errors
    /// [`TransitionError::Faulted`] from [`DriveState::Fault`] (a fault is left only by `clear`).
    pub fn disable(self) -> Result<Self, TransitionError> {
        match self {
            Self::Fault => Err(TransitionError::Faulted),
            _ => Ok(Self::Disabled),
        }
    }

    /// `quick_stop`: Enabled or QuickStop → QuickStop.
    ///
    /// # Errors
    /// [`TransitionError::Faulted`] from Fault, [`TransitionError::WrongState`] from Disabled.
    pub fn quick_stop(self) -> Result<Self, TransitionError> {
        match self {
            Self::Enabled | Self::QuickStop => Ok(Self::QuickStop),
            Self::Fault => Err(TransitionError::Faulted),
            Self::Disabled => Err(TransitionError::WrongState(self)),
        }
    }

    /// A fault was latched: any state → Fault.
    #[must_use]
    pub fn fault(self) -> Self {
        Self::Fault
    }

    /// `clear`: Fault → Disabled once the latch is empty (`latch_empty` after the caller reset it).
    /// Clearing a joint that is not faulted is accepted and changes nothing.
    ///
    /// # Errors
    /// [`TransitionError::FaultPersists`] if `latch_empty` is false.
    pub fn clear(self, latch_empty: bool) -> Result<Self, TransitionError> {
        match self {
            Self::Fault if latch_empty => Ok(Self::Disabled),
            Self::Fault => Err(TransitionError::FaultPersists),
            other => Ok(other),
        }
    }

    /// True in the states that run the position loop and command current.
    #[must_use]
    pub fn is_closed_loop(self) -> bool {
        matches!(self, Self::Enabled | Self::QuickStop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enable_disable_round_trip() {
        let s = DriveState::default();
        assert_eq!(s, DriveState::Disabled);
        let s = s.enable().unwrap();
        assert!(s.is_closed_loop());
        assert_eq!(s.disable().unwrap(), DriveState::Disabled);
    }

    #[test]
    fn quick_stop_needs_a_running_joint_and_enable_leaves_it() {
        assert_eq!(
            DriveState::Disabled.quick_stop(),
            Err(TransitionError::WrongState(DriveState::Disabled))
        );
        let q = DriveState::Enabled.quick_stop().unwrap();
        assert_eq!(q, DriveState::QuickStop);
        assert!(q.is_closed_loop());
        assert_eq!(q.enable().unwrap(), DriveState::Enabled);
        assert_eq!(q.disable().unwrap(), DriveState::Disabled);
    }

    #[test]
    fn fault_is_left_only_by_clear_with_an_empty_latch() {
        for s in [DriveState::Disabled, DriveState::Enabled, DriveState::QuickStop] {
            let f = s.fault();
            assert_eq!(f, DriveState::Fault);
            assert!(!f.is_closed_loop());
            assert_eq!(f.enable(), Err(TransitionError::Faulted));
            assert_eq!(f.disable(), Err(TransitionError::Faulted));
            assert_eq!(f.quick_stop(), Err(TransitionError::Faulted));
            assert_eq!(f.clear(false), Err(TransitionError::FaultPersists));
            assert_eq!(f.clear(true), Ok(DriveState::Disabled));
        }
        assert_eq!(DriveState::Enabled.clear(true), Ok(DriveState::Enabled));
    }
}
