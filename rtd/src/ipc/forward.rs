//! Command forwarding between the request-response server and the RT thread, without iceoryx2.
//!
//! [`CommandForwarder`] is generic over the responder `R` (in the daemon an iceoryx2 `ActiveRequest`,
//! in tests any token), so the whole protocol is unit-testable:
//! 1. [`CommandForwarder::submit`] checks what needs no joint state (`CommandRequest::validate`: schema,
//!    joint index, arguments) and rejects at once; otherwise it queues a [`CommandTicket`] with a fresh
//!    id for the RT thread and remembers `(id, deadline, R)`. A full ring or a full pending table is
//!    `RejectReason::QueueFull`: the forwarder never waits.
//! 2. [`CommandForwarder::poll`] matches the RT thread's [`ReplyTicket`]s to pending requests by id, and
//!    rejects requests past their deadline with `RejectReason::Timeout`. A reply that arrives after its
//!    request timed out is dropped and counted (the client has its answer already).
//! 3. [`CommandForwarder::shutdown`] rejects everything still pending with `RejectReason::ShuttingDown`.

use core::time::Duration;

use ringbuf::traits::{Consumer, Producer};
use ringbuf::{HeapCons, HeapProd};
use rtd_ipc_types::{CommandReply, CommandRequest, RejectReason};
use rtd_time::Nanos;

use super::ring::{CommandTicket, ReplyTicket};

/// What [`CommandForwarder::submit`] did with a request.
#[derive(Debug)]
pub enum Submitted<R> {
    /// Queued for the RT thread; the answer comes out of [`CommandForwarder::poll`].
    Forwarded {
        /// The ticket id.
        id: u64,
    },
    /// Answered at once (rejected); send the reply through the responder.
    Answered(R, CommandReply),
}

/// Counters of the forwarder, cumulative.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ForwarderCounters {
    /// Requests queued for the RT thread.
    pub forwarded: u64,
    /// Requests rejected by `CommandRequest::validate` without reaching the RT thread.
    pub rejected_invalid: u64,
    /// Requests rejected because the ring or the pending table was full.
    pub rejected_full: u64,
    /// Requests rejected because the RT thread did not answer in time.
    pub timed_out: u64,
    /// Replies from the RT thread that matched no pending request (late or unknown id).
    pub unmatched_replies: u64,
}

struct Pending<R> {
    id: u64,
    joint: u16,
    deadline: Nanos,
    responder: R,
}

/// The IPC side of command forwarding (see the module doc). Not for the RT thread: it owns a `Vec`
/// sized once at construction and never grows past it.
pub struct CommandForwarder<R> {
    command_tx: HeapProd<CommandTicket>,
    reply_rx: HeapCons<ReplyTicket>,
    pending: Vec<Pending<R>>,
    max_pending: usize,
    next_id: u64,
    timeout: Duration,
    joint_count: u16,
    counters: ForwarderCounters,
}

