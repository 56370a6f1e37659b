//! A CiA 402 drive for the engine's tests: a CanBus whose one drive answers each SYNC with TPDO1 and TPDO2 in
//! rtd's PDO map, runs the drive side of the power state machine on the controlwords it receives (both from
//! rtd-canopen), applies the target torque (CST) through an ideal torque loop to the paper's joint plant
//! (rtd-model), or takes the target position (CSP), sends its heartbeat every producer period, and has fault
//! knobs: a silent heartbeat, TPDOs dropped, an EMCY with a fault, a drop out of "operation enabled".
//!
//! Test-only, and deliberately small: the simulator's drive (rtd-joint-sim) is the full one.

#![allow(dead_code)]

use core::time::Duration;
use std::collections::VecDeque;

use rtd::engine::{Cia402Mode, Cia402Settings};
use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_canopen::cia402::State;
use rtd_canopen::cia402::drive::PowerStateMachine;
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::cia402::scaling::Scaling;
use rtd_canopen::cob::{NodeId, SYNC_ID};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::heartbeat;
use rtd_canopen::nmt::NmtState;
use rtd_model::JointParams;
use rtd_model::plant::{JointPlant, PlantState};
use rtd_time::Nanos;

/// The simulated drive.
#[derive(Debug)]
pub struct TestDrive {
    pub settings: Cia402Settings,
    node: NodeId,
    pub params: JointParams,
    scaling: Scaling,
    pub plant: JointPlant,
    pub power: PowerStateMachine,
    /// The target received last (applied from the next SYNC).
    pending: Option<Target>,
    torque_permille: i16,
    last_t: Option<Nanos>,
    next_heartbeat: Nanos,
    pub rx: VecDeque<CanFrame>,
    /// Fault knobs.
    pub heartbeat_silent: bool,
    pub drop_tpdos: u32,
    /// A slow drive: each power-state transition needs this many more RPDOs asking for it.
    pub transition_lag: u32,
    lag_left: u32,
    /// The controlwords and targets received, for the tests' checks (while `record`), and the last one.
    pub rpdos: Vec<(u16, i32)>,
    pub record: bool,
    pub last_rpdo: Option<(u16, i32)>,
}

impl TestDrive {
    pub fn new(settings: Cia402Settings) -> Self {
        let params = JointParams::paper_nominal();
        Self {
            settings,
            node: NodeId::new(settings.node).unwrap(),
            params,
            scaling: Scaling {
                increments_per_motor_rev: f64::from(settings.counts_per_turn),
                gear_ratio: params.gear_ratio,
                rated_torque_nm: settings.rated_torque_nm,
            },
            plant: JointPlant::new(
                &params,
                PlantState {
                    position_rad: 0.0,
                    velocity_rad_s: 0.0,
                },
            ),
            power: PowerStateMachine::new(),
            pending: None,
            torque_permille: 0,
            last_t: None,
            next_heartbeat: Nanos::ZERO,
            rx: VecDeque::with_capacity(16),
            heartbeat_silent: false,
            drop_tpdos: 0,
            transition_lag: 0,
            lag_left: 0,
            rpdos: Vec::new(),
            record: true,
            last_rpdo: None,
        }
    }

    pub fn state(&self) -> State {
        self.power.state()
    }

    /// The drive faults (as after an over-current): fault state, an EMCY with `code` and `register`.
    pub fn fault(&mut self, code: u16, register: u8) {
        self.power.fault();
        self.lag_left = self.transition_lag; // entering fault is a transition: leaving it lags too
        self.emcy(code, register);
    }

    /// An EMCY message now.
    pub fn emcy(&mut self, code: u16, register: u8) {
        let e = Emcy {
            error_code: code,
            error_register: register,
            manufacturer: [0; 5],
        };
        self.rx.push_back(e.encode(self.node));
    }

    /// The drive leaves "operation enabled" by itself (e.g. its own enable input).
    pub fn drop_out(&mut self) {
        self.power.force(State::SwitchOnDisabled);
    }

    fn integrate(&mut self, now: Nanos) {
        if let Some(t) = self.last_t {
            let dt = now.saturating_sub(t).as_secs_f64();
            let iq = if self.power.torque_on() && self.settings.mode == Cia402Mode::Cst {
                self.scaling.torque_nm(self.torque_permille) / self.params.torque_constant_nm_per_a
            } else {
                0.0
            };
            self.plant.step(dt, iq, 0.0);
        }
        self.last_t = Some(now);
    }

    fn on_sync(&mut self, now: Nanos) {
        self.integrate(now);
        // The target received in the last cycle applies from this SYNC on.
        match self.pending.take() {
            Some(Target::Torque(t)) => self.torque_permille = t,
            Some(Target::Position(p)) if self.power.torque_on() => {
                let rad = self.scaling.position_rad(p);
                self.plant.set_state(PlantState {
                    position_rad: rad,
                    velocity_rad_s: 0.0,
                });
            }
            _ => {}
        }
        if !self.power.torque_on() {
            self.torque_permille = 0;
        }
        if self.drop_tpdos > 0 {
            self.drop_tpdos -= 1;
        } else {
            let s = self.plant.state();
            let t1 = Tpdo1 {
                statusword: self.power.statusword(),
                position: self.scaling.position_increments(s.position_rad).unwrap(),
                torque: self.torque_permille,
            };
            self.rx.push_back(t1.encode(self.node));
            let t2 = Tpdo2 {
                velocity: self.scaling.velocity_increments(s.velocity_rad_s).unwrap(),
                mode_display: self.settings.mode.canopen().raw(),
            };
            self.rx.push_back(t2.encode(self.node));
        }
        if now >= self.next_heartbeat {
            let period = Duration::from_millis(u64::from(self.settings.heartbeat_producer_ms));
            self.next_heartbeat = now.saturating_add_duration(period);
            if !self.heartbeat_silent {
                self.rx
                    .push_back(heartbeat::encode(self.node, NmtState::Operational));
            }
        }
    }

    fn on_rpdo(&mut self, frame: &CanFrame) {
        let Ok((_, rpdo)) = Rpdo1::decode(frame, self.settings.mode.canopen()) else {
            return;
        };
        let before = self.power;
        let mut trial = self.power;
        trial.apply(rpdo.controlword);
        if trial.state() != before.state() && self.lag_left > 0 {
            self.lag_left -= 1;
        } else {
            self.power.apply(rpdo.controlword);
            if self.power.state() != before.state() {
                self.lag_left = self.transition_lag;
            }
        }
        let target = match rpdo.target {
            Target::Torque(t) => i32::from(t),
            Target::Position(p) | Target::Velocity(p) => p,
        };
        self.pending = Some(rpdo.target);
        self.last_rpdo = Some((rpdo.controlword, target));
        if self.record {
            self.rpdos.push((rpdo.controlword, target));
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
        if frame.id() == SYNC_ID {
            self.drive.on_sync(self.now);
        } else if frame.id() == 0x200 + u16::from(self.drive.settings.node) {
            self.drive.on_rpdo(frame);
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
