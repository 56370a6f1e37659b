//! How jog reaches the daemon: the local iceoryx2 viewer or client (`rtd-ipc`), or a remote bridge over Zenoh
//! (`rtd-bridge`'s `Remote`, with `--remote ENDPOINT`; the `remote` cargo feature). Every command is written
//! once against [`Link`], [`States`], [`StatsStream`] and [`Setpoints`], so a subcommand behaves the same,
//! prints the same and exits the same whichever way the daemon is reached.
//!
//! What it does not do: choose the way (that is [`crate::session`], from the command line), or retry.

use std::time::Duration;

use rtd_ipc::{Client, SetpointPublisher, Subscription, Viewer};
use rtd_ipc_types::{
    CommandReply, CommandRequest, DaemonStats, JointCommand, SetpointSample, StateSample, StopEvent,
};

/// The connection.
#[derive(Debug)]
pub enum Link {
    /// Local, read-only: state, stats, info, the stop event; no command slot taken.
    View(Viewer),
    /// Local, commanding: one of the daemon's command slots.
    Command(Client),
    /// Through a bridge (watching and commanding, as the bridge's ACL allows).
    #[cfg(feature = "remote")]
    Remote(rtd_bridge::Remote),
}

#[cfg(feature = "remote")]
fn no_state(waited: Duration) -> anyhow::Error {
    anyhow::anyhow!("no state from the daemon within {waited:?}")
}

impl Link {
    /// The state stream.
    ///
    /// # Errors
    /// The transport's.
    pub fn subscribe_state(&self) -> anyhow::Result<States> {
        Ok(match self {
            Self::View(v) => States::Local(v.subscribe_state()?),
            Self::Command(c) => States::Local(c.subscribe_state()?),
            #[cfg(feature = "remote")]
            Self::Remote(r) => States::Remote(Box::new(r.subscribe_state()?)),
        })
    }

    /// The statistics stream.
    ///
    /// # Errors
    /// The transport's.
    pub fn subscribe_stats(&self) -> anyhow::Result<StatsStream> {
        Ok(match self {
            Self::View(v) => StatsStream::Local(v.subscribe_stats()?),
            Self::Command(c) => StatsStream::Local(c.subscribe_stats()?),
            #[cfg(feature = "remote")]
            Self::Remote(r) => StatsStream::Remote(Box::new(r.subscribe_stats()?)),
        })
    }

    /// Send a stop event.
    ///
    /// # Errors
    /// The transport's.
    pub fn send_stop(&self, stop: StopEvent, timeout: Duration) -> anyhow::Result<()> {
        let _ = timeout;
        match self {
            Self::View(v) => v.send_stop(stop).map(|_| ())?,
            Self::Command(c) => c.viewer().send_stop(stop).map(|_| ())?,
            #[cfg(feature = "remote")]
            Self::Remote(r) => r.send_stop(stop, timeout)?,
        }
        Ok(())
    }

    /// Send one command and wait up to `timeout` for the daemon's reply.
    ///
    /// # Errors
    /// No reply (the transport's error); a viewer (a bug of the caller).
    pub fn command(
        &self,
        joint: u16,
        command: JointCommand,
        timeout: Duration,
    ) -> anyhow::Result<CommandReply> {
        Ok(match self {
            Self::View(_) => anyhow::bail!("internal: a viewer session cannot send commands"),
            Self::Command(c) => c.command(&CommandRequest::new(joint, command), timeout)?,
            #[cfg(feature = "remote")]
            Self::Remote(r) => r.command(joint, command, timeout)?,
        })
    }

    /// The id the daemon knows this client by (a stream holder's), if it commands.
    pub fn client_id(&self) -> Option<u64> {
        match self {
            Self::View(_) => None,
            Self::Command(c) => Some(c.id()),
            #[cfg(feature = "remote")]
            Self::Remote(r) => Some(r.id()),
        }
    }

