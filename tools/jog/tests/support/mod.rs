//! A fake daemon for jog's tests: the real IPC ports (`rtd_ipc::RtPorts` and `SidePorts`, so jog talks
//! real iceoryx2) with a small stand-in for the RT thread that simulates joints well enough to see commands act:
//! modes, homing, profiled moves at constant velocity, jog with a deadman, streams, quick-stop, an
//! injectable fault, and a first-order position lag. It is not the engine; the engine is tested with
//! `rtd --sim` (tests/e2e.rs).
#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

pub mod netns;
pub mod paper;
pub mod sim;

use rtd_ipc::{DaemonSetup, IpcConfig, RtPorts, SidePorts};
use rtd_ipc_types::{
    Command as Cmd, CommandField, CommandKind, CommandReply, DaemonInfo, DaemonStats, FaultBits, FixedStr,
    JointMode, MotionKind, MoveTarget, RejectReason, StateSample, StopAction, StopTarget, WarningBits,
};

/// The `jog` binary under test.
pub const JOG: &str = env!("CARGO_BIN_EXE_jog");

/// A fresh instance name per call, unique across processes and tests running in parallel.
pub fn unique_instance(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "j{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// Runs `jog <args> --instance <instance>` to completion.
pub fn jog(instance: &str, args: &[&str]) -> Output {
    Command::new(JOG)
        .args(args)
        .arg("--instance")
        .arg(instance)
        .env_remove("RTD_INSTANCE")
        .output()
        .expect("jog runs")
}

/// Stdout of a finished process as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr of a finished process as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Stdout parsed as one JSON value.
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}\nstderr: {}", stdout(o), stderr(o)))
}

/// Where cargo put this package's examples (next to the test binary's `deps/`).
pub fn example_path(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let profile_dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>");
    profile_dir.join("examples").join(name)
}

/// Soft position limits of the fake joints, rad.
pub const LIMIT_RAD: f64 = 3.0;
/// Velocity limit of the fake joints, rad/s.
pub const VMAX: f64 = 2.0;
const DT: f64 = 1e-3;

/// Knobs and observations shared with the test.
#[derive(Default)]
pub struct Shared {
    stop: AtomicBool,
    /// Fault bits to latch on joint 0 at the next cycle (0 = none).
    pub inject_fault: AtomicU32,
    /// Every command the fake RT side handled: (joint, kind, velocity argument).
    pub log: Mutex<Vec<(u16, CommandKind, f64)>>,
    /// Setpoints applied from the setpoint service (from the client holding the joint's stream).
    pub setpoints: AtomicU64,
    /// Setpoints refused (the client does not hold the joint's stream).
    pub setpoints_refused: AtomicU64,
    /// Stop events taken from the stop service.
    pub stop_events: AtomicU64,
}

impl Shared {
    /// The handled commands of `kind`.
    pub fn commands(&self, kind: CommandKind) -> Vec<(u16, f64)> {
        self.log
            .lock()
            .unwrap()
            .iter()
            .filter(|(_, k, _)| *k == kind)
            .map(|(j, _, v)| (*j, *v))
            .collect()
    }

    /// The joints of the handled commands of `kind`, in order.
    pub fn joints_of(&self, kind: CommandKind) -> Vec<u16> {
        self.commands(kind).iter().map(|c| c.0).collect()
    }
}

#[derive(Clone, Copy)]
struct Joint {
    mode: JointMode,
    motion: MotionKind,
    homed: bool,
    position: f64,
    setpoint: f64,
    velocity: f64,
    target: f64,
    jog_until: u64,
    faults: FaultBits,
    /// The client id holding the stream (0: none).
    holder: u64,
}

impl Joint {
    const START: Self = Self {
        mode: JointMode::Disabled,
        motion: MotionKind::Idle,
        homed: false,
        position: 0.25,
        setpoint: 0.25,
        velocity: 0.0,
        target: 0.0,
        jog_until: 0,
        faults: FaultBits::empty(),
        holder: 0,
    };

