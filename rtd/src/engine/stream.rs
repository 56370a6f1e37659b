//! A joint's setpoint stream: who holds it, the setpoint waiting for this cycle's control step, and the torque
//! feedforward of the setpoint being followed.
//!
//! # The rules
//! - **Ownership.** One client id at a time holds a joint's stream (`StreamClaim`). A claim while another client
//!   holds it is refused with [`RejectReason::StreamHeld`] unless the take-over flag is set; a release by anyone
//!   but the holder is [`RejectReason::NotStreamHolder`]. The holder may claim again (idempotent).
//! - **Who may stream.** Setpoint samples are taken only from the holder. The request-response `Stream` command
//!   needs the claim only while one is held: from the holder it is accepted, from anyone else refused with
//!   `NotStreamHolder` (a held stream is not disturbed); with nobody holding, it works as it always did.
//! - **Lapse.** A claim lapses when its holder has sent nothing (no sample taken, no `Stream` command, no claim)
//!   for longer than its stream timeout (the last setpoint's, else the joint's `command_timeout`) *and* the
//!   joint's reference has come to rest (the stream timed out and ramped to a hold, or it was disabled): a crashed
//!   planner does not lock the joint out, and a live one keeps its claim while it streams.
//! - **Disable, quick-stop, fault** leave the claim where it is: they end the motion (the reference holds or
//!   follows the measurement) and the holder's setpoints are refused until the joint is enabled again (the
//!   stream's gate needs Enabled), so no stream undoes a stop. If the holder then goes silent, the claim lapses by
//!   the rule above; the operator's own commands (enable, moves, jog, stop) never need the claim.
//! - **Counting** (`JointCanCounters::setpoints_*`): a sample entry is *refused* when its client does not hold
//!   the stream, its schema is another, a value is not finite (acceleration and torque may be NaN = none) or its
//!   timeout is out of range, or when the stream's gate refuses it at the control step (not enabled, not homed,
//!   outside the limits, too far from the reference); *superseded* when a newer one for the joint arrives before
//!   the control step; *applied* when the gate takes it (so are accepted `Stream` commands), and also *late* when
//!   the applying cycle's seq is past `answers_seq + 1`.
//!
//! What it does not do: judge the setpoint against the joint's limits (that is [`super::motion::Motion::stream`],
//! the one gate), or know about IPC (the engine hands it the sample's fields).

use core::time::Duration;

use rtd_ipc_types::{JointCanCounters, JointSetpoint, MAX_STREAM_TIMEOUT_MS, RejectReason};
use rtd_time::Nanos;

/// A setpoint taken from a sample, waiting for the control step of this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct PendingSetpoint {
    /// The joint's entry of the sample (acceleration and torque NaN = none).
    pub setpoint: JointSetpoint,
    /// The state seq the sample answers.
    pub answers_seq: u64,
    /// The stream timeout it asks for.
    pub timeout: Duration,
}

/// What a setpoint sample says about itself, for each of its joints' entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct SampleHeader {
    /// The sending client.
    pub client: u64,
    /// The sample's schema is the daemon's.
    pub schema_ok: bool,
    /// The state seq it answers.
    pub answers_seq: u64,
    /// Its stream timeout, ms (0 = the joint's configured one).
    pub timeout_ms: u32,
}

/// One joint's stream ownership and pending setpoint. Allocation-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct StreamHold {
    /// The holder's client id, 0 = nobody.
    holder: u64,
    /// The holder's last sign of life (claim, setpoint taken, stream command).
    last_active: Nanos,
    /// The holder's stream timeout (its last setpoint's), for the lapse.
    timeout: Duration,
    /// The setpoint for this cycle's control step.
    pending: Option<PendingSetpoint>,
    /// Torque feedforward of the followed setpoint as motor current, A (0 = none).
    pub torque_current_a: f64,
}

impl StreamHold {
    /// Nobody holds it; `timeout` is the joint's configured stream timeout.
    pub(super) const fn new(timeout: Duration) -> Self {
        Self {
            holder: 0,
            last_active: Nanos::ZERO,
            timeout,
            pending: None,
            torque_current_a: 0.0,
        }
    }

    /// The holder's client id, if anyone holds it.
    pub(super) fn holder(&self) -> Option<u64> {
        (self.holder != 0).then_some(self.holder)
    }

