//! [`SimBus`]: an in-process [`CanBus`] with simulated joints on it.
//!
//! The daemon (or a test) is the only other node. Every frame it sends is seen by every joint at the
//! clock's `now`; a SYNC makes each joint advance its physics to `now` and queue its replies, which
//! [`CanBus::try_recv`] hands out once due (immediately, unless a latency or delay knob holds them).
//! The clock is injected: [`rtd_time::MonotonicClock`] for `rtd --sim`,
//! [`rtd_time::ManualClock`] for deterministic tests. The bus never sleeps, not even in
//! [`CanBus::wait_rx`]: a frame in flight is released by the clock ([`SimBus::next_event_at`] says when).
//!
//! Frames are delivered joint by joint in the order the joints were added, each joint's in release
//! order (not in CAN arbitration order across joints: the protocol does not depend on it). Queues are
//! allocated in [`SimBus::new`]; `send`/`try_recv` do not allocate. Bus-off is injected with
//! [`SimBus::set_bus_off`] and shows up as [`BusEvent::Error`].

use crate::cia402::SimDrive;
use crate::joint::SimJoint;
use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusErrorEvent, BusEvent, CanBus};
use rtd_time::{Clock, Nanos};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

/// Receive-queue slots per joint (a SYNC produces at most 3 frames per joint).
const RX_SLOTS_PER_JOINT: usize = 16;
/// Pending injected controller events.
const ERROR_QUEUE: usize = 8;

/// Counters of a [`SimBus`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SimBusStats {
    /// Frames the controller sent.
    pub tx_frames: u64,
    /// Frames delivered to the controller.
    pub rx_frames: u64,
    /// Frames lost because the receive queue was full.
    pub rx_overflows: u64,
    /// Sends refused while bus-off.
    pub tx_refused: u64,
}

/// An in-process bus between one controller and simulated joints.
pub struct SimBus {
    name: String,
    clock: Arc<dyn Clock>,
    joints: Vec<SimJoint>,
    drives: Vec<SimDrive>,
    rx: VecDeque<CanFrame>,
    rx_capacity: usize,
    errors: VecDeque<BusErrorEvent>,
    bus_off: bool,
    stats: SimBusStats,
}

