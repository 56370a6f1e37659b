//! The engine's command handling on a simulated joint (`rtd::rig::Rig`: the engine, the
//! simulated boards on a SimBus, a manual clock; deterministic). A sequence of cycles, commands (through
//! the wire form's validation, as the daemon receives them) and injected faults must never make a
//! non-finite setpoint or current, a current above the limit, motion past the soft limits of a homed
//! joint (or further out from beyond one), a homing that puts the joint outside its limits, an unbounded
//! relative move while unhomed, or current in a fault state.
//!
//! Input: a list of operations, each an opcode byte and its arguments (see [`Op`]); at most
//! [`MAX_CYCLES`] cycles run per input so that each input's time is bounded.

use core::time::Duration;

use rtd::engine::JointSettings;
use rtd::rig::Rig;
use rtd_can::bus::BusErrorEvent;
use rtd_ipc_types::{Command, JointCommand, JointMode, JointState, MoveTarget};
use rtd_joint_sim::SimJointConfig;

use crate::command::joint_command_from_bytes;
use crate::input::Input;

/// Cycles one input may run at most (4 s of the 1 kHz loop: long enough for a full-span move).
pub const MAX_CYCLES: usize = 4000;

/// Values the structured commands draw from (before raw bits): around the paper wrist's limits
/// (±10 rad, 8 rad/s, 200 rad/s², 10 A) and the edges of `f64`.
const VALUES: [f64; 30] = [
    0.0,
    0.5,
    -0.5,
    1.0,
    -1.0,
    4.712,
    -4.712,
    9.99,
    -9.99,
    10.0,
    -10.0,
    10.01,
    -10.01,
    20.0,
    -20.0,
    50.0,
    -50.0,
    1e3,
    -1e3,
    1e308,
    -1e308,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e-9,
    8.0,
    8.01,
    200.0,
    201.0,
    0.001,
];

/// Timeouts (jog deadman, stream timeout) the structured commands draw from, ms.
const TIMEOUTS: [u32; 6] = [0, 1, 20, 200, 10_000, 10_001];

/// The operations an input is made of (opcode = first byte % 5).
#[derive(Debug)]
enum Op {
    /// Run 1..=256 cycles.
    Step(usize),
    /// A command built from a kind byte and values from [`VALUES`] (or raw bits).
    Command(JointCommand),
    /// A command from 32 raw wire bytes.
    Raw(JointCommand),
    /// Set one of the simulated boards' or bus' fault knobs.
    Fault(u8, u8),
    /// Clear every fault knob.
    Heal,
}

fn next_op(input: &mut Input<'_>) -> Op {
    match input.u8() % 5 {
        0 => Op::Step(usize::from(input.u8()) + 1),
        1 => Op::Command(structured_command(input)),
        2 => Op::Raw(joint_command_from_bytes(input)),
        3 => Op::Fault(input.u8(), input.u8()),
        _ => Op::Heal,
    }
}

fn structured_command(input: &mut Input<'_>) -> JointCommand {
    let kind = input.u8();
    let mut value = || input.pick_f64(&VALUES);
    let (a, b, c) = (value(), value(), value());
    let t = TIMEOUTS[usize::from(input.u8()) % TIMEOUTS.len()];
    match kind % 9 {
        0 => JointCommand::enable(),
        1 => JointCommand::disable(),
        2 => JointCommand::quick_stop(),
        3 => JointCommand::clear_faults(),
        4 => JointCommand::move_to(MoveTarget::Absolute(a), b, c),
        5 => JointCommand::move_to(MoveTarget::Relative(a), b, c),
        6 => JointCommand::jog(a, b, t),
        7 => JointCommand::set_zero(a),
        _ => JointCommand::stream(a, b, c, t),
    }
}

/// The rig's joint and what the checks remember between cycles.
struct Harness {
    rig: Rig,
    limits: rtd::engine::JointLimits,
    motor_node: u8,
    cycles: usize,
    /// The setpoint of the previous cycle while homed and in motion control (Enabled or QuickStop).
    previous_setpoint: Option<f64>,
    /// A set-zero was accepted: the next cycle's position must lie within the limits.
    check_homing: bool,
}

/// The fuzz target `engine_commands`.
pub fn engine_commands(data: &[u8]) {
    let joint = JointSettings::paper_wrist("fuzz");
    let limits = joint.limits;
    let motor_node = joint.motor_node;
    let rig =
        Rig::single(joint, SimJointConfig::default(), Duration::from_millis(1)).expect("paper wrist rig");
    let mut h = Harness {
        rig,
        limits,
        motor_node,
        cycles: 0,
        previous_setpoint: None,
        check_homing: false,
    };
    h.step(3);
    let mut input = Input::new(data);
    while !input.is_empty() && h.cycles < MAX_CYCLES {
        match next_op(&mut input) {
            Op::Step(n) => h.step(n),
            Op::Command(c) | Op::Raw(c) => h.command(&c),
            Op::Fault(which, value) => h.fault(which, value),
            Op::Heal => h.heal(),
        }
    }
    // Let whatever was started run on a while (each check runs every cycle).
    h.step(200);
}

impl Harness {
    fn state(&self) -> JointState {
        self.rig.state(0)
    }

