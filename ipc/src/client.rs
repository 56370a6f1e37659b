//! A command client: a [`Viewer`] plus one of the daemon's command ports, a random non-zero `client_id`
//! stamped on every request, stream ownership (claim, release) and the setpoint publisher.
//!
//! A client takes one of the daemon's [`qos::COMMAND_MAX_CLIENTS`] command slots for as long as it lives, so
//! tools open one only to command (`jog enable`, `jog move`, planners); when every slot is taken,
//! [`Client::connect`] is [`ClientError::CommandSlotsTaken`], and a stop still gets through on the stop event
//! service ([`Viewer::send_stop`]).
//!
//! Not RT: it allocates, sleeps while it waits for a reply.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::service::port_factory::client::ClientCreateError;
use rtd_ipc_types::service::{SETPOINT, qos};
use rtd_ipc_types::{
    CommandReply, CommandRequest, DaemonInfo, DaemonStats, JointCommand, SetpointSample, StateSample,
};

use crate::config::IpcConfig;
use crate::error::ClientError;
use crate::root::IpcRoot;
use crate::services::{self, Svc};
use crate::subscription::{POLL, Subscription};
use crate::viewer::Viewer;

/// A commanding connection to one daemon instance (see the module doc).
pub struct Client {
    viewer: Viewer,
    id: u64,
    commands: iceoryx2::port::client::Client<Svc, CommandRequest, (), CommandReply, ()>,
}

impl core::fmt::Debug for Client {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Client")
            .field("viewer", &self.viewer)
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

/// A random non-zero id: 8 bytes of the kernel's randomness, else the process id and the clock mixed.
fn random_client_id() -> u64 {
    use std::io::Read;
    let mut bytes = [0u8; 8];
    let from_kernel = std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut bytes));
    let mut id = u64::from_ne_bytes(bytes);
    if from_kernel.is_err() || id == 0 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        // splitmix64 of pid and time: distinct processes started in the same nanosecond still differ.
        let mut z = nanos ^ (u64::from(std::process::id()) << 32) ^ 0x9E37_79B9_7F4A_7C15;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        id = z ^ (z >> 31);
    }
    id.max(1)
}

impl Client {
    /// Connect to the daemon of `config`'s instance ([`Viewer::connect`]) and take a command slot.
    ///
    /// # Errors
    /// As [`Viewer::connect`]; [`ClientError::CommandSlotsTaken`] when every command slot is taken.
    pub fn connect(config: &IpcConfig) -> Result<Self, ClientError> {
        Self::from_viewer(Viewer::connect(config)?)
    }

    /// Take a command slot on the daemon `viewer` found.
    ///
    /// # Errors
    /// [`ClientError::CommandSlotsTaken`] when every command slot is taken; other iceoryx2 failures.
    pub fn from_viewer(viewer: Viewer) -> Result<Self, ClientError> {
        let commands = viewer.command.client_builder().create().map_err(|e| match e {
            ClientCreateError::ExceedsMaxSupportedClients => ClientError::CommandSlotsTaken {
                max: qos::COMMAND_MAX_CLIENTS,
            },
            e => ClientError::CreateClient(e),
        })?;
        Ok(Self {
            viewer,
            id: random_client_id(),
            commands,
        })
    }

    /// This client's id: stamped on every request, and what the daemon knows a stream holder by.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The read-only side (subscriptions, info, the stop event).
    pub fn viewer(&self) -> &Viewer {
        &self.viewer
    }

    /// The root the daemon was found in (resolved: symbolic links followed).
    pub fn root(&self) -> &IpcRoot {
        self.viewer.root()
    }

    /// The instance this client talks to.
    pub fn instance(&self) -> &str {
        self.viewer.instance()
    }

