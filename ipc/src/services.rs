//! The rtd services (state, stats, info, command, setpoint, stop) with their QoS from `rtd_ipc_types::service::qos`, built the same way by the
//! daemon (`open_or_create`) and by clients (`open`, whose QoS are minimum requirements), and the
//! node creation both bound in time.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeCreationFailure};
use iceoryx2::prelude::{NodeBuilder, NodeName, ServiceName, SignalHandlingMode, ZeroCopySend, ipc};
use iceoryx2::service::builder::event::Builder as EventBuilder;
use iceoryx2::service::builder::publish_subscribe::Builder as PubSubBuilder;
use iceoryx2::service::builder::request_response::Builder as ReqRespBuilder;
use iceoryx2::service::service_name::ServiceNameError;
use rtd_ipc_types::service::{self, qos};
use rtd_ipc_types::{
    CommandReply, CommandRequest, DaemonInfo, DaemonStats, SetpointSample, StateSample, StopEvent,
};

/// iceoryx2 service type used everywhere: inter-process, ports are `!Send` (created in the thread that
/// uses them).
pub(crate) type Svc = ipc::Service;

/// The constant service names are valid iceoryx2 names (checked by a unit test); this never fails in
/// practice, but stays a `Result` so no `unwrap` is needed.
pub(crate) fn name(s: &'static str) -> Result<ServiceName, ServiceNameError> {
    ServiceName::new(s)
}

/// A payload of one rtd pub/sub topic: the service name and QoS travel with the type, so a topic and
/// its payload cannot be mixed up. Sealed: implemented for [`StateSample`], [`DaemonStats`] and
/// [`DaemonInfo`] only.
pub trait TopicPayload: Debug + ZeroCopySend + Copy + 'static + sealed::Sealed {
    /// Service name, from `rtd_ipc_types::service`.
    const SERVICE: &'static str;
    /// History size of the service (samples a late joiner gets).
    const HISTORY: usize;
    /// Subscriber buffer size of the service.
    const BUFFER: usize;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for rtd_ipc_types::StateSample {}
    impl Sealed for rtd_ipc_types::DaemonStats {}
    impl Sealed for rtd_ipc_types::DaemonInfo {}
}

impl TopicPayload for StateSample {
    const SERVICE: &'static str = service::STATE;
    const HISTORY: usize = qos::STATE_HISTORY_SIZE;
    const BUFFER: usize = qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE;
}
impl TopicPayload for DaemonStats {
    const SERVICE: &'static str = service::STATS;
    const HISTORY: usize = qos::STATS_HISTORY_SIZE;
    const BUFFER: usize = qos::STATS_SUBSCRIBER_MAX_BUFFER_SIZE;
}
impl TopicPayload for DaemonInfo {
    const SERVICE: &'static str = service::INFO;
    const HISTORY: usize = qos::INFO_HISTORY_SIZE;
    const BUFFER: usize = qos::INFO_SUBSCRIBER_MAX_BUFFER_SIZE;
}

/// The builder of topic `T` with the rtd QoS applied (safe overflow: publishers never wait).
pub(crate) fn topic_builder<T: TopicPayload>(
    node: &Node<Svc>,
    name: &ServiceName,
) -> PubSubBuilder<T, (), Svc> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .history_size(T::HISTORY)
        .subscriber_max_buffer_size(T::BUFFER)
        .subscriber_max_borrowed_samples(qos::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .enable_safe_overflow(true)
}

/// The builder of the command service with the rtd QoS applied.
pub(crate) fn command_builder(
    node: &Node<Svc>,
    name: &ServiceName,
) -> ReqRespBuilder<CommandRequest, (), CommandReply, (), Svc> {
    node.service_builder(name)
        .request_response::<CommandRequest, CommandReply>()
        .max_servers(qos::COMMAND_MAX_SERVERS)
        .max_clients(qos::COMMAND_MAX_CLIENTS)
        .max_nodes(qos::MAX_NODES)
        .max_active_requests_per_client(qos::COMMAND_MAX_ACTIVE_REQUESTS_PER_CLIENT)
        .max_response_buffer_size(qos::COMMAND_MAX_RESPONSE_BUFFER_SIZE)
}

/// The builder of the setpoint service with the rtd QoS applied: many planners publish, the daemon
/// subscribes; safe overflow (a planner never waits for the daemon), no history. Public so that a bare
/// iceoryx2 baseline (`rtd-bench e2e`) runs with exactly the daemon's QoS.
pub fn setpoint_builder(node: &Node<Svc>, name: &ServiceName) -> PubSubBuilder<SetpointSample, (), Svc> {
    node.service_builder(name)
        .publish_subscribe::<SetpointSample>()
        .max_publishers(qos::SETPOINT_MAX_PUBLISHERS)
        .max_subscribers(qos::SETPOINT_MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .history_size(qos::SETPOINT_HISTORY_SIZE)
        .subscriber_max_buffer_size(qos::SETPOINT_SUBSCRIBER_MAX_BUFFER_SIZE)
        .subscriber_max_borrowed_samples(qos::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .enable_safe_overflow(true)
}

/// The builder of the stop event service with the rtd QoS applied (event ids are [`StopEvent`]s).
pub(crate) fn stop_builder(node: &Node<Svc>, name: &ServiceName) -> EventBuilder<Svc> {
    node.service_builder(name)
        .event()
        .max_notifiers(qos::STOP_MAX_NOTIFIERS)
        .max_listeners(qos::STOP_MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES)
        .event_id_max_value(StopEvent::MAX_EVENT_ID)
}

/// Why [`create_node_within`] returned no node.
#[derive(Debug)]
pub(crate) enum NodeWait {
    /// iceoryx2 refused.
    Failed(NodeCreationFailure),
    /// No answer within the bound: iceoryx2 is stuck (e.g. on a node counter of size 0, see
    /// `rtd_ipc::counter`). The helper thread is left behind; it ends with the process.
    TimedOut,
    /// The helper thread could not be spawned.
    Spawn(std::io::Error),
}

/// Create a node named `name` with `config` (iceoryx2's signal handling off: the caller owns SIGINT and
/// SIGTERM) on a helper thread, waiting at most `timeout` for it. iceoryx2 0.10 has waits without a
/// timeout in node creation, so neither a client call nor a daemon start may call it directly.
pub(crate) fn create_node_within(
    name: &'static str,
    config: &Config,
    timeout: Duration,
) -> Result<Node<Svc>, NodeWait> {
    let node_name = NodeName::new(name).map_err(|_| NodeWait::Failed(NodeCreationFailure::InternalError))?;
    let config = config.clone();
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("rtd-iox-node".into())
        .spawn(move || {
            let node = NodeBuilder::new()
                .name(&node_name)
                .config(&config)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Svc>();
            // A caller that gave up has dropped the receiver: the node is dropped here, and with it its files.
            let _ = tx.send(node);
        })
        .map_err(NodeWait::Spawn)?;
    match rx.recv_timeout(timeout) {
        Ok(node) => node.map_err(NodeWait::Failed),
        Err(_) => Err(NodeWait::TimedOut),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_are_valid_iceoryx2_names() {
        for s in [
            service::STATE,
            service::STATS,
            service::INFO,
            service::COMMAND,
            service::SETPOINT,
            service::STOP,
        ] {
            assert!(name(s).is_ok(), "{s}");
        }
    }
}