    /// `client` claims the stream at `now` (`configured` is the joint's stream timeout).
    ///
    /// # Errors
    /// [`RejectReason::StreamHeld`] if another client holds it and `take_over` is not set.
    pub(super) fn claim(
        &mut self,
        now: Nanos,
        client: u64,
        take_over: bool,
        configured: Duration,
        counters: &mut JointCanCounters,
    ) -> Result<(), RejectReason> {
        if self.holder != 0 && self.holder != client && !take_over {
            return Err(RejectReason::StreamHeld { holder: self.holder });
        }
        if self.holder != client {
            self.drop_pending(counters);
            self.timeout = configured;
        }
        self.holder = client;
        self.last_active = now;
        Ok(())
    }

    /// `client` releases the stream.
    ///
    /// # Errors
    /// [`RejectReason::NotStreamHolder`] if `client` does not hold it.
    pub(super) fn release(
        &mut self,
        client: u64,
        counters: &mut JointCanCounters,
    ) -> Result<(), RejectReason> {
        if self.holder == 0 || self.holder != client {
            return Err(RejectReason::NotStreamHolder { holder: self.holder });
        }
        self.holder = 0;
        self.drop_pending(counters);
        Ok(())
    }

    /// Whether a `Stream` command from `client` may go on: nobody holds the stream, or `client` does.
    ///
    /// # Errors
    /// [`RejectReason::NotStreamHolder`] with the holder otherwise.
    pub(super) fn admit_command(&self, client: u64) -> Result<(), RejectReason> {
        if self.holder == 0 || self.holder == client {
            Ok(())
        } else {
            Err(RejectReason::NotStreamHolder { holder: self.holder })
        }
    }

    /// A `Stream` command from `client` was accepted at `now` with `timeout`: a sign of life, no torque term.
    pub(super) fn on_command(&mut self, now: Nanos, client: u64, timeout: Duration) {
        if self.holder != 0 && self.holder == client {
            self.last_active = now;
            self.timeout = timeout;
        }
        self.torque_current_a = 0.0;
    }

    /// One sample's entry for this joint at `now`: kept as the pending setpoint, or refused (counted).
    /// `configured` is the joint's stream timeout (a sample's 0 asks for it).
    pub(super) fn offer(
        &mut self,
        now: Nanos,
        header: SampleHeader,
        setpoint: &JointSetpoint,
        configured: Duration,
        counters: &mut JointCanCounters,
    ) {
        let timeout = match header.timeout_ms {
            0 => Some(configured),
            ms if ms <= MAX_STREAM_TIMEOUT_MS => Some(Duration::from_millis(u64::from(ms))),
            _ => None,
        };
        let finite = setpoint.position_rad.is_finite()
            && setpoint.velocity_rad_s.is_finite()
            && !setpoint.acceleration_rad_s2.is_infinite()
            && !setpoint.torque_ff_nm.is_infinite();
        let held = self.holder != 0 && self.holder == header.client;
        let (true, true, Some(timeout)) = (held && header.schema_ok, finite, timeout) else {
            counters.setpoints_refused = counters.setpoints_refused.wrapping_add(1);
            return;
        };
        if self.pending.is_some() {
            counters.setpoints_superseded = counters.setpoints_superseded.wrapping_add(1);
        }
        self.pending = Some(PendingSetpoint {
            setpoint: *setpoint,
            answers_seq: header.answers_seq,
            timeout,
        });
        self.last_active = now;
        self.timeout = timeout;
    }

    /// The pending setpoint of this cycle, taken (the control step applies it or counts it refused).
    pub(super) fn take_pending(&mut self) -> Option<PendingSetpoint> {
        self.pending.take()
    }

    /// Once per cycle at `now`: the claim lapses if its holder has been silent past its timeout and the joint's
    /// reference is at rest (`moving` false).
    pub(super) fn check_lapse(&mut self, now: Nanos, moving: bool) {
        if self.holder != 0 && !moving && now.saturating_sub(self.last_active).as_duration() > self.timeout {
            self.holder = 0;
        }
    }

    fn drop_pending(&mut self, counters: &mut JointCanCounters) {
        if self.pending.take().is_some() {
            counters.setpoints_refused = counters.setpoints_refused.wrapping_add(1);
        }
    }
}

/// The sample's acceleration with NaN as none (0).
pub(super) fn or_zero(x: f64) -> f64 {
    if x.is_nan() { 0.0 } else { x }
}
