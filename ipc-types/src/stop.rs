//! The stop path that no client limit can close: an event on [`crate::service::STOP`].
//!
//! The command service has a fixed number of client ports ([`crate::service::qos::COMMAND_MAX_CLIENTS`]); when every
//! one is taken, a stop must still reach the joints. So quick-stop and disable also travel as iceoryx2 events: a
//! notifier is opened only for the moment of the stop (no tool holds one), so the service's many notifier slots
//! ([`crate::service::qos::STOP_MAX_NOTIFIERS`]) are free in practice, and the daemon's RT cycle drains its listener
//! every cycle without waiting. An event carries no reply: the stop's effect shows in the state stream (the joint's
//! mode and current), which `jog stop` waits for. [`StopEvent`] is the whole message, encoded in the event id.
//!
//! What it does not do: replace the command service's quick-stop and disable (their replies say why a stop was
//! refused, e.g. an unknown joint), or carry any other command.

use crate::UnknownValue;

/// Which joints a stop is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StopTarget {
    /// Every joint of the daemon.
    All,
    /// One joint index, `0..MAX_JOINTS`.
    Joint(u8),
}

/// What a stop does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum StopAction {
    /// Decelerate at the joint's limit to rest and hold (the quick-stop command).
    QuickStop = 1,
    /// Zero current and disable the motor board at once (the disable command).
    Disable = 2,
}

/// One stop, as it travels in an iceoryx2 event id: bits 0–7 the joint index (255 = every joint), bits 8–15 the
/// [`StopAction`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StopEvent {
    /// Which joints.
    pub target: StopTarget,
    /// What to do.
    pub action: StopAction,
}

const ALL_JOINTS: usize = 0xFF;

impl StopEvent {
    /// The largest event id a [`StopEvent`] uses (the service's `event_id_max_value`).
    pub const MAX_EVENT_ID: usize = 0xFFFF;

    /// The event id that carries this stop.
    pub const fn to_event_id(self) -> usize {
        let joint = match self.target {
            StopTarget::All => ALL_JOINTS,
            StopTarget::Joint(j) => j as usize,
        };
        joint | (self.action as usize) << 8
    }

    /// Decodes an event id.
    ///
    /// # Errors
    /// [`UnknownValue`] with the action byte for an unknown action or an id past [`StopEvent::MAX_EVENT_ID`].
    pub fn from_event_id(id: usize) -> Result<Self, UnknownValue> {
        let action_byte = ((id >> 8) & 0xFF) as u8;
        if id > Self::MAX_EVENT_ID {
            return Err(UnknownValue(action_byte));
        }
        let action = match action_byte {
            1 => StopAction::QuickStop,
            2 => StopAction::Disable,
            other => return Err(UnknownValue(other)),
        };
        let target = match id & 0xFF {
            ALL_JOINTS => StopTarget::All,
            j => StopTarget::Joint(j as u8),
        };
        Ok(Self { target, action })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stop_round_trips_and_garbage_is_refused() {
        for action in [StopAction::QuickStop, StopAction::Disable] {
            for target in [StopTarget::All, StopTarget::Joint(0), StopTarget::Joint(63)] {
                let e = StopEvent { target, action };
                assert_eq!(StopEvent::from_event_id(e.to_event_id()), Ok(e));
                assert!(e.to_event_id() <= StopEvent::MAX_EVENT_ID);
            }
        }
        assert!(StopEvent::from_event_id(0).is_err());
        assert!(StopEvent::from_event_id(0x0300).is_err());
        assert!(StopEvent::from_event_id(0x1_0100).is_err());
    }
}
