//! [`SimDrive`]: a simulated CiA 402 servo drive on the same physics as the paper's simulated joint
//! (`rtd-model`'s plant and current loop, one source of truth), the device side of `rtd-canopen`.
//!
//! It has an object dictionary ([`od::DriveOd`]) served by an SDO server, NMT (boot-up after power-up
//! and after each reset), PDOs by their mapping (synchronous TPDOs sampled at SYNC, synchronous RPDOs
//! applied at the next SYNC, or on receipt with [`SimDriveConfig::rpdo_on_receipt`]), the power state
//! machine, a heartbeat producer (0x1017), a consumer of its master's heartbeat (0x1016) with the abort connection
//! option (0x6007: fault, disable or quick stop on its loss, [`guard`]), EMCY on a fault and its reset, and fault knobs
//! ([`DriveFaultKnobs`]).
//!
//! Sans-I/O like [`crate::SimJoint`]: [`SimDrive::handle_frame`] and [`SimDrive::advance_to`] take
//! `now`; [`SimDrive::poll_transmit`] gives the frames due; [`SimDrive::poll_deadline`] when to
//! advance next. No allocation after [`SimDrive::new`].
//!
//! Modes: CST applies the target torque (per mille of 0x6076) as i_q = T / k_t; CSP and CSV run a
//! plain proportional position / velocity loop of the drive's own at each SYNC (enough to follow a
//! trajectory; not a tuned drive). Event-driven PDOs (transmission types 241..=255) are not sent.
//! What it does not do: SDO block transfer, node guarding, LSS, the profile modes, homing.

pub mod config;
pub mod guard;
pub mod od;

pub use config::{DriveFaultKnobs, SimDriveConfig};

use crate::config::SimConfigError;
use crate::outbox::Outbox;
use guard::{MasterGuard, Reaction};
use od::{DriveOd, pack, unpack};
use rtd_can::CanFrame;
use rtd_canopen::cia402::drive::PowerStateMachine;
use rtd_canopen::cia402::{EMCY_HEARTBEAT_ERROR, Mode, SW_FOLLOWS_COMMAND, State};
use rtd_canopen::cob::{Function, classify};
use rtd_canopen::emcy::{ERROR_REGISTER_GENERIC, Emcy};
use rtd_canopen::nmt::{NmtCommand, NmtEffect, NmtSlave, NmtState};
use rtd_canopen::sdo::server::SdoServer;
use rtd_canopen::sdo::{AbortCode, Addr};
use rtd_canopen::{NodeId, heartbeat};
use rtd_model::JointModel;
use rtd_model::plant::{DisturbanceTorques, PlantState};
use rtd_time::Nanos;

/// Below this joint speed a quick stop counts as done, rad/s.
const STANDSTILL_RAD_S: f64 = 1e-3;

/// Counters of what one simulated drive did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SimDriveStats {
    /// SYNCs received.
    pub syncs: u64,
    /// TPDOs sent.
    pub tpdos: u64,
    /// TPDOs left out by the knob.
    pub tpdos_skipped: u64,
    /// RPDOs applied.
    pub rpdos: u64,
    /// RPDOs not processed (length differs from the mapping).
    pub rpdos_bad_length: u64,
    /// SDO answers sent.
    pub sdo_answers: u64,
    /// EMCYs sent.
    pub emcys: u64,
    /// Heartbeats (and boot-ups) sent.
    pub heartbeats: u64,
    /// Times the master's heartbeat (0x1016) was lost.
    pub master_lost: u64,
}

/// One simulated CiA 402 drive.
#[derive(Clone, Debug)]
pub struct SimDrive {
    config: SimDriveConfig,
    node: NodeId,
    model: JointModel,
    disturbance_rad_s2: f64,
    od: DriveOd,
    nmt: NmtSlave,
    sdo: SdoServer,
    power: PowerStateMachine,
    /// RPDOs received since the last SYNC (applied at the next one).
    pending_rpdo: [Option<CanFrame>; 4],
    /// The fault's error code while in "fault".
    error_code: u16,
    physics_time: Option<Nanos>,
    now: Nanos,
    next_heartbeat: Option<Nanos>,
    master: MasterGuard,
    outbox: Outbox,
    stats: SimDriveStats,
}

