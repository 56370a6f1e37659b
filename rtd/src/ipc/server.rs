//! The daemon's IPC thread: owns the iceoryx2 node and ports, drains the rings, serves commands.
//!
//! Startup (in [`start`], may allocate): validate the instance, prepare the root and the node counter
//! (`ipc::counter`), remove stale resources of dead nodes of this instance (a crashed daemon), spawn the
//! thread, which creates node (bounded: `IpcConfig::node_timeout`), services and ports
//! (`ipc::Service` ports are `!Send`, so they are born in the thread that uses them) and reports back;
//! `start` returns only once the services exist, or with the error.
//!
//! Loop (every `poll_interval`): publish every queued `StateSample` and `DaemonStats` (safe overflow:
//! a slow subscriber loses its oldest samples, the publisher never waits); refresh connections so late
//! joiners get the history-1 sample (also of `DaemonInfo`, published once); take command requests into
//! the [`CommandForwarder`] and send the replies it hands back. On shutdown pending commands get
//! `ShuttingDown` (after a last drain of the rings and replies) and the node is dropped, which removes the services if no one else holds them.

use core::time::Duration;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::node::{Node, NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{CallbackProgression, NodeState};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::builder::request_response::RequestResponseOpenOrCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use rtd_ipc_types::service::{DAEMON_NODE_NAME, qos};
use rtd_ipc_types::{CommandReply, CommandRequest, DaemonInfo, MAX_JOINTS};
use rtd_time::{Clock, MonotonicClock};
use tracing::{debug, info, warn};

use super::config::{DaemonSetupError, InstanceNameError, IpcConfig};
use super::counter::{self, CounterError, NodeCounter};
use super::forward::{CommandForwarder, ForwarderCounters, Submitted};
use super::ring::IpcRings;
use super::root::IpcRoot;
use super::services::{self, NodeWait, Svc, TopicPayload};

type Responder = ActiveRequest<Svc, CommandRequest, (), CommandReply, ()>;

/// Why the IPC side could not start. Each variant names the service it was about.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// The instance name cannot form an iceoryx2 prefix.
    #[error(transparent)]
    Instance(#[from] InstanceNameError),
    /// Listing nodes for the dead-node cleanup failed.
    #[error("cannot list iceoryx2 nodes for stale-resource cleanup: {0:?}")]
    NodeList(NodeListFailure),
    /// The instance's iceoryx2 root directory cannot be used (see `ipc::IpcRoot`).
    #[error(transparent)]
    Root(#[from] super::root::RootError),
    /// The instance's node counter cannot be made safe (see `ipc::counter`).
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
    /// The services were not up within three times `IpcConfig::node_timeout` and a second.
    #[error(
        "the iceoryx2 services were not up within {waited:?} (node counter {}: {facts}); stop every process of \
         this instance and start again",
        counter.display()
    )]
    StartupTimeout {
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
    /// Another live daemon already publishes or serves on this instance.
    #[error("another rtd daemon is already running on instance '{instance}' ({service} is taken)")]
    AlreadyRunning {
        /// The instance.
        instance: String,
        /// The service whose single publisher/server slot is taken.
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
    /// The DaemonInfo could not be published.
    #[error("cannot publish the daemon info")]
    PublishInfo,
    /// The OS refused to spawn the IPC thread.
    #[error("cannot spawn the IPC thread: {0}")]
    Spawn(#[source] std::io::Error),
    /// The IPC thread ended without reporting (it panicked).
    #[error("the IPC thread ended unexpectedly")]
    ThreadExited,
}

/// What the IPC thread did, returned by [`IpcHandle::shutdown`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IpcReport {
    /// Dead nodes of this instance whose resources were removed at startup.
    pub stale_nodes_removed: u64,
    /// State samples published.
    pub state_published: u64,
    /// Stats snapshots published.
    pub stats_published: u64,
    /// Loan or send failures while publishing (the sample was lost).
    pub publish_errors: u64,
    /// Replies that could not be sent (client gone).
    pub reply_errors: u64,
    /// Command server receive failures.
    pub receive_errors: u64,
    /// Command forwarding counters.
    pub commands: ForwarderCounters,
}

/// The running IPC thread. Dropping it stops the thread too (without the report).
#[derive(Debug)]
pub struct IpcHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<IpcReport>>,
}

impl IpcHandle {
    /// True while the IPC thread runs.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stop the thread (pending commands get `ShuttingDown`), wait for it and return its report.
    ///
    /// # Errors
    /// [`IpcError::ThreadExited`] if the thread panicked.
    pub fn shutdown(mut self) -> Result<IpcReport, IpcError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| IpcError::ThreadExited),
            None => Err(IpcError::ThreadExited),
        }
    }
}

