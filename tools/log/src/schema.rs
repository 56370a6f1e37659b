//! How rtd's messages are laid out in a recording: `ros2msg` schemas and their CDR encoding.
//!
//! # Why CDR with a `ros2msg` schema
//! Foxglove decodes MCAP messages in a few encodings only (JSON, Protobuf, FlatBuffers, ROS 1, ROS 2
//! CDR); a home-made binary would show up as opaque bytes. CDR is a fixed little-endian binary with
//! a plain-text schema, so it costs about what a memcpy of the numbers costs, and a 6-joint sample is
//! ~0.6 KB where the same sample as JSON is ~2.4 KB. `cargo run --release -p rtd-log --example
//! encode_cost` measures both (the figures are in `docs/recorder.md`).
//!
//! The schemas below are the documentation of the format: field names carry their units, as in
//! `rtd_ipc_types`, and the field order is the wire order. Joint names are in every state message
//! (so a Foxglove plot path can say `joints[:]{name=="wrist"}.position_rad`); the rest of the daemon's
//! metadata is an MCAP metadata record (see [`crate::writer`]).
//!
//! What it deliberately does not do: write the file (that is [`crate::writer`]) or decide what is
//! recorded (the recorder copies every field of `StateSample`). The statistics message is generated from
//! `rtd_ipc_types`' counter tables in [`crate::stats_schema`].

use rtd_ipc_types::{
    FaultBits, JointMode, JointState, MAX_JOINTS, MotionKind, StateSample, UnknownValue, WarningBits,
};

use crate::cdr::{CdrError, CdrReader, CdrWriter};

pub use crate::stats_schema::{STATS_SCHEMA_NAME, StatsLayout, decode_stats, encode_stats, stats_schema};

/// MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// Topic of the per-cycle state.
pub const STATE_TOPIC: &str = "/rtd/state";
/// Topic of the statistics snapshots.
pub const STATS_TOPIC: &str = "/rtd/stats";

/// Schema name of [`STATE_SCHEMA`].
pub const STATE_SCHEMA_NAME: &str = "rtd_msgs/msg/StateSample";

/// The state message: one per control cycle, all joints of that cycle.
pub const STATE_SCHEMA: &str = "\
# One control cycle of the rtd daemon (rtd_ipc_types::StateSample), all joints together.
# Times are CLOCK_MONOTONIC nanoseconds of the daemon's machine.
uint64 seq            # control cycle counter, +1 per executed cycle; a jump is a lost sample
uint64 t_ns           # cycle start (wake-up), ns
uint64 lateness_ns    # wake-up lateness after the deadline, ns
uint64 busy_ns        # wake-up to end of the cycle's work, ns
uint64 overruns       # overruns since the daemon started
rtd_msgs/JointState[] joints
================================================================================
MSG: rtd_msgs/JointState
float64 position_rad             # measured joint position (multi-turn, after homing), rad
float64 velocity_rad_s           # measured joint velocity, rad/s
float64 setpoint_position_rad    # position setpoint of this cycle, rad
float64 setpoint_velocity_rad_s  # velocity setpoint of this cycle, rad/s
float64 iq_command_a             # q-axis current commanded (after saturation), A
float64 iq_measured_a            # q-axis current measured by the motor board, A
float64 following_error_rad      # setpoint minus measured position, rad
uint32 faults                    # latched fault bits (rtd_ipc_types::FaultBits)
uint32 warnings                  # warning bits (rtd_ipc_types::WarningBits)
uint8 mode                       # 0 disabled, 1 enabled, 2 quick-stop, 3 fault
uint8 motion                     # 0 idle, 1 move, 2 jog, 3 stream, 4 stopping
bool homed
string name                      # joint name from the daemon's configuration
";

/// Encode one state sample. `names[i]` is joint `i`'s name (missing names are written empty).
pub fn encode_state(sample: &StateSample, names: &[String], buf: &mut Vec<u8>) {
    let mut w = CdrWriter::new(buf);
    w.u64(sample.seq);
    w.u64(sample.t_ns);
    w.u64(sample.lateness_ns);
    w.u64(sample.busy_ns);
    w.u64(sample.overruns);
    let joints = sample.joints();
    w.len(joints.len());
    for (i, j) in joints.iter().enumerate() {
        w.f64(j.position_rad);
        w.f64(j.velocity_rad_s);
        w.f64(j.setpoint_position_rad);
        w.f64(j.setpoint_velocity_rad_s);
        w.f64(j.iq_command_a);
        w.f64(j.iq_measured_a);
        w.f64(j.following_error_rad);
        w.u32(j.faults.bits());
        w.u32(j.warnings.bits());
        // An unknown byte from another build is kept as it is: the file records what was sent.
        w.u8(j.mode().map_or(u8::MAX, |m| m as u8));
        w.u8(j.motion().map_or(u8::MAX, |m| m as u8));
        w.u8(u8::from(j.homed()));
        w.string(names.get(i).map_or("", String::as_str));
    }
}

/// Why a recorded message could not be decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The CDR bytes are malformed.
    #[error(transparent)]
    Cdr(#[from] CdrError),
    /// A recorded statistics schema that is not one rtd-log writes (the line, from 0, of the schema text).
    #[error("the statistics schema is not rtd-log's (line {line})")]
    Schema {
        /// The offending line of the schema text, from 0.
        line: usize,
    },
    /// A mode or motion byte that this build does not know.
    #[error("joint {joint}: {field} has {value}")]
    Unknown {
        /// Joint index in the sample.
        joint: usize,
        /// `mode` or `motion`.
        field: &'static str,
        /// The stored byte.
        value: UnknownValue,
    },
}

