//! The wire form's validation: every valid command survives it, every invalid field is named.

use super::*;

fn all_valid() -> [Command; 10] {
    [
        Command::Enable,
        Command::Disable,
        Command::QuickStop,
        Command::ClearFaults,
        Command::MoveTo {
            target: MoveTarget::Absolute(4.712),
            max_velocity_rad_s: Some(2.0),
            max_acceleration_rad_s2: None,
        },
        Command::MoveTo {
            target: MoveTarget::Relative(-0.5),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: Some(10.0),
        },
        Command::Jog {
            velocity_rad_s: -0.3,
            max_acceleration_rad_s2: None,
            deadman_ms: 200,
        },
        Command::SetZero { position_rad: 0.25 },
        Command::Stream {
            position_rad: 1.0,
            velocity_rad_s: 0.1,
            acceleration_rad_s2: 0.0,
            timeout_ms: None,
        },
        Command::Stream {
            position_rad: 1.0,
            velocity_rad_s: 0.1,
            acceleration_rad_s2: -2.0,
            timeout_ms: Some(50),
        },
    ]
}

#[test]
fn every_valid_command_round_trips_through_the_wire_form() {
    for c in all_valid() {
        assert_eq!(JointCommand::from(c).validate(), Ok(c), "{c:?}");
    }
}

#[test]
fn zero_and_nan_limits_mean_the_joints_limit() {
    for v in [0.0, f64::NAN, -0.0] {
        let c = JointCommand::move_to(MoveTarget::Absolute(1.0), v, v).validate();
        assert_eq!(
            c,
            Ok(Command::MoveTo {
                target: MoveTarget::Absolute(1.0),
                max_velocity_rad_s: None,
                max_acceleration_rad_s2: None
            })
        );
    }
}

#[test]
fn bad_payloads_are_rejected_with_the_field() {
    let cases: [(JointCommand, RejectReason); 9] = [
        (
            JointCommand {
                kind: 0,
                ..JointCommand::enable()
            },
            RejectReason::UnknownCommand { kind: 0 },
        ),
        (
            JointCommand {
                kind: 99,
                ..JointCommand::enable()
            },
            RejectReason::UnknownCommand { kind: 99 },
        ),
        (
            JointCommand {
                flags: JointCommand::FLAG_RELATIVE,
                ..JointCommand::enable()
            },
            invalid(CommandField::Flags, 1.0),
        ),
        (
            JointCommand {
                reserved: [0, 4],
                ..JointCommand::enable()
            },
            invalid(CommandField::Reserved, 4.0),
        ),
        (
            JointCommand::move_to(MoveTarget::Absolute(f64::INFINITY), 0.0, 0.0),
            invalid(CommandField::Position, f64::INFINITY),
        ),
        (
            JointCommand::move_to(MoveTarget::Absolute(1.0), -1.0, 0.0),
            invalid(CommandField::Velocity, -1.0),
        ),
        (
            JointCommand::move_to(MoveTarget::Absolute(1.0), 1.0, f64::INFINITY),
            invalid(CommandField::Acceleration, f64::INFINITY),
        ),
        (
            JointCommand::jog(1.0, 0.0, 0),
            invalid(CommandField::Timeout, 0.0),
        ),
        (
            JointCommand::jog(1.0, 0.0, MAX_DEADMAN_MS + 1),
            invalid(CommandField::Timeout, 10_001.0),
        ),
    ];
    for (cmd, want) in cases {
        assert_eq!(cmd.validate(), Err(want), "{cmd:?}");
    }
    // NaN values compare unequal, so check the variant and field.
    assert!(matches!(
        JointCommand::stream(f64::NAN, 0.0, 0.0, 0).validate(),
        Err(RejectReason::InvalidArgument { field: CommandField::Position, value }) if value.is_nan()
    ));
    assert!(matches!(
        JointCommand::jog(f64::NAN, 0.0, 100).validate(),
        Err(RejectReason::InvalidArgument {
            field: CommandField::Velocity,
            ..
        })
    ));
}

#[test]
fn request_checks_schema_and_joint_before_the_command() {
    let ok = CommandRequest::new(2, JointCommand::enable());
    assert_eq!(ok.validate(3), Ok((2, Command::Enable)));
    assert_eq!(
        ok.validate(2),
        Err(RejectReason::UnknownJoint {
            joint: 2,
            joint_count: 2
        })
    );
    let old = CommandRequest {
        schema_version: 0,
        ..ok
    };
    assert_eq!(
        old.validate(3),
        Err(RejectReason::SchemaMismatch {
            expected: SCHEMA_VERSION,
            got: 0
        })
    );
    let bad = CommandRequest::new(
        0,
        JointCommand {
            kind: 42,
            ..JointCommand::enable()
        },
    );
    assert_eq!(bad.validate(1), Err(RejectReason::UnknownCommand { kind: 42 }));
}
