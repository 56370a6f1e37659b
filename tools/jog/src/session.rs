//! A connection to one daemon: a viewer (`status`, `watch`: no command port) or a command client, the
//! daemon's info, and joint selection.
//!
//! Selection rules: a joint is named by its configured name or its index. Commands that act on one
//! joint (`move`, `jog`, `home`) need a name when the daemon has several joints; the plain mode
//! commands (`enable`, `disable`, `stop`, `clear`) act on every joint when none is named.

use std::time::Duration;

use rtd_ipc::{Client, IpcConfig, Viewer};
use rtd_ipc_types::{DaemonInfo, JointCommand, RejectReason, StopEvent};

use crate::cli::GlobalArgs;

/// Mistakes on the command line that only the daemon's info reveals (exit code 2).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum UsageError {
    /// No joint has this name or index.
    #[error("no joint '{given}' (the daemon has: {known})")]
    UnknownJoint {
        /// What the user typed.
        given: String,
        /// The daemon's joints, `index=name` comma-separated.
        known: String,
    },
    /// The command acts on one joint and the daemon has several.
    #[error("the daemon has {count} joints: name one with --joint NAME|ID (it has: {known})")]
    JointRequired {
        /// Joints configured.
        count: usize,
        /// The daemon's joints, `index=name` comma-separated.
        known: String,
    },
    /// The daemon has no joints at all.
    #[error("the daemon has no joints")]
    NoJoints,
}

/// Which joints a command addresses.
pub fn resolve_joints(info: &DaemonInfo, given: Option<&str>) -> Result<Vec<u16>, UsageError> {
    match given {
        Some(g) => Ok(vec![resolve_one(info, g)?]),
        None if info.joints().is_empty() => Err(UsageError::NoJoints),
        None => Ok((0u16..).take(info.joints().len()).collect()),
    }
}

/// The single joint a command addresses.
pub fn resolve_single(info: &DaemonInfo, given: Option<&str>) -> Result<u16, UsageError> {
    match given {
        Some(g) => resolve_one(info, g),
        None => match info.joints().len() {
            0 => Err(UsageError::NoJoints),
            1 => Ok(0),
            count => Err(UsageError::JointRequired {
                count,
                known: known(info),
            }),
        },
    }
}

fn resolve_one(info: &DaemonInfo, given: &str) -> Result<u16, UsageError> {
    if let Some(i) = info.joint_index(given) {
        return Ok(i);
    }
    match given.parse::<u16>() {
        Ok(i) if usize::from(i) < info.joints().len() => Ok(i),
        _ => Err(UsageError::UnknownJoint {
            given: given.to_owned(),
            known: known(info),
        }),
    }
}

fn known(info: &DaemonInfo) -> String {
    let names: Vec<String> = (0u16..)
        .zip(info.joints())
        .map(|(i, j)| format!("{i}={}", j.name))
        .collect();
    if names.is_empty() {
        "none".to_owned()
    } else {
        names.join(", ")
    }
}

pub use crate::link::Link;
use crate::link::{Setpoints, States, StatsStream};

/// A connected viewer or client and what the daemon said about itself.
#[derive(Debug)]
pub struct Session {
    /// The connection.
    pub link: Link,
    /// The daemon's info (names, limits, period).
    pub info: DaemonInfo,
    /// How long to wait for replies and first samples.
    pub timeout: Duration,
}

fn config(instance: &str, timeout: Duration) -> anyhow::Result<IpcConfig> {
    let mut config = IpcConfig::new(instance)?;
    // Connecting (the iceoryx2 node) honours --timeout too.
    config.node_timeout = timeout;
    Ok(config)
}

