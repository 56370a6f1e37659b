//! Record-and-replay buses: time only rtd's own work per cycle.
//!
//! A [`RecordBus`] wraps any bus (here the simulated joints' [`rtd_joint_sim::SimBus`]) and logs every
//! answer the engine gets from it (`try_recv`, `wait_rx`) and every frame the engine sends. A
//! [`ReplayBus`] then hands a fresh engine exactly the same answers in the same order, doing no
//! simulation at all, and checks that the engine sends the same frames as in the recording. Given the
//! same clock readings (a `ManualClock` advanced by one period per cycle) and the same commands at the
//! same cycles, the engine is deterministic, so the replayed run executes the very same code paths as
//! the recorded one; a divergence is counted in [`ReplayBus::mismatches`] and reported.
//!
//! Replaying costs one array read per bus call, so the time of `Engine::cycle` on a `ReplayBus` is rtd's
//! control work (decode, unwrap, safety, profile, controller, feedforward, encode, state fill).

use core::time::Duration;

use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};

/// One answer of the recorded bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Answer {
    Recv(Result<Option<BusEvent>, BusError>),
    Wait(Result<bool, BusError>),
}

/// A bus that records what `inner` answers and what is sent to it.
#[derive(Debug)]
pub struct RecordBus<B> {
    /// The recorded bus.
    pub inner: B,
    answers: Vec<Answer>,
    sent: Vec<CanFrame>,
}

impl<B: CanBus> RecordBus<B> {
    /// Record `inner`.
    pub fn new(inner: B) -> Self {
        Self {
            inner,
            answers: Vec::new(),
            sent: Vec::new(),
        }
    }

    /// The replay of everything recorded so far.
    #[must_use]
    pub fn replay(&self) -> ReplayBus {
        ReplayBus {
            name: format!("replay:{}", self.inner.name()),
            answers: self.answers.clone(),
            sent: self.sent.clone(),
            answer_pos: 0,
            sent_pos: 0,
            mismatches: 0,
        }
    }
}

impl<B: CanBus> CanBus for RecordBus<B> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.sent.push(*frame);
        self.inner.send(frame)
    }

    fn flush(&mut self) -> Result<(), BusError> {
        self.inner.flush()
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        let r = self.inner.try_recv();
        self.answers.push(Answer::Recv(r));
        r
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        let r = self.inner.wait_rx(timeout);
        self.answers.push(Answer::Wait(r));
        r
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        self.inner.poll_fd()
    }

    fn name(&self) -> &str {
        self.inner.name()
    }
}

/// A bus that answers from a recording and checks the frames sent against it.
#[derive(Debug, Clone)]
pub struct ReplayBus {
    name: String,
    answers: Vec<Answer>,
    sent: Vec<CanFrame>,
    answer_pos: usize,
    sent_pos: usize,
    mismatches: u64,
}

impl ReplayBus {
    /// Calls or sent frames that differed from the recording (0: the replay ran the recorded paths).
    #[must_use]
    pub fn mismatches(&self) -> u64 {
        self.mismatches
    }

    fn next(&mut self) -> Option<Answer> {
        let a = self.answers.get(self.answer_pos).copied();
        self.answer_pos += 1;
        a
    }
}

impl CanBus for ReplayBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if self.sent.get(self.sent_pos) != Some(frame) {
            self.mismatches += 1;
        }
        self.sent_pos += 1;
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        match self.next() {
            Some(Answer::Recv(r)) => r,
            _ => {
                self.mismatches += 1;
                Ok(None)
            }
        }
    }

    fn wait_rx(&mut self, _timeout: Duration) -> Result<bool, BusError> {
        match self.next() {
            Some(Answer::Wait(r)) => r,
            _ => {
                self.mismatches += 1;
                Ok(false)
            }
        }
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        &self.name
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_can::bus::loopback;

    #[test]
    fn a_replay_answers_as_recorded_and_flags_a_different_send() {
        let (a, mut b) = loopback::pair(16);
        let mut rec = RecordBus::new(a);
        let f1 = CanFrame::new(0x80, &[1]).unwrap();
        let f2 = CanFrame::new(0x81, &[2]).unwrap();
        b.send(&f1).unwrap();
        rec.send(&f2).unwrap();
        assert!(rec.wait_rx(Duration::from_millis(10)).unwrap());
        assert_eq!(rec.try_recv().unwrap(), Some(BusEvent::Frame(f1)));
        assert_eq!(rec.try_recv().unwrap(), None);

        let mut rp = rec.replay();
        rp.send(&f2).unwrap();
        assert!(rp.wait_rx(Duration::ZERO).unwrap());
        assert_eq!(rp.try_recv().unwrap(), Some(BusEvent::Frame(f1)));
        assert_eq!(rp.try_recv().unwrap(), None);
        assert_eq!(rp.mismatches(), 0);
        rp.send(&f1).unwrap(); // nothing recorded here
        assert_eq!(rp.try_recv().unwrap(), None); // past the end
        assert_eq!(rp.mismatches(), 2);
    }
}
