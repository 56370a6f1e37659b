//! A small client of a running daemon, for tools and tests: commands, state stream, info, stats.
//!
//! Not RT: it allocates, sleeps and copies samples out of shared memory. Every call that waits takes a
//! timeout; a daemon that is not running is [`ClientError::NotRunning`] at once (its services do not
//! exist, or nothing serves them), never a hang.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::node::{Node, NodeCreationFailure};
use iceoryx2::port::ReceiveError;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::{NodeBuilder, NodeName, SignalHandlingMode};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use iceoryx2::service::port_factory::client::ClientCreateError;
use rtd_ipc_types::service::COMMAND;
use rtd_ipc_types::{CommandReply, CommandRequest, DaemonInfo, DaemonStats, StateSample};

use super::config::{InstanceNameError, IpcConfig};
use super::services::{self, Svc, TopicPayload};

/// Node name of clients (labels only; need not be unique).
const CLIENT_NODE_NAME: &str = "rtd-client";
/// Sleep between polls while waiting for a reply or a sample.
const POLL: Duration = Duration::from_micros(100);

/// Why a client call failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// The instance name cannot form an iceoryx2 prefix.
    #[error(transparent)]
    Instance(#[from] InstanceNameError),
    /// No daemon serves this instance.
    #[error(
        "no rtd daemon is running on instance '{instance}' (start one with `rtd --sim`, and use the same \
         --instance / RTD_INSTANCE on both sides)"
    )]
    NotRunning {
        /// The instance asked for.
        instance: String,
    },
    /// The daemon uses other message types (another schema version).
    #[error("the daemon on instance '{instance}' speaks another rtd schema ({service}: {detail})")]
    Incompatible {
        /// The instance.
        instance: String,
        /// The service.
        service: &'static str,
        /// The iceoryx2 error, e.g. `IncompatibleTypes`.
        detail: &'static str,
    },
    /// Waited `waited` without an answer or a sample.
    #[error("no answer within {waited:?}")]
    Timeout {
        /// The timeout that expired.
        waited: Duration,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node: {0:?}")]
    Node(NodeCreationFailure),
    /// A service exists but could not be opened.
    #[error("cannot open service {service}: {detail}")]
    Open {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        detail: &'static str,
    },
    /// The command client port could not be created (too many clients?).
    #[error("cannot create the command client: {0:?}")]
    CreateClient(ClientCreateError),
    /// A subscriber could not be created (too many subscribers?).
    #[error("cannot subscribe to {service}: {source:?}")]
    Subscribe {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        source: SubscriberCreateError,
    },
    /// Sending a request failed (e.g. too many requests in flight).
    #[error("cannot send the request: {0:?}")]
    Send(RequestSendError),
    /// Receiving a reply or sample failed.
    #[error("cannot receive: {0:?}")]
    Receive(ReceiveError),
}

/// A connection to one daemon instance.
pub struct Client {
    instance: String,
    node: Node<Svc>,
    commands: iceoryx2::port::client::Client<Svc, CommandRequest, (), CommandReply, ()>,
}

impl core::fmt::Debug for Client {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Client")
            .field("instance", &self.instance)
            .finish_non_exhaustive()
    }
}

fn pubsub_detail(e: PublishSubscribeOpenError) -> &'static str {
    match e {
        PublishSubscribeOpenError::IncompatibleTypes => "IncompatibleTypes",
        PublishSubscribeOpenError::VersionMismatch => "VersionMismatch (another iceoryx2 version)",
        PublishSubscribeOpenError::InsufficientPermissions => "InsufficientPermissions",
        PublishSubscribeOpenError::ServiceInCorruptedState => "ServiceInCorruptedState",
        PublishSubscribeOpenError::ExceedsMaxNumberOfNodes => "ExceedsMaxNumberOfNodes",
        _ => "incompatible or unavailable service",
    }
}

