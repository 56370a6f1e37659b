//! The messages a topside sends and gets back: a command and its reply, a setpoint sample, a stop.
//!
//! Every message from the topside names the sender by `remote_id`, a random non-zero `u64` each remote
//! client draws once (as `rtd_ipc::Client` does locally): the bridge serves each remote id through a daemon
//! client of its own, so stream ownership works between remote planners as between local ones.
//!
//! Layouts after the header:
//! - command: `remote_id` u64, `joint` u16, then the [`JointCommand`]: `kind, flags` u8, `timeout_ms` u32,
//!   `position_rad, velocity_rad_s, acceleration_rad_s2` f64;
//! - reply: the daemon's [`CommandReply`] in its own byte form ([`CommandReply::to_le_bytes`], 40 bytes),
//!   so every typed rejection arrives as the daemon gave it;
//! - setpoint: `remote_id, answers_seq` u64, `timeout_ms` u32, a list of joints (`index` u16, `position_rad,
//!   velocity_rad_s, acceleration_rad_s2, torque_ff_nm` f64);
//! - stop: the [`StopEvent`]'s event id as u16.

use rtd_ipc_types::{
    CommandReply, JointCommand, JointSetpoint, MAX_JOINTS, REPLY_BYTES, SetpointSample, StopEvent,
};

use super::codec::{Reader, Writer};
use super::{Kind, WireError};

/// A command from a remote client.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemoteCommand {
    /// The remote client's id (non-zero).
    pub remote_id: u64,
    /// Joint index.
    pub joint: u16,
    /// The command, as the daemon takes it (the daemon validates it).
    pub command: JointCommand,
}

/// The daemon's reply to a remote command.
pub type RemoteReply = CommandReply;

/// A setpoint sample from a remote planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemoteSetpoint {
    /// The remote client's id (non-zero).
    pub remote_id: u64,
    /// The sample, `client_id` 0 (the bridge's daemon client stamps its own).
    pub sample: SetpointSample,
}

/// A stop from a remote client.
pub type RemoteStop = StopEvent;

fn remote_id(r: &mut Reader<'_>) -> Result<u64, WireError> {
    match r.u64()? {
        0 => Err(WireError::Value {
            field: "remote_id",
            value: 0,
        }),
        id => Ok(id),
    }
}

/// Encode a command.
pub fn encode_command(c: &RemoteCommand, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Command);
    w.u64(c.remote_id);
    w.u16(c.joint);
    w.u8(c.command.kind);
    w.u8(c.command.flags);
    w.u32(c.command.timeout_ms);
    w.f64(c.command.position_rad);
    w.f64(c.command.velocity_rad_s);
    w.f64(c.command.acceleration_rad_s2);
}

/// Decode a command.
///
/// # Errors
/// [`WireError`] for anything but a complete command message with a non-zero remote id.
pub fn decode_command(data: &[u8]) -> Result<RemoteCommand, WireError> {
    let mut r = Reader::new(data, Kind::Command)?;
    let remote_id = remote_id(&mut r)?;
    let joint = r.u16()?;
    let mut command = JointCommand::enable();
    command.kind = r.u8()?;
    command.flags = r.u8()?;
    command.timeout_ms = r.u32()?;
    command.position_rad = r.f64()?;
    command.velocity_rad_s = r.f64()?;
    command.acceleration_rad_s2 = r.f64()?;
    r.finish()?;
    Ok(RemoteCommand {
        remote_id,
        joint,
        command,
    })
}

/// Encode a reply.
pub fn encode_reply(reply: &RemoteReply, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Reply);
    w.bytes(&reply.to_le_bytes());
}

/// Decode a reply.
///
/// # Errors
/// [`WireError`] for anything but a complete reply message.
pub fn decode_reply(data: &[u8]) -> Result<RemoteReply, WireError> {
    let mut r = Reader::new(data, Kind::Reply)?;
    let bytes = r.bytes::<REPLY_BYTES>()?;
    r.finish()?;
    Ok(CommandReply::from_le_bytes(&bytes))
}

/// Encode a setpoint sample (its `joint_mask` names the joints sent).
pub fn encode_setpoint(s: &RemoteSetpoint, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Setpoint);
    w.u64(s.remote_id);
    w.u64(s.sample.answers_seq);
    w.u32(s.sample.timeout_ms);
    w.len(s.sample.iter().count());
    for (i, j) in s.sample.iter() {
        w.u16(i as u16);
        for v in [
            j.position_rad,
            j.velocity_rad_s,
            j.acceleration_rad_s2,
            j.torque_ff_nm,
        ] {
            w.f64(v);
        }
    }
}