    /// Send one command, stamped with [`Client::id`], and wait up to `timeout` for the daemon's reply (accepted
    /// or a typed rejection: look at `CommandReply::outcome`).
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] if the daemon went away; [`ClientError::Timeout`]; send/receive failures.
    pub fn command(&self, request: &CommandRequest, timeout: Duration) -> Result<CommandReply, ClientError> {
        self.submit(request)?.wait(timeout)
    }

    /// Send one command, stamped with [`Client::id`], without waiting: the reply comes through the returned
    /// [`PendingReply`] (at most [`qos::COMMAND_MAX_ACTIVE_REQUESTS_PER_CLIENT`] in flight at once).
    ///
    /// # Errors
    /// [`ClientError::Send`] (e.g. too many requests in flight).
    pub fn submit(&self, request: &CommandRequest) -> Result<PendingReply<'_>, ClientError> {
        let pending = self
            .commands
            .send_copy(request.from_client(self.id))
            .map_err(ClientError::Send)?;
        Ok(PendingReply {
            pending,
            viewer: &self.viewer,
        })
    }

    /// Hold joint `joint`'s setpoint stream (`take_over`: take it from the planner that holds it). The reply
    /// says `RejectReason::StreamHeld` when another holds it and `take_over` is false.
    ///
    /// # Errors
    /// As [`Client::command`].
    pub fn claim_stream(
        &self,
        joint: u16,
        take_over: bool,
        timeout: Duration,
    ) -> Result<CommandReply, ClientError> {
        self.command(
            &CommandRequest::new(joint, JointCommand::stream_claim(take_over)),
            timeout,
        )
    }

    /// Give joint `joint`'s stream back (`RejectReason::NotStreamHolder` if this client does not hold it).
    ///
    /// # Errors
    /// As [`Client::command`].
    pub fn release_stream(&self, joint: u16, timeout: Duration) -> Result<CommandReply, ClientError> {
        self.command(
            &CommandRequest::new(joint, JointCommand::stream_release()),
            timeout,
        )
    }

    /// A publisher on the setpoint service that stamps this client's id on every sample.
    ///
    /// # Errors
    /// [`ClientError::Publish`] (e.g. every setpoint publisher slot is taken), [`ClientError::Open`].
    pub fn setpoint_publisher(&self) -> Result<SetpointPublisher, ClientError> {
        let name = services::name(SETPOINT).map_err(|_| ClientError::Open {
            service: SETPOINT,
            detail: "bad name",
        })?;
        let service = services::setpoint_builder(&self.viewer.node, &name)
            .open()
            .map_err(|e| ClientError::Publish {
                service: SETPOINT,
                detail: format!("{e:?}"),
            })?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| ClientError::Publish {
                service: SETPOINT,
                detail: format!("{e:?}"),
            })?;
        Ok(SetpointPublisher {
            publisher,
            client_id: self.id,
            planner_seq: 0,
        })
    }

    /// Subscribe to the per-cycle state ([`Viewer::subscribe_state`]).
    ///
    /// # Errors
    /// As [`Viewer::subscribe_state`].
    pub fn subscribe_state(&self) -> Result<Subscription<StateSample>, ClientError> {
        self.viewer.subscribe_state()
    }

    /// Subscribe to the statistics ([`Viewer::subscribe_stats`]).
    ///
    /// # Errors
    /// As [`Viewer::subscribe_stats`].
    pub fn subscribe_stats(&self) -> Result<Subscription<DaemonStats>, ClientError> {
        self.viewer.subscribe_stats()
    }

    /// The daemon's info ([`Viewer::info`]).
    ///
    /// # Errors
    /// As [`Viewer::info`].
    pub fn info(&self, timeout: Duration) -> Result<DaemonInfo, ClientError> {
        self.viewer.info(timeout)
    }
}

/// A command on its way ([`Client::submit`]).
pub struct PendingReply<'a> {
    pending: iceoryx2::pending_response::PendingResponse<Svc, CommandRequest, (), CommandReply, ()>,
    viewer: &'a Viewer,
}

impl core::fmt::Debug for PendingReply<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PendingReply").finish_non_exhaustive()
    }
}

impl PendingReply<'_> {
    /// The reply if it is there.
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] if the daemon went away; [`ClientError::Receive`].
    pub fn try_recv(&self) -> Result<Option<CommandReply>, ClientError> {
        if let Some(response) = self.pending.receive().map_err(ClientError::Receive)? {
            return Ok(Some(*response));
        }
        if self.pending.number_of_server_connections() == 0 {
            return Err(self.viewer.stopped());
        }
        Ok(None)
    }

    /// Wait up to `timeout` for the reply.
    ///
    /// # Errors
    /// As [`PendingReply::try_recv`], and [`ClientError::Timeout`].
    pub fn wait(&self, timeout: Duration) -> Result<CommandReply, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(reply) = self.try_recv()? {
                return Ok(reply);
            }
            if Instant::now() >= deadline {
                return Err(ClientError::Timeout { waited: timeout });
            }
            std::thread::sleep(POLL);
        }
    }
}

/// A planner's port on the setpoint service (from [`Client::setpoint_publisher`]).
pub struct SetpointPublisher {
    publisher: Publisher<Svc, SetpointSample, ()>,
    client_id: u64,
    planner_seq: u64,
}

impl core::fmt::Debug for SetpointPublisher {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SetpointPublisher")
            .field("client_id", &self.client_id)
            .field("planner_seq", &self.planner_seq)
            .finish_non_exhaustive()
    }
}

impl SetpointPublisher {
    /// Publishes `sample` with this client's id and the next `planner_seq` (safe overflow: never waits).
    ///
    /// # Errors
    /// [`ClientError::Publish`] if the loan or the send failed.
    pub fn publish(&mut self, sample: &SetpointSample) -> Result<(), ClientError> {
        self.planner_seq += 1;
        let mut s = *sample;
        s.client_id = self.client_id;
        s.planner_seq = self.planner_seq;
        let loan = self.publisher.loan_uninit().map_err(|e| ClientError::Publish {
            service: SETPOINT,
            detail: format!("{e:?}"),
        })?;
        loan.write_payload(s).send().map_err(|e| ClientError::Publish {
            service: SETPOINT,
            detail: format!("{e:?}"),
        })?;
        Ok(())
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.planner_seq
    }
}
