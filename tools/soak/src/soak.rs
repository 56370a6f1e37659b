//! The run itself: start the daemon, the load, the driver, the planner, the recorder and the viewers;
//! attach and detach viewers at random; SIGKILL and restart the recorder and one viewer every few
//! minutes; sample `/proc` every second; at the end stop everything in order, snapshot the
//! instance's resources before and after, and hand the raw observations to `report`.
//!
//! What each client is: the driver is in-process (`driver`); the planner is the `planner` example
//! of rtd-jog (a streamed trajectory at ~600 Hz via commands); the recorder is `rtd-log record`;
//! the viewers are `jog watch`. Every one of them takes one of the daemon's command-client slots
//! (`COMMAND_MAX_CLIENTS`), so [`Plan::check`] keeps the count below it.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use nix::sys::signal::Signal;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rtd_ipc::IpcConfig;
use serde::{Deserialize, Serialize};

use crate::children::{Proc, command, describe, now_ns};
use crate::driver::{self, DriverConfig, DriverReport};
use crate::probe::{self, ProcSample, Resources};
use crate::recordings::RecorderRun;

/// No recorder SIGKILL this close to the end of the load: its restart (at most 2 s later) and a few
/// seconds of recording come before the final SIGINT, which the last file's clean close is judged on.
const LAST_KILL_BEFORE_END: Duration = Duration::from_secs(5);
/// What to run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Plan {
    /// Length of the loaded phase, s.
    pub duration_s: f64,
    /// Output directory (created; must not hold a previous run).
    pub out: PathBuf,
    /// The daemon's configuration.
    pub config: PathBuf,
    /// Directory of `rtd`, `rtd-log`, `jog` (and `examples/planner`).
    pub bin: PathBuf,
    /// Viewers (`jog watch`) attached and detached at random.
    pub viewers: usize,
    /// Mean interval between the scheduled kills of the recorder and of a viewer, s.
    pub kill_every_s: f64,
    /// RSS growth is measured after this, s.
    pub warmup_s: f64,
    /// `stress-ng --cpu N` (0: no load).
    pub stress_cpus: u32,
    /// Seed of the random schedule.
    pub seed: u64,
    /// The daemon instance.
    pub instance: String,
    /// The recorder's `--flush-interval`, s (its default).
    pub flush_interval_s: f64,
}

/// In-process clients besides the viewers: the driver, the planner, the recorder.
pub const FIXED_CLIENTS: usize = 3;

impl Plan {
    /// Refuse a plan that would take more command-client slots than the daemon has, leaving one
    /// free so that a killed client's replacement can connect before the dead one's slot is reaped.
    ///
    /// # Errors
    /// Too many viewers, or a duration that is not positive.
    pub fn check(&self) -> anyhow::Result<()> {
        let slots = rtd_ipc_types::service::qos::COMMAND_MAX_CLIENTS;
        if self.viewers + FIXED_CLIENTS + 1 > slots {
            bail!(
                "--viewers {}: with the driver, the planner and the recorder that is {} of the daemon's {slots} \
                 command-client slots, and one must stay free for a killed client's replacement; use at most {}",
                self.viewers,
                self.viewers + FIXED_CLIENTS,
                slots - FIXED_CLIENTS - 1
            );
        }
        if !(self.duration_s > 0.0 && self.duration_s.is_finite()) {
            bail!("--duration must be a positive number of seconds");
        }
        Ok(())
    }

    fn ipc_root(&self) -> PathBuf {
        self.out.join("ipc")
    }
}

/// A client that failed on its own (not killed by the soak).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ClientFailure {
    /// Which.
    pub who: String,
    /// When, s since the load started.
    pub t_s: f64,
    /// Exit status.
    pub status: String,
    /// Its stderr (last lines).
    pub stderr: String,
}

/// Counts of the client churn.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Churn {
    /// Viewers attached.
    pub viewer_attaches: u64,
    /// Viewers detached by SIGINT.
    pub viewer_detaches: u64,
    /// Viewers killed with SIGKILL.
    pub viewer_kills: u64,
    /// Recorders killed with SIGKILL.
    pub recorder_kills: u64,
    /// Planner runs (each a sweep of about 20 s).
    pub planner_runs: u64,
    /// Setpoints the planner runs reported streaming, and their mean rate, Hz.
    pub planner_setpoints: u64,
    /// Sum of the runs' durations, s.
    pub planner_seconds: f64,
    /// Clients that failed by themselves.
    pub failures: Vec<ClientFailure>,
}

