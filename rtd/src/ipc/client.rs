//! A small client of a running daemon, for tools and tests: finding it, commands, state stream, info,
//! stats.
//!
//! Not RT: it allocates, sleeps and copies samples out of shared memory. Every call that waits takes a
//! timeout; a daemon that is not running is [`ClientError::NotRunning`] at once (its services do not
//! exist, or nothing serves them), never a hang.
//!
//! # Finding the daemon
//! [`Client::connect`] tries the roots of [`IpcConfig::client_roots`] in order — the explicit root
//! (`IpcConfig::with_root`, else `RTD_IPC_ROOT`) alone if there is one; else the user's own root
//! (`$XDG_RUNTIME_DIR/rtd`, else `/tmp/rtd-<uid>`), then the system service's `/run/rtd` — and takes the
//! first where the instance's command service exists **and a daemon serves it**. It creates nothing in
//! a root without a daemon (a missing directory is skipped, not made), and it skips a user root that
//! another user owns or others may write ([`IpcRoot::check`]: a planted `/tmp/rtd-<uid>` could serve
//! a fake daemon). When none has a daemon, the error lists every root and what was found there
//! ([`Looked`]). Before it creates its node it checks the instance's node counter (`ipc::counter`) and
//! refuses one that would make iceoryx2 wait; the node creation itself is bounded by
//! [`IpcConfig::node_timeout`], so `connect` returns within it.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::node::{Node, NodeCreationFailure};
use iceoryx2::port::ReceiveError;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::MessagingPattern;
use iceoryx2::service::Service;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use iceoryx2::service::port_factory::client::ClientCreateError;
use rtd_ipc_types::service::{COMMAND, INFO, STATE, STATS};
use rtd_ipc_types::{CommandReply, CommandRequest, DaemonInfo, DaemonStats, StateSample};

use super::config::{self, InstanceNameError, IpcConfig};
use super::counter::{self, CounterError};
use super::found::details_found;
pub use super::found::{Found, Looked, LookedIn};
use super::root::{IpcRoot, RootError, RootKind};
use super::services::{self, NodeWait, Svc, TopicPayload};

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
    /// An explicit root (`RTD_IPC_ROOT`, `IpcConfig::with_root`) cannot be used.
    #[error(transparent)]
    Root(#[from] RootError),
    /// No daemon serves this instance in any root the client looked in.
    #[error(
        "no rtd daemon is running on instance '{instance}' (looked in {looked}). Start one with `rtd --sim`, \
         use the same --instance / RTD_INSTANCE on both sides, and RTD_IPC_ROOT if the daemon was given one"
    )]
    NotRunning {
        /// The instance asked for.
        instance: String,
        /// Every root tried, in order, and what was found there.
        looked: LookedIn,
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
    /// The instance's node counter would make node creation wait or fail (see `ipc::counter`).
    #[error(transparent)]
    Counter(#[from] CounterError),
    /// iceoryx2 did not create the node within `IpcConfig::node_timeout`.
    #[error(
        "no iceoryx2 node within {waited:?}: iceoryx2 is waiting on the node counter {} ({facts}); \
         restart the daemon (it checks the counter and makes a new one)",
        counter.display()
    )]
    NodeTimeout {
        /// The bound.
        waited: Duration,
        /// The counter file.
        counter: std::path::PathBuf,
        /// Its owner, mode and size when the bound expired.
        facts: String,
    },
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
    root: IpcRoot,
    node: Node<Svc>,
    commands: iceoryx2::port::client::Client<Svc, CommandRequest, (), CommandReply, ()>,
}

impl core::fmt::Debug for Client {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Client")
            .field("instance", &self.instance)
            .field("root", &self.root)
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

/// True if this process owns `root` or is root (and so may write below it).
fn owned_by_us(root: &IpcRoot) -> bool {
    use std::os::unix::fs::MetadataExt;
    let uid = super::root::euid();
    uid == 0 || std::fs::metadata(&root.path).is_ok_and(|m| m.uid() == uid)
}

/// The outcome of probing one root.
enum Probe {
    /// A daemon is there: the connection.
    Connected(Client),
    /// Nothing usable there (look on).
    Absent(Found),
}

impl Client {
    /// Connect to the daemon of `config`'s instance: find it (see the module doc) and open its command
    /// service.
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] (listing where it looked) if no root has a daemon of the instance;
    /// [`ClientError::Root`] if the explicit root is unusable; [`ClientError::Incompatible`] if a daemon
    /// of another schema serves the instance; others for iceoryx2 failures.
    pub fn connect(config: &IpcConfig) -> Result<Self, ClientError> {
        let roots = config.client_roots();
        // A root the user named must be usable; an error in it is theirs to fix, not "not running".
        if let Some(root) = roots
            .first()
            .filter(|r| matches!(r.kind, RootKind::Explicit | RootKind::Env))
        {
            root.validate()?;
        }
        let mut looked = Vec::with_capacity(roots.len());
        for root in roots {
            match Self::probe(config, &root)? {
                Probe::Connected(client) => return Ok(client),
                Probe::Absent(found) => looked.push(Looked { root, found }),
            }
        }
        Err(ClientError::NotRunning {
            instance: config.instance().to_owned(),
            looked: LookedIn(looked),
        })
    }