impl Client {
    /// Connect to the daemon of `config`'s instance (opens the command service).
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] if no daemon serves the instance; others for iceoryx2 failures.
    pub fn connect(config: &IpcConfig) -> Result<Self, ClientError> {
        let ice = config.iceoryx_config()?;
        let instance = config.instance().to_owned();
        let node_name = NodeName::new(CLIENT_NODE_NAME)
            .map_err(|_| ClientError::Node(NodeCreationFailure::InternalError))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&ice)
            // A tool keeps its own Ctrl-C behaviour; iceoryx2's handler would swallow it.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(ClientError::Node)?;
        let name = services::name(COMMAND).map_err(|_| ClientError::Open {
            service: COMMAND,
            detail: "bad name",
        })?;
        let service = services::command_builder(&node, &name)
            .open()
            .map_err(|e| match e {
                RequestResponseOpenError::DoesNotExist => ClientError::NotRunning {
                    instance: instance.clone(),
                },
                RequestResponseOpenError::IncompatibleRequestOrResponseType => ClientError::Incompatible {
                    instance: instance.clone(),
                    service: COMMAND,
                    detail: "IncompatibleTypes",
                },
                _ => ClientError::Open {
                    service: COMMAND,
                    detail: "open failed",
                },
            })?;
        if iceoryx2::service::port_factory::PortFactory::dynamic_config(&service).number_of_servers() == 0 {
            return Err(ClientError::NotRunning { instance });
        }
        let commands = service
            .client_builder()
            .create()
            .map_err(ClientError::CreateClient)?;
        Ok(Self {
            instance,
            node,
            commands,
        })
    }

    /// The instance this client talks to.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Send one command and wait up to `timeout` for the daemon's reply (accepted or a typed
    /// rejection: look at `CommandReply::outcome`).
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] if the daemon went away; [`ClientError::Timeout`]; send/receive failures.
    pub fn command(&self, request: &CommandRequest, timeout: Duration) -> Result<CommandReply, ClientError> {
        let deadline = Instant::now() + timeout;
        let pending = self.commands.send_copy(*request).map_err(ClientError::Send)?;
        loop {
            if let Some(response) = pending.receive().map_err(ClientError::Receive)? {
                return Ok(*response);
            }
            if pending.number_of_server_connections() == 0 {
                return Err(ClientError::NotRunning {
                    instance: self.instance.clone(),
                });
            }
            if Instant::now() >= deadline {
                return Err(ClientError::Timeout { waited: timeout });
            }
            std::thread::sleep(POLL);
        }
    }

    fn subscribe<T: TopicPayload>(&self) -> Result<Subscription<T>, ClientError> {
        let service = T::SERVICE;
        let name = services::name(service).map_err(|_| ClientError::Open {
            service,
            detail: "bad name",
        })?;
        let topic = services::topic_builder::<T>(&self.node, &name)
            .open()
            .map_err(|e| match e {
                PublishSubscribeOpenError::DoesNotExist => ClientError::NotRunning {
                    instance: self.instance.clone(),
                },
                PublishSubscribeOpenError::IncompatibleTypes => ClientError::Incompatible {
                    instance: self.instance.clone(),
                    service,
                    detail: "IncompatibleTypes",
                },
                e => ClientError::Open {
                    service,
                    detail: pubsub_detail(e),
                },
            })?;
        let subscriber = topic
            .subscriber_builder()
            .buffer_size(T::BUFFER)
            .history_request(T::HISTORY)
            .create()
            .map_err(|source| ClientError::Subscribe { service, source })?;
        Ok(Subscription { subscriber })
    }

    /// Subscribe to the per-cycle state. The latest sample (history 1) is delivered first.
    ///
    /// # Errors
    /// [`ClientError::NotRunning`], or iceoryx2 failures.
    pub fn subscribe_state(&self) -> Result<Subscription<StateSample>, ClientError> {
        self.subscribe()
    }

    /// Subscribe to the statistics snapshots (latest first).
    ///
    /// # Errors
    /// As [`Client::subscribe_state`].
    pub fn subscribe_stats(&self) -> Result<Subscription<DaemonStats>, ClientError> {
        self.subscribe()
    }

    /// The daemon's info (joint names, limits, period), waiting up to `timeout` for it.
    ///
    /// # Errors
    /// As [`Client::subscribe_state`], and [`ClientError::Timeout`].
    pub fn info(&self, timeout: Duration) -> Result<DaemonInfo, ClientError> {
        self.subscribe::<DaemonInfo>()?.recv_timeout(timeout)
    }
}

/// A subscription to one rtd topic. Samples are copied out of shared memory.
pub struct Subscription<T: TopicPayload> {
    subscriber: Subscriber<Svc, T, ()>,
}

impl<T: TopicPayload> core::fmt::Debug for Subscription<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscription")
            .field("service", &T::SERVICE)
            .finish_non_exhaustive()
    }
}

impl<T: TopicPayload> Subscription<T> {
    /// The next queued sample, oldest first, if any.
    ///
    /// # Errors
    /// [`ClientError::Receive`].
    pub fn try_recv(&self) -> Result<Option<T>, ClientError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ClientError::Receive)?
            .map(|s| *s))
    }

    /// Drain the queue and return only the newest sample, if any.
    ///
    /// # Errors
    /// [`ClientError::Receive`].
    pub fn latest(&self) -> Result<Option<T>, ClientError> {
        let mut last = None;
        while let Some(s) = self.try_recv()? {
            last = Some(s);
        }
        Ok(last)
    }

    /// The next sample, waiting up to `timeout`.
    ///
    /// # Errors
    /// [`ClientError::Timeout`], [`ClientError::Receive`].
    pub fn recv_timeout(&self, timeout: Duration) -> Result<T, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_recv()? {
                return Ok(s);
            }
            if Instant::now() >= deadline {
                return Err(ClientError::Timeout { waited: timeout });
            }
            std::thread::sleep(POLL);
        }
    }
}
