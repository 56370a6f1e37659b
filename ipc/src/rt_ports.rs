//! The RT thread's iceoryx2 ports: it publishes the state, serves the commands, takes the setpoints and the
//! stops itself, each call non-blocking.
//!
//! [`RtPorts::create`] runs on the RT thread before its loop (it allocates: node, services, ports;
//! `ipc::Service` ports are `!Send`). In the loop, the cycle calls, in this order:
//! [`RtPorts::drain_stops`] → [`RtPorts::serve_commands`] → [`RtPorts::drain_setpoints`] → (the engine) →
//! [`RtPorts::publish_state`]. None of them waits, logs or formats; failures are counted
//! ([`RtPortCounters`]). iceoryx2 0.10 allocates one small `Rc` per loan (the state sample, each reply): the
//! daemon's global allocator (`rtd-rt-alloc`) serves those from a static pool on the RT thread, and
//! `rtd/src/run/rt_loop.rs`'s counting test proves no call gets past it.
//!
//! What it does not do: decide anything (the closures are the engine's), or publish statistics and info
//! (those stay on the daemon's statistics thread, [`crate::SidePorts`]).

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::server::ServerCreateError;
use rtd_ipc_types::service::{COMMAND, SETPOINT, STOP, qos};
use rtd_ipc_types::{CommandReply, CommandRequest, SetpointSample, StateSample, StopEvent};

use crate::daemon::{DaemonSetup, IpcError, publisher};
use crate::services::{self, Svc};

/// What the RT ports did, cumulative (plain integers: the RT thread owns them; the cycle copies what it
/// reports into `DaemonStats`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtPortCounters {
    /// State samples published.
    pub state_published: u64,
    /// State loans or sends that failed (the sample was lost; sequence numbers show the gap).
    pub publish_errors: u64,
    /// Command requests answered.
    pub commands_served: u64,
    /// Replies that could not be sent (the client went away).
    pub reply_errors: u64,
    /// Receive failures of the command server or the setpoint subscriber.
    pub receive_errors: u64,
    /// Setpoint samples taken.
    pub setpoints_received: u64,
    /// Stop events taken.
    pub stop_events: u64,
    /// Stop events whose id is no [`StopEvent`] (ignored).
    pub stop_events_invalid: u64,
}

/// The RT thread's ports (see the module doc).
pub struct RtPorts {
    state: Publisher<Svc, StateSample, ()>,
    setpoints: Subscriber<Svc, SetpointSample, ()>,
    stops: Listener<Svc>,
    server: Server<Svc, CommandRequest, (), CommandReply, ()>,
    counters: RtPortCounters,
    /// Owns the services; dropped last.
    _node: Node<Svc>,
}

