//! The simulated drive's watch on its master: the heartbeat consumer that 0x1016:01 configures (rtd-canopen's
//! [`HeartbeatConsumer`]), and what 0x6007 (abort connection option code) says to do when the master falls
//! silent: fault, disable voltage, quick stop, or nothing.
//!
//! As CiA 301's consumer, it is armed by the master's first heartbeat after it is configured, so a drive whose
//! master has not started its heartbeat yet is not faulted. As CiA 402 drives do, the reaction applies only while
//! the power stage is on (operation enabled, or a quick stop under way): a drive that is already off has no
//! torque to quench. After a loss the consumer disarms, and re-arms on the next heartbeat. It decides; the drive
//! ([`super::SimDrive`]) acts.

use rtd_can::CanFrame;
use rtd_canopen::cia402::{ABORT_CONNECTION_DISABLE, ABORT_CONNECTION_FAULT, ABORT_CONNECTION_QUICK_STOP};
use rtd_canopen::heartbeat::{self, HeartbeatConsumer, HeartbeatStatus};
use rtd_time::Nanos;

/// What the drive does about a lost master.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reaction {
    /// 0x6007 = 1: to "fault" (EMCY 0x8130), until a fault reset.
    Fault,
    /// 0x6007 = 2: disable voltage.
    Disable,
    /// 0x6007 = 3: quick stop.
    QuickStop,
}

/// The master's heartbeat, as 0x1016:01 configures it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MasterGuard {
    entry: u32,
    consumer: Option<HeartbeatConsumer>,
    /// Losses seen since power-up.
    pub losses: u64,
}

impl MasterGuard {
    /// Follows a (possibly) new 0x1016:01 value: a changed entry rebuilds the consumer, disarmed.
    pub fn configure(&mut self, entry: u32) {
        if entry != self.entry {
            self.entry = entry;
            self.consumer =
                heartbeat::decode_consumer_entry(entry).map(|(n, t)| HeartbeatConsumer::new(n, t));
        }
    }

    /// Feeds a frame seen at `now` (the master's heartbeat arms and feeds the consumer).
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) {
        if let Some(c) = self.consumer.as_mut() {
            let _ = c.handle_frame(now, frame);
        }
    }

    /// When the master's loss shows (the first instant past its consumer time; `None` while disarmed or
    /// unconfigured): a caller that advances to it sees the loss.
    #[must_use]
    pub fn deadline(&self) -> Option<Nanos> {
        self.consumer.and_then(|c| c.deadline()).map(|d| d + Nanos(1))
    }

    /// At `now`: the reaction 0x6007 (`option`) asks for if the master has just been lost and the power stage
    /// is on; a loss disarms the consumer either way.
    pub fn check(&mut self, now: Nanos, option: i16, power_on: bool) -> Option<Reaction> {
        let c = self.consumer.as_mut()?;
        if !matches!(c.check(now), HeartbeatStatus::Lost { .. }) {
            return None;
        }
        c.reset();
        self.losses += 1;
        if !power_on {
            return None;
        }
        match option {
            ABORT_CONNECTION_FAULT => Some(Reaction::Fault),
            ABORT_CONNECTION_DISABLE => Some(Reaction::Disable),
            ABORT_CONNECTION_QUICK_STOP => Some(Reaction::QuickStop),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_canopen::NodeId;
    use rtd_canopen::nmt::NmtState;

    #[test]
    fn a_configured_guard_arms_on_the_first_heartbeat_and_reacts_once_per_loss() {
        let master = NodeId::new(127).unwrap();
        let hb = heartbeat::encode(master, NmtState::Operational);
        let ms = Nanos::from_millis;
        let mut g = MasterGuard::default();
        assert_eq!(g.check(ms(1000), 1, true), None, "unconfigured");
        g.configure(heartbeat::consumer_entry(master, 50));
        assert_eq!(
            g.check(ms(1000), 1, true),
            None,
            "not armed before the first heartbeat"
        );
        g.handle_frame(ms(1000), &hb);
        assert_eq!(g.deadline(), Some(ms(1050) + Nanos(1)));
        assert_eq!(g.check(ms(1050), 1, true), None, "within the consumer time");
        assert_eq!(g.check(ms(1051), 1, true), Some(Reaction::Fault));
        assert_eq!(g.check(ms(1100), 1, true), None, "disarmed after the loss");
        g.handle_frame(ms(1200), &hb);
        assert_eq!(
            g.check(ms(1300), 2, false),
            None,
            "power stage off: nothing to quench"
        );
        assert_eq!(g.losses, 2);
        g.handle_frame(ms(1400), &hb);
        assert_eq!(g.check(ms(1500), 3, true), Some(Reaction::QuickStop));
        g.configure(0);
        assert_eq!(g.deadline(), None);
    }
}