    /// Look for the daemon in one root. Creates a node there only if the instance's command service
    /// exists, so probing an empty root leaves nothing behind.
    fn probe(config: &IpcConfig, root: &IpcRoot) -> Result<Probe, ClientError> {
        match root.check() {
            Ok(()) => {}
            Err(RootError::Io { error, .. }) => {
                return Ok(Probe::Absent(match error {
                    std::io::ErrorKind::NotFound => Found::NoDirectory,
                    std::io::ErrorKind::PermissionDenied => Found::PermissionDenied,
                    _ => Found::Failed("stat"),
                }));
            }
            Err(RootError::Owner { owner, .. }) => return Ok(Probe::Absent(Found::Foreign { owner })),
            Err(RootError::Mode { mode, .. }) => return Ok(Probe::Absent(Found::Insecure { mode })),
            Err(_) => return Ok(Probe::Absent(Found::Unusable)),
        }
        let resolved = match root.resolve() {
            Ok(r) => r,
            Err(e) => {
                return Ok(Probe::Absent(match e.kind() {
                    std::io::ErrorKind::NotFound => Found::NoDirectory,
                    std::io::ErrorKind::PermissionDenied => Found::PermissionDenied,
                    _ => Found::Failed("realpath"),
                }));
            }
        };
        let ice = match config.iceoryx_config_at(&resolved) {
            Ok(ice) => ice,
            Err(_) => return Ok(Probe::Absent(Found::Unusable)),
        };
        let name = services::name(COMMAND).map_err(|_| ClientError::Open {
            service: COMMAND,
            detail: "bad name",
        })?;
        match Svc::does_exist(&name, &ice, MessagingPattern::RequestResponse) {
            Ok(true) => {}
            Ok(false) => return Ok(Probe::Absent(Found::NoService)),
            Err(e) => return Ok(Probe::Absent(details_found(e))),
        }
        let instance = config.instance().to_owned();
        // The counter is checked before iceoryx2 opens it: a bad one would make it wait forever.
        let counter = match counter::check_client(&resolved.path, &instance, &config.prefix_at(&resolved)) {
            Ok(counter) => counter,
            Err(CounterError::Io { error, .. }) if error.kind() == std::io::ErrorKind::PermissionDenied => {
                return Ok(Probe::Absent(Found::PermissionDenied));
            }
            Err(e) => return Err(e.into()),
        };
        let mut ice = ice;
        config::use_counter(&mut ice, &counter)?;
        // A tool keeps its own Ctrl-C behaviour (iceoryx2's handler is off).
        let node = match services::create_node_within(CLIENT_NODE_NAME, &ice, config.node_timeout) {
            Ok(node) => node,
            Err(NodeWait::Failed(NodeCreationFailure::InsufficientPermissions)) => {
                return Ok(Probe::Absent(Found::PermissionDenied));
            }
            // iceoryx2 0.10 reports a node directory it may not write (0750, another owner: e.g. a
            // group member next to the system service) as a bare InternalError.
            Err(NodeWait::Failed(NodeCreationFailure::InternalError)) if !owned_by_us(&resolved) => {
                return Ok(Probe::Absent(Found::PermissionDenied));
            }
            Err(NodeWait::Failed(e)) => return Err(ClientError::Node(e)),
            Err(NodeWait::TimedOut) => {
                return Err(ClientError::NodeTimeout {
                    waited: config.node_timeout,
                    facts: counter::describe(&counter.path),
                    counter: counter.path,
                });
            }
            Err(NodeWait::Spawn(_)) => return Err(ClientError::Node(NodeCreationFailure::InternalError)),
        };
        let service = match services::command_builder(&node, &name).open() {
            Ok(service) => service,
            Err(RequestResponseOpenError::DoesNotExist) => return Ok(Probe::Absent(Found::NotServed)),
            Err(RequestResponseOpenError::InsufficientPermissions) => {
                return Ok(Probe::Absent(Found::PermissionDenied));
            }
            Err(RequestResponseOpenError::IncompatibleRequestOrResponseType) => {
                return Err(ClientError::Incompatible {
                    instance,
                    service: COMMAND,
                    detail: "IncompatibleTypes",
                });
            }
            Err(_) => {
                return Err(ClientError::Open {
                    service: COMMAND,
                    detail: "open failed",
                });
            }
        };
        if iceoryx2::service::port_factory::PortFactory::dynamic_config(&service).number_of_servers() == 0 {
            return Ok(Probe::Absent(Found::NotServed));
        }
        // The daemon creates the command server before its topics (info last): until they all exist a
        // subscription right after connecting would find nothing.
        for topic in [STATE, STATS, INFO] {
            let topic_name = services::name(topic).map_err(|_| ClientError::Open {
                service: topic,
                detail: "bad name",
            })?;
            match Svc::does_exist(&topic_name, &ice, MessagingPattern::PublishSubscribe) {
                Ok(true) => {}
                Ok(false) => return Ok(Probe::Absent(Found::Starting)),
                Err(e) => return Ok(Probe::Absent(details_found(e))),
            }
        }
        let commands = service
            .client_builder()
            .create()
            .map_err(ClientError::CreateClient)?;
        Ok(Probe::Connected(Self {
            instance,
            root: resolved,
            node,
            commands,
        }))
    }

