//! The engine's CiA 402 joints against rtd-joint-sim's simulated drive (`SimDrive`, rtd-canopen's device side),
//! booted by rtd's own startup boot (`rtd::run::boot`): the shipped `config/wrist-and-drives.toml` (the paper's
//! wrist on its boards and two drives, CST and CSP, on one bus at 500 Hz) and the same joints on two buses at
//! 1 kHz, every joint following the paper's 3π/2 move; a fault the drive reports latched and cleared.

use core::time::Duration;
use std::sync::Arc;

use rtd::config::{Config, Mode};
use rtd::engine::Engine;
use rtd::rig::{self, PAPER_MOVE_RAD};
use rtd::run::boot::boot_drives;
use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_canopen::boot::BootTimeouts;
use rtd_ipc_types::{Command, FaultBits, JointMode, JointState, MoveTarget};
use rtd_joint_sim::{SimBus, SimDrive, SimDriveConfig, SimJoint, SimJointConfig};
use rtd_time::{Clock, ManualClock, Nanos};

/// One bus: the paper's boards (a SimBus, maybe without joints) and CiA 402 drives, on one clock.
struct MixedBus {
    boards: SimBus,
    drives: Vec<SimDrive>,
    clock: Arc<ManualClock>,
}

impl CanBus for MixedBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let now = self.clock.now();
        for d in &mut self.drives {
            d.handle_frame(now, frame);
        }
        self.boards.send(frame)
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        let now = self.clock.now();
        for d in &mut self.drives {
            d.advance_to(now);
            if let Some(f) = d.poll_transmit() {
                return Ok(Some(BusEvent::Frame(f)));
            }
        }
        self.boards.try_recv()
    }

    /// The startup boot's wait: time passes on the manual clock.
    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        self.clock.advance_by(timeout);
        Ok(true)
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        "mixed"
    }
}

struct Arm {
    cfg: Config,
    engine: Engine,
    buses: Vec<MixedBus>,
    clock: Arc<ManualClock>,
    states: Vec<JointState>,
}

impl Arm {
    /// `cfg`'s joints simulated: board joints on a SimBus, drives as SimDrives (powered up, booted by rtd).
    fn new(cfg: Config) -> Self {
        let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
        let dyn_clock: Arc<dyn Clock> = clock.clone();
        let mut buses: Vec<MixedBus> = cfg
            .buses()
            .iter()
            .map(|b| MixedBus {
                boards: SimBus::with_name(&b.name, dyn_clock.clone(), vec![]),
                drives: vec![],
                clock: Arc::clone(&clock),
            })
            .collect();
        let mut board_joints: Vec<Vec<SimJoint>> = cfg.buses().iter().map(|_| Vec::new()).collect();
        for j in cfg.joints() {
            let s = &j.settings;
            let bus = &mut buses[s.bus];
            match s.drive.cia402() {
                None => {
                    let sim = SimJointConfig {
                        resolver_node: s.resolver_node,
                        motor_node: s.motor_node,
                        ..SimJointConfig::default()
                    };
                    board_joints[s.bus].push(SimJoint::new(sim).unwrap());
                }
                Some(d) => {
                    let mut drive = SimDrive::new(SimDriveConfig {
                        node: d.node,
                        ..SimDriveConfig::default()
                    })
                    .unwrap();
                    drive.advance_to(clock.now());
                    while drive.poll_transmit().is_some() {}
                    bus.drives.push(drive);
                }
            }
        }
        for (bus, joints) in buses.iter_mut().zip(board_joints) {
            bus.boards = SimBus::with_name("boards", dyn_clock.clone(), joints);
        }
        let booted = boot_drives(&cfg, &mut buses, clock.as_ref(), BootTimeouts::default()).unwrap();
        assert_eq!(
            booted,
            cfg.joints()
                .iter()
                .filter(|j| j.settings.drive.cia402().is_some())
                .count()
        );
        let engine = Engine::new(cfg.engine_settings());
        let states = vec![JointState::ZERO; cfg.joints().len()];
        Self {
            cfg,
            engine,
            buses,
            clock,
            states,
        }
    }

    fn step(&mut self) {
        let now = self.clock.now();
        self.engine.cycle(now, &mut self.buses, &mut self.states);
        self.clock.set(now.saturating_add_duration(self.cfg.period()));
    }

    fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    fn all(&mut self, c: Command) {
        let now = self.clock.now();
        for j in 0..self.states.len() {
            self.engine
                .handle_command(now, j, &c)
                .unwrap_or_else(|e| panic!("joint {j}: {c:?}: {e:?}"));
        }
    }

