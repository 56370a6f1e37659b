//! The daemon's life: startup → RT loop → shutdown.
//!
//! **Startup** (may allocate, parse, open, spawn; runs on the main thread): block SIGTERM/SIGINT for
//! every thread to come ([`signal`]), open the buses ([`bus`]), build the engine and hand it the stored
//! homing records, prepare the instance's iceoryx2 root and counter and start the statistics thread (stats
//! and info), the RT log drain, the state-file writer and the signal waiter; then spawn the RT thread with a
//! small stack.
//!
//! **RT** ([`rt_loop`], on the RT thread): create its iceoryx2 ports (state, command, setpoint, stop:
//! `!Send`, so born here) and report them; lock memory, prefault the stack, SCHED_FIFO + affinity,
//! verified; report the result to the main thread (which sends `READY=1` and starts the watchdog feeder);
//! mark the thread for the RT allocation pool; then one cycle per period until the stop flag, the
//! `--duration` or a fatal condition.
//!
//! **Shutdown**: the RT thread commands zero current and disables every joint, publishes a last state
//! sample showing it, and returns; the main thread sends `STOPPING=1`, stops the helper threads (each
//! drains its ring first) and returns the outcome, which `cli` maps to the exit code.

pub mod boot;
pub mod bus;
pub mod info;
pub mod rt_loop;
pub mod signal;
pub mod stats;
pub mod wait;

use core::time::Duration;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::mpsc;

use rtd_time::{Clock, MonotonicClock};

use crate::config::Config;
use crate::engine::Engine;
use crate::ipc;
use crate::logging;
use crate::notify::{self, Notifier};
use crate::persist;
use crate::rt::setup::RT_STACK_BYTES;
use crate::rt::{self, RtSetupError, RtStatus};
use rtd_ipc::{DaemonSetup, IpcConfig, IpcError};

pub use rt_loop::{CycleParts, RtCycle, RtOutcome};

/// What the RT allocation pool reports for `DaemonStats`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PoolReport {
    /// Calls into the system allocator made on RT threads (past the pool): should stay 0.
    pub heap_allocations: u64,
    /// Most pool blocks in use at once (the sum of the size classes' marks).
    pub high_water: u64,
}

/// The RT pool's figures now (`rtd_rt_alloc::stats`: lock-free, allocation-free, RT-safe).
#[must_use]
pub fn alloc_report() -> PoolReport {
    let s = rtd_rt_alloc::stats();
    PoolReport {
        heap_allocations: s.inner_calls(),
        high_water: s.high_water(),
    }
}

/// How far (resolver counts, of 65 536 per motor turn) the live motor angle may differ from the stored one
/// for the stored homing to be restored: about 0.35° of motor shaft, 0.004° of joint at I = 80. A joint
/// that moved more while the daemon was down starts unhomed.
pub const HOMING_TOLERANCE_COUNTS: u16 = 64;

/// What the command line adds to the configuration.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// iceoryx2 instance name.
    pub instance: String,
    /// Stop cleanly after this long (tests); `None` = until SIGTERM/SIGINT.
    pub duration: Option<Duration>,
}

