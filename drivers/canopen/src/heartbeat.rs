//! Heartbeat (0x700 + n, one byte: the NMT state): the producer's frame, and the consumer that turns
//! a heartbeat missing for longer than its timeout into a loss (CiA 301's "heartbeat event").
//!
//! The consumer is armed by the first heartbeat it sees (as CiA 301's consumer is): before that a
//! silent node is the boot sequence's business (it waits for the boot-up with its own timeout).

use crate::cob::{Function, NodeId, classify, frame};
use crate::nmt::NmtState;
use rtd_can::CanFrame;
use rtd_time::Nanos;

/// The heartbeat (or, with [`NmtState::BootUp`], the boot-up) frame of `node`.
#[must_use]
pub fn encode(node: NodeId, state: NmtState) -> CanFrame {
    frame(
        Function::Heartbeat.cob_id(node),
        [state as u8, 0, 0, 0, 0, 0, 0, 0],
        1,
    )
}

/// The node and the state of a heartbeat frame; `None` for another id, a length other than 1, or an
/// undefined state byte.
#[must_use]
pub fn decode(frame: &CanFrame) -> Option<(NodeId, NmtState)> {
    let (Function::Heartbeat, Some(node)) = classify(frame.id())? else {
        return None;
    };
    let [state] = *frame.data() else { return None };
    Some((node, NmtState::from_raw(state)?))
}

/// The value of a consumer heartbeat time entry (0x1016:n): watch `node`'s heartbeat with a timeout of `ms`.
#[must_use]
pub const fn consumer_entry(node: NodeId, ms: u16) -> u32 {
    ((node.get() as u32) << 16) | ms as u32
}

/// The node and the time of a consumer heartbeat time entry; `None` when it watches nothing (node 0 or
/// outside 1..=127, or a time of 0: CiA 301's "not used").
#[must_use]
pub fn decode_consumer_entry(entry: u32) -> Option<(NodeId, Nanos)> {
    let ms = entry & 0xFFFF;
    let node = NodeId::new(u8::try_from((entry >> 16) & 0xFF).ok()?)?;
    (ms != 0).then(|| (node, Nanos::from_millis(u64::from(ms))))
}

/// What the consumer knows about its node's heartbeat.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeartbeatStatus {
    /// No heartbeat seen yet: the consumer is not armed.
    Waiting,
    /// Heartbeats arrive in time; the node's last reported state.
    Alive(NmtState),
    /// No heartbeat for longer than the timeout: `since` is the last one's time. Latched until
    /// [`HeartbeatConsumer::reset`].
    Lost {
        /// Time of the last heartbeat received.
        since: Nanos,
    },
}

/// The heartbeat consumer of one node: `timeout` is the consumer heartbeat time (CiA 301 recommends
/// at least 1.5 to 2 times the producer time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HeartbeatConsumer {
    node: NodeId,
    timeout: Nanos,
    last: Option<(Nanos, NmtState)>,
    lost: bool,
}

impl HeartbeatConsumer {
    /// A consumer of `node`'s heartbeat with `timeout`.
    #[must_use]
    pub const fn new(node: NodeId, timeout: Nanos) -> HeartbeatConsumer {
        HeartbeatConsumer {
            node,
            timeout,
            last: None,
            lost: false,
        }
    }

    /// The node it watches.
    #[must_use]
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Feeds a frame seen at `now`: `Some(state)` if it was this node's heartbeat. A heartbeat after a
    /// loss does not clear it (the loss latches until [`Self::reset`]).
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) -> Option<NmtState> {
        let (node, state) = decode(frame)?;
        if node != self.node {
            return None;
        }
        self.check(now);
        self.last = Some((now, state));
        Some(state)
    }

    /// The status at `now` (a deadline passed latches the loss).
    pub fn check(&mut self, now: Nanos) -> HeartbeatStatus {
        let Some((at, state)) = self.last else {
            return HeartbeatStatus::Waiting;
        };
        if self.lost || now.saturating_sub(at) > self.timeout {
            self.lost = true;
            return HeartbeatStatus::Lost { since: at };
        }
        HeartbeatStatus::Alive(state)
    }

    /// When the heartbeat is next due at the latest (`None` until armed, or once lost).
    #[must_use]
    pub fn deadline(&self) -> Option<Nanos> {
        match self.last {
            Some((at, _)) if !self.lost => Some(at + self.timeout),
            _ => None,
        }
    }

    /// Clears a latched loss and disarms the consumer (it re-arms on the next heartbeat).
    pub fn reset(&mut self) {
        self.last = None;
        self.lost = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consumer_latches_a_lost_heartbeat() {
        let n = NodeId::new(5).unwrap();
        let mut c = HeartbeatConsumer::new(n, Nanos::from_millis(25));
        assert_eq!(c.check(Nanos::from_secs(10)), HeartbeatStatus::Waiting);
        let hb = encode(n, NmtState::Operational);
        assert_eq!(hb.to_string(), "705#05");
        assert_eq!(
            c.handle_frame(Nanos::from_millis(0), &hb),
            Some(NmtState::Operational)
        );
        assert_eq!(
            c.handle_frame(
                Nanos::from_millis(1),
                &encode(NodeId::new(6).unwrap(), NmtState::Stopped)
            ),
            None
        );
        assert_eq!(
            c.check(Nanos::from_millis(25)),
            HeartbeatStatus::Alive(NmtState::Operational)
        );
        assert_eq!(c.deadline(), Some(Nanos::from_millis(25)));
        assert_eq!(
            c.check(Nanos::from_millis(26)),
            HeartbeatStatus::Lost { since: Nanos::ZERO }
        );
        c.handle_frame(Nanos::from_millis(27), &hb);
        assert!(
            matches!(c.check(Nanos::from_millis(27)), HeartbeatStatus::Lost { .. }),
            "latched"
        );
        c.reset();
        assert_eq!(c.check(Nanos::from_millis(28)), HeartbeatStatus::Waiting);
        assert_eq!(decode(&CanFrame::new(0x705, &[3]).unwrap()), None);
        let master = NodeId::new(127).unwrap();
        assert_eq!(consumer_entry(master, 50), 0x007F_0032);
        assert_eq!(
            decode_consumer_entry(0x007F_0032),
            Some((master, Nanos::from_millis(50)))
        );
        assert_eq!(decode_consumer_entry(0x007F_0000), None, "time 0: not used");
        assert_eq!(decode_consumer_entry(0x0000_0032), None, "node 0: not used");
        assert_eq!(decode(&CanFrame::new(0x705, &[5, 0]).unwrap()), None);
    }
}