/// Decode a setpoint sample.
///
/// # Errors
/// [`WireError`] for anything but a complete setpoint message with distinct joint indices below
/// [`MAX_JOINTS`] and a non-zero remote id.
pub fn decode_setpoint(data: &[u8]) -> Result<RemoteSetpoint, WireError> {
    let mut r = Reader::new(data, Kind::Setpoint)?;
    let remote_id = remote_id(&mut r)?;
    let mut sample = SetpointSample::new(0, r.u64()?);
    sample.timeout_ms = r.u32()?;
    for _ in 0..r.len(MAX_JOINTS, "setpoint joints")? {
        let i = r.u16()?;
        let sp = JointSetpoint {
            position_rad: r.f64()?,
            velocity_rad_s: r.f64()?,
            acceleration_rad_s2: r.f64()?,
            torque_ff_nm: r.f64()?,
        };
        if sample.get(usize::from(i)).is_some() || !sample.set(usize::from(i), sp) {
            return Err(WireError::Value {
                field: "setpoint joint",
                value: i.into(),
            });
        }
    }
    r.finish()?;
    Ok(RemoteSetpoint { remote_id, sample })
}

/// Encode a stop.
pub fn encode_stop(s: &RemoteStop, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Stop);
    w.u16(s.to_event_id() as u16);
}

/// Decode a stop.
///
/// # Errors
/// [`WireError`] for anything but a complete stop message naming a known action.
pub fn decode_stop(data: &[u8]) -> Result<RemoteStop, WireError> {
    let mut r = Reader::new(data, Kind::Stop)?;
    let id = r.u16()?;
    r.finish()?;
    StopEvent::from_event_id(usize::from(id)).map_err(|_| WireError::Value {
        field: "stop",
        value: id.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_ipc_types::{MoveTarget, RejectReason, StopAction, StopTarget};

    #[test]
    fn commands_replies_setpoints_and_stops_round_trip() {
        let mut buf = Vec::new();
        let c = RemoteCommand {
            remote_id: 5,
            joint: 1,
            command: JointCommand::move_to(MoveTarget::Absolute(4.712), 0.5, f64::NAN),
        };
        encode_command(&c, &mut buf);
        let back = decode_command(&buf).unwrap();
        assert_eq!(
            (back.remote_id, back.joint, back.command.kind),
            (5, 1, c.command.kind)
        );
        assert_eq!(back.command.position_rad, 4.712);

        let reply = CommandReply::rejected(1, RejectReason::NotHomed);
        encode_reply(&reply, &mut buf);
        assert_eq!(decode_reply(&buf).unwrap().outcome(), Err(RejectReason::NotHomed));

        let mut sample = SetpointSample::new(0, 99);
        sample.timeout_ms = 50;
        sample.set(2, JointSetpoint::new(1.0, 0.5));
        let s = RemoteSetpoint { remote_id: 5, sample };
        encode_setpoint(&s, &mut buf);
        let back = decode_setpoint(&buf).unwrap();
        assert_eq!(back.sample.answers_seq, 99);
        assert_eq!(back.sample.get(2).map(|j| j.position_rad), Some(1.0));

        let stop = StopEvent {
            target: StopTarget::Joint(0),
            action: StopAction::Disable,
        };
        encode_stop(&stop, &mut buf);
        assert_eq!(decode_stop(&buf), Ok(stop));
    }

    #[test]
    fn garbage_and_anonymous_senders_are_refused() {
        let mut buf = Vec::new();
        let c = RemoteCommand {
            remote_id: 0,
            joint: 0,
            command: JointCommand::enable(),
        };
        encode_command(&c, &mut buf);
        assert_eq!(
            decode_command(&buf),
            Err(WireError::Value {
                field: "remote_id",
                value: 0
            })
        );
        assert_eq!(decode_command(b"hello, world"), Err(WireError::Magic));
        assert!(decode_setpoint(&[b'r', b'z', 1, 6, 1]).is_err());
        // The same joint twice.
        let mut w = Writer::new(&mut buf, Kind::Setpoint);
        w.u64(1);
        w.u64(1);
        w.u32(0);
        w.len(2);
        for _ in 0..2 {
            w.u16(0);
            for _ in 0..4 {
                w.f64(0.0);
            }
        }
        assert!(decode_setpoint(&buf).is_err());
        assert!(decode_stop(&[b'r', b'z', 1, 7, 0, 9]).is_err());
    }
}
