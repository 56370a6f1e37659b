//! One joint's state in one control cycle, and its mode enumerations.
//!
//! Invariants: `mode`, `motion` and `homed` are stored as `u8` so that any byte pattern written by
//! another process is a valid `JointState`; the typed accessors decode them. All other fields are plain
//! numbers whose meaning does not depend on the other fields.

use iceoryx2::prelude::ZeroCopySend;

use crate::{FaultBits, HomingRestore, UnknownValue, WarningBits};

/// The joint's power state machine, modelled on CiA 402.
///
/// `Disabled → Enabled ↔ QuickStop`; any latched fault → `Fault`, left only by clear-faults (→ `Disabled`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum JointMode {
    /// No current; the motor board is disabled. The state after start-up and after clear-faults.
    Disabled = 0,
    /// The position loop runs and current flows.
    Enabled = 1,
    /// Decelerating to rest and holding, still powered; motion commands are rejected until re-enabled.
    QuickStop = 2,
    /// A fault latched: zero current, motor board disabled. Only clear-faults leaves it.
    Fault = 3,
}

impl JointMode {
    /// Every mode, in discriminant order.
    pub const ALL: [JointMode; 4] = [Self::Disabled, Self::Enabled, Self::QuickStop, Self::Fault];

    /// Short lower-case name, as tools print it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Disabled => "disabled",
            Self::Enabled => "enabled",
            Self::QuickStop => "quick-stop",
            Self::Fault => "fault",
        }
    }
}

impl TryFrom<u8> for JointMode {
    type Error = UnknownValue;
    fn try_from(v: u8) -> Result<Self, UnknownValue> {
        match v {
            0 => Ok(Self::Disabled),
            1 => Ok(Self::Enabled),
            2 => Ok(Self::QuickStop),
            3 => Ok(Self::Fault),
            _ => Err(UnknownValue(v)),
        }
    }
}

impl core::fmt::Display for JointMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What generates the setpoint while the joint is enabled (a sub-state of [`JointMode::Enabled`] and
/// [`JointMode::QuickStop`]; `Idle` otherwise).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MotionKind {
    /// No motion: holding the last setpoint (or disabled).
    Idle = 0,
    /// A profiled move-to is running.
    Move = 1,
    /// Jogging at a commanded velocity under a deadman timeout.
    Jog = 2,
    /// Following streamed setpoints from a planner.
    Stream = 3,
    /// Decelerating to rest (quick-stop, deadman or stream timeout, soft limit).
    Stopping = 4,
}

impl MotionKind {
    /// Short lower-case name, as tools print it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Move => "move",
            Self::Jog => "jog",
            Self::Stream => "stream",
            Self::Stopping => "stopping",
        }
    }
}

impl TryFrom<u8> for MotionKind {
    type Error = UnknownValue;
    fn try_from(v: u8) -> Result<Self, UnknownValue> {
        match v {
            0 => Ok(Self::Idle),
            1 => Ok(Self::Move),
            2 => Ok(Self::Jog),
            3 => Ok(Self::Stream),
            4 => Ok(Self::Stopping),
            _ => Err(UnknownValue(v)),
        }
    }
}

impl core::fmt::Display for MotionKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One joint in one control cycle. Joint-side units.
///
/// `seq` and `t_ns` equal those of the enclosing [`crate::StateSample`]; they are repeated so that a
/// `JointState` copied out of a sample (a logger, a plot) stays self-describing. The cycle's timing
/// (wake-up lateness, busy time) is a property of the cycle, not of a joint, and lives once in
/// [`crate::StateSample`].
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.JointState.v1")]
#[repr(C)]
pub struct JointState {
    /// Control cycle counter, +1 per executed cycle (skipped periods do not count).
    pub seq: u64,
    /// Time the cycle started, ns on CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// Measured joint position, rad (multi-turn, after the homing offset).
    pub position_rad: f64,
    /// Measured joint velocity, rad/s.
    pub velocity_rad_s: f64,
    /// Position setpoint of this cycle, rad.
    pub setpoint_position_rad: f64,
    /// Velocity setpoint of this cycle, rad/s.
    pub setpoint_velocity_rad_s: f64,
    /// q-axis current commanded to the motor board this cycle (after saturation), A.
    pub iq_command_a: f64,
    /// q-axis current measured by the motor board (latest status frame), A.
    pub iq_measured_a: f64,
    /// Setpoint minus measured position, rad.
    pub following_error_rad: f64,
    /// Latched faults (non-empty ⇔ mode is `Fault`, modulo one cycle).
    pub faults: FaultBits,
    /// Warnings that hold this cycle.
    pub warnings: WarningBits,
    mode: u8,
    motion: u8,
    homed: u8,
    /// A CiA 402 drive's latched EMCY: error code (little-endian) and error register; all zero for none. Taken
    /// from bytes that were reserved (zero), so the layout and a v1 reader stay as they were.
    drive_emcy: [u8; 3],
    /// What became of the stored homing at start-up ([`HomingRestore`]); taken from a reserved (zero) byte, so
    /// 0 is "none" for a v1 reader and writer alike.
    homing_restore: u8,
    _reserved: [u8; 1],
}