impl Drop for IpcHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Start the IPC thread for `config`'s instance: publish `info` once, then serve the rings.
/// Returns when the services exist (clients can connect) or with the reason they could not be made.
///
/// # Errors
/// Any [`IpcError`] of the startup; [`IpcError::AlreadyRunning`] if a live daemon owns the instance.
pub fn start(config: &IpcConfig, info: &DaemonInfo, rings: IpcRings) -> Result<IpcHandle, IpcError> {
    let (ice, root, counter) = config.daemon_iceoryx_config().map_err(|e| match e {
        DaemonSetupError::Root(e) => IpcError::Root(e),
        DaemonSetupError::Counter(e) => IpcError::Counter(e),
    })?;
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<Result<(), IpcError>>(1);
    let bound = config
        .node_timeout
        .saturating_mul(3)
        .saturating_add(Duration::from_secs(1));
    let (config, info, thread_stop) = (config.clone(), *info, Arc::clone(&stop));
    let counter_path = counter.path.clone();
    let thread = std::thread::Builder::new()
        .name("rtd-ipc".into())
        .spawn(move || {
            let mut ports = match Ports::create(&config, &info, &ice, &root, &counter) {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return IpcReport::default();
                }
            };
            let _ = ready_tx.send(Ok(()));
            ports.run(&config, &info, rings, &thread_stop)
        })
        .map_err(IpcError::Spawn)?;
    // Node creation is bounded on its own (`NodeTimeout`); this bounds the services after it too. A thread
    // still stuck in iceoryx2 is left behind and ends with the process.
    match ready_rx.recv_timeout(bound) {
        Ok(Ok(())) => Ok(IpcHandle {
            stop,
            thread: Some(thread),
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Err(IpcError::StartupTimeout {
            waited: bound,
            facts: counter::describe(&counter_path),
            counter: counter_path,
        }),
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
            let _ = thread.join();
            Err(IpcError::ThreadExited)
        }
    }
}

/// Remove resources of dead nodes (crashed daemons or clients) of this instance's iceoryx2 config.
fn remove_stale_nodes(ice: &iceoryx2::config::Config) -> Result<u64, IpcError> {
    let mut removed = 0u64;
    Node::<Svc>::list(ice, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(e) => warn!(error = ?e, "could not remove the resources of a dead iceoryx2 node"),
            }
        }
        CallbackProgression::Continue
    })
    .map_err(IpcError::NodeList)?;
    Ok(removed)
}

struct Ports {
    /// Owns the services; kept alive for as long as the ports.
    _node: Node<Svc>,
    state: Publisher<Svc, rtd_ipc_types::StateSample, ()>,
    stats: Publisher<Svc, rtd_ipc_types::DaemonStats, ()>,
    info: Publisher<Svc, DaemonInfo, ()>,
    server: iceoryx2::port::server::Server<Svc, CommandRequest, (), CommandReply, ()>,
    report: IpcReport,
}