impl SimDrive {
    /// A drive at rest, powered up (its boot-up message goes out at the first input).
    ///
    /// # Errors
    /// [`SimConfigError`] for a node id outside 1..=127 or physics out of range.
    pub fn new(config: SimDriveConfig) -> Result<SimDrive, SimConfigError> {
        let node = NodeId::new(config.node).ok_or(SimConfigError::NodeId(config.node))?;
        let initial = PlantState {
            position_rad: config.initial_position_rad,
            velocity_rad_s: 0.0,
        };
        let model = JointModel::new(config.params, config.current_loop, initial)?;
        let d = &config.disturbance;
        let disturbance_rad_s2 = DisturbanceTorques {
            load_nm: d.load_nm,
            seal_nm: d.seal_nm,
            external_nm: d.external_nm,
        }
        .acceleration(&config.params);
        let od = DriveOd::new(
            node,
            config.increments_per_motor_rev,
            config.params.gear_ratio,
            config.rated_torque_mnm,
        );
        Ok(SimDrive {
            node,
            model,
            disturbance_rad_s2,
            od,
            nmt: NmtSlave::new(node),
            sdo: SdoServer::new(node),
            power: PowerStateMachine::new(),
            pending_rpdo: [None; 4],
            error_code: 0,
            physics_time: None,
            now: Nanos::ZERO,
            next_heartbeat: None,
            master: MasterGuard::default(),
            outbox: Outbox::new(),
            stats: SimDriveStats::default(),
            config,
        })
    }

    /// Its node id.
    #[must_use]
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Joint-side position and velocity.
    #[must_use]
    pub const fn state(&self) -> PlantState {
        self.model.state()
    }

    /// The physics.
    #[must_use]
    pub const fn model(&self) -> &JointModel {
        &self.model
    }

    /// The power state.
    #[must_use]
    pub const fn power_state(&self) -> State {
        self.power.state()
    }

    /// The NMT state.
    #[must_use]
    pub const fn nmt_state(&self) -> NmtState {
        self.nmt.state()
    }

    /// The object dictionary.
    #[must_use]
    pub const fn od(&self) -> &DriveOd {
        &self.od
    }

    /// What it did so far.
    #[must_use]
    pub const fn stats(&self) -> SimDriveStats {
        self.stats
    }

    /// The configuration, with the knobs as they are now.
    #[must_use]
    pub const fn config(&self) -> &SimDriveConfig {
        &self.config
    }

    /// The fault knobs (take effect at the next input).
    pub fn faults_mut(&mut self) -> &mut DriveFaultKnobs {
        &mut self.config.faults
    }

    /// The next frame due at the latest `now` seen.
    #[must_use]
    pub fn poll_transmit(&mut self) -> Option<CanFrame> {
        self.outbox.pop_due(self.now)
    }