    fn command(&mut self, wire: &JointCommand) {
        // As the daemon does: the wire form's validation first, then the engine.
        let Ok(command) = wire.validate() else { return };
        let before = self.state();
        if self.rig.command(0, command).is_err() {
            return;
        }
        match command {
            Command::SetZero { .. } => self.check_homing = true,
            Command::MoveTo {
                target: MoveTarget::Relative(d),
                ..
            } if !before.homed() => {
                let travel = self.limits.position_max_rad - self.limits.position_min_rad;
                assert!(
                    d.abs() <= travel,
                    "an unhomed relative move of {d} rad was accepted: more than the joint's whole \
                     travel ({travel} rad) with no limit to stop it"
                );
            }
            _ => {}
        }
    }

    fn fault(&mut self, which: u8, value: u8) {
        let tap = &mut self.rig.buses[0];
        let knobs = tap.sim.joints_mut()[0].faults_mut();
        match which % 11 {
            0 => knobs.resolver_silent = value % 2 == 1,
            1 => knobs.motor_silent = value % 2 == 1,
            2 => knobs.motor_fault_bits = value,
            3 => knobs.resolver_fault_bits = value,
            4 => knobs.drop_every_nth = u32::from(value % 6),
            5 => knobs.corrupt_every_nth = u32::from(value % 6),
            6 => knobs.motor_ignores_enable = value % 2 == 1,
            7 => knobs.motor_ignores_disable = value % 2 == 1,
            8 => tap.sim.set_bus_off(value % 2 == 1),
            9 => tap.refuse_tx = value % 2 == 1,
            _ => {
                const EVENTS: [BusErrorEvent; 6] = [
                    BusErrorEvent::ErrorPassive,
                    BusErrorEvent::ErrorWarning,
                    BusErrorEvent::ErrorActive,
                    BusErrorEvent::RxOverflow,
                    BusErrorEvent::NoAck,
                    BusErrorEvent::Protocol,
                ];
                tap.sim.inject_error(EVENTS[usize::from(value) % EVENTS.len()]);
            }
        }
    }

    fn heal(&mut self) {
        let tap = &mut self.rig.buses[0];
        *tap.sim.joints_mut()[0].faults_mut() = Default::default();
        tap.sim.set_bus_off(false);
        tap.refuse_tx = false;
    }

    fn step(&mut self, n: usize) {
        for _ in 0..n {
            self.rig.step();
            self.cycles += 1;
            self.check_cycle();
        }
    }

    /// The invariants of one cycle's state and command frame.
    fn check_cycle(&mut self) {
        let s = self.state();
        let l = self.limits;
        let mode = s.mode();
        for (name, v) in [
            ("position", s.position_rad),
            ("setpoint", s.setpoint_position_rad),
            ("setpoint velocity", s.setpoint_velocity_rad_s),
            ("i_q command", s.iq_command_a),
        ] {
            assert!(v.is_finite(), "non-finite {name} {v} in {s:?}");
        }
        assert!(
            s.iq_command_a.abs() <= l.current_a * (1.0 + 1e-12),
            "i_q command {} A beyond the {} A limit: {s:?}",
            s.iq_command_a,
            l.current_a
        );
        assert!(
            s.setpoint_velocity_rad_s.abs() <= l.velocity_rad_s * (1.0 + 1e-9) + 1e-9,
            "setpoint velocity {} beyond the {} rad/s limit: {s:?}",
            s.setpoint_velocity_rad_s,
            l.velocity_rad_s
        );
        let tap = &self.rig.buses[0];
        let sent = !tap.refuse_tx && !tap.sim.is_bus_off();
        if mode == Ok(JointMode::Fault) || !s.faults.is_empty() {
            assert_eq!(
                s.iq_command_a, 0.0,
                "current commanded with faults {} latched: {s:?}",
                s.faults
            );
            if let (true, Some(cmd)) = (sent, tap.last_command(self.motor_node)) {
                assert!(
                    !cmd.enable && cmd.iq_a == 0.0,
                    "fault {}: the board was sent {cmd:?}",
                    s.faults
                );
            }
        }
        if mode == Ok(JointMode::Disabled) {
            assert_eq!(s.iq_command_a, 0.0, "current commanded while disabled: {s:?}");
        }
        if std::mem::take(&mut self.check_homing) && s.homed() {
            // One cycle after the set-zero; the joint moves at most v·T in it.
            let slack = l.velocity_rad_s * 1e-3 + 1e-6;
            assert!(
                s.position_rad >= l.position_min_rad - slack && s.position_rad <= l.position_max_rad + slack,
                "a set-zero was accepted that puts the joint at {} rad, outside its limits [{}, {}]",
                s.position_rad,
                l.position_min_rad,
                l.position_max_rad
            );
        }
        let controlled = matches!(mode, Ok(JointMode::Enabled | JointMode::QuickStop));
        if !(controlled && s.homed()) {
            self.previous_setpoint = None;
            return;
        }
        let p = s.setpoint_position_rad;
        let eps = 1e-9;
        if let Some(prev) = self.previous_setpoint {
            // Inside: stays inside. Beyond a limit (a joint enabled out there): never further out.
            let hi = l.position_max_rad.max(prev) + eps;
            let lo = l.position_min_rad.min(prev) - eps;
            assert!(
                (lo..=hi).contains(&p),
                "homed setpoint went from {prev} to {p} rad: past the limits [{}, {}]",
                l.position_min_rad,
                l.position_max_rad
            );
        }
        self.previous_setpoint = Some(p);
    }
}