fn publisher<T: TopicPayload>(node: &Node<Svc>, instance: &str) -> Result<Publisher<Svc, T, ()>, IpcError> {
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

impl Ports {
    fn create(
        config: &IpcConfig,
        info: &DaemonInfo,
        ice: &iceoryx2::config::Config,
        root: &IpcRoot,
        counter: &NodeCounter,
    ) -> Result<Self, IpcError> {
        let stale_nodes_removed = remove_stale_nodes(ice)?;
        // The daemon's shell owns SIGINT/SIGTERM (disable joints, then exit).
        let node =
            services::create_node_within(DAEMON_NODE_NAME, ice, config.node_timeout).map_err(
                |e| match e {
                    NodeWait::Failed(e) => IpcError::Node(e),
                    NodeWait::TimedOut => IpcError::NodeTimeout {
                        waited: config.node_timeout,
                        counter: counter.path.clone(),
                        facts: counter::describe(&counter.path),
                    },
                    NodeWait::Spawn(e) => IpcError::Spawn(e),
                },
            )?;
        let instance = config.instance();
        let service = rtd_ipc_types::service::COMMAND;
        let name = services::name(service).map_err(|source| IpcError::ServiceName { service, source })?;
        let command = services::command_builder(&node, &name)
            .open_or_create()
            .map_err(|source| IpcError::CommandService { service, source })?;
        let server = command.server_builder().create().map_err(|e| match e {
            ServerCreateError::ExceedsMaxSupportedServers => IpcError::AlreadyRunning {
                instance: instance.to_owned(),
                service,
            },
            e => IpcError::Server(e),
        })?;
        let ports = Self {
            state: publisher(&node, instance)?,
            stats: publisher(&node, instance)?,
            info: publisher(&node, instance)?,
            server,
            _node: node,
            report: IpcReport {
                stale_nodes_removed,
                ..IpcReport::default()
            },
        };
        ports.info.send_copy(*info).map_err(|_| IpcError::PublishInfo)?;
        info!(
            instance,
            stale_nodes_removed,
            joints = info.joint_count,
            "iceoryx2 services up (root {}, prefix {}, node counter {})",
            root.path.display(),
            config.prefix_at(root),
            counter.path.display()
        );
        Ok(ports)
    }

    fn run(
        &mut self,
        config: &IpcConfig,
        info: &DaemonInfo,
        rings: IpcRings,
        stop: &AtomicBool,
    ) -> IpcReport {
        let IpcRings {
            mut state_rx,
            mut stats_rx,
            command_tx,
            reply_rx,
        } = rings;
        let max_pending = qos::COMMAND_MAX_CLIENTS * qos::COMMAND_MAX_ACTIVE_REQUESTS_PER_CLIENT;
        let joint_count = info.joint_count.min(MAX_JOINTS as u16);
        let mut forwarder: CommandForwarder<Responder> = CommandForwarder::new(
            command_tx,
            reply_rx,
            joint_count,
            max_pending,
            config.command_timeout,
        );
        let clock = MonotonicClock;
        let mut report = self.report;
        while !stop.load(Ordering::Acquire) {
            drain_into(
                &mut state_rx,
                &self.state,
                &mut report.state_published,
                &mut report.publish_errors,
            );
            drain_into(
                &mut stats_rx,
                &self.stats,
                &mut report.stats_published,
                &mut report.publish_errors,
            );
            // Deliver the history-1 samples to subscribers that joined since the last send.
            for r in [
                self.state.update_connections(),
                self.stats.update_connections(),
                self.info.update_connections(),
            ] {
                if let Err(e) = r {
                    debug!(error = ?e, "update_connections failed");
                }
            }
            let now = clock.now();
            loop {
                match self.server.receive() {
                    Ok(Some(active)) => {
                        let request = *active.payload();
                        if let Submitted::Answered(active, reply) = forwarder.submit(now, &request, active) {
                            respond(active, reply, &mut report);
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        report.receive_errors += 1;
                        debug!(error = ?e, "command receive failed");
                        break;
                    }
                }
            }
            forwarder.poll(now, |active, reply| respond(active, reply, &mut report));
            std::thread::sleep(config.poll_interval);
        }
        // Publish what the RT thread queued before the stop, so a clean shutdown loses nothing.
        drain_into(
            &mut state_rx,
            &self.state,
            &mut report.state_published,
            &mut report.publish_errors,
        );
        drain_into(
            &mut stats_rx,
            &self.stats,
            &mut report.stats_published,
            &mut report.publish_errors,
        );
        forwarder.poll(clock.now(), |active, reply| respond(active, reply, &mut report));
        forwarder.shutdown(|active, reply| respond(active, reply, &mut report));
        report.commands = forwarder.counters();
        info!(?report, "IPC thread stopped");
        report
    }
}

fn respond(active: Responder, reply: CommandReply, report: &mut IpcReport) {
    if active.send_copy(reply).is_err() {
        report.reply_errors += 1;
    }
}

/// Publish everything queued in `rx`. `loan_uninit` allocates one `Rc` per sample (see the module
/// doc of `ipc`), which is why this runs here and not in the RT thread.
fn drain_into<T: TopicPayload>(
    rx: &mut ringbuf::HeapCons<T>,
    publisher: &Publisher<Svc, T, ()>,
    published: &mut u64,
    errors: &mut u64,
) {
    use ringbuf::traits::Consumer;
    while let Some(value) = rx.try_pop() {
        let sent = publisher.loan_uninit().map(|s| s.write_payload(value).send());
        match sent {
            Ok(Ok(_)) => *published += 1,
            Ok(Err(_)) | Err(_) => *errors += 1,
        }
    }
}
