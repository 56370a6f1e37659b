//! A read-only connection to a running daemon: finding it, the state stream, stats, info, and the stop event.
//! A viewer opens **no command port** (`jog watch`, `jog status`, `rtd-log record`, subscribers), so any
//! number of them leaves the daemon's command slots to the clients that command ([`crate::Client`]).
//!
//! Not RT: it allocates, sleeps and copies samples out of shared memory. Every call that waits takes a
//! timeout; a daemon that is not running is [`ClientError::NotRunning`] at once (its services do not
//! exist, or nothing serves them), never a hang.
//!
//! # Finding the daemon
//! [`Viewer::connect`] tries the roots of [`IpcConfig::client_roots`] in order — the explicit root
//! (`IpcConfig::with_root`, else `RTD_IPC_ROOT`) alone if there is one; else the user's own root
//! (`$XDG_RUNTIME_DIR/rtd`, else `/tmp/rtd-<uid>`), then the system service's `/run/rtd` — and takes the
//! first where the instance's command service exists **and a daemon serves it**. It creates nothing in
//! a root without a daemon (a missing directory is skipped, not made), and it skips a user root that
//! another user owns or others may write ([`IpcRoot::check`]: a planted `/tmp/rtd-<uid>` could serve
//! a fake daemon). When none has a daemon, the error lists every root and what was found there
//! ([`Looked`]). Before it creates its node it checks the instance's node counter (`rtd_ipc::counter`) and
//! refuses one that would make iceoryx2 wait; the node creation itself is bounded by
//! [`IpcConfig::node_timeout`], so `connect` returns within it.

use core::time::Duration;

use iceoryx2::node::{Node, NodeCreationFailure};
use iceoryx2::prelude::MessagingPattern;
use iceoryx2::service::Service;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use rtd_ipc_types::service::{COMMAND, INFO, STATE, STATS};
use rtd_ipc_types::{CommandReply, CommandRequest, DaemonInfo, DaemonStats, StateSample};

use crate::config::{self, IpcConfig};
use crate::counter::{self, CounterError};
use crate::error::ClientError;
use crate::found::{Found, Looked, LookedIn, details_found};
use crate::root::{IpcRoot, RootError, RootKind};
use crate::services::{self, NodeWait, Svc, TopicPayload};
use crate::subscription::Subscription;

/// Node name of viewers and clients (labels only; need not be unique).
const CLIENT_NODE_NAME: &str = "rtd-client";

/// A read-only connection to one daemon instance (see the module doc).
pub struct Viewer {
    instance: String,
    root: IpcRoot,
    pub(crate) node: Node<Svc>,
    pub(crate) command: CommandService,
}

/// The opened command service (no port).
pub(crate) type CommandService =
    iceoryx2::service::port_factory::request_response::PortFactory<Svc, CommandRequest, (), CommandReply, ()>;

impl core::fmt::Debug for Viewer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Viewer")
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
    let uid = crate::root::euid();
    uid == 0 || std::fs::metadata(&root.path).is_ok_and(|m| m.uid() == uid)
}

/// The outcome of probing one root.
enum Probe {
    /// A daemon is there: the connection.
    Connected(Viewer),
    /// Nothing usable there (look on).
    Absent(Found),
}

impl Viewer {
    /// Connect to the daemon of `config`'s instance: find it (see the module doc). Opens the command service
    /// (to see that a daemon serves it) but no port of it.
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
        Ok(Probe::Connected(Self {
            instance,
            root: resolved,
            node,
            command: service,
        }))
    }

    /// The error for a daemon that was reached and has gone away.
    pub(crate) fn stopped(&self) -> ClientError {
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
    /// As [`Viewer::subscribe_state`].
    pub fn subscribe_stats(&self) -> Result<Subscription<DaemonStats>, ClientError> {
        self.subscribe()
    }

    /// The daemon's info (joint names, limits, period), waiting up to `timeout` for it.
    ///
    /// # Errors
    /// As [`Viewer::subscribe_state`], and [`ClientError::Timeout`].
    pub fn info(&self, timeout: Duration) -> Result<DaemonInfo, ClientError> {
        self.subscribe::<DaemonInfo>()?.recv_timeout(timeout)
    }
}

#[cfg(test)]
mod tests {
    use rtd_ipc_types::DaemonInfo;

    use super::*;
    use crate::{DaemonSetup, RtPorts, SidePorts};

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
        let err = Viewer::connect(&config).unwrap_err();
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
        let mut info = DaemonInfo::EMPTY;
        info.pid = 4242;
        let setup = DaemonSetup::prepare(&config).unwrap();
        let side = SidePorts::create(&setup, &info).unwrap();
        let rt = RtPorts::create(&setup).unwrap();
        let client = Viewer::connect(&config).unwrap();
        assert_eq!(client.root().path, std::fs::canonicalize(&dir).unwrap());
        // The daemon's stats thread refreshes its ports every few ms; here the test does, once the viewer
        // subscribed, so the history-1 info reaches it.
        let infos = client.subscribe::<DaemonInfo>().unwrap();
        side.refresh();
        assert_eq!(infos.recv_timeout(Duration::from_secs(2)).unwrap().pid, 4242);
        // Another instance in the same root is another daemon: not found.
        let other = IpcConfig::new("explicit-other").unwrap().with_root(&dir);
        let err = Viewer::connect(&other).unwrap_err();
        assert!(
            matches!(&err, ClientError::NotRunning { looked, .. } if looked.0[0].found == Found::NoService),
            "{err:?}"
        );
        drop(client);
        drop(rt);
        drop(side);
        // A clean shutdown removes the services: the root is there, the daemon is not.
        let err = Viewer::connect(&config).unwrap_err();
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
            Viewer::connect(&config),
            Err(ClientError::Root(RootError::Relative { .. }))
        ));
    }
}