    fn handle(&mut self, cycle: u64, client: u64, cmd: Cmd) -> Result<(), RejectReason> {
        let enabled = self.mode == JointMode::Enabled;
        let wrong = Err(RejectReason::WrongMode { mode: self.mode });
        match cmd {
            Cmd::Enable if self.mode == JointMode::Fault => {
                return Err(RejectReason::Faulted { faults: self.faults });
            }
            Cmd::Enable => {
                self.mode = JointMode::Enabled;
                self.setpoint = self.position;
                self.motion = MotionKind::Idle;
            }
            Cmd::Disable if self.mode == JointMode::Fault => return wrong,
            Cmd::Disable => {
                self.mode = JointMode::Disabled;
                self.motion = MotionKind::Idle;
            }
            Cmd::QuickStop if !enabled => return wrong,
            Cmd::QuickStop => {
                self.mode = JointMode::QuickStop;
                self.motion = MotionKind::Idle;
            }
            Cmd::ClearFaults => {
                if self.mode == JointMode::Fault {
                    self.mode = JointMode::Disabled;
                    self.faults = FaultBits::empty();
                }
            }
            Cmd::MoveTo { .. } | Cmd::Jog { .. } | Cmd::Stream { .. } if !enabled => return wrong,
            Cmd::MoveTo {
                target,
                max_velocity_rad_s,
                ..
            } => {
                let target = match target {
                    MoveTarget::Absolute(_) if !self.homed => return Err(RejectReason::NotHomed),
                    MoveTarget::Absolute(p) => p,
                    MoveTarget::Relative(d) => self.setpoint + d,
                };
                if target.abs() > LIMIT_RAD {
                    return Err(RejectReason::OutsideLimits {
                        value: target,
                        min: -LIMIT_RAD,
                        max: LIMIT_RAD,
                    });
                }
                let v = max_velocity_rad_s.unwrap_or(1.0);
                if v > VMAX {
                    return Err(RejectReason::LimitExceeded {
                        field: CommandField::Velocity,
                        value: v,
                        limit: VMAX,
                    });
                }
                self.target = target;
                self.velocity = v;
                self.motion = MotionKind::Move;
            }
            Cmd::Jog {
                velocity_rad_s,
                deadman_ms,
                ..
            } => {
                self.velocity = velocity_rad_s;
                self.jog_until = cycle + u64::from(deadman_ms);
                self.motion = if velocity_rad_s == 0.0 {
                    MotionKind::Idle
                } else {
                    MotionKind::Jog
                };
            }
            Cmd::StreamClaim { take_over } => {
                if self.holder != 0 && self.holder != client && !take_over {
                    return Err(RejectReason::StreamHeld { holder: self.holder });
                }
                self.holder = client;
            }
            Cmd::StreamRelease if self.holder != client => {
                return Err(RejectReason::NotStreamHolder { holder: self.holder });
            }
            Cmd::StreamRelease => self.holder = 0,
            Cmd::SetZero { .. } if self.motion != MotionKind::Idle => return Err(RejectReason::Busy),
            Cmd::SetZero { position_rad } => {
                self.setpoint += position_rad - self.position;
                self.position = position_rad;
                self.homed = true;
            }
            Cmd::Stream { position_rad, .. } => {
                self.setpoint = position_rad;
                self.motion = MotionKind::Stream;
            }
        }
        Ok(())
    }

    fn step(&mut self, cycle: u64) -> WarningBits {
        let mut w = WarningBits::empty();
        match self.motion {
            MotionKind::Move => {
                let d = self.target - self.setpoint;
                let step = self.velocity * DT;
                if d.abs() <= step {
                    self.setpoint = self.target;
                    self.motion = MotionKind::Idle;
                } else {
                    self.setpoint += step.copysign(d);
                }
            }
            MotionKind::Jog if cycle > self.jog_until => {
                self.motion = MotionKind::Idle;
                w.insert(WarningBits::JOG_DEADMAN);
            }
            MotionKind::Jog => self.setpoint += self.velocity * DT,
            _ => {}
        }
        if matches!(self.mode, JointMode::Enabled | JointMode::QuickStop) {
            // First-order lag, time constant 5 ms.
            self.position += (self.setpoint - self.position) * 0.2;
        }
        w
    }
}

/// The fake daemon: IPC thread + fake RT thread. Stopped on drop.
pub struct FakeDaemon {
    /// The instance it serves.
    pub instance: String,
    /// Knobs and the command log.
    pub shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

fn info(joints: &[&str]) -> DaemonInfo {
    let mut info = DaemonInfo::EMPTY;
    info.pid = std::process::id();
    info.period_ns = 1_000_000;
    info.joint_count = joints.len() as u16;
    info.bus_count = 1;
    info.bus_names[0] = FixedStr::new("sim0").unwrap();
    for (slot, name) in info.joints.iter_mut().zip(joints) {
        slot.name = FixedStr::new(name).unwrap();
        slot.gear_ratio = 100.0;
        slot.position_min_rad = -LIMIT_RAD;
        slot.position_max_rad = LIMIT_RAD;
        slot.velocity_max_rad_s = VMAX;
        slot.acceleration_max_rad_s2 = 10.0;
        slot.current_max_a = 10.0;
        slot.following_error_min_rad = 0.05;
    }
    info
}

impl FakeDaemon {
    /// Serve a fresh instance with joints named `joints`.
    pub fn start(tag: &str, joints: &[&str]) -> Self {
        let instance = unique_instance(tag);
        let config = IpcConfig::new(&instance).unwrap();
        let setup = DaemonSetup::prepare(&config).expect("ipc root");
        let shared = Arc::new(Shared::default());
        let s = Arc::clone(&shared);
        let n = joints.len();
        let info = info(joints);
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            // The ports are `!Send`: made on the thread that uses them, stats and info first.
            let side = SidePorts::create(&setup, &info).expect("stats and info");
            let rt = RtPorts::create(&setup).expect("rt ports");
            ready_tx.send(()).unwrap();
            fake_rt(rt, side, n, &s);
        });
        ready_rx.recv().expect("the fake daemon's ports");
        Self {
            instance,
            shared,
            thread: Some(thread),
        }
    }

    /// `jog <args>` against this daemon.
    pub fn jog(&self, args: &[&str]) -> Output {
        jog(&self.instance, args)
    }
}

