//! Why a call of a viewer or client failed: every variant says what to do.

use core::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::ReceiveError;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::service::port_factory::client::ClientCreateError;

use crate::config::InstanceNameError;
use crate::counter::CounterError;
use crate::found::LookedIn;
use crate::root::RootError;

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
    /// The instance's node counter would make node creation wait or fail (see `rtd_ipc::counter`).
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
    /// Every command client slot of the daemon is taken ([`rtd_ipc_types::service::qos::COMMAND_MAX_CLIENTS`]).
    /// Viewers need none; a stop still gets through ([`crate::Viewer::send_stop`]).
    #[error(
        "every command client slot of the daemon is taken ({max}); close a command client, or use `jog stop` /          `jog disable`, which get through on the stop event service"
    )]
    CommandSlotsTaken {
        /// The daemon's limit.
        max: usize,
    },
    /// The command client port could not be created.
    #[error("cannot create the command client: {0:?}")]
    CreateClient(ClientCreateError),
    /// A publisher could not be created (e.g. every setpoint publisher slot is taken).
    #[error("cannot create the publisher of {service}: {detail}")]
    Publish {
        /// The service.
        service: &'static str,
        /// The iceoryx2 error.
        detail: String,
    },
    /// The stop event could not be sent.
    #[error("cannot send the stop event: {detail}")]
    Stop {
        /// The iceoryx2 error.
        detail: String,
    },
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
