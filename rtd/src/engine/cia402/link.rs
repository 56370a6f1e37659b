//! One CiA 402 joint's side of the bus, [`Cia402Link`]: what its drive last reported (statusword, position,
//! velocity and torque actual, heartbeat, EMCY), the scalings between increments, per mille and the engine's
//! units (rtd-canopen's `Scaling`), the power state machine's next controlword (rtd-canopen's `PowerMaster`), and
//! the RPDO of the cycle.
//!
//! It records and encodes; it does not judge. The checks that turn a silent heartbeat, an EMCY, a drive out of
//! "operation enabled" or a missing PDO into faults are `super::detect`'s; the current is the loop's.

use rtd_can::CanFrame;
use rtd_canopen::cia402::process::Target;
use rtd_canopen::cia402::scaling::Scaling;
use rtd_canopen::nmt::NmtState;
use rtd_time::Nanos;

use super::settings::{Cia402Mode, Cia402Settings};
use super::wire::{self, DriveFrame, PowerMaster, PowerState, Want};

/// The engine's multi-turn tracker counts 2^16 per motor turn.
const TRACKER_COUNTS: i64 = 1 << 16;

/// A CiA 402 drive as the engine sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cia402Link {
    /// The drive's settings.
    pub settings: Cia402Settings,
    scaling: Scaling,
    torque_constant_nm_per_a: f64,
    /// The last statusword (0x6041).
    pub statusword: u16,
    /// The last position actual (0x6064), increments.
    pub position_counts: i32,
    /// The position actual unwrapped across the i32's wrap (a move of less than 2³¹ increments per TPDO), and the
    /// engine's tracker counts of it; `None` before the first TPDO1.
    unwrapped: Option<(i64, i64)>,
    /// The tracker counts moved by the last TPDO1 (`None` for the first).
    pub tracker_step: Option<i64>,
    /// When the last heartbeat arrived, and its NMT state.
    pub last_heartbeat: Option<(Nanos, NmtState)>,
    /// An EMCY with a non-zero code not yet judged (the latest one wins).
    pub pending_emcy: Option<(u16, u8)>,
    /// The EMCY that latched `drive-emcy` (published with the state until the clear).
    pub latched_emcy: Option<(u16, u8)>,
    /// Consecutive cycles with a TPDO missing.
    pub missed_cycles: u8,
    /// rtd's joint has been closed loop since this cycle.
    pub enabled_since: Option<Nanos>,
    /// The drive reported operation enabled since rtd enabled the joint.
    pub reached_enabled: bool,
    /// A clear's fault reset is under way until this time (the enable timeout after it began): the drive's
    /// fault state is not judged, and the reset goes on, until it has left fault or the time is up.
    pub reset_until: Option<Nanos>,
    power: PowerMaster,
    /// CSP: the position target relative to the measured position of this cycle, rad (joint side).
    pub position_error_rad: f64,
}

impl Cia402Link {
    /// Nothing received yet; `gear_ratio` and `torque_constant_nm_per_a` are the joint model's.
    #[must_use]
    pub fn new(settings: Cia402Settings, gear_ratio: f64, torque_constant_nm_per_a: f64) -> Self {
        Self {
            settings,
            scaling: Scaling {
                increments_per_motor_rev: f64::from(settings.counts_per_turn),
                gear_ratio,
                rated_torque_nm: settings.rated_torque_nm,
            },
            torque_constant_nm_per_a,
            statusword: 0,
            position_counts: 0,
            unwrapped: None,
            tracker_step: None,
            last_heartbeat: None,
            pending_emcy: None,
            latched_emcy: None,
            missed_cycles: 0,
            enabled_since: None,
            reached_enabled: false,
            reset_until: None,
            power: PowerMaster::new(),
            position_error_rad: 0.0,
        }
    }

    /// The power state of the last statusword.
    #[must_use]
    pub fn power_state(&self) -> PowerState {
        wire::power_state(self.statusword)
    }