/// Everything observed.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct Observed {
    /// The plan.
    pub plan: Plan,
    /// Load phase start and end, ns (CLOCK_MONOTONIC).
    pub load_ns: (u64, u64),
    /// The daemon's pid.
    pub daemon_pid: i32,
    /// How the daemon ended after SIGTERM, and whether it died during the load.
    pub daemon_exit: String,
    /// The daemon exited before the end of the load.
    pub daemon_died: bool,
    /// Load averages at the start and the end of the load.
    pub loadavg: ([f64; 3], [f64; 3]),
    /// `/proc` samples, one a second.
    pub samples: Vec<ProcSample>,
    /// Resources before the first client and after the last one left; and after the daemon exited.
    pub before: Resources,
    /// After the clients.
    pub after: Resources,
    /// After the daemon.
    pub after_exit: Resources,
    /// The driver's view.
    pub driver: DriverReport,
    /// Recorder runs.
    pub recorders: Vec<RecorderRun>,
    /// Client churn.
    pub churn: Churn,
}

fn tail(s: &str, lines: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

struct Ctx<'a> {
    plan: &'a Plan,
    load_start: Instant,
    churn: Churn,
}

impl Ctx<'_> {
    fn cmd(&self, program: &Path, out: Stdio, err: Stdio) -> std::process::Command {
        let mut c = command(program, out, err);
        c.env(rtd_ipc_types::service::IPC_ROOT_ENV, self.plan.ipc_root())
            .env(rtd_ipc_types::service::INSTANCE_ENV, &self.plan.instance);
        c
    }

    fn t_s(&self) -> f64 {
        self.load_start.elapsed().as_secs_f64()
    }

    fn failure(&mut self, who: &str, p: &mut Proc) {
        let stderr = tail(&p.stderr_text(), 5);
        self.churn.failures.push(ClientFailure {
            who: who.to_owned(),
            t_s: self.t_s(),
            status: describe(p.poll()),
            stderr,
        });
    }

    fn viewer(&mut self, slot: usize) -> anyhow::Result<Proc> {
        self.churn.viewer_attaches += 1;
        let mut c = self.cmd(&self.plan.bin.join("jog"), Stdio::null(), Stdio::piped());
        c.arg("watch");
        Proc::spawn(format!("viewer {slot}"), &mut c, false)
    }

    fn recorder(&mut self, runs: &[RecorderRun]) -> anyhow::Result<(Proc, PathBuf)> {
        let n = runs.len();
        let dir = self.plan.out.join("recorder");
        let path = dir.join(format!("rec-{n:03}.mcap"));
        let out = std::fs::File::create(dir.join(format!("rec-{n:03}.json")))?;
        let err = std::fs::File::create(dir.join(format!("rec-{n:03}.err")))?;
        let mut c = self.cmd(&self.plan.bin.join("rtd-log"), out.into(), err.into());
        c.args(["record", "--json", "--flush-interval"])
            .arg(self.plan.flush_interval_s.to_string())
            .arg("--out")
            .arg(&path);
        Ok((Proc::spawn(format!("recorder {n}"), &mut c, false)?, path))
    }

    fn planner(&mut self) -> anyhow::Result<Proc> {
        self.churn.planner_runs += 1;
        let mut c = self.cmd(
            &self.plan.bin.join("examples").join("planner"),
            Stdio::piped(),
            Stdio::piped(),
        );
        c.args([
            "--joint",
            "0",
            "--amplitude",
            "0.5",
            "--f0",
            "0.2",
            "--f1",
            "1.0",
            "--seconds",
            "20",
        ]);
        Proc::spawn("planner", &mut c, false)
    }

    /// `jog move 0 --wait` on the planner's joint before each sweep: a sweep starts at the joint's
    /// setpoint, so sweeps cut short by faults would otherwise creep towards the soft limit (the
    /// first one-hour run's did, and the planner refused to start after 20 minutes).
    fn planner_return(&mut self) -> anyhow::Result<Proc> {
        let mut c = self.cmd(&self.plan.bin.join("jog"), Stdio::null(), Stdio::null());
        c.args(["--joint", "0", "move", "0", "--wait", "--wait-timeout", "10"]);
        Proc::spawn("planner return", &mut c, false)
    }

    /// Read a finished planner's report line: `streamed N setpoints in W s (H Hz)`.
    fn planner_done(&mut self, p: &mut Proc) {
        let out = p.stdout_text();
        if let Some(line) = out.lines().find(|l| l.starts_with("streamed ")) {
            let mut w = line.split_whitespace();
            let n = w.nth(1).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
            let s = w.nth(2).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
            self.churn.planner_setpoints += n;
            self.churn.planner_seconds += s;
        }
        if p.poll().is_some_and(|s| !s.success()) {
            self.failure("planner", p);
        }
    }
}