impl<R> core::fmt::Debug for CommandForwarder<R> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CommandForwarder")
            .field("pending", &self.pending.len())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl<R> CommandForwarder<R> {
    /// A forwarder over the IPC ends of the command and reply rings, for a daemon with `joint_count`
    /// joints, holding at most `max_pending` requests in flight, each for at most `timeout`.
    pub fn new(
        command_tx: HeapProd<CommandTicket>,
        reply_rx: HeapCons<ReplyTicket>,
        joint_count: u16,
        max_pending: usize,
        timeout: Duration,
    ) -> Self {
        Self {
            command_tx,
            reply_rx,
            pending: Vec::with_capacity(max_pending),
            max_pending,
            next_id: 1,
            timeout,
            joint_count,
            counters: ForwarderCounters::default(),
        }
    }

    /// Take one request from a client (see the module doc).
    pub fn submit(&mut self, now: Nanos, request: &CommandRequest, responder: R) -> Submitted<R> {
        if let Err(reason) = request.validate(self.joint_count) {
            self.counters.rejected_invalid += 1;
            return Submitted::Answered(responder, CommandReply::rejected(request.joint, reason));
        }
        if self.pending.len() >= self.max_pending {
            self.counters.rejected_full += 1;
            return Submitted::Answered(
                responder,
                CommandReply::rejected(request.joint, RejectReason::QueueFull),
            );
        }
        let id = self.next_id;
        if self
            .command_tx
            .try_push(CommandTicket {
                id,
                request: *request,
            })
            .is_err()
        {
            self.counters.rejected_full += 1;
            return Submitted::Answered(
                responder,
                CommandReply::rejected(request.joint, RejectReason::QueueFull),
            );
        }
        self.next_id = self.next_id.wrapping_add(1).max(1);
        self.pending.push(Pending {
            id,
            joint: request.joint,
            deadline: now.saturating_add_duration(self.timeout),
            responder,
        });
        self.counters.forwarded += 1;
        Submitted::Forwarded { id }
    }

    /// Deliver the RT thread's replies and expire overdue requests; `done` gets each finished
    /// responder with its reply.
    pub fn poll(&mut self, now: Nanos, mut done: impl FnMut(R, CommandReply)) {
        while let Some(ticket) = self.reply_rx.try_pop() {
            match self.pending.iter().position(|p| p.id == ticket.id) {
                Some(i) => done(self.pending.swap_remove(i).responder, ticket.reply),
                None => self.counters.unmatched_replies += 1,
            }
        }
        let mut i = 0;
        while let Some(p) = self.pending.get(i) {
            if now >= p.deadline {
                let p = self.pending.swap_remove(i);
                self.counters.timed_out += 1;
                done(
                    p.responder,
                    CommandReply::rejected(p.joint, RejectReason::Timeout),
                );
            } else {
                i += 1;
            }
        }
    }

    /// Reject everything still pending with `ShuttingDown`.
    pub fn shutdown(&mut self, mut done: impl FnMut(R, CommandReply)) {
        for p in self.pending.drain(..) {
            done(
                p.responder,
                CommandReply::rejected(p.joint, RejectReason::ShuttingDown),
            );
        }
    }

    /// Requests waiting for the RT thread.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Counters so far.
    pub fn counters(&self) -> ForwarderCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::super::ring::{RingCapacities, rings};
    use super::*;
    use rtd_ipc_types::{Command, CommandField, JointCommand, JointMode};

    const T0: Nanos = Nanos(1_000_000_000);

    fn setup(commands: usize, max_pending: usize) -> (super::super::ring::RtIpc, CommandForwarder<u32>) {
        let (rt, ipc) = rings(&RingCapacities {
            commands,
            ..RingCapacities::default()
        })
        .unwrap();
        let fwd = CommandForwarder::new(
            ipc.command_tx,
            ipc.reply_rx,
            2,
            max_pending,
            Duration::from_millis(10),
        );
        (rt, fwd)
    }

    fn collect(fwd: &mut CommandForwarder<u32>, now: Nanos) -> Vec<(u32, CommandReply)> {
        let mut out = Vec::new();
        fwd.poll(now, |r, reply| out.push((r, reply)));
        out
    }

    #[test]
    fn rt_reply_reaches_the_right_responder() {
        let (mut rt, mut fwd) = setup(8, 8);
        let a = fwd.submit(T0, &CommandRequest::new(0, JointCommand::enable()), 10);
        let b = fwd.submit(T0, &CommandRequest::new(1, JointCommand::disable()), 11);
        assert!(matches!(a, Submitted::Forwarded { .. }) && matches!(b, Submitted::Forwarded { .. }));
        // The RT side answers in reverse order.
        let t1 = rt.pop_command().unwrap();
        let t2 = rt.pop_command().unwrap();
        assert_eq!(t1.request.command.validate(), Ok(Command::Enable));
        rt.push_reply(
            t2.id,
            CommandReply::rejected(
                1,
                RejectReason::WrongMode {
                    mode: JointMode::Fault,
                },
            ),
        );
        rt.push_reply(t1.id, CommandReply::accepted(0));
        let mut got = collect(&mut fwd, T0);
        got.sort_by_key(|(r, _)| *r);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0], (10, CommandReply::accepted(0)));
        assert_eq!(
            got[1].1.outcome(),
            Err(RejectReason::WrongMode {
                mode: JointMode::Fault
            })
        );
        assert_eq!(fwd.pending(), 0);
    }

    #[test]
    fn invalid_requests_never_reach_the_rt_thread() {
        let (mut rt, mut fwd) = setup(8, 8);
        let bad = [
            CommandRequest::new(5, JointCommand::enable()),
            CommandRequest {
                schema_version: 99,
                ..CommandRequest::new(0, JointCommand::enable())
            },
            CommandRequest::new(
                0,
                JointCommand {
                    kind: 0xEE,
                    ..JointCommand::enable()
                },
            ),
            CommandRequest::new(0, JointCommand::jog(1.0, 0.0, 0)),
        ];
        let want = [
            RejectReason::UnknownJoint {
                joint: 5,
                joint_count: 2,
            },
            RejectReason::SchemaMismatch {
                expected: rtd_ipc_types::SCHEMA_VERSION,
                got: 99,
            },
            RejectReason::UnknownCommand { kind: 0xEE },
            RejectReason::InvalidArgument {
                field: CommandField::Timeout,
                value: 0.0,
            },
        ];
        for (req, want) in bad.iter().zip(want) {
            match fwd.submit(T0, req, 0) {
                Submitted::Answered(_, reply) => assert_eq!(reply.outcome(), Err(want)),
                Submitted::Forwarded { .. } => panic!("forwarded {req:?}"),
            }
        }
        assert!(rt.pop_command().is_none());
        assert_eq!(fwd.counters().rejected_invalid, 4);
    }

    #[test]
    fn unanswered_requests_time_out_and_late_replies_are_dropped() {
        let (mut rt, mut fwd) = setup(8, 8);
        let Submitted::Forwarded { id } = fwd.submit(T0, &CommandRequest::new(0, JointCommand::enable()), 7)
        else {
            panic!("not forwarded");
        };
        assert!(collect(&mut fwd, Nanos(T0.0 + 9_999_999)).is_empty());
        let got = collect(&mut fwd, Nanos(T0.0 + 10_000_000));
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, 7);
        assert_eq!(got[0].1.outcome(), Err(RejectReason::Timeout));
        rt.push_reply(id, CommandReply::accepted(0));
        assert!(collect(&mut fwd, Nanos(T0.0 + 20_000_000)).is_empty());
        assert_eq!(fwd.counters().unmatched_replies, 1);
        assert_eq!(fwd.counters().timed_out, 1);
    }

    #[test]
    fn full_ring_or_table_is_queue_full_not_a_wait() {
        let (_rt, mut fwd) = setup(1, 8);
        let req = CommandRequest::new(0, JointCommand::enable());
        assert!(matches!(fwd.submit(T0, &req, 1), Submitted::Forwarded { .. }));
        match fwd.submit(T0, &req, 2) {
            Submitted::Answered(2, reply) => assert_eq!(reply.outcome(), Err(RejectReason::QueueFull)),
            other => panic!("{other:?}"),
        }
        let (_rt, mut fwd) = setup(8, 1);
        assert!(matches!(fwd.submit(T0, &req, 1), Submitted::Forwarded { .. }));
        assert!(matches!(fwd.submit(T0, &req, 2), Submitted::Answered(2, _)));
        let mut out = Vec::new();
        fwd.shutdown(|r, reply| out.push((r, reply.outcome())));
        assert_eq!(out, vec![(1, Err(RejectReason::ShuttingDown))]);
    }
}
