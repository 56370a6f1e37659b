//! The master's side of the power state machine: each cycle, the controlword that moves the drive one
//! step toward what rtd wants, from the state its statusword shows. The daemon's own state machine
//! decides what it wants; this only knows the path (CiA 402 Figure 6).

use super::{CW_FAULT_RESET, Command, State};

/// What rtd wants of the drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Want {
    /// "Operation enabled": shutdown, switch on, enable operation, one per cycle. A fault stays (it
    /// needs [`Want::FaultReset`]).
    Enabled,
    /// No torque: disable voltage ("switch on disabled").
    Disabled,
    /// Quick stop (from "operation enabled"; elsewhere it is a disable).
    QuickStop,
    /// Reset a fault: the rising edge of bit 7 (the word alternates 0x80 / 0x00 while the drive stays
    /// in "fault", so a reset refused because its cause was present is tried again).
    FaultReset,
}

/// The controlword for `want` when the drive shows `state` and the last word sent was `previous`.
#[must_use]
pub const fn controlword(state: State, want: Want, previous: u16) -> u16 {
    match want {
        Want::Disabled => Command::DisableVoltage.word(),
        Want::QuickStop => Command::QuickStop.word(),
        Want::FaultReset => match state {
            State::Fault if previous & CW_FAULT_RESET == 0 => Command::FaultReset.word(),
            _ => Command::DisableVoltage.word(),
        },
        Want::Enabled => match state {
            State::SwitchOnDisabled | State::NotReadyToSwitchOn => Command::Shutdown.word(),
            State::ReadyToSwitchOn => Command::SwitchOn.word(),
            State::SwitchedOn | State::OperationEnabled => Command::EnableOperation.word(),
            State::QuickStopActive | State::FaultReactionActive | State::Fault => {
                Command::DisableVoltage.word()
            }
        },
    }
}

/// The master's power-state bookkeeping of one drive: the last word sent, so the fault reset's edge
/// is right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PowerMaster {
    previous: u16,
}

impl PowerMaster {
    /// Nothing sent yet.
    #[must_use]
    pub const fn new() -> PowerMaster {
        PowerMaster { previous: 0 }
    }

    /// The controlword to send this cycle (remembered for the next).
    pub fn next(&mut self, state: State, want: Want) -> u16 {
        self.previous = controlword(state, want, self.previous);
        self.previous
    }

    /// The last word sent.
    #[must_use]
    pub const fn previous(&self) -> u16 {
        self.previous
    }
}

#[cfg(test)]
mod tests {
    use super::super::drive::PowerStateMachine;
    use super::*;

    fn run(drive: &mut PowerStateMachine, master: &mut PowerMaster, want: Want, cycles: usize) {
        for _ in 0..cycles {
            let cw = master.next(drive.state(), want);
            drive.apply(cw);
        }
    }

    #[test]
    fn the_master_enables_a_drive_in_three_cycles_and_resets_a_fault() {
        let mut d = PowerStateMachine::new();
        let mut m = PowerMaster::new();
        run(&mut d, &mut m, Want::Enabled, 3);
        assert_eq!(d.state(), State::OperationEnabled);
        d.fault();
        run(&mut d, &mut m, Want::Enabled, 5);
        assert_eq!(d.state(), State::Fault, "enable does not reset a fault");
        run(&mut d, &mut m, Want::FaultReset, 1);
        assert_eq!(d.state(), State::SwitchOnDisabled);
        run(&mut d, &mut m, Want::Enabled, 3);
        assert_eq!(d.state(), State::OperationEnabled);
        run(&mut d, &mut m, Want::QuickStop, 1);
        assert_eq!(d.state(), State::QuickStopActive);
        run(&mut d, &mut m, Want::Disabled, 1);
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }

    #[test]
    fn a_refused_reset_is_retried_on_a_new_edge() {
        let mut d = PowerStateMachine::new();
        let mut m = PowerMaster::new();
        d.fault();
        assert_eq!(m.next(d.state(), Want::FaultReset), 0x80);
        // The cause is present: the drive stays in fault (the simulated drive re-faults).
        assert_eq!(m.next(State::Fault, Want::FaultReset), 0x00);
        assert_eq!(m.next(State::Fault, Want::FaultReset), 0x80);
    }
}