fn start_daemon(plan: &Plan) -> anyhow::Result<(Proc, IpcConfig)> {
    let log = std::fs::File::create(plan.out.join("rtd.log"))?;
    let out = std::fs::File::create(plan.out.join("rtd.out"))?;
    let mut c = command(&plan.bin.join("rtd"), out.into(), log.into());
    c.env(rtd_ipc_types::service::IPC_ROOT_ENV, plan.ipc_root())
        .arg("--config")
        .arg(&plan.config)
        .arg("--state-file")
        .arg(plan.out.join("state.toml"))
        .args(["--instance", &plan.instance, "--rt-strictness", "warn"]);
    let mut daemon = Proc::spawn("rtd", &mut c, false)?;
    let ipc = IpcConfig::new(&plan.instance)?.with_root(plan.ipc_root());
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(s) = daemon.poll() {
            bail!(
                "the daemon exited at startup ({}); see {}",
                describe(Some(s)),
                plan.out.join("rtd.log").display()
            );
        }
        if rtd_ipc::Viewer::connect(&ipc).is_ok_and(|c| c.info(Duration::from_secs(1)).is_ok()) {
            return Ok((daemon, ipc));
        }
        if Instant::now() > deadline {
            bail!(
                "the daemon did not answer within 30 s; see {}",
                plan.out.join("rtd.log").display()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn jitter(rng: &mut Pcg64, mean_s: f64) -> Duration {
    Duration::from_secs_f64(mean_s * rng.random_range(0.5..1.5))
}

enum Viewer {
    Detached(Instant),
    Attached(Proc, Instant),
}

/// Run the plan; `interrupted` ends the load early (Ctrl-C), and the run is still wound down and
/// reported.
///
/// # Errors
/// The output directory, the daemon's startup, or a client that cannot be spawned at all.
#[allow(clippy::too_many_lines)]
pub fn run(plan: &Plan, interrupted: &Arc<AtomicBool>) -> anyhow::Result<Observed> {
    plan.check()?;
    if plan.out.exists() && std::fs::read_dir(&plan.out)?.next().is_some() {
        bail!(
            "{} is not empty: give a new directory for each run",
            plan.out.display()
        );
    }
    std::fs::create_dir_all(plan.out.join("recorder"))
        .with_context(|| format!("cannot create {}", plan.out.display()))?;
    let (mut daemon, ipc) = start_daemon(plan)?;
    let pid = daemon.pid();
    let prefix = ipc.prefix_at(&ipc.daemon_root().resolve().unwrap_or_else(|_| ipc.daemon_root()));
    std::thread::sleep(Duration::from_secs(1));
    let before = Resources::take(&prefix, &plan.ipc_root(), Some(pid));

    let mut rng = Pcg64::seed_from_u64(plan.seed);
    let stress = if plan.stress_cpus > 0 {
        let log = std::fs::File::create(plan.out.join("stress-ng.log"))?;
        let mut c = command(Path::new("stress-ng"), log.try_clone()?.into(), log.into());
        c.args([
            "--cpu",
            &plan.stress_cpus.to_string(),
            "--metrics-brief",
            "--timeout",
        ])
        .arg(format!("{}s", plan.duration_s.ceil() as u64 + 300));
        Some(Proc::spawn("stress-ng", &mut c, true).context("stress-ng (apt-get install stress-ng)")?)
    } else {
        None
    };

    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let dcfg = DriverConfig {
        ipc: ipc.clone(),
        move_joints: (1..6).collect(),
        move_every: Duration::from_millis(800),
        amplitude: 1.0,
        priority: 10,
    };
    let driver = {
        let stop = Arc::clone(&stop);
        std::thread::Builder::new()
            .name("soak-driver".into())
            .spawn(move || driver::run(dcfg, &stop, &ready_tx))?
    };
    match ready_rx.recv_timeout(Duration::from_secs(30)) {
        Ok(Ok(())) => {}
        Ok(Err(e)) => bail!("{e}"),
        Err(_) => bail!("the driver did not get ready within 30 s"),
    }

    let load_start = Instant::now();
    let load_start_ns = now_ns();
    let load_avg_start = probe::loadavg();
    let mut cx = Ctx {
        plan,
        load_start,
        churn: Churn::default(),
    };
    let mut runs: Vec<RecorderRun> = Vec::new();
    let (mut rec, mut rec_path) = cx.recorder(&runs)?;
    let mut rec_restart: Option<Instant> = None;
    let mut planner = Some(cx.planner()?);
    let mut returning: Option<Proc> = None;
    let mut viewers: Vec<Viewer> = (0..plan.viewers)
        .map(|_| Viewer::Detached(load_start + Duration::from_secs_f64(rng.random_range(0.0..3.0))))
        .collect();
    let mut next_rec_kill = load_start + jitter(&mut rng, plan.kill_every_s);
    let mut next_viewer_kill = load_start + jitter(&mut rng, plan.kill_every_s);
    let mut next_sample = load_start;
    let mut samples = Vec::new();
    let end = load_start + Duration::from_secs_f64(plan.duration_s);
    let mut daemon_died = false;

    while Instant::now() < end && !interrupted.load(Ordering::Relaxed) {
        let now = Instant::now();
        if daemon.poll().is_some() {
            daemon_died = true;
            break;
        }
        if now >= next_sample {
            samples.extend(probe::sample(pid, cx.t_s()));
            next_sample += Duration::from_secs(1);
        }
        // The recorder: killed on schedule, restarted after a short pause; exiting by itself is a failure.
        if let Some(at) = rec_restart {
            if now >= at {
                (rec, rec_path) = cx.recorder(&runs)?;
                rec_restart = None;
            }
        } else if now >= next_rec_kill && now + LAST_KILL_BEFORE_END < end {
            // Not in the run's last seconds: the restarted recorder (within 2 s) must still be there to be
            // stopped with SIGINT at the end, so that the last file is the cleanly closed one.
            rec.signal(Signal::SIGKILL);
            let _ = rec.stop(Signal::SIGKILL, Duration::from_secs(2));
            runs.push(RecorderRun {
                path: rec_path.clone(),
                spawned_ns: rec.started_ns,
                ended_ns: now_ns(),
                ended_by: "SIGKILL".into(),
            });
            cx.churn.recorder_kills += 1;
            rec_restart = Some(now + Duration::from_secs_f64(rng.random_range(0.2..2.0)));
            next_rec_kill = now + jitter(&mut rng, plan.kill_every_s);
        } else if let Some(s) = rec.poll() {
            runs.push(RecorderRun {
                path: rec_path.clone(),
                spawned_ns: rec.started_ns,
                ended_ns: now_ns(),
                ended_by: describe(Some(s)),
            });
            let name = format!("recorder {}", runs.len() - 1);
            cx.failure(&name, &mut rec);
            rec_restart = Some(now + Duration::from_millis(500));
        }
        // The planner: one sweep after the other, each after a move back to 0.
        if let Some(p) = planner.as_mut() {
            if p.poll().is_some() {
                cx.planner_done(p);
                planner = None;
                returning = Some(cx.planner_return()?);
            }
        } else if returning.as_mut().is_none_or(|r| r.poll().is_some()) {
            returning = None;
            planner = Some(cx.planner()?);
        }
        // The viewers: attach for 2–40 s, detach (SIGINT) for 0.2–5 s; one killed on schedule.
        let kill_one = now >= next_viewer_kill;
        let mut killed = false;
        for (slot, v) in viewers.iter_mut().enumerate() {
            match v {
                Viewer::Detached(at) if now >= *at => {
                    let p = cx.viewer(slot)?;
                    *v = Viewer::Attached(p, now + Duration::from_secs_f64(rng.random_range(2.0..40.0)));
                }
                Viewer::Attached(p, until) => {
                    let next = now + Duration::from_secs_f64(rng.random_range(0.2..5.0));
                    if p.poll().is_some() {
                        cx.failure(&format!("viewer {slot}"), p);
                        *v = Viewer::Detached(next);
                    } else if kill_one && !killed {
                        let _ = p.stop(Signal::SIGKILL, Duration::from_secs(2));
                        cx.churn.viewer_kills += 1;
                        killed = true;
                        // Straight back, the way a crashed viewer is restarted.
                        *v = Viewer::Detached(now);
                    } else if now >= *until {
                        let (s, forced) = p.stop(Signal::SIGINT, Duration::from_secs(5));
                        cx.churn.viewer_detaches += 1;
                        if forced || !s.is_some_and(|s| s.success()) {
                            cx.failure(&format!("viewer {slot} (detach)"), p);
                        }
                        *v = Viewer::Detached(next);
                    }
                }
                Viewer::Detached(_) => {}
            }
        }
        if kill_one && (killed || viewers.is_empty()) {
            next_viewer_kill = now + jitter(&mut rng, plan.kill_every_s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let load_end_ns = now_ns();
    let load_avg_end = probe::loadavg();

    // Wind down: viewers, planner, recorder (cleanly, SIGINT), the driver, the load.
    for (slot, v) in viewers.iter_mut().enumerate() {
        if let Viewer::Attached(p, _) = v {
            let (s, forced) = p.stop(Signal::SIGINT, Duration::from_secs(5));
            cx.churn.viewer_detaches += 1;
            if forced || !s.is_some_and(|s| s.success()) {
                cx.failure(&format!("viewer {slot} (detach)"), p);
            }
        }
    }
    if let Some(mut r) = returning.take() {
        let _ = r.stop(Signal::SIGTERM, Duration::from_secs(5));
    }
    if let Some(mut p) = planner.take() {
        let _ = p.stop(Signal::SIGTERM, Duration::from_secs(5));
    }
    if rec_restart.is_none() {
        let (s, forced) = rec.stop(Signal::SIGINT, Duration::from_secs(15));
        runs.push(RecorderRun {
            path: rec_path.clone(),
            spawned_ns: rec.started_ns,
            ended_ns: now_ns(),
            ended_by: if forced {
                "SIGINT, then SIGKILL (no exit within 15 s)".into()
            } else {
                format!("SIGINT, {}", describe(s))
            },
        });
    }
    stop.store(true, Ordering::Relaxed);
    let driver = driver
        .join()
        .map_err(|_| anyhow::anyhow!("the driver thread panicked"))??;
    if let Some(mut s) = stress {
        let _ = s.stop(Signal::SIGTERM, Duration::from_secs(10));
    }
    std::thread::sleep(Duration::from_secs(2));
    let after = Resources::take(&prefix, &plan.ipc_root(), Some(pid));
    let (status, forced) = daemon.stop(Signal::SIGTERM, Duration::from_secs(15));
    let daemon_exit = if forced {
        "no exit within 15 s of SIGTERM (killed)".into()
    } else {
        describe(status)
    };
    let after_exit = Resources::take(&prefix, &plan.ipc_root(), None);
    // Reported above; not left behind on the machine.
    for name in after_exit.shm.keys() {
        let _ = std::fs::remove_file(Path::new("/dev/shm").join(name));
    }
    Ok(Observed {
        plan: plan.clone(),
        load_ns: (load_start_ns, load_end_ns),
        daemon_pid: pid,
        daemon_exit,
        daemon_died,
        loadavg: (load_avg_start, load_avg_end),
        samples,
        before,
        after,
        after_exit,
        driver,
        recorders: runs,
        churn: cx.churn,
    })
}