    /// The controlword of the last RPDO.
    #[must_use]
    pub const fn controlword(&self) -> u16 {
        self.power.previous()
    }

    /// The motor angle as the engine's 16-bit tracker counts it, from position actual increments.
    #[must_use]
    pub fn tracker_angle(&self, counts: i32) -> u16 {
        let cpt = i64::from(self.settings.counts_per_turn.max(1));
        let within = i64::from(counts).rem_euclid(cpt);
        u16::try_from(within * TRACKER_COUNTS / cpt).unwrap_or(0)
    }

    /// The engine's tracker counts (2^16 per motor turn) of `counts` unwrapped increments: whole turns, and within
    /// the turn as [`Self::tracker_angle`] has it, so a step between two of them agrees with the angles.
    fn tracker_count(&self, counts: i64) -> i64 {
        let cpt = i64::from(self.settings.counts_per_turn.max(1));
        counts
            .div_euclid(cpt)
            .wrapping_mul(TRACKER_COUNTS)
            .wrapping_add(counts.rem_euclid(cpt) * TRACKER_COUNTS / cpt)
    }

    /// Joint velocity, rad/s, from velocity actual increments/s.
    #[must_use]
    pub fn joint_velocity_rad_s(&self, counts_s: i32) -> f64 {
        self.scaling.velocity_rad_s(counts_s)
    }

    /// Motor current equivalent (A, through k_t) of a torque in per mille of the rated torque.
    #[must_use]
    pub fn current_a(&self, permille: i16) -> f64 {
        self.scaling.torque_nm(permille) / self.torque_constant_nm_per_a
    }

    /// The target torque, per mille of rated, of a current command in A (NaN: 0).
    #[must_use]
    pub fn torque_permille(&self, iq_a: f64) -> i16 {
        self.scaling
            .torque_per_mille(iq_a * self.torque_constant_nm_per_a)
            .unwrap_or(0)
    }

    /// CSP's target: the measured position increments moved by `error_rad` at the joint.
    #[must_use]
    pub fn target_counts(&self, error_rad: f64) -> i32 {
        let delta = self.scaling.position_increments(error_rad).unwrap_or(0);
        self.position_counts.saturating_add(delta)
    }

    /// Record a decoded frame at `now`.
    pub fn on_frame(&mut self, now: Nanos, frame: DriveFrame) {
        match frame {
            DriveFrame::Tpdo1(t) => {
                self.statusword = t.statusword;
                let counts = match self.unwrapped {
                    Some((u, _)) => u.wrapping_add(i64::from(t.position.wrapping_sub(self.position_counts))),
                    None => i64::from(t.position),
                };
                let tracker = self.tracker_count(counts);
                self.tracker_step = self.unwrapped.map(|(_, before)| tracker.wrapping_sub(before));
                self.unwrapped = Some((counts, tracker));
                self.position_counts = t.position;
                if !wire::is_fault(self.power_state()) {
                    self.reset_until = None;
                }
                if self.enabled_since.is_some() && self.power_state() == PowerState::OperationEnabled {
                    self.reached_enabled = true;
                }
            }
            DriveFrame::Tpdo2(_) => {}
            DriveFrame::Emcy { code, register } => {
                if code != 0 {
                    self.pending_emcy = Some((code, register));
                }
            }
            DriveFrame::Heartbeat(state) => self.last_heartbeat = Some((now, state)),
        }
    }

    /// Whether a clear's fault reset is still under way at `now` (see [`Cia402Link::reset_until`]).
    #[must_use]
    pub fn resetting(&self, now: Nanos) -> bool {
        self.reset_until.is_some_and(|until| now <= until)
    }

