use super::*;

const STATES: [State; 8] = [
    State::NotReadyToSwitchOn,
    State::SwitchOnDisabled,
    State::ReadyToSwitchOn,
    State::SwitchedOn,
    State::OperationEnabled,
    State::QuickStopActive,
    State::FaultReactionActive,
    State::Fault,
];

#[test]
fn every_state_decodes_from_its_bits_with_any_extra_bits() {
    for s in STATES {
        for extra in [0, SW_VOLTAGE_ENABLED, SW_WARNING | SW_REMOTE, 0xFF00] {
            let sw = s.statusword_bits() | extra;
            // Bit 5 (quick stop) is "don't care" for the states whose mask is 0x4F.
            assert_eq!(State::from_statusword(sw), Some(s), "{sw:#06x}");
        }
    }
    assert_eq!(State::from_statusword(0x0001), None);
    assert_eq!(
        State::from_statusword(0x0637),
        Some(State::OperationEnabled),
        "a typical drive's word"
    );
}

#[test]
fn commands_round_trip_through_their_words() {
    for c in [
        Command::Shutdown,
        Command::SwitchOn,
        Command::EnableOperation,
        Command::DisableVoltage,
        Command::QuickStop,
    ] {
        assert_eq!(Command::decode(c.word(), 0), c, "{}", c.name());
    }
    assert_eq!(Command::decode(0x80, 0x00), Command::FaultReset);
    assert_eq!(
        Command::decode(0x80, 0x80),
        Command::DisableVoltage,
        "no edge, no reset"
    );
    assert_eq!(
        [0x06, 0x07, 0x0F, 0x00, 0x02],
        [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::DisableVoltage,
            Command::QuickStop
        ]
        .map(Command::word)
    );
}

#[test]
fn modes() {
    assert_eq!(Mode::CyclicSyncTorque.raw(), 10);
    assert_eq!(Mode::CyclicSyncPosition.raw(), 8);
    assert_eq!(Mode::CyclicSyncVelocity.raw(), 9);
    assert_eq!(Mode::from_raw(10), Some(Mode::CyclicSyncTorque));
    assert_eq!(Mode::from_raw(1), None);
}
