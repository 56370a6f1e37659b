//! The daemon's side of iceoryx2 at startup, and the ports of its statistics thread.
//!
//! [`DaemonSetup::prepare`] (main thread, may allocate): validate the instance, prepare the root and the node
//! counter ([`crate::counter`]), remove stale resources of dead nodes of this instance (a crashed daemon). The
//! result is `Send`; each thread that owns ports makes its own node from it, because `ipc::Service` ports are
//! `!Send` and are born in the thread that uses them:
//! - [`SidePorts`] (the daemon's statistics thread): the `rtd/stats` and `rtd/info` publishers;
//! - [`crate::RtPorts`] (the RT thread): state, commands, setpoints, stops.
//!
//! What it does not do: publish the state or serve commands (that is [`crate::RtPorts`], on the RT thread), or
//! decide anything about joints.

use iceoryx2::node::{Node, NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{CallbackProgression, NodeState};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::builder::request_response::RequestResponseOpenOrCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use rtd_ipc_types::service::{DAEMON_NODE_NAME, qos};
use rtd_ipc_types::{DaemonInfo, DaemonStats};

use crate::config::{DaemonSetupError, InstanceNameError, IpcConfig};
use crate::counter::{self, CounterError, NodeCounter};
use crate::root::IpcRoot;
use crate::services::{self, NodeWait, Svc, TopicPayload};

/// Why the daemon's IPC could not start. Each variant names the service it was about.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// The instance name cannot form an iceoryx2 prefix.
    #[error(transparent)]
    Instance(#[from] InstanceNameError),
    /// Listing nodes for the dead-node cleanup failed.
    #[error("cannot list iceoryx2 nodes for stale-resource cleanup: {0:?}")]
    NodeList(NodeListFailure),
    /// The instance's iceoryx2 root directory cannot be used (see [`IpcRoot`]).
    #[error(transparent)]
    Root(#[from] crate::root::RootError),
    /// The instance's node counter cannot be made safe (see [`crate::counter`]).
    #[error(transparent)]
    Counter(#[from] CounterError),
    /// iceoryx2 did not create the node within `IpcConfig::node_timeout`.
    #[error(
        "the iceoryx2 node was not created within {waited:?}: iceoryx2 waits on its node counter {} ({facts}). \
         Stop every process of this instance and start the daemon again: it checks the counter and makes a new one",
        counter.display()
    )]
    NodeTimeout {
        /// The bound.
        waited: core::time::Duration,
        /// The counter file.
        counter: std::path::PathBuf,
        /// Its owner, mode and size when the bound expired.
        facts: String,
    },
    /// The iceoryx2 node could not be created (permissions of the root directory or /dev/shm).
    #[error(
        "cannot create the iceoryx2 node: {0:?} (check permissions of the instance's root directory and /dev/shm)"
    )]
    Node(NodeCreationFailure),
    /// A constant service name was rejected by iceoryx2.
    #[error("invalid service name {service}: {source:?}")]
    ServiceName {
        /// The name.
        service: &'static str,
        /// The iceoryx2 error.
        source: ServiceNameError,
    },
    /// A pub/sub service could not be opened or created (e.g. left with other QoS by another build).
    #[error("cannot open or create service {service}: {source:?}")]
    Topic {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The command service could not be opened or created.
    #[error("cannot open or create service {service}: {source:?}")]
    CommandService {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        source: RequestResponseOpenOrCreateError,
    },
    /// The stop event service could not be opened or created.
    #[error("cannot open or create service {service}: {source:?}")]
    EventService {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        source: EventOpenOrCreateError,
    },
    /// Another live daemon already publishes or serves on this instance.
    #[error("another rtd daemon is already running on instance '{instance}' ({service} is taken)")]
    AlreadyRunning {
        /// The instance.
        instance: String,
        /// The service whose single publisher/server/listener slot is taken.
        service: &'static str,
    },
    /// A publisher could not be created.
    #[error("cannot create the publisher of {service}: {source:?}")]
    Publisher {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        source: PublisherCreateError,
    },
    /// The command server could not be created.
    #[error("cannot create the command server: {0:?}")]
    Server(ServerCreateError),
    /// A subscriber or listener port could not be created.
    #[error("cannot create the {service} port: {detail}")]
    Port {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        detail: String,
    },
    /// The DaemonInfo could not be published.
    #[error("cannot publish the daemon info")]
    PublishInfo,
    /// The OS refused to spawn a thread.
    #[error("cannot spawn a thread: {0}")]
    Spawn(#[source] std::io::Error),
}

/// The daemon's prepared iceoryx2 configuration: root, node counter, stale nodes removed. `Send`: each
/// port-owning thread makes its node from it ([`DaemonSetup::node`]).
#[derive(Clone, Debug)]
pub struct DaemonSetup {
    config: IpcConfig,
    ice: iceoryx2::config::Config,
    root: IpcRoot,
    counter: NodeCounter,
    stale_nodes_removed: u64,
}

impl DaemonSetup {
    /// Prepare root and counter of `config`'s instance and remove the resources of its dead nodes.
    ///
    /// # Errors
    /// [`IpcError::Root`], [`IpcError::Counter`], [`IpcError::NodeList`].
    pub fn prepare(config: &IpcConfig) -> Result<Self, IpcError> {
        let (ice, root, counter) = config.daemon_iceoryx_config().map_err(|e| match e {
            DaemonSetupError::Root(e) => IpcError::Root(e),
            DaemonSetupError::Counter(e) => IpcError::Counter(e),
        })?;
        let stale_nodes_removed = remove_stale_nodes(&ice)?;
        Ok(Self {
            config: config.clone(),
            ice,
            root,
            counter,
            stale_nodes_removed,
        })
    }

    /// The instance's settings.
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }

    /// The resolved root.
    pub fn root(&self) -> &IpcRoot {
        &self.root
    }

    /// The node counter's file.
    pub fn counter_path(&self) -> &std::path::Path {
        &self.counter.path
    }

    /// Dead nodes of this instance whose resources were removed.
    pub fn stale_nodes_removed(&self) -> u64 {
        self.stale_nodes_removed
    }

    /// A daemon node of the instance, bounded by `IpcConfig::node_timeout` (iceoryx2's signal handling off:
    /// the daemon's shell owns SIGINT/SIGTERM).
    pub(crate) fn node(&self) -> Result<Node<Svc>, IpcError> {
        services::create_node_within(DAEMON_NODE_NAME, &self.ice, self.config.node_timeout).map_err(|e| {
            match e {
                NodeWait::Failed(e) => IpcError::Node(e),
                NodeWait::TimedOut => IpcError::NodeTimeout {
                    waited: self.config.node_timeout,
                    counter: self.counter.path.clone(),
                    facts: counter::describe(&self.counter.path),
                },
                NodeWait::Spawn(e) => IpcError::Spawn(e),
            }
        })
    }
}