    /// This cycle's RPDO: towards operation enabled with the torque (CST) or position (CSP) target while
    /// `closed_loop`, else disable voltage with zero torque (the power stage off); a fault reset while
    /// `clearing` and the drive is in fault.
    pub fn rpdo(&mut self, now: Nanos, closed_loop: bool, clearing: bool, iq_a: f64) -> Option<CanFrame> {
        if closed_loop {
            self.enabled_since.get_or_insert(now);
        } else {
            self.enabled_since = None;
            self.reached_enabled = false;
        }
        let state = self.power_state();
        if clearing && wire::is_fault(state) && self.reset_until.is_none() {
            self.reset_until = Some(now.saturating_add_duration(self.settings.enable_timeout));
        }
        let resetting = self.resetting(now);
        let want = match (closed_loop, (clearing || resetting) && wire::is_fault(state)) {
            (_, true) => Want::FaultReset,
            (true, false) => Want::Enabled,
            (false, false) => Want::Disabled,
        };
        let cw = self.power.next(state, want);
        let driving = closed_loop && state == PowerState::OperationEnabled;
        let target = match self.settings.mode {
            Cia402Mode::Cst => Target::Torque(if driving { self.torque_permille(iq_a) } else { 0 }),
            Cia402Mode::Csp => Target::Position(if driving {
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
    use core::f64::consts::TAU;

    fn link() -> Cia402Link {
        Cia402Link::new(Cia402Settings::cst(5), 80.0, 0.132)
    }

    fn words(f: Option<CanFrame>) -> (u16, i16) {
        let d = f.unwrap();
        let d = d.data();
        (u16::from_le_bytes([d[0], d[1]]), i16::from_le_bytes([d[2], d[3]]))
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
        assert_eq!(l.torque_permille(1e9), 32767);
        // One motor turn per second = 2π/80 rad/s at the joint.
        assert!((l.joint_velocity_rad_s(4096) - TAU / 80.0).abs() < 1e-12);
        assert_eq!(l.target_counts(TAU / 80.0), 4096);
    }

    #[test]
    fn the_tracker_step_is_the_drives_whole_move_across_turns_and_the_i32_wrap() {
        let mut l = link();
        let t1 = |position| {
            DriveFrame::Tpdo1(rtd_canopen::cia402::process::Tpdo1 {
                statusword: 0x0237,
                position,
                torque: 0,
            })
        };
        l.on_frame(Nanos(0), t1(100));
        assert_eq!(l.tracker_step, None);
        // 2.75 turns in one TPDO (a stalled master): the whole of it, not the short way round (-0.25 turn).
        l.on_frame(Nanos(1), t1(100 + 4096 * 11 / 4));
        assert_eq!(l.tracker_step, Some(65536 * 11 / 4));
        l.on_frame(Nanos(2), t1(i32::MAX - 10));
        l.on_frame(Nanos(3), t1(i32::MIN + 9));
        assert_eq!(
            l.tracker_step,
            Some(20 * 16),
            "20 increments across the i32's wrap"
        );
    }

    #[test]
    fn a_fault_reset_is_a_rising_edge_repeated_while_the_drive_stays_in_fault() {
        let mut l = link();
        l.statusword = 0x0208; // fault
        let reset = rtd_canopen::cia402::Command::FaultReset.word();
        assert_eq!(words(l.rpdo(Nanos(0), false, true, 0.0)).0, reset);
        assert_eq!(words(l.rpdo(Nanos(1), false, true, 0.0)).0, 0);
        assert_eq!(words(l.rpdo(Nanos(2), false, true, 0.0)).0, reset);
        // Not clearing: held disabled.
        assert_eq!(words(l.rpdo(Nanos(3), false, false, 0.0)).0, 0);
    }

    #[test]
    fn torque_is_sent_only_in_operation_enabled() {
        let mut l = link();
        l.statusword = 0x0233; // switched on
        let enable = rtd_canopen::cia402::Command::EnableOperation.word();
        assert_eq!(words(l.rpdo(Nanos(0), true, false, 1.0)), (enable, 0));
        l.statusword = 0x0237;
        assert_eq!(words(l.rpdo(Nanos(1), true, false, 1.0)), (enable, 264));
        assert_eq!(words(l.rpdo(Nanos(2), false, false, 1.0)), (0, 0));
    }
}