    /// A setpoint publisher naming this client.
    ///
    /// # Errors
    /// The transport's; a viewer.
    pub fn setpoint_publisher(&self) -> anyhow::Result<Setpoints> {
        Ok(match self {
            Self::View(_) => anyhow::bail!("internal: a viewer session cannot stream"),
            Self::Command(c) => Setpoints::Local(c.setpoint_publisher()?),
            #[cfg(feature = "remote")]
            Self::Remote(r) => Setpoints::Remote(r.setpoint_publisher()?),
        })
    }
}

/// A state stream.
#[derive(Debug)]
pub enum States {
    /// iceoryx2.
    Local(Subscription<StateSample>),
    /// Zenoh, through the bridge.
    #[cfg(feature = "remote")]
    Remote(Box<rtd_bridge::RemoteStream<rtd_bridge::wire::TetherState>>),
}

impl States {
    /// The next queued state, if any.
    ///
    /// # Errors
    /// The transport's.
    pub fn try_recv(&self) -> anyhow::Result<Option<StateSample>> {
        Ok(match self {
            Self::Local(s) => s.try_recv()?,
            #[cfg(feature = "remote")]
            Self::Remote(s) => s.try_recv().map(|t| t.sample),
        })
    }

    /// Drain the queue; the newest state, if any.
    ///
    /// # Errors
    /// The transport's.
    pub fn latest(&self) -> anyhow::Result<Option<StateSample>> {
        Ok(match self {
            Self::Local(s) => s.latest()?,
            #[cfg(feature = "remote")]
            Self::Remote(s) => s.latest().map(|t| t.sample),
        })
    }

    /// The next state, waiting up to `timeout`.
    ///
    /// # Errors
    /// None within `timeout`; the transport's.
    pub fn recv_timeout(&self, timeout: Duration) -> anyhow::Result<StateSample> {
        match self {
            Self::Local(s) => Ok(s.recv_timeout(timeout)?),
            #[cfg(feature = "remote")]
            Self::Remote(s) => s
                .recv_timeout(timeout)
                .map(|t| t.sample)
                .ok_or_else(|| no_state(timeout)),
        }
    }
}

/// A statistics stream.
#[derive(Debug)]
pub enum StatsStream {
    /// iceoryx2.
    Local(Subscription<DaemonStats>),
    /// Zenoh, through the bridge.
    #[cfg(feature = "remote")]
    Remote(Box<rtd_bridge::RemoteStream<DaemonStats>>),
}

impl StatsStream {
    /// Drain the queue; the newest, if any.
    ///
    /// # Errors
    /// The transport's.
    pub fn latest(&self) -> anyhow::Result<Option<DaemonStats>> {
        Ok(match self {
            Self::Local(s) => s.latest()?,
            #[cfg(feature = "remote")]
            Self::Remote(s) => s.latest(),
        })
    }

    /// The next, waiting up to `timeout`.
    ///
    /// # Errors
    /// None within `timeout`; the transport's.
    pub fn recv_timeout(&self, timeout: Duration) -> anyhow::Result<DaemonStats> {
        match self {
            Self::Local(s) => Ok(s.recv_timeout(timeout)?),
            #[cfg(feature = "remote")]
            Self::Remote(s) => s
                .recv_timeout(timeout)
                .ok_or_else(|| anyhow::anyhow!("no statistics within {timeout:?}")),
        }
    }
}

/// A setpoint publisher.
#[derive(Debug)]
pub enum Setpoints {
    /// iceoryx2.
    Local(SetpointPublisher),
    /// Zenoh, through the bridge.
    #[cfg(feature = "remote")]
    Remote(rtd_bridge::RemoteSetpointPublisher),
}

impl Setpoints {
    /// Publish one sample (the publisher stamps the client's id).
    ///
    /// # Errors
    /// The transport's.
    pub fn publish(&mut self, sample: &SetpointSample) -> anyhow::Result<()> {
        match self {
            Self::Local(p) => p.publish(sample)?,
            #[cfg(feature = "remote")]
            Self::Remote(p) => p.publish(sample)?,
        }
        Ok(())
    }
}
