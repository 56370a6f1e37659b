//! rtd-bridge's ROS 2 side (`--ros2`): rtd's joints as a ROS 2 node on the bridge's Zenoh session, in
//! rmw_zenoh's conventions (rtd-ros2), so that a ROS 2 machine running `rmw_zenoh_cpp` sees them.
//!
//! - `/joint_states` (`sensor_msgs/msg/JointState`) at `--ros-rate` Hz (the daemon's state decimated);
//! - `/diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`): each joint's mode and faults, and the last
//!   trajectory's verdict, once a second and at once when a mode, a fault or the verdict changes;
//! - `/joint_trajectory` (`trajectory_msgs/msg/JointTrajectory`): each message checked as a whole against the
//!   joints' limits (rejected with its reason on `/diagnostics`, nothing sent) or played into the setpoint
//!   stream, one sample per state; a new trajectory replaces the one playing.
//!
//! One thread, polling: the daemon's state for each new cycle, the trajectory subscription. Not here: the
//! Zenoh session and its configuration, rtd's own topics (the rest of the bridge), the CDR and the checks
//! (rtd-ros2).

mod player;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc::Client;
use rtd_ipc_types::{DaemonInfo, StateSample};
use rtd_ros2::msg::{self, JointState, JointTrajectory, Time};
use rtd_ros2::node::{Node, Publisher};
use rtd_ros2::plan::Plan;
use rtd_ros2::rmw::Qos;
use rtd_ros2::status::{TrajectoryVerdict, diagnostics};

use player::{Player, Step};

/// The ROS 2 side's command-line options (flattened into rtd-bridge's).
#[derive(Clone, Debug, clap::Args)]
pub struct Ros2Args {
    /// Also speak ROS 2 (rmw_zenoh's conventions): /joint_states, /diagnostics, a JointTrajectory topic.
    #[arg(long)]
    pub ros2: bool,
    /// ROS_DOMAIN_ID of the ROS 2 side.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub ros_domain: u32,
    /// /joint_states rate, Hz (the daemon's state decimated; at most its rate).
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    pub ros_rate: f64,
    /// The ROS node's name (default rtd_<instance>, '-' written '_').
    #[arg(long, value_name = "NAME")]
    pub ros_node: Option<String>,
    /// The ROS node's namespace.
    #[arg(long, default_value = "/", value_name = "NS")]
    pub ros_namespace: String,
    /// The topic trajectories come on.
    #[arg(long, default_value = "/joint_trajectory", value_name = "TOPIC")]
    pub ros_trajectory_topic: String,
}

impl Ros2Args {
    /// The options, `None` without `--ros2`.
    ///
    /// # Errors
    /// A rate that is not a finite number > 0, or a node name ROS does not take.
    pub fn options(&self, instance: &str, timeout: Duration) -> anyhow::Result<Option<Ros2Options>> {
        if !self.ros2 {
            return Ok(None);
        }
        anyhow::ensure!(
            self.ros_rate.is_finite() && self.ros_rate > 0.0,
            "--ros-rate {}: must be a number of Hz > 0 (e.g. 100)",
            self.ros_rate
        );
        let node = self
            .ros_node
            .clone()
            .unwrap_or_else(|| format!("rtd_{}", instance.replace('-', "_")));
        anyhow::ensure!(
            node.chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && node.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'),
            "--ros-node {node}: a ROS node name is letters, digits and '_', not starting with a digit"
        );
        Ok(Some(Ros2Options {
            domain: self.ros_domain,
            namespace: self.ros_namespace.clone(),
            node,
            rate_hz: self.ros_rate,
            trajectory_topic: self.ros_trajectory_topic.clone(),
            instance: instance.to_owned(),
            timeout,
        }))
    }
}

/// The ROS 2 side's settings.
#[derive(Clone, Debug)]
pub struct Ros2Options {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The node's namespace (`/` for none).
    pub namespace: String,
    /// The node's name.
    pub node: String,
    /// `/joint_states` rate, Hz (at most the daemon's).
    pub rate_hz: f64,
    /// The trajectory topic.
    pub trajectory_topic: String,
    /// The instance name (in the diagnostics' names).
    pub instance: String,
    /// Command timeout (claims, releases).
    pub timeout: Duration,
}

/// How often `/diagnostics` is sent when nothing changes.
const DIAGNOSTICS_EVERY: Duration = Duration::from_secs(1);

/// When `/diagnostics` was last sent, each joint's (mode, faults) then, and the verdict then.
type LastDiagnostics = (Instant, Vec<(u8, u32)>, TrajectoryVerdict);

struct Ros2 {
    options: Ros2Options,
    info: DaemonInfo,
    joint_states: Publisher,
    diagnostics: Publisher,
    verdict: TrajectoryVerdict,
    last_joint_states_ns: Option<u64>,
    last_diagnostics: Option<LastDiagnostics>,
}

/// How long the ROS 2 side waits before it looks for the daemon again.
const RETRY: Duration = Duration::from_secs(1);