    /// When to call [`Self::advance_to`] next without a frame arriving.
    #[must_use]
    /// Before its first input the drive is "off": the deadline is at once, so a bus that advances due
    /// devices powers it up (and sends its boot-up) before the master's first frame.
    pub fn poll_deadline(&self) -> Option<Nanos> {
        if self.physics_time.is_none() {
            return Some(Nanos::ZERO);
        }
        [
            self.outbox.next_release(),
            self.next_heartbeat,
            self.master.deadline(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// Release time of the earliest queued frame.
    #[must_use]
    pub fn next_release(&self) -> Option<Nanos> {
        self.outbox.next_release()
    }

    /// Drops every queued frame (a bus that went bus-off).
    pub fn clear_transmit_queue(&mut self) {
        self.outbox.clear();
    }

    fn emit(&mut self, frame: CanFrame, delay_ns: u64) {
        let _queued = self
            .outbox
            .push(Nanos(self.now.0.saturating_add(delay_ns)), frame);
    }

    fn boot_up(&mut self) {
        let f = self.nmt.boot_up();
        self.emit(f, 0);
        self.stats.heartbeats += 1;
        self.schedule_heartbeat(self.now);
    }

    fn schedule_heartbeat(&mut self, from: Nanos) {
        self.next_heartbeat =
            (self.od.heartbeat_ms > 0).then(|| from + Nanos::from_millis(u64::from(self.od.heartbeat_ms)));
    }

    /// Advances physics, heartbeat and knobs to `now`.
    pub fn advance_to(&mut self, now: Nanos) {
        let Some(t0) = self.physics_time else {
            self.physics_time = Some(now);
            self.now = now;
            self.boot_up();
            return;
        };
        if now < t0 {
            return;
        }
        self.model
            .advance(now.saturating_sub(t0).as_secs_f64(), self.disturbance_rad_s2);
        self.physics_time = Some(now);
        self.now = now;
        while let Some(due) = self.next_heartbeat.filter(|d| *d <= now) {
            if !self.config.faults.heartbeat_stopped && self.nmt.state() != NmtState::BootUp {
                let f = heartbeat::encode(self.node, self.nmt.state());
                self.emit(f, 0);
                self.stats.heartbeats += 1;
            }
            self.schedule_heartbeat(due);
            if self.next_heartbeat.is_none() {
                break;
            }
        }
        self.watch_master(now);
        self.apply_knobs();
    }

    /// The master's heartbeat lost (0x1016) while the power stage is on: 0x6007's reaction.
    fn watch_master(&mut self, now: Nanos) {
        let on = matches!(
            self.power.state(),
            State::OperationEnabled | State::QuickStopActive
        );
        let losses = self.master.losses;
        let reaction = self.master.check(now, self.od.abort_connection, on);
        self.stats.master_lost += self.master.losses - losses;
        let Some(reaction) = reaction else {
            return;
        };
        match reaction {
            Reaction::Fault => self.fault(EMCY_HEARTBEAT_ERROR),
            Reaction::Disable => {
                self.power.force(State::SwitchOnDisabled);
                self.model.cut_current();
            }
            Reaction::QuickStop => self.power.force(State::QuickStopActive),
        }
    }

    fn apply_knobs(&mut self) {
        let knobs = &mut self.config.faults;
        let refuse = knobs.sdo_abort_object.map(|(i, s)| {
            let code = if knobs.sdo_abort_code == 0 {
                AbortCode::INVALID_VALUE.0
            } else {
                knobs.sdo_abort_code
            };
            (Addr::new(i, s), AbortCode(code))
        });
        self.od.refuse = refuse;
        if knobs.emcy_error_code != 0 {
            let code = knobs.emcy_error_code;
            knobs.emcy_error_code = 0;
            self.fault(code);
        }
        let persistent = self.config.faults.persistent_error_code;
        if persistent != 0 && self.power.state() != State::Fault {
            self.fault(persistent);
        }
        if self.config.faults.drop_out_of_operation {
            self.config.faults.drop_out_of_operation = false;
            if self.power.state() == State::OperationEnabled {
                self.power.force(State::SwitchOnDisabled);
                self.model.cut_current();
            }
        }
    }

    /// A fault with `code`: to "fault", torque off, EMCY out.
    fn fault(&mut self, code: u16) {
        self.power.fault();
        self.model.cut_current();
        self.error_code = code;
        // The error register's class bit from the code's class (current 0x2xxx: bit 1, voltage: bit 2,
        // temperature: bit 3, communication 0x81xx: bit 4, else manufacturer bit 7).
        let class = match code >> 12 {
            2 => 0x02,
            3 => 0x04,
            4 => 0x08,
            8 => 0x10,
            _ => 0x80,
        };
        self.od.error_register = ERROR_REGISTER_GENERIC | class;
        let emcy = Emcy {
            error_code: code,
            error_register: self.od.error_register,
            manufacturer: [0; 5],
        };
        let f = emcy.encode(self.node);
        self.emit(f, 0);
        self.stats.emcys += 1;
    }

    /// Feeds one frame seen on the bus at `now`.
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) {
        self.advance_to(now);
        self.master.handle_frame(now, frame);
        let id = frame.id();
        if u32::from(id) == self.od.cob_sync & 0x7FF {
            self.on_sync();
            return;
        }
        match classify(id) {
            Some((Function::Nmt, _)) => self.on_nmt(frame),
            Some((Function::SdoRx, Some(n))) if n == self.node => {
                if let Some(answer) = self.sdo.handle_frame(&mut self.od, frame) {
                    self.emit(answer, self.config.reply_latency_ns);
                    self.stats.sdo_answers += 1;
                }
                self.master.configure(self.od.consumer_heartbeat);
                // A new producer time (0x1017) takes effect at once.
                let period = Nanos::from_millis(u64::from(self.od.heartbeat_ms));
                if self.od.heartbeat_ms == 0 {
                    self.next_heartbeat = None;
                } else if self.next_heartbeat.is_none_or(|d| d > self.now + period) {
                    self.schedule_heartbeat(self.now);
                }
            }
            _ => self.on_rpdo(frame),
        }
    }

    fn on_nmt(&mut self, frame: &CanFrame) {
        match self.nmt.handle_command(frame) {
            NmtEffect::Reset(command) => {
                self.od.reset_communication(self.node);
                self.master.configure(self.od.consumer_heartbeat);
                self.pending_rpdo = [None; 4];
                if command == NmtCommand::ResetNode {
                    self.od.abort_connection = rtd_canopen::cia402::ABORT_CONNECTION_FAULT;
                    self.power = PowerStateMachine::new();
                    self.model.cut_current();
                }
                self.od.sdo_allowed = true;
                self.boot_up();
            }
            NmtEffect::Changed(state) => {
                self.od.sdo_allowed = state != NmtState::Stopped;
                if state != NmtState::Operational {
                    // Leaving operational stops the PDOs; a drive then disables (CiA 402's default
                    // reaction to a communication loss is a fault; rtd's drives disable).
                    self.pending_rpdo = [None; 4];
                }
            }
            NmtEffect::None => {}
        }
    }

    fn on_rpdo(&mut self, frame: &CanFrame) {
        if self.nmt.state() != NmtState::Operational {
            return;
        }
        let id = u32::from(frame.id());
        let Some(i) = self.od.rpdo.iter().position(|p| p.valid() && p.cob & 0x7FF == id) else {
            return;
        };
        let immediate = self.config.rpdo_on_receipt || self.od.rpdo.get(i).is_some_and(|p| !p.synchronous());
        if immediate {
            self.apply_rpdo(i, frame);
            self.apply_command();
        } else if let Some(slot) = self.pending_rpdo.get_mut(i) {
            *slot = Some(*frame);
        }
    }

    fn apply_rpdo(&mut self, i: usize, frame: &CanFrame) {
        let Some(p) = self.od.rpdo.get(i).copied() else {
            return;
        };
        if unpack(&mut self.od, &p, frame.data()) {
            self.stats.rpdos += 1;
        } else {
            self.stats.rpdos_bad_length += 1;
        }
    }

    fn sample(&mut self) {
        let per_rad = f64::from(self.config.increments_per_motor_rev) / core::f64::consts::TAU;
        let clamp = |x: f64| {
            // Clamped to the i32 range: exact after rounding.
            #[allow(clippy::cast_possible_truncation)]
            let v = x.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
            v
        };
        self.od.position = clamp(self.model.motor_angle_rad() * per_rad);
        self.od.velocity = clamp(self.model.motor_velocity_rad_s() * per_rad);
        let torque_nm = self.model.current_loop().output_a() * self.config.params.torque_constant_nm_per_a;
        let rated = f64::from(self.od.rated_torque_mnm.max(1)) / 1000.0;
        // Clamped to the i16 range.
        #[allow(clippy::cast_possible_truncation)]
        let torque = (torque_nm / rated * 1000.0).round().clamp(-32767.0, 32767.0) as i16;
        self.od.torque_actual = torque;
        let follows = if self.power.state() == State::OperationEnabled {
            SW_FOLLOWS_COMMAND
        } else {
            0
        };
        self.od.statusword = self.power.statusword() | follows;
        self.od.mode_display = self.od.mode;
    }

    fn on_sync(&mut self) {
        self.stats.syncs += 1;
        if self.nmt.state() != NmtState::Operational {
            return;
        }
        self.sample();
        let n = self.stats.syncs;
        let skip_every = self.config.faults.skip_tpdo_every_nth;
        for i in 0..4 {
            let Some(p) = self.od.tpdo.get(i).copied() else {
                continue;
            };
            if !p.valid()
                || p.transmission == 0
                || !p.synchronous()
                || !n.is_multiple_of(u64::from(p.transmission))
            {
                continue;
            }
            if i == 0 && skip_every != 0 && n.is_multiple_of(u64::from(skip_every)) {
                self.stats.tpdos_skipped += 1;
                continue;
            }
            let Some((data, len)) = pack(&mut self.od, &p) else {
                continue;
            };
            // p.cob & 0x7FF fits 11 bits.
            #[allow(clippy::cast_possible_truncation)]
            let id = (p.cob & 0x7FF) as u16;
            if let Ok(frame) = CanFrame::from_array(id, data, len) {
                self.emit(frame, self.config.reply_latency_ns);
                self.stats.tpdos += 1;
            }
        }
        for i in 0..4 {
            if let Some(frame) = self.pending_rpdo.get_mut(i).and_then(Option::take) {
                self.apply_rpdo(i, &frame);
            }
        }
        self.apply_command();
    }

    /// The controlword through the power state machine, then the torque of the mode.
    fn apply_command(&mut self) {
        let before = self.power.state();
        self.power.apply(self.od.controlword);
        if before == State::Fault && self.power.state() != State::Fault {
            if self.config.faults.persistent_error_code != 0 {
                let code = self.config.faults.persistent_error_code;
                self.fault(code);
                return;
            }
            self.error_code = 0;
            self.od.error_register = 0;
            let f = Emcy::default().encode(self.node);
            self.emit(f, 0);
            self.stats.emcys += 1;
        }
        let s = self.model.state();
        let kt = self.config.params.torque_constant_nm_per_a;
        let iq = match (self.power.state(), Mode::from_raw(self.od.mode)) {
            (State::QuickStopActive, _) => {
                if s.velocity_rad_s.abs() < STANDSTILL_RAD_S {
                    self.power.standstill();
                    self.model.cut_current();
                    return;
                }
                -self.config.kv_a_per_rad_s * s.velocity_rad_s * 4.0
            }
            (State::OperationEnabled, Some(Mode::CyclicSyncTorque)) => {
                f64::from(self.od.target_torque) * f64::from(self.od.rated_torque_mnm) / 1e6 / kt
            }
            (State::OperationEnabled, Some(Mode::CyclicSyncPosition)) => {
                let target = f64::from(self.od.target_position) / self.increments_per_joint_rad();
                self.config.csp_kp_a_per_rad * (target - s.position_rad)
                    - self.config.kv_a_per_rad_s * s.velocity_rad_s
            }
            (State::OperationEnabled, Some(Mode::CyclicSyncVelocity)) => {
                let target = f64::from(self.od.target_velocity) / self.increments_per_joint_rad();
                self.config.kv_a_per_rad_s * (target - s.velocity_rad_s)
            }
            _ => {
                self.model.cut_current();
                return;
            }
        };
        self.model.set_current_command(iq);
    }

    fn increments_per_joint_rad(&self) -> f64 {
        f64::from(self.config.increments_per_motor_rev) * self.config.params.gear_ratio
            / core::f64::consts::TAU
    }
}
