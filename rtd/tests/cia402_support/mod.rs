//! A CiA 402 drive for the engine's tests: a CanBus whose one drive answers each SYNC with TPDO1 and TPDO2 in
//! rtd's PDO map, runs the drive side of the power state machine on the controlwords it receives, applies the
//! target torque (CST) through an ideal torque loop to the paper's joint plant (rtd-model), or follows the
//! target position (CSP), sends its heartbeat every producer period, and has fault knobs: a silent heartbeat,
//! TPDOs dropped, an EMCY with a fault, a drop out of "operation enabled".
//!
//! Test-only, and deliberately small: the simulator's drive (rtd-joint-sim, rtd-canopen) is the full one.

#![allow(dead_code)]

use core::f64::consts::TAU;
use core::time::Duration;
use std::collections::VecDeque;

use rtd::engine::cia402::wire::{self, PowerState};
use rtd::engine::{Cia402Mode, Cia402Settings};
use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_model::JointParams;
use rtd_model::plant::{JointPlant, PlantState};
use rtd_time::Nanos;

/// The statusword of each power state the drive reports.
fn statusword(state: PowerState) -> u16 {
    match state {
        PowerState::NotReady => 0x0000,
        PowerState::SwitchOnDisabled => 0x0240,
        PowerState::ReadyToSwitchOn => 0x0221,
        PowerState::SwitchedOn => 0x0223,
        PowerState::OperationEnabled => 0x0227,
        PowerState::QuickStopActive => 0x0207,
        PowerState::FaultReactionActive => 0x020F,
        PowerState::Fault => 0x0208,
    }
}

/// The simulated drive.
#[derive(Debug)]
pub struct TestDrive {
    pub settings: Cia402Settings,
    pub params: JointParams,
    pub plant: JointPlant,
    pub state: PowerState,
    last_controlword: u16,
    /// The target received last (applied from the next SYNC).
    pending_torque: i16,
    pending_position: Option<i32>,
    torque_permille: i16,
    last_t: Option<Nanos>,
    next_heartbeat: Nanos,
    pub rx: VecDeque<CanFrame>,
    /// Fault knobs.
    pub heartbeat_silent: bool,
    pub drop_tpdos: u32,
    /// The controlwords and targets received, for the tests' checks (while `record`), and the last one.
    pub rpdos: Vec<(u16, i32)>,
    pub record: bool,
    pub last_rpdo: Option<(u16, i32)>,
    pub syncs: u32,
}

impl TestDrive {
    pub fn new(settings: Cia402Settings) -> Self {
        let params = JointParams::paper_nominal();
        Self {
            settings,
            params,
            plant: JointPlant::new(
                &params,
                PlantState {
                    position_rad: 0.0,
                    velocity_rad_s: 0.0,
                },
            ),
            state: PowerState::SwitchOnDisabled,
            last_controlword: 0,
            pending_torque: 0,
            pending_position: None,
            torque_permille: 0,
            last_t: None,
            next_heartbeat: Nanos::ZERO,
            rx: VecDeque::with_capacity(16),
            heartbeat_silent: false,
            drop_tpdos: 0,
            rpdos: Vec::new(),
            record: true,
            last_rpdo: None,
            syncs: 0,
        }
    }

    fn counts_per_joint_rad(&self) -> f64 {
        self.params.gear_ratio / TAU * f64::from(self.settings.counts_per_turn)
    }

    fn position_counts(&self) -> i32 {
        (self.plant.state().position_rad * self.counts_per_joint_rad()).round() as i32
    }

    /// The drive faults (as after an over-current): fault state, an EMCY with `code` and `register`.
    pub fn fault(&mut self, code: u16, register: u8) {
        self.state = PowerState::Fault;
        self.emcy(code, register);
    }

    /// An EMCY message now.
    pub fn emcy(&mut self, code: u16, register: u8) {
        let [c0, c1] = code.to_le_bytes();
        let id = wire::EMCY_BASE + u16::from(self.settings.node);
        self.rx
            .push_back(CanFrame::new(id, &[c0, c1, register, 0, 0, 0, 0, 0]).unwrap());
    }

    /// The drive leaves "operation enabled" by itself (e.g. its own quick stop input).
    pub fn drop_out(&mut self) {
        self.state = PowerState::SwitchOnDisabled;
    }