impl Session {
    /// Connect to `g.instance` as a command client (locally, or through the bridge at `--remote`) and read
    /// its info.
    ///
    /// # Errors
    /// The client's error (a daemon that is not running is reported at once, with how to start one;
    /// `rtd_ipc::ClientError::CommandSlotsTaken` when every command slot is taken).
    pub fn connect(g: &GlobalArgs) -> anyhow::Result<Self> {
        if let Some((link, info)) = crate::remote::open(g)? {
            return Ok(Self {
                link,
                info,
                timeout: g.timeout,
            });
        }
        let client = Client::connect(&config(&g.instance, g.timeout)?)?;
        let info = client.info(g.timeout)?;
        Ok(Self {
            link: Link::Command(client),
            info,
            timeout: g.timeout,
        })
    }

    /// Connect to `g.instance` as a viewer (no command port; through the bridge at `--remote`) and read its
    /// info.
    ///
    /// # Errors
    /// The viewer's error (a daemon that is not running is reported at once).
    pub fn view(g: &GlobalArgs) -> anyhow::Result<Self> {
        if let Some((link, info)) = crate::remote::open(g)? {
            return Ok(Self {
                link,
                info,
                timeout: g.timeout,
            });
        }
        let viewer = Viewer::connect(&config(&g.instance, g.timeout)?)?;
        let info = viewer.info(g.timeout)?;
        Ok(Self {
            link: Link::View(viewer),
            info,
            timeout: g.timeout,
        })
    }

    /// The state stream.
    ///
    /// # Errors
    /// The transport's.
    pub fn subscribe_state(&self) -> anyhow::Result<States> {
        self.link.subscribe_state()
    }

    /// The statistics stream.
    ///
    /// # Errors
    /// The transport's.
    pub fn subscribe_stats(&self) -> anyhow::Result<StatsStream> {
        self.link.subscribe_stats()
    }

    /// Send a stop event (no reply: its effect shows in the state).
    ///
    /// # Errors
    /// The transport's.
    pub fn send_stop(&self, stop: StopEvent) -> anyhow::Result<()> {
        self.link.send_stop(stop, self.timeout)
    }

    /// The id the daemon knows this session by, if it commands.
    pub fn client_id(&self) -> Option<u64> {
        self.link.client_id()
    }

    /// A setpoint publisher naming this session's client.
    ///
    /// # Errors
    /// The transport's; a viewer session.
    pub fn setpoint_publisher(&self) -> anyhow::Result<Setpoints> {
        self.link.setpoint_publisher()
    }

    /// Send `command` to joint `index` and return the daemon's verdict.
    ///
    /// # Errors
    /// IPC failures (daemon gone, no reply in time); a viewer session (a bug of the caller); a rejection is
    /// `Ok(Err(reason))`.
    pub fn command(&self, index: u16, command: JointCommand) -> anyhow::Result<Result<(), RejectReason>> {
        Ok(self.link.command(index, command, self.timeout)?.outcome())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_ipc_types::FixedStr;

    fn info(n: u16) -> DaemonInfo {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = n;
        for (i, j) in info.joints.iter_mut().take(usize::from(n)).enumerate() {
            j.name = FixedStr::new(["shoulder", "elbow", "3"][i]).unwrap();
        }
        info
    }

    #[test]
    fn names_win_over_indices() {
        let i = info(3);
        assert_eq!(resolve_single(&i, Some("elbow")), Ok(1));
        assert_eq!(resolve_single(&i, Some("0")), Ok(0));
        // A joint literally named "3" is that joint, not index 3.
        assert_eq!(resolve_single(&i, Some("3")), Ok(2));
        assert_eq!(resolve_joints(&i, None), Ok(vec![0, 1, 2]));
    }

    #[test]
    fn ambiguity_and_unknown_names_are_usage_errors() {
        let i = info(2);
        assert!(matches!(
            resolve_single(&i, None),
            Err(UsageError::JointRequired { count: 2, .. })
        ));
        let e = resolve_single(&i, Some("wrist")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no joint 'wrist' (the daemon has: 0=shoulder, 1=elbow)"
        );
        assert!(resolve_single(&i, Some("7")).is_err());
        assert_eq!(resolve_single(&info(1), None), Ok(0));
        assert_eq!(resolve_joints(&info(0), None), Err(UsageError::NoJoints));
    }
}
