//! `CommandRequest` validation (`rtd_ipc_types`): a request is accepted only with the schema, a joint that
//! exists, zero reserved bytes, a known kind and finite, in-range arguments; an accepted command survives
//! the wire form unchanged; a rejection names the field that is actually wrong.
//!
//! Input: the 48-byte `#[repr(C)]` request, field by field, little-endian (as a client writes it), then
//! one byte of the daemon's joint count.

use rtd_ipc_types::{
    Command, CommandField, CommandKind, CommandRequest, JointCommand, MAX_DEADMAN_MS, MAX_JOINTS,
    MAX_STREAM_TIMEOUT_MS, MoveTarget, RejectReason, SCHEMA_VERSION,
};

use crate::input::Input;

/// A request from its wire bytes (offsets as `#[repr(C)]` lays them out: no padding in this struct).
#[must_use]
pub fn request_from_bytes(input: &mut Input<'_>) -> CommandRequest {
    // Half the inputs keep the schema right, so that most reach the command's own checks.
    let schema_version = match input.u32() {
        v if v.is_multiple_of(2) => SCHEMA_VERSION,
        v => v >> 1,
    };
    CommandRequest {
        schema_version,
        joint: input.u16(),
        reserved: input.bytes(),
        client_id: input.u64(),
        command: joint_command_from_bytes(input),
    }
}

/// A joint command from its 32 wire bytes.
#[must_use]
pub fn joint_command_from_bytes(input: &mut Input<'_>) -> JointCommand {
    JointCommand {
        kind: input.u8(),
        flags: input.u8(),
        reserved: input.bytes(),
        timeout_ms: input.u32(),
        position_rad: input.f64(),
        velocity_rad_s: input.f64(),
        acceleration_rad_s2: input.f64(),
    }
}

/// The fuzz target `command_request`.
pub fn command_request(data: &[u8]) {
    let mut input = Input::new(data);
    let request = request_from_bytes(&mut input);
    let joint_count = u16::from(input.u8()) % (MAX_JOINTS as u16 + 1);
    match request.validate(joint_count) {
        Ok((joint, command)) => check_accepted(&request, joint_count, joint, &command),
        Err(reason) => check_rejected(&request, joint_count, &reason),
    }
}

fn limit_ok(v: Option<f64>) -> bool {
    v.is_none_or(|v| v.is_finite() && v > 0.0)
}

fn check_accepted(request: &CommandRequest, joint_count: u16, joint: u16, command: &Command) {
    assert_eq!(
        request.schema_version, SCHEMA_VERSION,
        "{request:?}: accepted with another schema"
    );
    assert!(
        joint < joint_count && joint == request.joint,
        "{request:?}: accepted for joint {joint}/{joint_count}"
    );
    assert_eq!(
        request.reserved, [0; 2],
        "{request:?}: accepted with reserved bytes set"
    );
    assert_eq!(
        request.command.reserved, [0; 2],
        "{request:?}: accepted with reserved bytes set"
    );
    assert_eq!(
        command.kind() as u8,
        request.command.kind,
        "{request:?}: accepted as another kind"
    );
    let finite = match *command {
        Command::Enable | Command::Disable | Command::QuickStop | Command::ClearFaults => true,
        // A claim or release names its holder: only a client with an id may send one.
        Command::StreamClaim { .. } | Command::StreamRelease => request.client_id != 0,
        Command::MoveTo {
            target: MoveTarget::Absolute(p) | MoveTarget::Relative(p),
            max_velocity_rad_s,
            max_acceleration_rad_s2,
        } => p.is_finite() && limit_ok(max_velocity_rad_s) && limit_ok(max_acceleration_rad_s2),
        Command::Jog {
            velocity_rad_s,
            max_acceleration_rad_s2,
            deadman_ms,
        } => {
            velocity_rad_s.is_finite()
                && limit_ok(max_acceleration_rad_s2)
                && (1..=MAX_DEADMAN_MS).contains(&deadman_ms)
        }
        Command::SetZero { position_rad } => position_rad.is_finite(),
        Command::Stream {
            position_rad,
            velocity_rad_s,
            acceleration_rad_s2,
            timeout_ms,
        } => {
            position_rad.is_finite()
                && velocity_rad_s.is_finite()
                && acceleration_rad_s2.is_finite()
                && timeout_ms.is_none_or(|t| (1..=MAX_STREAM_TIMEOUT_MS).contains(&t))
        }
    };
    assert!(
        finite,
        "{request:?}: accepted as {command:?}, which has a non-finite or out-of-range argument"
    );
    let wire = JointCommand::from(*command);
    assert_eq!(
        wire.validate(),
        Ok(*command),
        "{command:?} does not survive its wire form"
    );
}

fn check_rejected(request: &CommandRequest, joint_count: u16, reason: &RejectReason) {
    let c = &request.command;
    let bad = |v: f64| !v.is_finite();
    let bad_limit = |v: f64| !(v.is_nan() || v == 0.0 || (v.is_finite() && v > 0.0));
    let ok = match *reason {
        RejectReason::SchemaMismatch { expected, got } => {
            expected == SCHEMA_VERSION && got == request.schema_version && got != SCHEMA_VERSION
        }
        RejectReason::UnknownJoint {
            joint,
            joint_count: n,
        } => joint == request.joint && n == joint_count && joint >= joint_count,
        RejectReason::UnknownCommand { kind } => kind == c.kind,
        RejectReason::InvalidArgument { field, value } => match field {
            CommandField::Reserved => request.reserved != [0; 2] || c.reserved != [0; 2],
            CommandField::Flags => value == f64::from(c.flags) && c.flags != 0,
            CommandField::Position => bad(c.position_rad) && value.to_bits() == c.position_rad.to_bits(),
            CommandField::Velocity => {
                // A limit for move-to, a velocity (any finite value) for jog and stream.
                let wrong = if c.kind == CommandKind::MoveTo as u8 {
                    bad_limit
                } else {
                    bad
                };
                wrong(c.velocity_rad_s) && value.to_bits() == c.velocity_rad_s.to_bits()
            }
            CommandField::Acceleration => {
                // A limit for move-to and jog, a setpoint (finite, or NaN for none) for stream.
                let stream = c.kind == CommandKind::Stream as u8;
                let a = c.acceleration_rad_s2;
                let wrong = if stream { a.is_infinite() } else { bad_limit(a) };
                wrong && value.to_bits() == a.to_bits()
            }
            CommandField::Timeout => value == f64::from(c.timeout_ms),
            CommandField::ClientId => {
                request.client_id == 0
                    && [CommandKind::StreamClaim as u8, CommandKind::StreamRelease as u8].contains(&c.kind)
            }
        },
        _ => false,
    };
    assert!(
        ok,
        "{request:?} (joint count {joint_count}) rejected for a reason its bytes do not show: {reason:?}"
    );
    assert!(!reason.to_string().is_empty(), "{reason:?}: empty message");
}