/// Remove resources of dead nodes (crashed daemons or clients) of this instance's iceoryx2 config.
fn remove_stale_nodes(ice: &iceoryx2::config::Config) -> Result<u64, IpcError> {
    let mut removed = 0u64;
    Node::<Svc>::list(ice, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(e) => {
                    tracing::warn!(error = ?e, "could not remove the resources of a dead iceoryx2 node")
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(IpcError::NodeList)?;
    Ok(removed)
}

/// The single-publisher port of daemon topic `T`; a second daemon on the instance gets
/// [`IpcError::AlreadyRunning`].
pub(crate) fn publisher<T: TopicPayload>(
    node: &Node<Svc>,
    instance: &str,
) -> Result<Publisher<Svc, T, ()>, IpcError> {
    let service = T::SERVICE;
    let name = services::name(service).map_err(|source| IpcError::ServiceName { service, source })?;
    let topic = services::topic_builder::<T>(node, &name)
        .open_or_create()
        .map_err(|source| IpcError::Topic { service, source })?;
    topic
        .publisher_builder()
        .max_loaned_samples(qos::PUBLISHER_MAX_LOANED_SAMPLES)
        .create()
        .map_err(|source| match source {
            PublisherCreateError::ExceedsMaxSupportedPublishers => IpcError::AlreadyRunning {
                instance: instance.to_owned(),
                service,
            },
            source => IpcError::Publisher { service, source },
        })
}

/// Counters of [`SidePorts`], cumulative.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SideCounters {
    /// Stats snapshots published.
    pub stats_published: u64,
    /// Loan or send failures (the snapshot was lost).
    pub publish_errors: u64,
}

/// The statistics thread's ports: `rtd/stats` and `rtd/info` (published once, delivered to late joiners by
/// [`SidePorts::refresh`]). Not for the RT thread: a loan allocates.
pub struct SidePorts {
    _node: Node<Svc>,
    stats: Publisher<Svc, DaemonStats, ()>,
    info: Publisher<Svc, DaemonInfo, ()>,
    counters: SideCounters,
}

impl core::fmt::Debug for SidePorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SidePorts")
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl SidePorts {
    /// Creates the node and both publishers, and publishes `info`. Call it before [`crate::RtPorts::create`]:
    /// clients take the instance as served once the command server exists, and look for these topics then.
    ///
    /// # Errors
    /// [`IpcError::AlreadyRunning`] if a live daemon owns the instance; node and port failures.
    pub fn create(setup: &DaemonSetup, info: &DaemonInfo) -> Result<Self, IpcError> {
        let node = setup.node()?;
        let instance = setup.config.instance();
        let ports = Self {
            stats: publisher(&node, instance)?,
            info: publisher(&node, instance)?,
            _node: node,
            counters: SideCounters::default(),
        };
        ports.info.send_copy(*info).map_err(|_| IpcError::PublishInfo)?;
        Ok(ports)
    }

    /// Publishes one statistics snapshot (safe overflow: never waits).
    pub fn publish_stats(&mut self, stats: &DaemonStats) {
        match self.stats.loan_uninit().map(|s| s.write_payload(*stats).send()) {
            Ok(Ok(_)) => self.counters.stats_published += 1,
            Ok(Err(_)) | Err(_) => self.counters.publish_errors += 1,
        }
    }

    /// Delivers the history-1 samples (info, the latest stats) to subscribers that joined since.
    pub fn refresh(&self) {
        for r in [self.stats.update_connections(), self.info.update_connections()] {
            if let Err(e) = r {
                tracing::debug!(error = ?e, "update_connections failed");
            }
        }
    }

    /// What was published.
    pub fn counters(&self) -> SideCounters {
        self.counters
    }
}
