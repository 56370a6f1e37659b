//! One CiA 402 joint's side of the bus, [`Cia402Link`]: what its drive last reported (statusword, position,
//! velocity and torque actual, heartbeat, EMCY), the scalings between counts, per mille and the engine's units,
//! the power state machine's next controlword, and the RPDO of the cycle.
//!
//! It records and encodes; it does not judge. The checks that turn a silent heartbeat, an EMCY, a drive out of
//! "operation enabled" or a missing PDO into faults are `super::detect`'s; the current is the loop's.

use core::f64::consts::TAU;

use rtd_can::CanFrame;
use rtd_time::Nanos;

use super::settings::{Cia402Mode, Cia402Settings};
use super::wire::{self, CW_FAULT_RESET, DriveFrame, PowerState, Target};

/// The engine's multi-turn tracker counts 2^16 per motor turn.
const TRACKER_COUNTS: i64 = 1 << 16;

/// A CiA 402 drive as the engine sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cia402Link {
    /// The drive's settings.
    pub settings: Cia402Settings,
    gear_ratio: f64,
    torque_constant_nm_per_a: f64,
    /// The last statusword (0x6041).
    pub statusword: u16,
    /// The last position actual (0x6064), counts.
    pub position_counts: i32,
    /// When the last heartbeat arrived, and its NMT state.
    pub last_heartbeat: Option<(Nanos, u8)>,
    /// An EMCY with a non-zero code not yet judged (the latest one wins).
    pub pending_emcy: Option<(u16, u8)>,
    /// The drive's error register after its last EMCY (0 once it sent an error reset).
    pub error_register: u8,
    /// Consecutive cycles with a TPDO missing.
    pub missed_cycles: u8,
    /// rtd's joint has been closed loop since this cycle, and whether the drive reached operation enabled since.
    pub enabled_since: Option<Nanos>,
    /// The drive reported operation enabled since rtd enabled the joint.
    pub reached_enabled: bool,
    /// The controlword of the last RPDO.
    pub controlword: u16,
    /// CSP: the position target relative to the measured position of this cycle, rad (joint side).
    pub position_error_rad: f64,
}

impl Cia402Link {
    /// Nothing received yet; `gear_ratio` and `torque_constant_nm_per_a` are the joint model's.
    #[must_use]
    pub const fn new(settings: Cia402Settings, gear_ratio: f64, torque_constant_nm_per_a: f64) -> Self {
        Self {
            settings,
            gear_ratio,
            torque_constant_nm_per_a,
            statusword: 0,
            position_counts: 0,
            last_heartbeat: None,
            pending_emcy: None,
            error_register: 0,
            missed_cycles: 0,
            enabled_since: None,
            reached_enabled: false,
            controlword: wire::CW_SHUTDOWN,
            position_error_rad: 0.0,
        }
    }

    /// The power state of the last statusword.
    #[must_use]
    pub const fn power_state(&self) -> PowerState {
        PowerState::from_statusword(self.statusword)
    }

    /// The motor angle as the engine's 16-bit tracker counts it, from position actual counts.
    #[must_use]
    pub fn tracker_angle(&self, counts: i32) -> u16 {
        let cpt = i64::from(self.settings.counts_per_turn.max(1));
        let within = i64::from(counts).rem_euclid(cpt);
        u16::try_from(within * TRACKER_COUNTS / cpt).unwrap_or(0)
    }

    /// Joint velocity, rad/s, from velocity actual counts/s.
    #[must_use]
    pub fn joint_velocity_rad_s(&self, counts_s: i32) -> f64 {
        f64::from(counts_s) / f64::from(self.settings.counts_per_turn.max(1)) * TAU / self.gear_ratio
    }

    /// Motor current equivalent (A, through k_t) of a torque in per mille of the rated torque.
    #[must_use]
    pub fn current_a(&self, permille: i16) -> f64 {
        f64::from(permille) / 1000.0 * self.settings.rated_torque_nm / self.torque_constant_nm_per_a
    }

    /// The target torque, per mille of rated (rounded, saturated to i16), of a current command in A.
    #[must_use]
    pub fn torque_permille(&self, iq_a: f64) -> i16 {
        let permille =
            (iq_a * self.torque_constant_nm_per_a / self.settings.rated_torque_nm * 1000.0).round();
        if permille.is_nan() {
            return 0;
        }
        #[allow(clippy::cast_possible_truncation)] // clamped to the i16 range first
        let t = permille.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16;
        t
    }

    /// CSP's target: the measured position counts moved by `error_rad` at the joint.
    #[must_use]
    pub fn target_counts(&self, error_rad: f64) -> i32 {
        let counts = error_rad * self.gear_ratio / TAU * f64::from(self.settings.counts_per_turn);
        let counts = if counts.is_finite() { counts.round() } else { 0.0 };
        #[allow(clippy::cast_possible_truncation)] // clamped to the i32 range first
        let delta = counts.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        self.position_counts.saturating_add(delta)
    }