    fn integrate(&mut self, now: Nanos) {
        if let Some(t) = self.last_t {
            let dt = now.saturating_sub(t).as_secs_f64();
            let iq = if self.state == PowerState::OperationEnabled && self.settings.mode == Cia402Mode::Cst {
                f64::from(self.torque_permille) / 1000.0 * self.settings.rated_torque_nm
                    / self.params.torque_constant_nm_per_a
            } else {
                0.0
            };
            self.plant.step(dt, iq, 0.0);
        }
        self.last_t = Some(now);
    }

    fn on_sync(&mut self, now: Nanos) {
        self.integrate(now);
        self.syncs += 1;
        // The target received in the last cycle applies from this SYNC on.
        self.torque_permille = self.pending_torque;
        if let Some(p) = self.pending_position.take()
            && self.state == PowerState::OperationEnabled
        {
            let rad = f64::from(p) / self.counts_per_joint_rad();
            self.plant.set_state(PlantState {
                position_rad: rad,
                velocity_rad_s: 0.0,
            });
        }
        if self.drop_tpdos > 0 {
            self.drop_tpdos -= 1;
        } else {
            let node = u16::from(self.settings.node);
            let [s0, s1] = statusword(self.state).to_le_bytes();
            let [p0, p1, p2, p3] = self.position_counts().to_le_bytes();
            self.rx
                .push_back(CanFrame::new(wire::TPDO1_BASE + node, &[s0, s1, p0, p1, p2, p3]).unwrap());
            let v = (self.plant.state().velocity_rad_s * self.counts_per_joint_rad()).round() as i32;
            let [v0, v1, v2, v3] = v.to_le_bytes();
            let [t0, t1] = self.torque_permille.to_le_bytes();
            self.rx
                .push_back(CanFrame::new(wire::TPDO2_BASE + node, &[v0, v1, v2, v3, t0, t1]).unwrap());
        }
        if now >= self.next_heartbeat {
            self.next_heartbeat = now.saturating_add_duration(Duration::from_millis(u64::from(
                self.settings.heartbeat_producer_ms,
            )));
            if !self.heartbeat_silent {
                let id = wire::HEARTBEAT_BASE + u16::from(self.settings.node);
                self.rx
                    .push_back(CanFrame::new(id, &[wire::NMT_OPERATIONAL]).unwrap());
            }
        }
    }

    fn on_rpdo(&mut self, data: &[u8]) {
        let cw = u16::from_le_bytes([data[0], data[1]]);
        let fault_reset = cw & 0x80 != 0 && self.last_controlword & 0x80 == 0;
        self.last_controlword = cw;
        let target = match self.settings.mode {
            Cia402Mode::Cst => {
                self.pending_torque = i16::from_le_bytes([data[2], data[3]]);
                i32::from(self.pending_torque)
            }
            Cia402Mode::Csp => {
                let p = i32::from_le_bytes([data[2], data[3], data[4], data[5]]);
                self.pending_position = Some(p);
                p
            }
        };
        self.last_rpdo = Some((cw, target));
        if self.record {
            self.rpdos.push((cw, target));
        }
        use PowerState as S;
        self.state = match (self.state, cw & 0x8F) {
            (S::Fault, _) if fault_reset => S::SwitchOnDisabled,
            (S::Fault | S::FaultReactionActive, _) => S::Fault,
            (_, 0x06) => S::ReadyToSwitchOn,
            (S::ReadyToSwitchOn | S::SwitchedOn | S::OperationEnabled, 0x07) => S::SwitchedOn,
            (S::SwitchedOn | S::OperationEnabled, 0x0F) => S::OperationEnabled,
            (_, 0x00) => S::SwitchOnDisabled,
            (s, _) => s,
        };
        if self.state != S::OperationEnabled {
            self.pending_torque = 0;
        }
    }
}

/// One bus with one test drive.
#[derive(Debug)]
pub struct DriveBus {
    pub drive: TestDrive,
    pub now: Nanos,
}

impl CanBus for DriveBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let node = u16::from(self.drive.settings.node);
        if frame.id() == wire::SYNC_ID {
            self.drive.on_sync(self.now);
        } else if frame.id() == wire::RPDO1_BASE + node {
            self.drive.on_rpdo(frame.data());
        }
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        Ok(self.drive.rx.pop_front().map(BusEvent::Frame))
    }

    fn wait_rx(&mut self, _timeout: Duration) -> Result<bool, BusError> {
        Ok(!self.drive.rx.is_empty())
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        "drive-bus"
    }
}
