//! rtd's own heartbeat as the CANopen master of a bus with drives ([`MasterBeat`]): the frame (0x700 + rtd's
//! node, NMT state operational), sent after the cycle's commands every so many cycles that its interval is the
//! configured producer time, so each drive's consumer (0x1016, written at boot) sees rtd alive, and a drive whose
//! master died quenches its torque by its abort connection option (0x6007).
//!
//! Counted in cycles, not read from a clock: a cycle that does not run (the RT thread stalled, the daemon dead)
//! sends no heartbeat, which is what the drives are to notice. No allocation.

use core::time::Duration;

use rtd_can::CanFrame;
use rtd_canopen::NodeId;
use rtd_canopen::heartbeat;
use rtd_canopen::nmt::NmtState;

use super::settings::MasterHeartbeat;

/// The heartbeat of one bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MasterBeat {
    frame: CanFrame,
    every: u32,
    left: u32,
}

impl MasterBeat {
    /// rtd's heartbeat `m` at control period `period`: every `heartbeat_ms / period` cycles (at least 1), the
    /// first in the first cycle. `None` for a node outside 1..=127 (the configuration refuses it first).
    #[must_use]
    pub fn new(m: MasterHeartbeat, period: Duration) -> Option<Self> {
        let node = NodeId::new(m.node)?;
        let producer = Duration::from_millis(u64::from(m.heartbeat_ms));
        let every = (producer.as_nanos() / period.as_nanos().max(1)).max(1);
        Some(Self {
            frame: heartbeat::encode(node, NmtState::Operational),
            every: u32::try_from(every).unwrap_or(u32::MAX),
            left: 0,
        })
    }

    /// This cycle's heartbeat, if one is due.
    #[inline]
    pub fn tick(&mut self) -> Option<CanFrame> {
        if self.left == 0 {
            self.left = self.every - 1;
            Some(self.frame)
        } else {
            self.left -= 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heartbeat_every_producer_time_in_cycles_the_first_at_once() {
        let m = MasterHeartbeat::DEFAULT;
        let mut b = MasterBeat::new(m, Duration::from_millis(1)).unwrap();
        let sent: Vec<usize> = (0..35).filter(|_| b.tick().is_some()).collect();
        assert_eq!(sent, [0, 10, 20, 30]);
        let mut b = MasterBeat::new(m, Duration::from_millis(1)).unwrap();
        assert_eq!(b.tick().unwrap().to_string(), "77F#05");
        // A period longer than the producer time: every cycle.
        let mut slow = MasterBeat::new(m, Duration::from_millis(20)).unwrap();
        assert!((0..5).all(|_| slow.tick().is_some()));
        assert_eq!(
            MasterBeat::new(MasterHeartbeat { node: 0, ..m }, Duration::from_millis(1)),
            None
        );
    }
}