    /// Record a decoded frame at `now`.
    pub fn on_frame(&mut self, now: Nanos, frame: DriveFrame) {
        match frame {
            DriveFrame::Tpdo1 {
                statusword,
                position_counts,
            } => {
                self.statusword = statusword;
                self.position_counts = position_counts;
                if self.enabled_since.is_some() && self.power_state() == PowerState::OperationEnabled {
                    self.reached_enabled = true;
                }
            }
            DriveFrame::Tpdo2 { .. } => {}
            DriveFrame::Emcy { code, register } => {
                self.error_register = register;
                if code != 0 {
                    self.pending_emcy = Some((code, register));
                }
            }
            DriveFrame::Heartbeat { state } => self.last_heartbeat = Some((now, state)),
        }
    }

    /// This cycle's RPDO: towards operation enabled with the torque (CST) or position (CSP) target while
    /// `closed_loop`, else towards ready to switch on with zero torque (the power stage off); a fault reset
    /// while `clearing`.
    pub fn rpdo(&mut self, now: Nanos, closed_loop: bool, clearing: bool, iq_a: f64) -> Option<CanFrame> {
        if closed_loop {
            self.enabled_since.get_or_insert(now);
        } else {
            self.enabled_since = None;
            self.reached_enabled = false;
        }
        let state = self.power_state();
        let cw = if clearing && state.is_fault() && self.controlword != CW_FAULT_RESET {
            CW_FAULT_RESET
        } else {
            wire::next_controlword(state, closed_loop)
        };
        self.controlword = cw;
        let driving = closed_loop && state == PowerState::OperationEnabled;
        let target = match self.settings.mode {
            Cia402Mode::Cst => Target::TorquePermille(if driving { self.torque_permille(iq_a) } else { 0 }),
            Cia402Mode::Csp => Target::PositionCounts(if driving {
                self.target_counts(self.position_error_rad)
            } else {
                self.position_counts
            }),
        };
        wire::rpdo1(self.settings.node, cw, target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link() -> Cia402Link {
        Cia402Link::new(Cia402Settings::cst(5), 80.0, 0.132)
    }

    #[test]
    fn scalings_round_trip() {
        let l = link();
        assert_eq!(l.tracker_angle(1024), 16384);
        assert_eq!(l.tracker_angle(-1), 65520);
        assert_eq!(l.tracker_angle(4096 * 3 + 2048), 32768);
        // 1 A * 0.132 N·m/A of 0.5 N·m = 264 per mille; back within one per mille.
        assert_eq!(l.torque_permille(1.0), 264);
        assert!((l.current_a(264) - 1.0).abs() < 0.004);
        assert_eq!(l.torque_permille(f64::NAN), 0);
        assert_eq!(l.torque_permille(1e9), i16::MAX);
        // One motor turn per second = 2π/80 rad/s at the joint.
        assert!((l.joint_velocity_rad_s(4096) - TAU / 80.0).abs() < 1e-12);
        // 2π/80 rad at the joint is one motor turn.
        assert_eq!(l.target_counts(TAU / 80.0), 4096);
    }

    #[test]
    fn a_fault_reset_is_one_rising_edge_then_shutdown() {
        let mut l = link();
        l.statusword = 0x0218; // fault
        l.controlword = wire::CW_SHUTDOWN;
        let cw = |f: Option<CanFrame>| u16::from_le_bytes([f.unwrap().data()[0], f.unwrap().data()[1]]);
        assert_eq!(cw(l.rpdo(Nanos(0), false, true, 0.0)), CW_FAULT_RESET);
        assert_eq!(cw(l.rpdo(Nanos(1), false, true, 0.0)), wire::CW_SHUTDOWN);
        assert_eq!(cw(l.rpdo(Nanos(2), false, true, 0.0)), CW_FAULT_RESET);
    }

    #[test]
    fn torque_is_sent_only_in_operation_enabled() {
        let mut l = link();
        l.statusword = 0x0233; // switched on
        let f = l.rpdo(Nanos(0), true, false, 1.0).unwrap();
        assert_eq!(f.data(), &[0x0F, 0, 0, 0]);
        l.statusword = 0x0237;
        let f = l.rpdo(Nanos(1), true, false, 1.0).unwrap();
        assert_eq!(f.data(), &[0x0F, 0, 0x08, 0x01]);
        let f = l.rpdo(Nanos(2), false, false, 1.0).unwrap();
        assert_eq!(f.data(), &[0x06, 0, 0, 0]);
    }
}
