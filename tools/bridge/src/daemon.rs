//! The bridge's side towards the daemon: one viewer (state, stats, info, stop events) and, per remote
//! client id, a daemon command client of its own ([`Remotes`]), so that the daemon tells remote planners
//! apart exactly as it tells local ones (stream claims, `StreamHeld` naming the holder).
//!
//! Not RT, and never in the daemon's way: the viewer is one more subscriber of the daemon's safe-overflow
//! state service (a bridge that falls behind loses its oldest samples; the daemon never waits for it).
//!
//! What it does not do: anything with Zenoh (that is [`crate::serve`]).

use std::collections::HashMap;
use std::time::{Duration, Instant};

use rtd_ipc::{Client, ClientError, IpcConfig, SetpointPublisher, Subscription, Viewer};
use rtd_ipc_types::{
    CommandReply, CommandRequest, DaemonInfo, DaemonStats, JointCommand, RejectReason, SetpointSample,
    StateSample,
};

/// Most remote client ids served at once (each takes one of the daemon's command slots).
pub const MAX_REMOTE_CLIENTS: usize = 8;
/// A remote client id unheard of for this long gives its daemon client back.
pub const REMOTE_IDLE: Duration = Duration::from_secs(30);

/// The connection to a running daemon.
#[derive(Debug)]
pub struct DaemonLink {
    config: IpcConfig,
    /// The read-only connection.
    pub viewer: Viewer,
    /// The state stream.
    pub states: Subscription<StateSample>,
    /// The statistics.
    pub stats: Subscription<DaemonStats>,
    /// The daemon's info, read at connect.
    pub info: DaemonInfo,
    remotes: Remotes,
}

impl DaemonLink {
    /// Connect to the daemon of `config` and read its info.
    ///
    /// # Errors
    /// The viewer's (not running, timeouts).
    pub fn connect(config: &IpcConfig, timeout: Duration) -> Result<Self, ClientError> {
        let viewer = Viewer::connect(config)?;
        let info = viewer.info(timeout)?;
        Ok(Self {
            states: viewer.subscribe_state()?,
            stats: viewer.subscribe_stats()?,
            info,
            viewer,
            config: config.clone(),
            remotes: Remotes::default(),
        })
    }

    /// Pass `command` from `remote_id` to the daemon and wait up to `timeout` for its reply; the client ids
    /// in a `StreamHeld` or `NotStreamHolder` reason are given as the remote ids they serve.
    ///
    /// # Errors
    /// The bridge could not ask the daemon (no client slot, daemon gone, no reply in time): the text says why.
    pub fn command(
        &mut self,
        remote_id: u64,
        joint: u16,
        command: JointCommand,
        timeout: Duration,
    ) -> Result<CommandReply, String> {
        let client = self.remotes.client(&self.config, remote_id)?;
        let reply = client
            .client
            .command(&CommandRequest::new(joint, command), timeout)
            .map_err(|e| format!("the daemon did not answer: {e}"))?;
        Ok(self.remotes.translate(reply))
    }

    /// Pass a setpoint sample from `remote_id` to the daemon (stamped with that remote's daemon client id).
    ///
    /// # Errors
    /// The bridge could not (no client slot, no setpoint publisher slot, daemon gone).
    pub fn setpoint(&mut self, remote_id: u64, sample: &SetpointSample) -> Result<(), String> {
        let client = self.remotes.client(&self.config, remote_id)?;
        if client.publisher.is_none() {
            client.publisher = Some(client.client.setpoint_publisher().map_err(|e| e.to_string())?);
        }
        match client.publisher.as_mut() {
            Some(p) => p.publish(sample).map_err(|e| e.to_string()),
            None => Err("no setpoint publisher".to_owned()),
        }
    }

    /// Remote ids served now.
    pub fn remote_clients(&self) -> usize {
        self.remotes.by_remote.len()
    }

    /// Give back the daemon clients of remote ids unheard of for [`REMOTE_IDLE`].
    pub fn expire_idle(&mut self, now: Instant) {
        self.remotes
            .by_remote
            .retain(|_, c| now.duration_since(c.last_used) < REMOTE_IDLE);
    }
}

#[derive(Debug)]
struct RemoteClient {
    client: Client,
    publisher: Option<SetpointPublisher>,
    last_used: Instant,
}

/// The daemon clients of the remote ids.
#[derive(Debug, Default)]
struct Remotes {
    by_remote: HashMap<u64, RemoteClient>,
}

impl Remotes {
    fn client(&mut self, config: &IpcConfig, remote_id: u64) -> Result<&mut RemoteClient, String> {
        let now = Instant::now();
        if !self.by_remote.contains_key(&remote_id) {
            if self.by_remote.len() >= MAX_REMOTE_CLIENTS {
                self.by_remote
                    .retain(|_, c| now.duration_since(c.last_used) < REMOTE_IDLE);
            }
            if self.by_remote.len() >= MAX_REMOTE_CLIENTS {
                return Err(format!(
                    "the bridge serves {MAX_REMOTE_CLIENTS} remote clients already (one is given back after {} s unheard of)",
                    REMOTE_IDLE.as_secs()
                ));
            }
            let client = Client::connect(config).map_err(|e| format!("no daemon client: {e}"))?;
            self.by_remote.insert(
                remote_id,
                RemoteClient {
                    client,
                    publisher: None,
                    last_used: now,
                },
            );
        }
        let c = self
            .by_remote
            .get_mut(&remote_id)
            .ok_or_else(|| "internal: remote client vanished".to_owned())?;
        c.last_used = now;
        Ok(c)
    }

    /// The remote id a daemon client id serves, else the id itself (a local client).
    fn remote_of(&self, local: u64) -> u64 {
        self.by_remote
            .iter()
            .find(|(_, c)| c.client.id() == local)
            .map_or(local, |(remote, _)| *remote)
    }

    fn translate(&self, reply: CommandReply) -> CommandReply {
        match reply.outcome() {
            Err(RejectReason::StreamHeld { holder }) => CommandReply::rejected(
                reply.joint(),
                RejectReason::StreamHeld {
                    holder: self.remote_of(holder),
                },
            ),
            Err(RejectReason::NotStreamHolder { holder }) => CommandReply::rejected(
                reply.joint(),
                RejectReason::NotStreamHolder {
                    holder: self.remote_of(holder),
                },
            ),
            _ => reply,
        }
    }
}
