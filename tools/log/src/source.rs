//! Where `rtd-log record` reads from: the daemon's iceoryx2 services on this machine, or (with
//! `--remote ENDPOINT`, the `remote` cargo feature) its rtd-bridge over Zenoh, for a recorder on the topside.
//! The recording is the same either way; a remote one holds the states the bridge's rate policy sends
//! (`rtd-bridge --rate full` for every cycle), and its gap count is the cycles that did not arrive.
//!
//! What it does not do: write anything (that is [`crate::record`]).

use std::time::Duration;

use rtd_ipc::{IpcConfig, Subscription, Viewer};
use rtd_ipc_types::{DaemonInfo, DaemonStats, StateSample};

/// A connected source.
#[derive(Debug)]
pub enum Source {
    /// This machine's daemon (a viewer: no command slot).
    Local {
        /// The viewer.
        viewer: Viewer,
        /// Its state stream.
        states: Subscription<StateSample>,
        /// Its statistics.
        stats: Subscription<DaemonStats>,
    },
    /// A daemon's bridge.
    #[cfg(feature = "remote")]
    Remote {
        /// The bridge's client.
        remote: rtd_bridge::Remote,
        /// Its state stream (boxed: a remote stream keeps its newest sample, the size of a whole state).
        states: Box<rtd_bridge::RemoteStream<rtd_bridge::wire::TetherState>>,
        /// Its statistics.
        stats: Box<rtd_bridge::RemoteStream<DaemonStats>>,
    },
}

/// A bridge to record from (`--remote`, `--zenoh-config`).
#[derive(Clone, Debug)]
pub struct RemoteSource {
    /// The bridge's Zenoh endpoint.
    pub endpoint: String,
    /// A Zenoh configuration file.
    pub zenoh_config: Option<std::path::PathBuf>,
}

impl Source {
    /// Connect locally, or to `remote` if given.
    ///
    /// # Errors
    /// No daemon (or no bridge answering); a jog built without the `remote` feature asked for one.
    pub fn connect(config: &IpcConfig, remote: Option<&RemoteSource>) -> anyhow::Result<Self> {
        match remote {
            None => {
                let viewer = Viewer::connect(config)?;
                Ok(Self::Local {
                    states: viewer.subscribe_state()?,
                    stats: viewer.subscribe_stats()?,
                    viewer,
                })
            }
            #[cfg(feature = "remote")]
            Some(r) => {
                let opts = rtd_bridge::ZenohOpts {
                    config: r.zenoh_config.clone(),
                    listen: Vec::new(),
                    connect: vec![r.endpoint.clone()],
                };
                let remote = rtd_bridge::Remote::open(&opts, config.instance())?;
                Ok(Self::Remote {
                    states: Box::new(remote.subscribe_state()?),
                    stats: Box::new(remote.subscribe_stats()?),
                    remote,
                })
            }
            #[cfg(not(feature = "remote"))]
            Some(_) => anyhow::bail!(
                "this rtd-log was built without the `remote` feature: build it with `cargo build -p rtd-log --features remote`"
            ),
        }
    }

    /// The daemon's info.
    ///
    /// # Errors
    /// None within `timeout`.
    pub fn info(&self, timeout: Duration) -> anyhow::Result<DaemonInfo> {
        Ok(match self {
            Self::Local { viewer, .. } => viewer.info(timeout)?,
            #[cfg(feature = "remote")]
            Self::Remote { remote, .. } => remote.info(timeout)?,
        })
    }

    /// The next queued state.
    ///
    /// # Errors
    /// The transport's.
    pub fn try_state(&self) -> anyhow::Result<Option<StateSample>> {
        Ok(match self {
            Self::Local { states, .. } => states.try_recv()?,
            #[cfg(feature = "remote")]
            Self::Remote { states, .. } => states.try_recv().map(|t| t.sample),
        })
    }

    /// The next queued statistics.
    ///
    /// # Errors
    /// The transport's.
    pub fn try_stats(&self) -> anyhow::Result<Option<DaemonStats>> {
        Ok(match self {
            Self::Local { stats, .. } => stats.try_recv()?,
            #[cfg(feature = "remote")]
            Self::Remote { stats, .. } => stats.try_recv(),
        })
    }
}