const _: () = assert!(core::mem::size_of::<JointState>() == 88);
const _: () = assert!(core::mem::align_of::<JointState>() == 8);

impl JointState {
    /// All zero: seq 0, disabled, idle, not homed, no faults.
    pub const ZERO: Self = Self {
        seq: 0,
        t_ns: 0,
        position_rad: 0.0,
        velocity_rad_s: 0.0,
        setpoint_position_rad: 0.0,
        setpoint_velocity_rad_s: 0.0,
        iq_command_a: 0.0,
        iq_measured_a: 0.0,
        following_error_rad: 0.0,
        faults: FaultBits::empty(),
        warnings: WarningBits::empty(),
        mode: JointMode::Disabled as u8,
        motion: MotionKind::Idle as u8,
        homed: 0,
        drive_emcy: [0; 3],
        homing_restore: HomingRestore::None as u8,
        _reserved: [0; 1],
    };

    /// The power mode.
    ///
    /// # Errors
    /// [`UnknownValue`] if the stored byte is not a mode (a foreign or corrupt writer).
    pub fn mode(&self) -> Result<JointMode, UnknownValue> {
        JointMode::try_from(self.mode)
    }

    /// Set the power mode.
    pub fn set_mode(&mut self, mode: JointMode) {
        self.mode = mode as u8;
    }

    /// The motion sub-state.
    ///
    /// # Errors
    /// [`UnknownValue`] if the stored byte is not a motion kind.
    pub fn motion(&self) -> Result<MotionKind, UnknownValue> {
        MotionKind::try_from(self.motion)
    }

    /// Set the motion sub-state.
    pub fn set_motion(&mut self, motion: MotionKind) {
        self.motion = motion as u8;
    }

    /// True once the joint has a valid zero (set-zero, or restored from the state file). Any non-zero
    /// byte reads as true.
    pub fn homed(&self) -> bool {
        self.homed != 0
    }

    /// Set the homed flag.
    pub fn set_homed(&mut self, homed: bool) {
        self.homed = u8::from(homed);
    }

    /// The EMCY a CiA 402 drive sent that latched `drive-emcy`: (error code, error register); `None` if none
    /// is latched (error code 0).
    pub fn drive_emcy(&self) -> Option<(u16, u8)> {
        let [c0, c1, register] = self.drive_emcy;
        let code = u16::from_le_bytes([c0, c1]);
        (code != 0).then_some((code, register))
    }

    /// Set the latched EMCY (`None`: none).
    pub fn set_drive_emcy(&mut self, emcy: Option<(u16, u8)>) {
        let (code, register) = emcy.unwrap_or((0, 0));
        let [c0, c1] = code.to_le_bytes();
        self.drive_emcy = [c0, c1, register];
    }
}

impl JointState {
    /// What became of the stored homing at start-up.
    ///
    /// # Errors
    /// [`UnknownValue`] if the stored byte is not a [`HomingRestore`].
    pub fn homing_restore(&self) -> Result<HomingRestore, UnknownValue> {
        HomingRestore::try_from(self.homing_restore)
    }

    /// Set what became of the stored homing.
    pub fn set_homing_restore(&mut self, restore: HomingRestore) {
        self.homing_restore = restore as u8;
    }
}

impl Default for JointState {
    fn default() -> Self {
        Self::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enums_round_trip_through_u8_and_reject_others() {
        for m in JointMode::ALL {
            assert_eq!(JointMode::try_from(m as u8), Ok(m));
        }
        assert_eq!(JointMode::try_from(4), Err(UnknownValue(4)));
        for v in 0..=4u8 {
            assert_eq!(MotionKind::try_from(v).map(|k| k as u8), Ok(v));
        }
        assert_eq!(MotionKind::try_from(200), Err(UnknownValue(200)));
    }

    #[test]
    fn private_field_offsets_are_pinned() {
        assert_eq!(core::mem::offset_of!(JointState, mode), 80);
        assert_eq!(core::mem::offset_of!(JointState, motion), 81);
        assert_eq!(core::mem::offset_of!(JointState, homed), 82);
        assert_eq!(core::mem::offset_of!(JointState, drive_emcy), 83);
        assert_eq!(core::mem::offset_of!(JointState, homing_restore), 86);
        assert_eq!(core::mem::offset_of!(JointState, _reserved), 87);
    }

    #[test]
    fn accessors_decode_what_setters_store() {
        let mut s = JointState::ZERO;
        assert_eq!(s.mode(), Ok(JointMode::Disabled));
        s.set_mode(JointMode::QuickStop);
        s.set_motion(MotionKind::Stopping);
        s.set_homed(true);
        assert_eq!(s.mode(), Ok(JointMode::QuickStop));
        assert_eq!(s.motion(), Ok(MotionKind::Stopping));
        assert!(s.homed());
        s.mode = 77;
        assert_eq!(s.mode(), Err(UnknownValue(77)));
    }
}
