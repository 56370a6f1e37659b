//! The state message: one control cycle's [`StateSample`] with only its live joints, plus the bridge's own
//! sequence number (`bridge_seq`, +1 per state the bridge publishes: a gap on the topside is a sample lost
//! on the tether, whatever the rate policy skipped on purpose; `seq` still counts the daemon's cycles).
//!
//! Layout after the header: `bridge_seq, seq, t_ns, lateness_ns, busy_ns, overruns` (u64 each),
//! `joint_count` (u16), then per joint `position_rad, velocity_rad_s, setpoint_position_rad,
//! setpoint_velocity_rad_s, iq_command_a, iq_measured_a, following_error_rad` (f64 each), `faults, warnings`
//! (u32 each), `mode, motion, homed` (u8 each): 67 bytes a joint. A joint's own `seq` and `t_ns` are the
//! sample's (they are repeated in shared memory only for copies of one joint).

use rtd_ipc_types::{FaultBits, JointMode, JointState, MAX_JOINTS, MotionKind, StateSample, WarningBits};

use super::codec::{Reader, Writer};
use super::{Kind, WireError};

/// A state as it crossed the tether.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TetherState {
    /// The bridge's count of published states (1 for the first).
    pub bridge_seq: u64,
    /// The daemon's sample.
    pub sample: StateSample,
}

/// Encode `sample` as the bridge's `bridge_seq`-th state into `buf`.
pub fn encode_state(bridge_seq: u64, sample: &StateSample, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::State);
    for v in [
        bridge_seq,
        sample.seq,
        sample.t_ns,
        sample.lateness_ns,
        sample.busy_ns,
        sample.overruns,
    ] {
        w.u64(v);
    }
    let joints = sample.joints();
    w.len(joints.len());
    for j in joints {
        for v in [
            j.position_rad,
            j.velocity_rad_s,
            j.setpoint_position_rad,
            j.setpoint_velocity_rad_s,
            j.iq_command_a,
            j.iq_measured_a,
            j.following_error_rad,
        ] {
            w.f64(v);
        }
        w.u32(j.faults.bits());
        w.u32(j.warnings.bits());
        // A byte that is no mode or motion in shared memory is passed on as it is; the topside refuses it.
        w.u8(j.mode().map_or(u8::MAX, |m| m as u8));
        w.u8(j.motion().map_or(u8::MAX, |m| m as u8));
        w.u8(u8::from(j.homed()));
    }
}

/// Decode a state message.
///
/// # Errors
/// [`WireError`] for anything but a complete state message with valid modes and motions.
pub fn decode_state(data: &[u8]) -> Result<TetherState, WireError> {
    let mut r = Reader::new(data, Kind::State)?;
    let bridge_seq = r.u64()?;
    let mut sample = StateSample::ZERO;
    sample.seq = r.u64()?;
    sample.t_ns = r.u64()?;
    sample.lateness_ns = r.u64()?;
    sample.busy_ns = r.u64()?;
    sample.overruns = r.u64()?;
    let n = r.len(MAX_JOINTS, "joint_count")?;
    sample.joint_count = n as u16;
    let (seq, t_ns) = (sample.seq, sample.t_ns);
    for j in sample.joints_mut() {
        *j = JointState::ZERO;
        j.seq = seq;
        j.t_ns = t_ns;
        j.position_rad = r.f64()?;
        j.velocity_rad_s = r.f64()?;
        j.setpoint_position_rad = r.f64()?;
        j.setpoint_velocity_rad_s = r.f64()?;
        j.iq_command_a = r.f64()?;
        j.iq_measured_a = r.f64()?;
        j.following_error_rad = r.f64()?;
        j.faults = FaultBits::from_bits_retain(r.u32()?);
        j.warnings = WarningBits::from_bits_retain(r.u32()?);
        let mode = r.u8()?;
        j.set_mode(JointMode::try_from(mode).map_err(|_| WireError::Value {
            field: "mode",
            value: mode.into(),
        })?);
        let motion = r.u8()?;
        j.set_motion(MotionKind::try_from(motion).map_err(|_| WireError::Value {
            field: "motion",
            value: motion.into(),
        })?);
        let homed = r.u8()?;
        if homed > 1 {
            return Err(WireError::Value {
                field: "homed",
                value: homed.into(),
            });
        }
        j.set_homed(homed == 1);
    }
    r.finish()?;
    Ok(TetherState { bridge_seq, sample })
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample(n: u16) -> StateSample {
        let mut s = StateSample::ZERO;
        s.seq = 42;
        s.t_ns = 1_000_000_042;
        s.lateness_ns = 7;
        s.busy_ns = 30_000;
        s.overruns = 1;
        s.joint_count = n;
        let (seq, t) = (s.seq, s.t_ns);
        for (i, j) in s.joints_mut().iter_mut().enumerate() {
            j.seq = seq;
            j.t_ns = t;
            j.position_rad = 4.712 + i as f64;
            j.velocity_rad_s = -0.5;
            j.setpoint_position_rad = 4.7;
            j.iq_command_a = 1.25;
            j.faults = FaultBits::from_bits_retain(0b101);
            j.set_mode(JointMode::Enabled);
            j.set_motion(MotionKind::Stream);
            j.set_homed(true);
        }
        s
    }

    #[test]
    fn a_state_round_trips_with_its_live_joints_only() {
        let mut buf = Vec::new();
        let s = sample(3);
        encode_state(9, &s, &mut buf);
        assert_eq!(buf.len(), 4 + 6 * 8 + 2 + 3 * 67);
        assert_eq!(
            decode_state(&buf),
            Ok(TetherState {
                bridge_seq: 9,
                sample: s
            })
        );
    }

    #[test]
    fn every_truncation_and_a_bad_mode_are_refused() {
        let mut buf = Vec::new();
        encode_state(1, &sample(2), &mut buf);
        for cut in 0..buf.len() {
            assert!(decode_state(&buf[..cut]).is_err(), "cut at {cut}");
        }
        let mut long = buf.clone();
        long.push(0);
        assert!(matches!(
            decode_state(&long),
            Err(WireError::Trailing { extra: 1, .. })
        ));
        // The first joint's mode byte.
        let mode_at = 4 + 48 + 2 + 56 + 8;
        buf[mode_at] = 200;
        assert_eq!(
            decode_state(&buf),
            Err(WireError::Value {
                field: "mode",
                value: 200
            })
        );
        buf[2] = 99;
        assert_eq!(decode_state(&buf), Err(WireError::Version { got: 99 }));
    }
}
