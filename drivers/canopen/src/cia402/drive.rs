//! The drive's side of the power state machine: controlwords in, state and statusword out. The
//! simulated drive runs it; the master never does.
//!
//! Choices where CiA 402 leaves room (the defaults of most drives): the fault reaction is immediate
//! (transitions 13 and 14 in one step: torque off at once); quick stop option code 2 (after the stop,
//! "switch on disabled", once the caller reports standstill); "switch on + enable operation" from
//! "ready to switch on" goes to "switched on" first (one step per controlword, as transition 3 then 4).

use super::{Command, SW_REMOTE, SW_VOLTAGE_ENABLED, State};

/// The power state machine of one drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PowerStateMachine {
    state: State,
    previous: u16,
}

impl Default for PowerStateMachine {
    fn default() -> Self {
        Self::new()
    }
}

impl PowerStateMachine {
    /// A drive after power-up: transitions 0 and 1 done, "switch on disabled".
    #[must_use]
    pub const fn new() -> PowerStateMachine {
        PowerStateMachine {
            state: State::SwitchOnDisabled,
            previous: 0,
        }
    }

    /// The state.
    #[must_use]
    pub const fn state(&self) -> State {
        self.state
    }

    /// Whether the drive applies torque (operation enabled, or quick stop active while it stops).
    #[must_use]
    pub const fn torque_on(&self) -> bool {
        matches!(self.state, State::OperationEnabled | State::QuickStopActive)
    }

    /// The statusword: the state's bits, voltage enabled from "ready to switch on" up, remote.
    #[must_use]
    pub const fn statusword(&self) -> u16 {
        let voltage = match self.state {
            State::ReadyToSwitchOn | State::SwitchedOn | State::OperationEnabled | State::QuickStopActive => {
                SW_VOLTAGE_ENABLED
            }
            _ => 0,
        };
        self.state.statusword_bits() | voltage | SW_REMOTE
    }

    /// Applies a controlword; returns the new state.
    pub fn apply(&mut self, controlword: u16) -> State {
        let command = Command::decode(controlword, self.previous);
        self.previous = controlword;
        use State as S;
        self.state = match (self.state, command) {
            (S::Fault, Command::FaultReset) => S::SwitchOnDisabled,
            (S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn, _) => self.state,
            (
                S::ReadyToSwitchOn | S::SwitchedOn | S::OperationEnabled | S::QuickStopActive,
                Command::DisableVoltage,
            ) => S::SwitchOnDisabled,
            (S::OperationEnabled, Command::QuickStop) => S::QuickStopActive,
            (S::ReadyToSwitchOn | S::SwitchedOn, Command::QuickStop) => S::SwitchOnDisabled,
            (S::SwitchOnDisabled | S::SwitchedOn | S::OperationEnabled, Command::Shutdown) => {
                S::ReadyToSwitchOn
            }
            (S::ReadyToSwitchOn, Command::SwitchOn | Command::EnableOperation) => S::SwitchedOn,
            (S::OperationEnabled, Command::SwitchOn) => S::SwitchedOn,
            (S::SwitchedOn, Command::EnableOperation) => S::OperationEnabled,
            (state, _) => state,
        };
        self.state
    }

    /// A fault: to "fault" at once (13 and 14), torque off.
    pub fn fault(&mut self) {
        self.state = State::Fault;
    }

    /// The motor stands still: a quick stop completes to "switch on disabled" (option code 2).
    pub fn standstill(&mut self) {
        if self.state == State::QuickStopActive {
            self.state = State::SwitchOnDisabled;
        }
    }

    /// Forces a state (a fault knob: the drive drops out of "operation enabled" on its own).
    pub fn force(&mut self, state: State) {
        self.state = state;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_enable_path_and_the_ways_out() {
        let mut d = PowerStateMachine::new();
        assert_eq!(d.statusword(), 0x0240);
        assert_eq!(
            d.apply(Command::EnableOperation.word()),
            State::SwitchOnDisabled,
            "needs shutdown first"
        );
        assert_eq!(d.apply(Command::Shutdown.word()), State::ReadyToSwitchOn);
        assert_eq!(d.apply(Command::SwitchOn.word()), State::SwitchedOn);
        assert_eq!(d.apply(Command::EnableOperation.word()), State::OperationEnabled);
        assert_eq!(d.statusword(), 0x0237);
        assert!(d.torque_on());
        assert_eq!(
            d.apply(Command::SwitchOn.word()),
            State::SwitchedOn,
            "disable operation"
        );
        d.apply(Command::EnableOperation.word());
        assert_eq!(d.apply(Command::QuickStop.word()), State::QuickStopActive);
        assert!(d.torque_on());
        d.standstill();
        assert_eq!(d.state(), State::SwitchOnDisabled);
        d.apply(Command::Shutdown.word());
        assert_eq!(d.apply(Command::DisableVoltage.word()), State::SwitchOnDisabled);
    }

    #[test]
    fn a_fault_latches_until_the_reset_edge() {
        let mut d = PowerStateMachine::new();
        d.apply(Command::Shutdown.word());
        d.fault();
        assert_eq!(d.statusword(), 0x0208);
        assert_eq!(d.apply(Command::EnableOperation.word()), State::Fault);
        assert_eq!(d.apply(0x80), State::SwitchOnDisabled, "rising edge of bit 7");
        d.fault();
        assert_eq!(d.apply(0x80), State::Fault, "bit 7 held: no new edge");
        assert_eq!(d.apply(0x00), State::Fault);
        assert_eq!(d.apply(0x80), State::SwitchOnDisabled);
    }
}