    /// Enable and home every joint, move each 3π/2 and return (overshoot %, settling s) per joint.
    fn paper_move(&mut self) -> Vec<(f64, Option<f64>)> {
        self.run(20);
        self.all(Command::Enable);
        self.all(Command::SetZero { position_rad: 0.0 });
        self.run(20);
        for (j, s) in self.states.iter().enumerate() {
            assert_eq!(s.mode(), Ok(JointMode::Enabled), "joint {j}: {}", s.faults);
        }
        self.all(Command::MoveTo {
            target: MoveTarget::Absolute(PAPER_MOVE_RAD),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        });
        let t0 = self.clock.now();
        let n = self.states.len();
        let mut samples = vec![Vec::new(); n];
        let cycles = (3.0 / self.cfg.period().as_secs_f64()) as usize;
        for _ in 0..cycles {
            let t = self.clock.now().saturating_sub(t0).as_secs_f64();
            self.step();
            for (j, s) in self.states.iter().enumerate() {
                assert!(s.faults.is_empty(), "joint {j} faulted: {}", s.faults);
                samples[j].push((t, s.position_rad));
            }
        }
        samples
            .iter()
            .map(|s| rig::analyse(s, 0.0, PAPER_MOVE_RAD))
            .collect()
    }
}

fn shipped() -> Config {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/wrist-and-drives.toml");
    Config::from_file(std::path::Path::new(path), Mode::Sim).unwrap()
}

fn assert_moves(results: &[(f64, Option<f64>)], what: &str) {
    let names = [
        "wrist (boards)",
        "elbow (CiA 402, CST)",
        "shoulder (CiA 402, CSP)",
    ];
    for ((overshoot, settling), name) in results.iter().zip(names) {
        println!("{what}: {name}: overshoot {overshoot:.3} %, settling {settling:?} s");
        assert!(*overshoot <= 0.5, "{what}: {name}: overshoot {overshoot:.3} %");
        assert!(
            settling.is_some_and(|t| t <= 0.76),
            "{what}: {name}: settling {settling:?}"
        );
    }
}

#[test]
fn the_wrist_on_its_boards_and_two_drives_on_one_bus_each_meet_the_papers_goal() {
    let mut arm = Arm::new(shipped());
    assert_eq!(arm.buses.len(), 1);
    let results = arm.paper_move();
    assert_moves(&results, "one bus, 500 Hz");
}

#[test]
fn the_same_joints_on_two_buses_at_1_khz() {
    // The wrist keeps sim0, the drives get sim1 of their own: each bus fits 1 kHz.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/wrist-and-drives.toml"
    ))
    .unwrap()
    .replace(
        "period_us = 2000\nrx_window_us = 1400",
        "period_us = 1000\nrx_window_us = 700",
    )
    .replace(
        "[[joint]]\nname = \"wrist\"",
        "[[bus]]\nname = \"sim1\"\ntransport = { kind = \"sim\", seed = 2 }\n\n[[joint]]\nname = \"wrist\"",
    )
    .replace(
        "name = \"elbow\"\nbus = \"sim0\"",
        "name = \"elbow\"\nbus = \"sim1\"",
    )
    .replace(
        "name = \"shoulder\"\nbus = \"sim0\"",
        "name = \"shoulder\"\nbus = \"sim1\"",
    );
    let cfg = Config::from_toml_str(&text, Mode::Sim).unwrap();
    let mut arm = Arm::new(cfg);
    assert_eq!(arm.buses.len(), 2);
    let results = arm.paper_move();
    assert_moves(&results, "two buses, 1 kHz");
}

#[test]
fn an_emcy_from_the_simulated_drive_latches_with_zero_torque_and_clears() {
    let mut arm = Arm::new(shipped());
    arm.run(20);
    arm.all(Command::Enable);
    arm.run(20);
    arm.buses[0].drives[0].faults_mut().emcy_error_code = 0x2310;
    let mut cycles = 0;
    while !arm.states[1].faults.contains(FaultBits::DRIVE_EMCY) {
        assert!(cycles < 10, "no EMCY latched: {}", arm.states[1].faults);
        arm.step();
        cycles += 1;
    }
    assert_eq!(arm.states[1].iq_command_a, 0.0);
    assert_eq!(arm.states[1].mode(), Ok(JointMode::Fault));
    assert!(
        arm.states[0].faults.is_empty() && arm.states[2].faults.is_empty(),
        "the other joints run on"
    );
    println!("{:?}", arm.engine.first_fault(1));
    arm.buses[0].drives[0].faults_mut().emcy_error_code = 0;
    arm.run(20);
    let now = arm.clock.now();
    arm.engine.handle_command(now, 1, &Command::ClearFaults).unwrap();
    arm.run(20);
    let now = arm.clock.now();
    arm.engine.handle_command(now, 1, &Command::Enable).unwrap();
    arm.run(20);
    assert_eq!(
        arm.states[1].mode(),
        Ok(JointMode::Enabled),
        "{}",
        arm.states[1].faults
    );
    assert_eq!(
        arm.buses[0].drives[0].power_state(),
        rtd_canopen::cia402::State::OperationEnabled
    );
}
