//! Plays one checked trajectory ([`rtd_ros2::plan::Plan`]) into rtd's setpoint service: claims the joints'
//! streams, sends one sample per state (answering its seq, the time counted from the first state answered),
//! stops when a joint leaves enabled or stops following, and gives the streams back at the end.
//!
//! Not here: checking the trajectory (rtd-ros2's `Plan::new`), publishing the verdict (the caller).

use std::time::Duration;

use rtd_ipc::{Client, SetpointPublisher};
use rtd_ipc_types::{DaemonInfo, JointMode, MotionKind, SetpointSample, StateSample};
use rtd_ros2::plan::Plan;

/// Cycles a joint may take to show the stream's motion before it counts as not following.
const NEVER_FOLLOWED: u64 = 100;

/// How a step went.
#[derive(Debug, PartialEq)]
pub enum Step {
    /// A sample was sent; more to come.
    Playing,
    /// The last sample was taken: the streams were given back.
    Done,
    /// Stopped, streams given back, with the reason.
    Stopped(String),
}

/// A trajectory being played.
#[derive(Debug)]
pub struct Player {
    plan: Plan,
    claimed: Vec<u16>,
    first: Option<StateSample>,
    following: Vec<bool>,
    sent_last: bool,
    timeout: Duration,
}

fn joint_name(info: &DaemonInfo, j: u16) -> String {
    info.joints()
        .get(usize::from(j))
        .and_then(|ji| ji.name.as_str().ok())
        .map_or_else(|| j.to_string(), str::to_owned)
}

impl Player {
    /// Claims every joint of `plan` (none held on failure: the ones taken are given back).
    ///
    /// # Errors
    /// The refusal's reason for a person (the joint and the daemon's typed reason), or the IPC error.
    pub fn start(client: &Client, info: &DaemonInfo, plan: Plan, timeout: Duration) -> Result<Self, String> {
        let mut claimed = Vec::with_capacity(plan.joints().len());
        for &j in plan.joints() {
            let outcome = client
                .claim_stream(j, false, timeout)
                .map_err(|e| e.to_string())
                .and_then(|r| r.outcome().map_err(|reason| reason.to_string()));
            if let Err(reason) = outcome {
                release(client, &claimed, timeout);
                return Err(format!(
                    "stream claim of joint '{}' refused: {reason}",
                    joint_name(info, j)
                ));
            }
            claimed.push(j);
        }
        let n = claimed.len();
        Ok(Self {
            plan,
            claimed,
            first: None,
            following: vec![false; n],
            sent_last: false,
            timeout,
        })
    }

    /// The trajectory's length, s.
    pub fn duration_s(&self) -> f64 {
        self.plan.duration_s()
    }

    /// One new state: the sample that answers it, or the end.
    pub fn step(
        &mut self,
        client: &Client,
        publisher: &mut SetpointPublisher,
        info: &DaemonInfo,
        s: &StateSample,
    ) -> Step {
        if self.sent_last {
            // Commands come before setpoints in a cycle: this state is after the cycle that took the last
            // sample, so the release does not overtake it.
            self.stop(client);
            return Step::Done;
        }
        if let Some(reason) = self.not_following(info, s) {
            self.stop(client);
            return Step::Stopped(reason);
        }
        let t0 = *self.first.get_or_insert(*s);
        let t = s.t_ns.saturating_sub(t0.t_ns) as f64 * 1e-9;
        let mut sample = SetpointSample::new(client.id(), s.seq);
        self.plan.fill(t, &mut sample);
        if let Err(e) = publisher.publish(&sample) {
            self.stop(client);
            return Step::Stopped(format!("setpoint publish failed: {e}"));
        }
        self.sent_last = t >= self.plan.duration_s();
        Step::Playing
    }

    fn not_following(&mut self, info: &DaemonInfo, s: &StateSample) -> Option<String> {
        let since = self.first.map_or(0, |f| s.seq.saturating_sub(f.seq));
        for (column, &j) in self.claimed.iter().enumerate() {
            let js = s.joint(usize::from(j));
            if js.is_none_or(|js| js.mode() != Ok(JointMode::Enabled)) {
                let mode = js
                    .and_then(|js| js.mode().ok())
                    .map_or("unknown", JointMode::as_str);
                return Some(format!(
                    "joint '{}' left enabled ({mode}) at seq {}",
                    joint_name(info, j),
                    s.seq
                ));
            }
            let streaming = js.is_some_and(|js| js.motion() == Ok(MotionKind::Stream));
            self.following[column] |= streaming;
            if !streaming && (self.following[column] || since >= NEVER_FOLLOWED) {
                let motion = js
                    .and_then(|js| js.motion().ok())
                    .map_or("unknown", MotionKind::as_str);
                return Some(format!(
                    "joint '{}' does not follow the stream (motion {motion} at seq {}): the bridge was away longer \
                     than the stream timeout, or a sample was refused (setpoints_refused in the daemon's stats)",
                    joint_name(info, j),
                    s.seq
                ));
            }
        }
        None
    }

    /// Gives the streams back (a preempted or stopped trajectory).
    pub fn stop(&mut self, client: &Client) {
        release(client, &self.claimed, self.timeout);
        self.claimed.clear();
    }
}

fn release(client: &Client, joints: &[u16], timeout: Duration) {
    for &j in joints {
        // A lapsed claim is given back already: nothing to do about an error here.
        let _ = client.release_stream(j, timeout);
    }
}