/// One joint of a decoded state message.
#[derive(Clone, Debug, PartialEq)]
pub struct JointRecord {
    /// The joint's name as recorded.
    pub name: String,
    /// Its state; `seq` and `t_ns` are those of the enclosing [`StateRecord`].
    pub state: JointState,
}

/// A decoded state message.
#[derive(Clone, Debug, PartialEq)]
pub struct StateRecord {
    /// Control cycle counter.
    pub seq: u64,
    /// Cycle start, ns on the daemon's CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// Wake-up lateness, ns.
    pub lateness_ns: u64,
    /// Busy time, ns.
    pub busy_ns: u64,
    /// Overruns since start.
    pub overruns: u64,
    /// The joints, in index order.
    pub joints: Vec<JointRecord>,
}

/// Decode a state message written by [`encode_state`].
///
/// # Errors
/// [`DecodeError`] for malformed bytes or unknown mode/motion values.
pub fn decode_state(data: &[u8]) -> Result<StateRecord, DecodeError> {
    let mut r = CdrReader::new(data)?;
    let (seq, t_ns, lateness_ns, busy_ns, overruns) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?, r.u64()?);
    let n = r.len(MAX_JOINTS)?;
    let mut joints = Vec::with_capacity(n);
    for joint in 0..n {
        let mut s = JointState::ZERO;
        s.seq = seq;
        s.t_ns = t_ns;
        s.position_rad = r.f64()?;
        s.velocity_rad_s = r.f64()?;
        s.setpoint_position_rad = r.f64()?;
        s.setpoint_velocity_rad_s = r.f64()?;
        s.iq_command_a = r.f64()?;
        s.iq_measured_a = r.f64()?;
        s.following_error_rad = r.f64()?;
        s.faults = FaultBits::from_bits_retain(r.u32()?);
        s.warnings = WarningBits::from_bits_retain(r.u32()?);
        let mode = JointMode::try_from(r.u8()?).map_err(|value| DecodeError::Unknown {
            joint,
            field: "mode",
            value,
        })?;
        let motion = MotionKind::try_from(r.u8()?).map_err(|value| DecodeError::Unknown {
            joint,
            field: "motion",
            value,
        })?;
        s.set_mode(mode);
        s.set_motion(motion);
        s.set_homed(r.u8()? != 0);
        let name = r.string()?.to_owned();
        joints.push(JointRecord { name, state: s });
    }
    Ok(StateRecord {
        seq,
        t_ns,
        lateness_ns,
        busy_ns,
        overruns,
        joints,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> StateSample {
        let mut s = StateSample::ZERO;
        s.seq = 42;
        s.t_ns = 1_000_000_042;
        s.lateness_ns = 17_000;
        s.busy_ns = 9_000;
        s.overruns = 3;
        s.joint_count = 2;
        for (i, j) in s.joints_mut().iter_mut().enumerate() {
            let k = i as f64 + 1.0;
            j.seq = 42;
            j.t_ns = 1_000_000_042;
            j.position_rad = 0.1 * k;
            j.velocity_rad_s = -0.2 * k;
            j.setpoint_position_rad = 0.3 * k;
            j.setpoint_velocity_rad_s = 0.4 * k;
            j.iq_command_a = 1.5 * k;
            j.iq_measured_a = 1.25 * k;
            j.following_error_rad = 0.2 * k;
            j.faults = FaultBits::FOLLOWING_ERROR;
            j.warnings = WarningBits::from_bits_retain(0x8000_0001);
            j.set_mode(JointMode::QuickStop);
            j.set_motion(MotionKind::Stopping);
            j.set_homed(i == 1);
        }
        s
    }

    #[test]
    fn state_round_trips_every_field() {
        let s = sample();
        let names = vec!["wrist".to_owned(), "elbow".to_owned()];
        let mut buf = Vec::new();
        encode_state(&s, &names, &mut buf);
        let r = decode_state(&buf).unwrap();
        assert_eq!(
            (r.seq, r.t_ns, r.lateness_ns, r.busy_ns, r.overruns),
            (42, 1_000_000_042, 17_000, 9_000, 3)
        );
        assert_eq!(r.joints.len(), 2);
        for (i, j) in r.joints.iter().enumerate() {
            assert_eq!(j.name, names[i]);
            assert_eq!(j.state, s.joints[i]);
        }
        // 4 header + 5 x 8 + 4 count, then per joint 7 x 8 + 2 x 4 + 3 + a 4-byte length, the
        // name and its NUL (aligned to 8 before the next joint's first float).
        assert_eq!(
            buf.len(),
            4 + 40 + 4 + 4 + 56 + 8 + 3 + 1 + 4 + 6 + 2 + 56 + 8 + 3 + 1 + 4 + 6
        );
    }

    #[test]
    fn truncated_or_unknown_state_is_an_error() {
        let mut buf = Vec::new();
        encode_state(&sample(), &[], &mut buf);
        for cut in [3, 10, 48, buf.len() - 1] {
            assert!(
                matches!(decode_state(&buf[..cut]), Err(DecodeError::Cdr(_))),
                "cut at {cut}"
            );
        }
        // The mode byte of joint 0 sits right after its 7 floats and 2 u32s.
        let mode_at = 4 + 40 + 4 + 4 + 56 + 8;
        buf[mode_at] = 9;
        assert_eq!(
            decode_state(&buf),
            Err(DecodeError::Unknown {
                joint: 0,
                field: "mode",
                value: UnknownValue(9)
            })
        );
    }
}
