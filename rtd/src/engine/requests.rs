//! What reaches the [`Engine`] between its cycles: command requests (with the requesting client, for stream
//! ownership), the setpoint service's samples and the stop service's events. Each is handed to the joint it is
//! for (`super::command`, `super::stream`); nothing here waits, allocates or runs the loop. The cycle itself is
//! `super::engine`'s.

use rtd_ipc_types::{
    Command, CommandReply, CommandRequest, RejectReason, SCHEMA_VERSION, SetpointSample, StopEvent,
    StopTarget,
};
use rtd_time::Nanos;

use super::command::CommandContext;
use super::engine::Engine;
use super::stream::SampleHeader;

impl Engine {
    /// Validate a request from IPC and apply it; the reply says accepted or why not.
    pub fn handle_request(&mut self, now: Nanos, request: &CommandRequest) -> CommandReply {
        let count = u16::try_from(self.joints.len()).unwrap_or(u16::MAX);
        match request.validate(count) {
            Ok((joint, command)) => {
                match self.handle_client_command(now, usize::from(joint), request.client_id, &command) {
                    Ok(()) => CommandReply::accepted(joint),
                    Err(reason) => CommandReply::rejected(joint, reason),
                }
            }
            Err(reason) => CommandReply::rejected(request.joint, reason),
        }
    }

    /// Apply a validated command to joint `joint`; it takes effect in the next cycle. Which command needs
    /// what is the table in `rtd/src/engine/command.rs` (one copy); every value reaches the reference through
    /// the checks of [`super::motion::Motion`]'s entry points. Non-finite arguments are rejected as
    /// [`RejectReason::InvalidArgument`].
    ///
    /// # Errors
    /// The [`RejectReason`] why the joint cannot take it now.
    pub fn handle_command(
        &mut self,
        now: Nanos,
        joint: usize,
        command: &Command,
    ) -> Result<(), RejectReason> {
        self.handle_client_command(now, joint, 0, command)
    }

    /// [`Engine::handle_command`] from client `client` (a [`CommandRequest::client_id`], 0 = anonymous): stream
    /// claims and releases are held by it, and a stream command needs it while a stream is held (the rules of
    /// `rtd/src/engine/stream.rs`).
    ///
    /// # Errors
    /// The [`RejectReason`] why the joint cannot take it now.
    pub fn handle_client_command(
        &mut self,
        now: Nanos,
        joint: usize,
        client: u64,
        command: &Command,
    ) -> Result<(), RejectReason> {
        let count = u16::try_from(self.joints.len()).unwrap_or(u16::MAX);
        let slot = self.joints.get_mut(joint).ok_or(RejectReason::UnknownJoint {
            joint: u16::try_from(joint).unwrap_or(u16::MAX),
            joint_count: count,
        })?;
        let bus_state = self
            .buses
            .get(slot.settings.bus)
            .map(|b| b.condition_for(slot.motor_node, now))
            .unwrap_or_default();
        let overruns = self.timing.window(now);
        let ctx = CommandContext {
            now,
            started: self.started.unwrap_or(now),
            client,
            bus: bus_state,
            overruns,
        };
        slot.apply(ctx, command)
    }

    /// One sample of the setpoint service, received at `now`: the RT loop hands in every sample it received, in
    /// arrival order, before the cycle's control step. For each joint of the mask, the entry becomes the joint's
    /// setpoint for this cycle (a newer one supersedes it), or is refused: from a client that does not hold the
    /// joint's stream, another schema, not finite. Entries for joints the engine does not have are ignored. All
    /// counted in the joint's `setpoints_*` counters; the rules are `rtd/src/engine/stream.rs`'s.
    /// Allocation-free.
    pub fn handle_setpoints(&mut self, now: Nanos, sample: &SetpointSample) {
        let header = SampleHeader {
            client: sample.client_id,
            schema_ok: sample.schema_version == SCHEMA_VERSION,
            answers_seq: sample.answers_seq,
            timeout_ms: sample.timeout_ms,
        };
        for (j, setpoint) in sample.iter() {
            if let Some(slot) = self.joints.get_mut(j) {
                slot.offer_setpoint(now, header, setpoint);
            }
        }
    }

    /// A stop event (the stop service), at `now`: quick-stop or disable of one joint or every joint, as the
    /// commands do but never refused for a client's reason (a quick-stop leaves a joint that is not enabled as it
    /// is; a disable zeroes the current of this cycle's command; a fault stays a fault). Counted in
    /// [`Engine::stop_events`], also when its joint index does not exist (then it does nothing). Allocation-free.
    pub fn handle_stop(&mut self, now: Nanos, stop: StopEvent) {
        let _ = now;
        self.stop_events = self.stop_events.wrapping_add(1);
        match stop.target {
            StopTarget::All => self.joints.iter_mut().for_each(|j| j.stop(stop.action)),
            StopTarget::Joint(j) => {
                if let Some(slot) = self.joints.get_mut(usize::from(j)) {
                    slot.stop(stop.action);
                }
            }
        }
    }

    /// Stop events handled since start (`DaemonStats::stop_events`).
    #[must_use]
    pub fn stop_events(&self) -> u64 {
        self.stop_events
    }

    /// The client id holding joint `joint`'s setpoint stream, if anyone holds it.
    #[must_use]
    pub fn stream_holder(&self, joint: usize) -> Option<u64> {
        self.joints.get(joint).and_then(|j| j.stream.holder())
    }
}
