//! Shared pieces of the `ipc_*` tests: unique instances, a fake RT loop, a daemon info.
#![allow(dead_code)] // each test binary uses a different subset

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use rtd::ipc::{self, IpcConfig, IpcHandle, IpcRings, RingCapacities, RtIpc};
use rtd_ipc_types::{
    Command, CommandReply, DaemonInfo, DaemonStats, FixedStr, JointMode, MoveTarget, RejectReason,
    StateSample,
};

/// A fresh instance name per call, unique across processes and tests running in parallel.
pub fn unique_config(tag: &str) -> IpcConfig {
    static N: AtomicU64 = AtomicU64::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let name = format!("t{}-{tag}-{n}", std::process::id());
    let mut config = IpcConfig::new(&name).expect("valid instance name");
    config.poll_interval = Duration::from_micros(100);
    config
}

/// A daemon info with `joints` joints named `j0`, `j1`, … on one bus `sim0`.
pub fn info(joints: u16) -> DaemonInfo {
    let mut info = DaemonInfo::EMPTY;
    info.pid = std::process::id();
    info.period_ns = 1_000_000;
    info.joint_count = joints;
    info.bus_count = 1;
    info.bus_names[0] = FixedStr::new("sim0").unwrap();
    for (i, j) in info.joints.iter_mut().take(usize::from(joints)).enumerate() {
        j.name = FixedStr::new(&format!("j{i}")).unwrap();
        j.gear_ratio = 100.0;
        j.position_min_rad = -3.0;
        j.position_max_rad = 3.0;
        j.velocity_max_rad_s = 2.0;
    }
    info
}

/// Knobs and observations of the fake RT loop, shared with the test.
#[derive(Default)]
pub struct FakeRtShared {
    pub stop: AtomicBool,
    /// Publish one state per period while set.
    pub publishing: AtomicBool,
    /// Answer commands while set (clear it to test the daemon-side timeout).
    pub answering: AtomicBool,
    /// Commands the RT side received.
    pub commands_seen: AtomicU64,
    /// Samples pushed so far (the next seq).
    pub pushed: AtomicU64,
}

/// A stand-in for the RT thread: pushes a `StateSample` per 1 ms period and answers commands like a
/// minimal engine (enable/disable/quick-stop/clear accepted; absolute moves need homing; set-zero homes).
pub struct FakeRt {
    pub shared: Arc<FakeRtShared>,
    thread: Option<JoinHandle<RtIpc>>,
}

impl FakeRt {
    pub fn spawn(mut rt: RtIpc, joints: u16) -> Self {
        let shared = Arc::new(FakeRtShared::default());
        shared.publishing.store(true, Ordering::SeqCst);
        shared.answering.store(true, Ordering::SeqCst);
        let s = Arc::clone(&shared);
        let thread = std::thread::spawn(move || {
            let mut sample = StateSample::ZERO;
            sample.joint_count = joints;
            let mut homed = false;
            let mut mode = JointMode::Disabled;
            while !s.stop.load(Ordering::SeqCst) {
                if s.answering.load(Ordering::SeqCst) {
                    while let Some(ticket) = rt.pop_command() {
                        s.commands_seen.fetch_add(1, Ordering::SeqCst);
                        let joint = ticket.request.joint;
                        let reply = match ticket.request.command.validate() {
                            Err(r) => CommandReply::rejected(joint, r),
                            Ok(Command::Enable) => {
                                mode = JointMode::Enabled;
                                CommandReply::accepted(joint)
                            }
                            Ok(Command::Disable) => {
                                mode = JointMode::Disabled;
                                CommandReply::accepted(joint)
                            }
                            Ok(Command::SetZero { .. }) => {
                                homed = true;
                                CommandReply::accepted(joint)
                            }
                            Ok(Command::MoveTo { .. }) if mode != JointMode::Enabled => {
                                CommandReply::rejected(joint, RejectReason::WrongMode { mode })
                            }
                            Ok(Command::MoveTo {
                                target: MoveTarget::Absolute(_),
                                ..
                            }) if !homed => CommandReply::rejected(joint, RejectReason::NotHomed),
                            Ok(_) => CommandReply::accepted(joint),
                        };
                        rt.push_reply(ticket.id, reply);
                    }
                }
                if s.publishing.load(Ordering::SeqCst) {
                    let seq = s.pushed.load(Ordering::SeqCst);
                    sample.seq = seq;
                    sample.t_ns = seq * 1_000_000;
                    for j in sample.joints_mut() {
                        j.seq = seq;
                        j.position_rad = seq as f64 * 1e-3;
                        j.set_mode(mode);
                        j.set_homed(homed);
                    }
                    if rt.push_state(&sample) {
                        s.pushed.fetch_add(1, Ordering::SeqCst);
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            rt
        });
        Self {
            shared,
            thread: Some(thread),
        }
    }

    /// Stop the loop and give back the RT ends (for their drop counters).
    pub fn stop(mut self) -> RtIpc {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for FakeRt {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Rings + IPC thread + fake RT loop for one instance.
pub fn daemon(config: &IpcConfig, joints: u16) -> (IpcHandle, FakeRt) {
    let (rt, rings): (RtIpc, IpcRings) = ipc::rings(&RingCapacities::default()).unwrap();
    let handle = ipc::start(config, &info(joints), rings).expect("ipc starts");
    (handle, FakeRt::spawn(rt, joints))
}

/// Rings + IPC thread, the RT ends given to the test.
pub fn daemon_manual(config: &IpcConfig, joints: u16, capacities: &RingCapacities) -> (IpcHandle, RtIpc) {
    let (rt, rings) = ipc::rings(capacities).unwrap();
    let handle = ipc::start(config, &info(joints), rings).expect("ipc starts");
    (handle, rt)
}

/// A stats snapshot with a recognisable `seq`.
pub fn stats(seq: u64) -> DaemonStats {
    let mut s = DaemonStats::ZERO;
    s.seq = seq;
    s.cycles = seq * 100;
    s.period.record(1_000_000);
    s
}