impl Drop for FakeDaemon {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn fake_rt(mut rt: RtPorts, mut side: SidePorts, n: usize, s: &Shared) {
    let mut joints = vec![Joint::START; n];
    let mut sample = StateSample::ZERO;
    sample.joint_count = n as u16;
    let mut stats = DaemonStats::ZERO;
    stats.joint_count = n as u16;
    let mut cycle = 0u64;
    while !s.stop.load(Ordering::SeqCst) {
        cycle += 1;
        rt.drain_stops(|stop| {
            s.stop_events.fetch_add(1, Ordering::SeqCst);
            let cmd = match stop.action {
                StopAction::QuickStop => Cmd::QuickStop,
                StopAction::Disable => Cmd::Disable,
            };
            for (i, j) in joints.iter_mut().enumerate() {
                if stop.target == StopTarget::All || stop.target == StopTarget::Joint(i as u8) {
                    let _ = j.handle(cycle, 0, cmd);
                }
            }
        });
        rt.serve_commands(|request| {
            let index = request.joint;
            stats.commands += 1;
            match (request.command.validate(), joints.get_mut(usize::from(index))) {
                (Err(r), _) => CommandReply::rejected(index, r),
                (Ok(cmd), Some(j)) => {
                    let v = match cmd {
                        Cmd::Jog { velocity_rad_s, .. } => velocity_rad_s,
                        _ => 0.0,
                    };
                    s.log.lock().unwrap().push((index, cmd.kind(), v));
                    match j.handle(cycle, request.client_id, cmd) {
                        Ok(()) => CommandReply::accepted(index),
                        Err(r) => CommandReply::rejected(index, r),
                    }
                }
                (Ok(_), None) => CommandReply::rejected(
                    index,
                    RejectReason::UnknownJoint {
                        joint: index,
                        joint_count: n as u16,
                    },
                ),
            }
        });
        rt.drain_setpoints(|sample| {
            for (i, setpoint) in sample.iter() {
                match joints.get_mut(i) {
                    Some(j)
                        if j.holder != 0 && j.holder == sample.client_id && j.mode == JointMode::Enabled =>
                    {
                        j.setpoint = setpoint.position_rad;
                        j.motion = MotionKind::Stream;
                        s.setpoints.fetch_add(1, Ordering::SeqCst);
                    }
                    _ => {
                        s.setpoints_refused.fetch_add(1, Ordering::SeqCst);
                    }
                }
            }
        });
        let inject = s.inject_fault.swap(0, Ordering::SeqCst);
        if let (true, Some(j)) = (inject != 0, joints.first_mut()) {
            j.faults = FaultBits::from_bits_retain(inject);
            j.mode = JointMode::Fault;
            j.motion = MotionKind::Idle;
        }
        sample.seq = cycle;
        sample.t_ns = cycle * 1_000_000;
        let t_ns = sample.t_ns;
        for (out, j) in sample.joints_mut().iter_mut().zip(joints.iter_mut()) {
            out.warnings = j.step(cycle);
            out.seq = cycle;
            out.t_ns = t_ns;
            out.position_rad = j.position;
            out.setpoint_position_rad = j.setpoint;
            out.following_error_rad = j.setpoint - j.position;
            out.iq_command_a = 50.0 * out.following_error_rad;
            out.iq_measured_a = out.iq_command_a;
            out.faults = j.faults;
            out.set_mode(j.mode);
            out.set_motion(j.motion);
            out.set_homed(j.homed);
        }
        rt.publish_state(&sample);
        stats.cycles = cycle;
        stats.lateness.record(20_000 + cycle % 7 * 1000);
        stats.busy.record(5_000);
        if cycle.is_multiple_of(100) {
            stats.seq += 1;
            stats.t_ns = sample.t_ns;
            side.publish_stats(&stats);
            side.refresh();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
