//! The status topic's content (`diagnostic_msgs/msg/DiagnosticArray`, ROS's convention for status): one
//! [`DiagnosticStatus`] per joint with its mode, motion, homed flag, faults and warnings, and one for the last
//! trajectory the bridge was sent (accepted, playing, done, or rejected with its reason).
//!
//! Levels: a latched fault is ERROR; warnings or a quick-stop are WARN; otherwise OK. A rejected trajectory
//! is ERROR until the next one is accepted. Not here: publishing or its rate (the bridge).

use rtd_ipc_types::{DaemonInfo, JointMode, StateSample};

use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Level, Time};

/// What became of the last trajectory.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum TrajectoryVerdict {
    /// None received yet.
    #[default]
    None,
    /// Accepted and being played (`duration_s` long).
    Playing {
        /// Its length, s.
        duration_s: f64,
    },
    /// Played to its end.
    Done,
    /// Refused as a whole (nothing sent), or stopped while playing; the reason for a person.
    Rejected(String),
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_owned(),
        value: value.to_string(),
    }
}

/// The statuses of every joint of `state`, named `rtd/<instance>/<joint>`, and the trajectory's.
pub fn diagnostics(
    info: &DaemonInfo,
    state: &StateSample,
    instance: &str,
    verdict: &TrajectoryVerdict,
    stamp: Time,
) -> DiagnosticArray {
    let mut status: Vec<DiagnosticStatus> = info
        .joints()
        .iter()
        .zip(state.joints())
        .map(|(ji, js)| {
            let mode = js.mode();
            let mode_text = mode.map_or("unknown", JointMode::as_str);
            let motion = js.motion().map_or("unknown", |m| m.as_str());
            let level = if mode == Ok(JointMode::Fault) || !js.faults.is_empty() || mode.is_err() {
                Level::Error
            } else if !js.warnings.is_empty() || mode == Ok(JointMode::QuickStop) {
                Level::Warn
            } else {
                Level::Ok
            };
            let message = match level {
                Level::Error => format!("{mode_text}: {}", js.faults),
                Level::Warn if !js.warnings.is_empty() => format!("{mode_text}, {motion}: {}", js.warnings),
                _ => format!("{mode_text}, {motion}"),
            };
            DiagnosticStatus {
                level,
                name: format!("rtd/{instance}/{}", ji.name.as_str().unwrap_or("?")),
                message,
                hardware_id: format!(
                    "bus {} resolver node {} motor node {}",
                    info.bus_names()
                        .get(usize::from(ji.bus))
                        .map_or_else(|| ji.bus.to_string(), |b| b.as_str().unwrap_or("?").to_owned()),
                    ji.resolver_node,
                    ji.motor_node
                ),
                values: vec![
                    kv("mode", mode_text),
                    kv("motion", motion),
                    kv("homed", js.homed()),
                    kv("faults", js.faults),
                    kv("warnings", js.warnings),
                    kv("following_error_rad", js.following_error_rad),
                    kv("seq", state.seq),
                ],
            }
        })
        .collect();
    let (level, message) = match verdict {
        TrajectoryVerdict::None => (Level::Ok, "no trajectory received".to_owned()),
        TrajectoryVerdict::Playing { duration_s } => {
            (Level::Ok, format!("playing a {duration_s} s trajectory"))
        }
        TrajectoryVerdict::Done => (Level::Ok, "last trajectory played to its end".to_owned()),
        TrajectoryVerdict::Rejected(reason) => (Level::Error, format!("trajectory rejected: {reason}")),
    };
    status.push(DiagnosticStatus {
        level,
        name: format!("rtd/{instance}/trajectory"),
        message,
        hardware_id: String::new(),
        values: Vec::new(),
    });
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status,
    }
}

#[cfg(test)]
mod tests {
    use rtd_ipc_types::{FaultBits, FixedStr};

    use super::*;

    #[test]
    fn a_fault_is_an_error_naming_the_fault_and_a_rejection_is_reported() {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = 2;
        info.joints[0].name = FixedStr::new("wrist").unwrap();
        info.joints[1].name = FixedStr::new("elbow").unwrap();
        let mut state = StateSample::ZERO;
        state.joint_count = 2;
        state.joints[0].set_mode(JointMode::Fault);
        state.joints[0].faults = FaultBits::NAMED[0].0;
        state.joints[1].set_mode(JointMode::Enabled);
        let verdict = TrajectoryVerdict::Rejected("joint 'x' is not one of the daemon's joints".into());
        let d = diagnostics(&info, &state, "arm", &verdict, Time::default());
        assert_eq!(d.status.len(), 3);
        assert_eq!(
            (d.status[0].level, d.status[0].name.as_str()),
            (Level::Error, "rtd/arm/wrist")
        );
        assert!(
            d.status[0].message.contains(FaultBits::NAMED[0].1),
            "{}",
            d.status[0].message
        );
        assert_eq!(
            (d.status[1].level, d.status[1].message.as_str()),
            (Level::Ok, "enabled, idle")
        );
        assert_eq!(d.status[2].level, Level::Error);
        assert!(d.status[2].message.contains("not one of the daemon's joints"));
    }
}