impl core::fmt::Debug for RtPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RtPorts")
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl RtPorts {
    /// Creates the RT thread's node and ports: the state publisher, the setpoint subscriber, the stop listener
    /// and, last, the command server (a client takes the instance as served once it exists). Call it on the
    /// thread that will use the ports, after [`crate::SidePorts::create`].
    ///
    /// # Errors
    /// [`IpcError::AlreadyRunning`] if a live daemon owns the instance; node and port failures.
    pub fn create(setup: &DaemonSetup) -> Result<Self, IpcError> {
        let node = setup.node()?;
        let instance = setup.config().instance();
        let taken = |service| IpcError::AlreadyRunning {
            instance: instance.to_owned(),
            service,
        };
        let state = publisher::<StateSample>(&node, instance)?;

        let name = services::name(SETPOINT).map_err(|source| IpcError::ServiceName {
            service: SETPOINT,
            source,
        })?;
        let setpoints = services::setpoint_builder(&node, &name)
            .open_or_create()
            .map_err(|source| IpcError::Topic {
                service: SETPOINT,
                source,
            })?
            .subscriber_builder()
            .buffer_size(qos::SETPOINT_SUBSCRIBER_MAX_BUFFER_SIZE)
            .create()
            .map_err(|e| IpcError::Port {
                service: SETPOINT,
                detail: format!("{e:?}"),
            })?;

        let name = services::name(STOP).map_err(|source| IpcError::ServiceName {
            service: STOP,
            source,
        })?;
        let stops = services::stop_builder(&node, &name)
            .open_or_create()
            .map_err(|source| IpcError::EventService {
                service: STOP,
                source,
            })?
            .listener_builder()
            .create()
            .map_err(|e| match e {
                ListenerCreateError::ExceedsMaxSupportedListeners => taken(STOP),
                e => IpcError::Port {
                    service: STOP,
                    detail: format!("{e:?}"),
                },
            })?;

        let name = services::name(COMMAND).map_err(|source| IpcError::ServiceName {
            service: COMMAND,
            source,
        })?;
        let server = services::command_builder(&node, &name)
            .open_or_create()
            .map_err(|source| IpcError::CommandService {
                service: COMMAND,
                source,
            })?
            .server_builder()
            .create()
            .map_err(|e| match e {
                ServerCreateError::ExceedsMaxSupportedServers => taken(COMMAND),
                e => IpcError::Server(e),
            })?;
        Ok(Self {
            state,
            setpoints,
            stops,
            server,
            counters: RtPortCounters::default(),
            _node: node,
        })
    }

    /// Publishes `sample` (loan, copy, send; safe overflow: a slow subscriber loses its oldest samples, the
    /// daemon never waits). `false` if the loan or the send failed (counted).
    pub fn publish_state(&mut self, sample: &StateSample) -> bool {
        let sent = match self.state.loan_uninit() {
            Ok(loan) => loan.write_payload(*sample).send().is_ok(),
            Err(_) => false,
        };
        if sent {
            self.counters.state_published += 1;
        } else {
            self.counters.publish_errors += 1;
        }
        sent
    }

    /// Answers every pending command request with `answer`'s reply, at once. Returns how many were served.
    pub fn serve_commands(&mut self, mut answer: impl FnMut(&CommandRequest) -> CommandReply) -> usize {
        let mut served = 0;
        loop {
            match self.server.receive() {
                Ok(Some(active)) => {
                    let reply = answer(active.payload());
                    served += 1;
                    self.counters.commands_served += 1;
                    if active.send_copy(reply).is_err() {
                        self.counters.reply_errors += 1;
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    self.counters.receive_errors += 1;
                    break;
                }
            }
        }
        served
    }

    /// Hands every queued setpoint sample to `take`, oldest first (the engine keeps the newest per joint and
    /// counts the ones it passed over). Returns how many.
    pub fn drain_setpoints(&mut self, mut take: impl FnMut(&SetpointSample)) -> usize {
        let mut taken = 0;
        loop {
            match self.setpoints.receive() {
                Ok(Some(sample)) => {
                    take(sample.payload());
                    taken += 1;
                }
                Ok(None) => break,
                Err(_) => {
                    self.counters.receive_errors += 1;
                    break;
                }
            }
        }
        self.counters.setpoints_received += taken as u64;
        taken
    }

    /// Hands every stop event that arrived since the last call to `stop` (an id notified twice in between
    /// arrives once). Ids that are no [`StopEvent`] are counted and ignored. Returns how many were valid.
    pub fn drain_stops(&mut self, mut stop: impl FnMut(StopEvent)) -> usize {
        let mut valid = 0usize;
        let mut invalid = 0u64;
        let waited =
            self.stops.try_wait(
                |activation| match StopEvent::from_event_id(activation.id.as_value()) {
                    Ok(event) => {
                        stop(event);
                        valid += 1;
                    }
                    Err(_) => invalid += 1,
                },
            );
        if waited.is_err() {
            self.counters.receive_errors += 1;
        }
        self.counters.stop_events += valid as u64;
        self.counters.stop_events_invalid += invalid;
        valid
    }

    /// What the ports did so far.
    pub fn counters(&self) -> RtPortCounters {
        self.counters
    }
}