/// Serves the ROS 2 side of daemon `instance` until `stop` is set: waits for the daemon, runs, and after
/// an error (the daemon gone, a publish refused) logs it and starts over.
///
/// # Errors
/// Only an instance name the IPC layer refuses; everything later is logged and retried.
pub fn serve(
    session: &zenoh::Session,
    instance: &str,
    options: Ros2Options,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<()> {
    let config = rtd_ipc::IpcConfig::new(instance)?;
    while !stop.load(Ordering::Relaxed) {
        let result = Client::connect(&config)
            .map_err(anyhow::Error::from)
            .and_then(|client| run(session, &client, options.clone(), stop));
        match result {
            Ok(()) => break,
            Err(e) => {
                tracing::warn!("ROS 2 side of '{instance}': {e:#}; retrying in {RETRY:?}");
                let until = Instant::now() + RETRY;
                while Instant::now() < until && !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        }
    }
    Ok(())
}

/// Runs the ROS 2 side until `stop` is set.
///
/// # Errors
/// Zenoh's or the daemon's (no info, no state subscription) at start; publishing errors later.
pub fn run(
    session: &zenoh::Session,
    client: &Client,
    options: Ros2Options,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<()> {
    let info = client.info(options.timeout)?;
    let states = client.subscribe_state()?;
    let mut setpoints = client.setpoint_publisher()?;
    let mut node = z(Node::new(
        session,
        options.domain,
        &options.namespace,
        &options.node,
    ))?;
    let joint_states = z(node.publisher("/joint_states", msg::JOINT_STATE, Qos::DEFAULT_10))?;
    let diagnostics = z(node.publisher("/diagnostics", msg::DIAGNOSTIC_ARRAY, Qos::DEFAULT_10))?;
    let trajectories =
        z(node.subscription(&options.trajectory_topic, msg::JOINT_TRAJECTORY, Qos::DEFAULT_10))?;
    let mut ros = Ros2 {
        options,
        info,
        joint_states,
        diagnostics,
        verdict: TrajectoryVerdict::None,
        last_joint_states_ns: None,
        last_diagnostics: None,
    };
    let mut player: Option<Player> = None;
    let mut last_seq = 0;
    let mut latest: Option<StateSample> = None;
    while !stop.load(Ordering::Relaxed) {
        while let Some(payload) = z(trajectories.try_recv())? {
            if let Some(p) = player.as_mut() {
                p.stop(client);
                player = None;
            }
            ros.verdict = match start(client, &ros, latest.as_ref(), &payload) {
                Ok(p) => {
                    let verdict = TrajectoryVerdict::Playing {
                        duration_s: p.duration_s(),
                    };
                    player = Some(p);
                    verdict
                }
                Err(reason) => TrajectoryVerdict::Rejected(reason),
            };
            if let Some(s) = latest.as_ref() {
                ros.send_diagnostics(s, true)?;
            }
        }
        match states.latest()? {
            Some(s) if s.seq > last_seq => {
                last_seq = s.seq;
                if let Some(p) = player.as_mut() {
                    match p.step(client, &mut setpoints, &ros.info, &s) {
                        Step::Playing => {}
                        Step::Done => {
                            player = None;
                            ros.verdict = TrajectoryVerdict::Done;
                        }
                        Step::Stopped(reason) => {
                            player = None;
                            ros.verdict = TrajectoryVerdict::Rejected(reason);
                        }
                    }
                }
                ros.on_state(&s)?;
                latest = Some(s);
            }
            _ => std::thread::sleep(Duration::from_micros(if player.is_some() { 20 } else { 500 })),
        }
    }
    if let Some(mut p) = player {
        p.stop(client);
    }
    Ok(())
}

/// Zenoh's boxed error as anyhow's.
fn z<T>(r: zenoh::Result<T>) -> anyhow::Result<T> {
    r.map_err(anyhow::Error::msg)
}

/// Decodes and checks a trajectory, then claims its joints.
fn start(
    client: &Client,
    ros: &Ros2,
    latest: Option<&StateSample>,
    payload: &[u8],
) -> Result<Player, String> {
    let traj = JointTrajectory::from_cdr(payload).map_err(|e| format!("not a JointTrajectory: {e}"))?;
    let state = latest.ok_or("no state from the daemon yet")?;
    let plan = Plan::new(&traj, &ros.info, state).map_err(|e| e.to_string())?;
    Player::start(client, &ros.info, plan, ros.options.timeout)
}

impl Ros2 {
    fn on_state(&mut self, s: &StateSample) -> anyhow::Result<()> {
        let period_ns = (1e9 / self.options.rate_hz) as u64;
        if self
            .last_joint_states_ns
            .is_none_or(|t| s.t_ns >= t.saturating_add(period_ns))
        {
            // Keep the grid: a late cycle does not shift the following ones.
            let t = self.last_joint_states_ns.map_or(s.t_ns, |t| {
                let behind = (s.t_ns - t) / period_ns.max(1);
                t + behind * period_ns
            });
            self.last_joint_states_ns = Some(t);
            let msg = JointState::from_state(&self.info, s, Time::now());
            z(self.joint_states.publish(msg.to_cdr()))?;
        }
        self.send_diagnostics(s, false)
    }

    fn send_diagnostics(&mut self, s: &StateSample, force: bool) -> anyhow::Result<()> {
        let summary: Vec<(u8, u32)> = s
            .joints()
            .iter()
            .map(|j| (j.mode().map_or(u8::MAX, |m| m as u8), j.faults.bits()))
            .collect();
        let due = match &self.last_diagnostics {
            None => true,
            Some((at, last, verdict)) => {
                force || *last != summary || *verdict != self.verdict || at.elapsed() >= DIAGNOSTICS_EVERY
            }
        };
        if due {
            let d = diagnostics(&self.info, s, &self.options.instance, &self.verdict, Time::now());
            z(self.diagnostics.publish(d.to_cdr()))?;
            self.last_diagnostics = Some((Instant::now(), summary, self.verdict.clone()));
        }
        Ok(())
    }
}