impl core::fmt::Debug for SimBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SimBus")
            .field("name", &self.name)
            .field("joints", &self.joints.len())
            .field("rx_pending", &self.rx.len())
            .field("bus_off", &self.bus_off)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl SimBus {
    /// A bus named `"sim"` carrying `joints`, reading time from `clock`. Allocates all queues now.
    #[must_use]
    pub fn new(clock: Arc<dyn Clock>, joints: Vec<SimJoint>) -> Self {
        Self::with_name("sim", clock, joints)
    }

    /// As [`SimBus::new`] with a name for logs and statistics.
    #[must_use]
    pub fn with_name(name: &str, clock: Arc<dyn Clock>, joints: Vec<SimJoint>) -> Self {
        let rx_capacity = RX_SLOTS_PER_JOINT * joints.len().max(1);
        Self {
            name: name.to_owned(),
            clock,
            joints,
            drives: Vec::new(),
            rx: VecDeque::with_capacity(rx_capacity),
            rx_capacity,
            errors: VecDeque::with_capacity(ERROR_QUEUE),
            bus_off: false,
            stats: SimBusStats::default(),
        }
    }

    /// The joints, in the order given.
    #[must_use]
    pub fn joints(&self) -> &[SimJoint] {
        &self.joints
    }

    /// The joints, mutable (fault knobs, disturbances).
    pub fn joints_mut(&mut self) -> &mut [SimJoint] {
        &mut self.joints
    }

    /// Puts a simulated CiA 402 drive on the bus (at setup: the receive queue grows by its share).
    /// Drives see every frame after the joints, and their frames follow the joints'.
    pub fn add_drive(&mut self, drive: SimDrive) {
        self.drives.push(drive);
        self.rx_capacity += RX_SLOTS_PER_JOINT;
        self.rx.reserve(RX_SLOTS_PER_JOINT);
    }

    /// The simulated CiA 402 drives, in the order they were added.
    #[must_use]
    pub fn drives(&self) -> &[SimDrive] {
        &self.drives
    }

    /// The drives, to change their fault knobs.
    pub fn drives_mut(&mut self) -> &mut [SimDrive] {
        &mut self.drives
    }

    /// Counters.
    #[must_use]
    pub const fn stats(&self) -> SimBusStats {
        self.stats
    }

    /// Whether the controller is bus-off.
    #[must_use]
    pub const fn is_bus_off(&self) -> bool {
        self.bus_off
    }

    /// Puts the controller bus-off (sends fail with [`BusError::BusOff`], frames in flight are lost,
    /// [`BusErrorEvent::BusOff`] is reported) or restarts it ([`BusErrorEvent::Restarted`]).
    pub fn set_bus_off(&mut self, bus_off: bool) {
        if bus_off == self.bus_off {
            return;
        }
        self.bus_off = bus_off;
        if bus_off {
            self.rx.clear();
            for j in &mut self.joints {
                j.clear_transmit_queue();
            }
            for d in &mut self.drives {
                d.clear_transmit_queue();
            }
            self.inject_error(BusErrorEvent::BusOff);
        } else {
            self.inject_error(BusErrorEvent::Restarted);
        }
    }

    /// Queues a controller error report for [`CanBus::try_recv`] (dropped if 8 are already pending).
    pub fn inject_error(&mut self, event: BusErrorEvent) {
        if self.errors.len() < ERROR_QUEUE {
            self.errors.push_back(event);
        }
    }

    /// When the next frame in flight (a delayed reply) is released, by the bus clock; `None` if none is in
    /// flight (only a send can produce one). A deterministic caller jumps its clock there instead of sleeping.
    #[must_use]
    pub fn next_event_at(&self) -> Option<Nanos> {
        let joints = self.joints.iter().filter_map(SimJoint::next_release);
        joints
            .chain(self.drives.iter().filter_map(SimDrive::next_release))
            .min()
    }

    /// Moves every joint's due frames into the receive queue.
    fn collect(&mut self) {
        for joint in &mut self.joints {
            while let Some(frame) = joint.poll_transmit() {
                if self.bus_off {
                    continue;
                }
                if self.rx.len() < self.rx_capacity {
                    self.rx.push_back(frame);
                } else {
                    self.stats.rx_overflows += 1;
                }
            }
        }
        for drive in &mut self.drives {
            while let Some(frame) = drive.poll_transmit() {
                if self.bus_off {
                    continue;
                }
                if self.rx.len() < self.rx_capacity {
                    self.rx.push_back(frame);
                } else {
                    self.stats.rx_overflows += 1;
                }
            }
        }
    }

    /// Lets joints with a due deadline (delayed frame, watchdog) catch up with `now`.
    fn catch_up(&mut self, now: Nanos) {
        for joint in &mut self.joints {
            if joint.poll_deadline().is_some_and(|d| d <= now) {
                joint.advance_to(now);
            }
        }
        for drive in &mut self.drives {
            if drive.poll_deadline().is_some_and(|d| d <= now) {
                drive.advance_to(now);
            }
        }
        self.collect();
    }
}

impl CanBus for SimBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if self.bus_off {
            self.stats.tx_refused += 1;
            return Err(BusError::BusOff);
        }
        let now = self.clock.now();
        self.stats.tx_frames += 1;
        for joint in &mut self.joints {
            joint.handle_frame(now, frame);
        }
        for drive in &mut self.drives {
            drive.handle_frame(now, frame);
        }
        self.collect();
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        if let Some(e) = self.errors.pop_front() {
            return Ok(Some(BusEvent::Error(e)));
        }
        self.catch_up(self.clock.now());
        Ok(self.rx.pop_front().map(|f| {
            self.stats.rx_frames += 1;
            BusEvent::Frame(f)
        }))
    }

    /// Never sleeps: `Ok(true)` if an event is pending at the bus clock's `now`, else `Ok(false)` at once,
    /// whatever `timeout` (a delayed frame is released by the clock, not by waiting: a caller with a
    /// [`rtd_time::ManualClock`] moves it to [`SimBus::next_event_at`], one with a real clock calls
    /// again later). The bus has no [`CanBus::poll_fd`]: the RT loop never waits for it.
    fn wait_rx(&mut self, _timeout: Duration) -> Result<bool, BusError> {
        if !self.errors.is_empty() {
            return Ok(true);
        }
        self.catch_up(self.clock.now());
        Ok(!self.rx.is_empty())
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        &self.name
    }
}