    /// The error for a daemon that was reached and has gone away.
    fn stopped(&self) -> ClientError {
        ClientError::NotRunning {
            instance: self.instance.clone(),
            looked: LookedIn(vec![Looked {
                root: self.root.clone(),
                found: Found::Stopped,
            }]),
        }
    }

    /// The root the daemon was found in (resolved: symbolic links followed).
    pub fn root(&self) -> &IpcRoot {
        &self.root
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
                return Err(self.stopped());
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
                PublishSubscribeOpenError::DoesNotExist => self.stopped(),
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

#[cfg(test)]
mod tests {
    use rtd_ipc_types::DaemonInfo;

    use super::*;
    use crate::ipc::{RingCapacities, rings, start};

    fn scratch(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("rtd-client-test-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn an_explicit_root_is_searched_alone_and_named_in_the_error() {
        let dir = scratch("explicit");
        let config = IpcConfig::new("explicit").unwrap().with_root(&dir);
        // Nothing there yet: the directory is reported missing and is not created by the client.
        let err = Client::connect(&config).unwrap_err();
        let ClientError::NotRunning { looked, .. } = &err else {
            panic!("{err:?}")
        };
        assert_eq!(
            looked.0,
            vec![Looked {
                root: IpcRoot::new(&dir, RootKind::Explicit),
                found: Found::NoDirectory
            }]
        );
        assert!(err.to_string().contains(&format!(
            "{} (set by the program): no such directory",
            dir.display()
        )));
        assert!(!dir.exists());

        // A daemon there is found, at the resolved root.
        let (_rt, ipc_rings) = rings(&RingCapacities::default()).unwrap();
        let mut info = DaemonInfo::EMPTY;
        info.pid = 4242;
        let handle = start(&config, &info, ipc_rings).unwrap();
        let client = Client::connect(&config).unwrap();
        assert_eq!(client.root().path, std::fs::canonicalize(&dir).unwrap());
        assert_eq!(client.info(Duration::from_secs(2)).unwrap().pid, 4242);
        // Another instance in the same root is another daemon: not found.
        let other = IpcConfig::new("explicit-other").unwrap().with_root(&dir);
        let err = Client::connect(&other).unwrap_err();
        assert!(
            matches!(&err, ClientError::NotRunning { looked, .. } if looked.0[0].found == Found::NoService),
            "{err:?}"
        );
        drop(client);
        handle.shutdown().unwrap();
        // A clean shutdown removes the services: the root is there, the daemon is not.
        let err = Client::connect(&config).unwrap_err();
        assert!(
            matches!(&err, ClientError::NotRunning { looked, .. } if looked.0[0].found == Found::NoService),
            "{err:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unusable_explicit_root_is_the_users_error_not_not_running() {
        let config = IpcConfig::new("a").unwrap().with_root("relative/root");
        assert!(matches!(
            Client::connect(&config),
            Err(ClientError::Root(RootError::Relative { .. }))
        ));
    }
}