/// Why the daemon stopped other than cleanly.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A bus could not be opened.
    #[error(transparent)]
    Bus(#[from] bus::OpenError),
    /// A CiA 402 drive did not boot (NMT, SDO configuration): the joint, the bus, the node and the object.
    #[error(transparent)]
    DriveBoot(#[from] boot::DriveBootError),
    /// The instance name is not usable for iceoryx2 (the command line checks it too).
    #[error("ipc: {0}")]
    Instance(#[from] rtd_ipc::InstanceNameError),
    /// The IPC ports could not be made (another daemon owns the instance, shared memory, ...).
    #[error("ipc: {0}")]
    Ipc(#[from] IpcError),
    /// The state file's location is not trusted or not known (see `persist::file`).
    #[error(transparent)]
    StateLocation(#[from] persist::file::LocationError),
    /// The state file cannot be used (another instance's).
    #[error(transparent)]
    State(#[from] persist::PersistError),
    /// An RT setting was refused under `strictness = "fail"`.
    #[error("real-time setup refused: {0} (or run with --rt-strictness warn to continue degraded)")]
    RtSetup(#[from] RtSetupError),
    /// A thread could not be spawned, or signals could not be blocked.
    #[error("startup: {what}: {detail}")]
    Startup {
        /// What was being started.
        what: &'static str,
        /// The OS error.
        detail: String,
    },
    /// The RT thread panicked (a bug: release builds abort instead).
    #[error("the RT thread panicked")]
    RtPanic,
    /// The RT loop stopped on a fault it cannot recover from.
    #[error("the control loop stopped: {0}")]
    Fault(RtOutcome),
}

impl RunError {
    /// Whether this is a configuration/deployment problem a restart will not fix (exit code 2).
    #[must_use]
    /// An unusable iceoryx2 root (`RTD_IPC_ROOT` relative or too long, a directory owned by someone else, no
    /// permission), a node counter that cannot be made safe, and a state file another user could write or
    /// another instance wrote are: under systemd a restart would only loop. A node creation that timed out
    /// is not (exit 1): the next start checks the counter and makes a new one. Another master on a bus is a
    /// configuration problem too (a restart would only meet it again).
    pub fn is_config(&self) -> bool {
        matches!(
            self,
            Self::RtSetup(_)
                | Self::Instance(_)
                | Self::StateLocation(_)
                | Self::State(_)
                | Self::Ipc(IpcError::Root(_) | IpcError::Counter(_))
                | Self::Bus(bus::OpenError::ForeignMaster { .. })
        ) || matches!(self, Self::DriveBoot(e) if e.is_config())
    }
}

impl From<boot::BootStop> for RunError {
    fn from(e: boot::BootStop) -> Self {
        match e {
            boot::BootStop::Drive(e) => Self::DriveBoot(e),
            boot::BootStop::ForeignMaster(e) => Self::Bus(e),
        }
    }
}

fn startup(what: &'static str) -> impl FnOnce(std::io::Error) -> RunError {
    move |e| RunError::Startup {
        what,
        detail: e.to_string(),
    }
}

/// The threads that serve the RT thread, stopped together at shutdown.
struct Helpers {
    stop: Arc<AtomicBool>,
    ipc: ipc::StatsHandle,
    log: std::thread::JoinHandle<()>,
    persist: std::thread::JoinHandle<persist::WriterStats>,
    watchdog: Option<std::thread::JoinHandle<u64>>,
}

impl Helpers {
    fn stop(self) {
        match self.ipc.shutdown() {
            Some(report) => tracing::debug!(?report, "stats thread stopped"),
            None => tracing::warn!("the stats thread panicked"),
        }
        self.stop.store(true, Ordering::Release);
        let _ = self.log.join();
        if let Ok(stats) = self.persist.join() {
            tracing::debug!(
                writes = stats.writes,
                failures = stats.failures,
                "state-file writer stopped"
            );
        }
        if let Some(w) = self.watchdog {
            let _ = w.join();
        }
    }
}

/// Runs the daemon until SIGTERM/SIGINT, `opts.duration`, or a fatal fault.
///
/// # Errors
/// See [`RunError`]; each variant's message says what to do.
pub fn run(cfg: &Config, opts: &RunOptions) -> Result<(), RunError> {
    // Before any thread exists, so that every thread inherits the mask.
    signal::block_termination_signals().map_err(|e| RunError::Startup {
        what: "blocking SIGTERM/SIGINT",
        detail: e.to_string(),
    })?;
    let stop = Arc::new(AtomicBool::new(false));
    let last_signal = Arc::new(AtomicI32::new(0));
    signal::spawn_waiter(Arc::clone(&stop), Arc::clone(&last_signal)).map_err(startup("signal thread"))?;

    let clock: Arc<dyn Clock> = Arc::new(MonotonicClock);
    let mut buses = bus::open_buses(cfg, &clock)?;
    bus::listen_for_other_master(cfg, &mut buses, bus::FOREIGN_MASTER_LISTEN)?;
    let drives = boot::boot_drives(
        cfg,
        &mut buses,
        clock.as_ref(),
        rtd_canopen::boot::BootTimeouts::default(),
    )?;
    if drives > 0 {
        tracing::info!("{drives} CiA 402 drive(s) booted: configured and operational");
    }
    if let Some(master) = boot::master_summary(cfg) {
        tracing::info!("{master}");
    }
    let mut engine = Engine::new(cfg.engine_settings());
    let state = state_target(cfg, &opts.instance)?;
    let identities = joint_identities(cfg);
    let stored = load_homing(&state, &identities, &mut engine)?;

    let start_ns = rt::monotonic_now();
    let ipc_config = IpcConfig::new(&opts.instance)?;
    let ipc_setup = DaemonSetup::prepare(&ipc_config)?;
    // Stats and info first: a client takes the instance as served once the RT thread's command server exists.
    let (stats_tx, stats_handle) = ipc::start(&ipc_setup, &info::daemon_info(cfg, start_ns))?;
    tracing::info!(
        instance = ipc_config.instance(),
        stale_nodes_removed = ipc_setup.stale_nodes_removed(),
        "iceoryx2 root {}, prefix {}, node counter {}",
        ipc_setup.root().path.display(),
        ipc_config.prefix_at(ipc_setup.root()),
        ipc_setup.counter_path().display()
    );

    let helpers_stop = Arc::new(AtomicBool::new(false));
    let (rt_log, drain) = logging::ring(1024);
    let log_thread = drain
        .spawn(Duration::from_millis(20), Arc::clone(&helpers_stop))
        .map_err(startup("log thread"))?;
    let (homing_sink, persist_thread) =
        persist::spawn_writer(state, identities, stored, Arc::clone(&helpers_stop))
            .map_err(startup("state-file thread"))?;

    let heartbeat = Arc::new(AtomicU64::new(0));
    let cycle = CycleParts {
        engine,
        buses,
        stats: stats_tx,
        log: rt_log,
        homing: homing_sink,
        heartbeat: Arc::clone(&heartbeat),
        start_ns,
    };
    let parts = rt_loop::RtParts {
        cycle,
        ipc: ipc_setup,
        stop: Arc::clone(&stop),
        period_ns: u64::try_from(cfg.period().as_nanos()).unwrap_or(1_000_000),
        deadline_ns: opts
            .duration
            .map(|d| start_ns.saturating_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))),
    };
    let (ports_tx, ports_rx) = mpsc::sync_channel(1);
    let (setup_tx, setup_rx) = mpsc::sync_channel(1);
    let rt_settings = cfg.rt().thread.clone();
    let strictness = cfg.rt().strictness;
    let rt_thread = std::thread::Builder::new()
        .name("rtd-rt".into())
        .stack_size(RT_STACK_BYTES)
        .spawn(move || rt_loop::run(parts, &rt_settings, strictness, ports_tx, setup_tx))
        .map_err(startup("RT thread"))?;
    // The RT thread's ports (and with them the command server) exist, or the start fails with their reason.
    let ports = ports_rx.recv();
    if !matches!(ports, Ok(Ok(()))) {
        let _ = rt_thread.join();
        stats_handle.shutdown();
        helpers_stop.store(true, Ordering::Release);
        let _ = log_thread.join();
        let _ = persist_thread.join();
        return Err(match ports {
            Ok(Err(e)) => RunError::Ipc(e),
            _ => RunError::RtPanic,
        });
    }

    tracing::info!(
        instance = ipc_config.instance(),
        "iceoryx2 services up: rtd/state, rtd/command, rtd/setpoint, rtd/stop on the RT thread; rtd/stats, rtd/info \
         on the statistics thread"
    );

    let notifier = Arc::new(Notifier::from_env().unwrap_or_else(|e| {
        tracing::warn!("{e}; systemd notifications disabled");
        Notifier::disabled()
    }));
    let setup = setup_rx.recv();
    let mut watchdog = None;
    if let Ok(Ok(status)) = &setup {
        announce(cfg, status, &notifier);
        if let Some(interval) = notify::watchdog_interval(
            std::env::var_os("WATCHDOG_USEC"),
            std::env::var_os("WATCHDOG_PID"),
        ) {
            watchdog = notify::spawn_watchdog(
                Arc::clone(&notifier),
                heartbeat,
                interval,
                Arc::clone(&helpers_stop),
            )
            .map_err(|e| tracing::warn!("watchdog thread: {e}"))
            .ok();
        }
    }

    // The RT thread published the final, disabled state itself before it returned.
    let outcome = rt_thread.join();
    if let Err(e) = notifier.stopping() {
        tracing::warn!("{e}");
    }
    Helpers {
        stop: helpers_stop,
        ipc: stats_handle,
        log: log_thread,
        persist: persist_thread,
        watchdog,
    }
    .stop();

    match (setup, outcome) {
        (Ok(Err(e)), _) => Err(RunError::RtSetup(e)),
        (_, Err(_)) => Err(RunError::RtPanic),
        (_, Ok(RtOutcome::Stopped)) => {
            match last_signal.load(Ordering::Acquire) {
                0 => tracing::info!("stopped: joints disabled, current zeroed"),
                sig => tracing::info!("stopped by signal {sig}: joints disabled, current zeroed"),
            }
            Ok(())
        }
        (_, Ok(outcome)) => Err(RunError::Fault(outcome)),
    }
}

/// The state file of this daemon: the configured one, else the per-instance default (its directory made
/// if missing), after checking that no one else can write it or its directory.
fn state_target(cfg: &Config, instance: &str) -> Result<persist::Target, RunError> {
    let path = match cfg.state_file() {
        Some(p) => p.to_owned(),
        None => {
            let p = persist::file::default_path(instance).ok_or(persist::file::LocationError::NoDefault)?;
            persist::file::create_default_dir(&p)?;
            p
        }
    };
    persist::file::check_location(&path)?;
    tracing::info!("homing state file {}", path.display());
    Ok(persist::Target {
        path,
        instance: instance.to_owned(),
    })
}

/// Each joint's name, bus name and node ids: what its stored homing is keyed by.
fn joint_identities(cfg: &Config) -> Vec<persist::JointIdentity> {
    cfg.joints()
        .iter()
        .map(|j| persist::JointIdentity {
            name: j.settings.name.clone(),
            bus: cfg
                .buses()
                .get(j.settings.bus)
                .map(|b| b.name.clone())
                .unwrap_or_default(),
            resolver_node: j.settings.resolver_node,
            motor_node: j.settings.motor_node,
        })
        .collect()
}

/// Loads the state file and offers each joint the record stored for it (same name, bus and nodes; the
/// engine checks it against the first live reading, and the RT log says if it disagrees). A missing file
/// is a first start; an unreadable one is logged and ignored; one of another instance stops the start.
fn load_homing(
    state: &persist::Target,
    identities: &[persist::JointIdentity],
    engine: &mut Engine,
) -> Result<persist::Records, RunError> {
    let stored = match persist::load(&state.path, &state.instance) {
        Ok(stored) => stored,
        Err(e @ persist::PersistError::OtherInstance { .. }) => return Err(e.into()),
        Err(e) => {
            tracing::warn!("{e}; all joints start unhomed (stored homing discarded)");
            Default::default()
        }
    };
    let (offered, discarded) = persist::match_joints(&stored, identities);
    for why in &discarded {
        tracing::warn!("{why}");
    }
    for (index, record) in offered.iter().enumerate() {
        if let (Some(record), Some(j)) = (record, identities.get(index)) {
            tracing::info!(
                "joint {}: stored homing offered (motor angle {} counts, turn {}); restored if the live angle \
                 agrees within {HOMING_TOLERANCE_COUNTS} counts",
                j.name,
                record.motor_angle_raw,
                record.turns
            );
            engine.restore_homing(index, *record, HOMING_TOLERANCE_COUNTS);
        }
    }
    Ok(stored)
}

/// Logs what the RT setup achieved and tells systemd the daemon is ready.
fn announce(cfg: &Config, status: &RtStatus, notifier: &Notifier) {
    let label = if status.degraded(&cfg.rt().thread) {
        "DEGRADED (RT settings missing, see warnings)"
    } else {
        "real-time"
    };
    tracing::info!(
        fifo = status.fifo,
        priority = status.priority,
        memory_locked = status.memory_locked,
        affinity = status.affinity,
        "control loop running at {} Hz, {label}",
        1e9 / cfg.period().as_nanos() as f64
    );
    if let Err(e) = notifier.ready(&format!("controlling {} joint(s), {label}", cfg.joints().len())) {
        tracing::warn!("{e}");
    }
}
