//! [`Engine`]: N joints on M buses, one control cycle at a time, sans-I/O: it reacts to the times and the
//! events it is handed and never reads a clock, sleeps or waits.
//!
//! # The cycle
//! The caller (the RT loop in `rtd::run::wait`, the rig in `rtd::rig`, a benchmark) drives it in four steps,
//! in the shape of quinn-proto's `Connection`:
//! 1. [`Engine::begin`]`(now, buses)`: drain what is pending on every bus (frames that missed the previous
//!    cycle's window count as *late* and are used if nothing newer arrives, error reports update the bus
//!    state), then send SYNC on every bus and flush it.
//! 2. [`Engine::handle_frame`]`(now, bus, event)` for every event the caller receives ([`Engine::read_bus`]
//!    drains one bus without blocking, bounded).
//! 3. [`Engine::poll_deadline`]: the end of the receive window (`EngineSettings::rx_window` after the
//!    cycle's `now`) while an expected frame (one resolver sample and one motor status per joint) is missing,
//!    `None` once all arrived. The caller waits for its buses until then, or not at all.
//! 4. [`Engine::finish`]`(now, buses, states)`: per joint count missed frames, detect faults (the loop's
//!    overruns against their budget, timeouts, board faults, bus state), run the loop (reference, feedback,
//!    feedforward, saturation), detect loop faults (following error, limits, saturation time, non-finite
//!    values) and react in the same cycle (zero current and a disable command); send one command frame per
//!    motor board (each re-arms the board's watchdog), fill the `JointState`s and flush the buses.
//!
//! Every decision of the cycle is taken at the `now` given to [`Engine::begin`] (the cycle's time, the one in
//! the states); a frame is stamped with the `now` of its [`Engine::handle_frame`]. [`Engine::cycle`] is the
//! four steps at one `now` without waiting (what arrived by then is what the cycle sees), for callers whose
//! buses answer at once (replayed recordings, benchmarks).
//!
//! No allocation, lock, log, format, clock read or blocking happens in any method but [`Engine::new`]: all
//! state is allocated there.

use core::time::Duration;

use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::protocol::{self, MessageKind};
use rtd_ipc_types::{BusCounters, JointCanCounters, JointState};
use rtd_time::Nanos;

use super::bus::BusSlot;
use super::cia402;
use super::cycle::{ControlTotals, CycleInputs};
use super::detectors::FaultSet;
use super::dispatch;
use super::multiturn::{HomingRecord, RestoreOutcome};
use super::runtime::JointRuntime;
use super::safety::{Fault, FaultPolicy};
use super::timing::{OverrunWindow, TimingMonitor};
use super::valid::ValidSettings;

/// What one cycle did, for the shell's statistics and persistence.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CycleReport {
    /// The cycle's sequence number (the one written into the states).
    pub seq: u64,
    /// Faults newly latched this cycle (count over all joints).
    pub new_faults: u32,
    /// Expected frames that did not arrive in this cycle's window (over all joints).
    pub missed_frames: u32,
    /// Bit `j` set: joint `j`'s homing changed (set-zero, restore decided); persist `homing_record(j)`.
    pub homing_changed: u64,
    /// Time from [`Engine::begin`] to [`Engine::finish`], ns (by the times the caller gave): the SYNC and the
    /// wait for the boards' frames.
    pub rx_wait_ns: u64,
}

/// Receive passes of [`Engine::cycle`] beyond the expected frames, so a babbling bus cannot keep the cycle busy.
const EXTRA_PASSES: usize = 8;

/// The control engine. Built at startup; every method but [`Engine::new`] is allocation-free.
pub struct Engine {
    period: Duration,
    rx_window: Duration,
    pub(super) joints: Vec<JointRuntime>,
    pub(super) buses: Vec<BusSlot>,
    policy: FaultPolicy,
    pub(super) timing: TimingMonitor,
    seq: u64,
    pub(super) started: Option<Nanos>,
    /// Stop events handled ([`Engine::handle_stop`]).
    pub(super) stop_events: u64,
    /// The `now` of the running cycle's [`Engine::begin`], until its [`Engine::finish`].
    cycle_now: Option<Nanos>,
}

impl core::fmt::Debug for Engine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Engine")
            .field("period", &self.period)
            .field("joints", &self.joints.len())
            .field("buses", &self.buses.len())
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

impl Engine {
    /// Build the engine from validated settings (startup: allocates every buffer). Every rule was checked by
    /// [`super::EngineSettings::validate`], so this cannot fail.
    #[must_use]
    pub fn new(valid: &ValidSettings) -> Self {
        let settings = valid.settings();
        let period_s = settings.period.as_secs_f64();
        let mut buses: Vec<BusSlot> = Vec::new();
        let mut joints = Vec::with_capacity(settings.joints.len());
        for (j, (js, built)) in settings.joints.iter().zip(valid.joints()).enumerate() {
            while buses.len() <= js.bus {
                buses.push(BusSlot::new());
            }
            if let (Some(bus), Ok(index)) = (buses.get_mut(js.bus), u8::try_from(j)) {
                // Validation claimed the same ids on the same buses: both claims succeed.
                if let Some(drive) = js.drive.cia402() {
                    bus.claim(MessageKind::MotorStatus, built.motor, index);
                    bus.drives += 1;
                    if bus.master.is_none() {
                        bus.master = drive
                            .master
                            .and_then(|m| cia402::master::MasterBeat::new(m, settings.period));
                    }
                } else {
                    bus.claim(MessageKind::ResolverSample, built.resolver, index);
                    bus.claim(MessageKind::MotorStatus, built.motor, index);
                    bus.boards += 1;
                }
            }
            joints.push(JointRuntime::new(
                js.clone(),
                built.motor,
                built.control.clone(),
                period_s,
            ));
        }
        for (b, bus) in buses.iter_mut().enumerate() {
            bus.expected = joints.iter().filter(|j| j.settings.bus == b).count() * 2;
        }
        Self {
            period: settings.period,
            rx_window: settings.rx_window,
            joints,
            buses,
            policy: FaultPolicy,
            timing: TimingMonitor::new(settings.overrun_budget),
            seq: 0,
            started: None,
            stop_events: 0,
            cycle_now: None,
        }
    }

    /// Number of joints.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Number of buses the joints use (the `buses` slices given to a cycle must be at least this long).
    #[must_use]
    pub fn bus_count(&self) -> usize {
        self.buses.len()
    }

    /// Offer joint `joint` a persisted homing record before the first cycle; it is checked against the first
    /// live resolver reading (see [`super::multiturn::PositionTracker::restore`]). Returns false for an unknown joint
    /// or if the joint already has a position.
    pub fn restore_homing(&mut self, joint: usize, record: HomingRecord, tolerance_counts: u16) -> bool {
        self.joints
            .get_mut(joint)
            .is_some_and(|j| j.tracker.restore(record, tolerance_counts))
    }

    /// The record to persist for joint `joint` (offset, current turn count and motor angle), if it is homed.
    #[must_use]
    pub fn homing_record(&self, joint: usize) -> Option<HomingRecord> {
        self.joints.get(joint).and_then(|j| j.tracker.record())
    }

    /// The outcome of the stored-record check for joint `joint`, once decided.
    #[must_use]
    pub fn restore_outcome(&self, joint: usize) -> Option<RestoreOutcome> {
        self.joints.get(joint).and_then(|j| j.restore_outcome)
    }

    /// The first fault latched on joint `joint` since its last clear, with its values.
    #[must_use]
    pub fn first_fault(&self, joint: usize) -> Option<Fault> {
        self.joints.get(joint).and_then(|j| j.latch.first())
    }

    /// The loop's overruns within the window when joint `joint`'s first fault latched (`None`: none, or no
    /// fault): a stall that ended in another fault shows here.
    #[must_use]
    pub fn first_fault_overruns(&self, joint: usize) -> Option<OverrunWindow> {
        self.joints
            .get(joint)
            .and_then(|j| j.latch.overruns_before_first())
    }

    /// One overrun of the loop, reported by the shell's cycle timer after the cycle that ran late: at `at`
    /// (the cycle's wake-up), finished `late_ns` after its due time, `skipped` periods skipped. The next cycles
    /// judge the window against the budget (the `overrun` warning, the `timing` fault). Allocation-free.
    pub fn record_overrun(&mut self, at: Nanos, late_ns: u64, skipped: u64) {
        self.timing.record(at, late_ns, skipped);
        let window = self.timing.window(at);
        for j in &mut self.joints {
            j.latch.overrun_in_cycle(at, window);
        }
    }

    /// The loop's overruns within the window ending at `now`.
    #[must_use]
    pub fn overruns(&self, now: Nanos) -> OverrunWindow {
        self.timing.window(now)
    }

    /// Cumulative CAN counters of joint `joint`.
    #[must_use]
    pub fn joint_counters(&self, joint: usize) -> Option<JointCanCounters> {
        self.joints.get(joint).map(|j| j.counters)
    }

    /// Cumulative counters of bus `bus`.
    #[must_use]
    pub fn bus_counters(&self, bus: usize) -> Option<BusCounters> {
        self.buses.get(bus).map(|b| b.counters)
    }

    /// Step 1 of a cycle at `now` (the cycle's time, read once by the caller) on `buses` (indexed as in the
    /// joints' settings): drain what is pending as late, then send and flush SYNC on every bus in use.
    pub fn begin<B: CanBus>(&mut self, now: Nanos, buses: &mut [B]) {
        self.seq = self.seq.wrapping_add(1);
        self.started.get_or_insert(now);
        self.cycle_now = None;
        // Whatever is pending now arrived after the previous window: late.
        for (b, bus) in buses.iter_mut().enumerate().take(self.buses.len()) {
            self.read_bus(now, b, bus);
        }
        for j in &mut self.joints {
            j.begin_cycle();
        }
        for (b, bus) in buses.iter_mut().enumerate() {
            let Some(slot) = self.buses.get_mut(b) else { break };
            if slot.expected == 0 {
                continue;
            }
            let frame = if slot.boards == 0 {
                cia402::wire::sync()
            } else {
                protocol::Sync {
                    counter: slot.sync_counter,
                }
                .encode()
            };
            slot.sync_counter = slot.sync_counter.wrapping_add(1);
            slot.send(bus, &frame);
            // A batching transport (CAN over UDP) sends the SYNC now: the answers are awaited next.
            slot.flush(bus);
        }
        self.cycle_now = Some(now);
    }

    /// Step 2: one event received at `now` on bus `bus`. Outside a cycle (before [`Self::begin`] or after
    /// [`Self::finish`]) a frame counts as late.
    #[inline]
    pub fn handle_frame(&mut self, now: Nanos, bus: usize, event: BusEvent) {
        let late = self.cycle_now.is_none();
        match event {
            // By reference into the event: moving the frame out first copied it with an 8-byte load over the
            // transport's narrower stores, a store-to-load forwarding stall on every frame (7 % of
            // `Engine::cycle` in `perf` of `rtd-bench cost`, issue 13).
            BusEvent::Frame(ref frame) => {
                if let Some(slot) = self.buses.get_mut(bus) {
                    dispatch::frame(slot, &mut self.joints, frame, now, late);
                }
            }
            BusEvent::Error(e) => {
                if let Some(slot) = self.buses.get_mut(bus) {
                    slot.on_error(e);
                }
            }
        }
    }

    /// Drain what bus `b` has pending without blocking, each event through [`Self::handle_frame`] at `now`;
    /// bounded (4 × the bus's expected frames + 16), so a bus delivering without end cannot hold the caller.
    /// Returns the number of events handled.
    pub fn read_bus<B: CanBus>(&mut self, now: Nanos, b: usize, bus: &mut B) -> usize {
        let bound = self.buses.get(b).map_or(0, |s| 4 * s.expected + 16);
        for n in 0..bound {
            match bus.try_recv() {
                Ok(Some(event)) => self.handle_frame(now, b, event),
                Ok(None) | Err(_) => return n,
            }
        }
        bound
    }

    /// Step 3: until when the caller should wait for frames: the end of the receive window while an expected
    /// frame is missing, `None` once every expected frame arrived (or outside a cycle).
    #[must_use]
    pub fn poll_deadline(&self) -> Option<Nanos> {
        let now = self.cycle_now?;
        let missing = self.joints.iter().any(|j| j.missing() > 0);
        missing.then(|| now.saturating_add_duration(self.rx_window))
    }

    /// Whether bus `b` still owes frames in this cycle (the caller waits on those buses only).
    #[must_use]
    pub fn awaits(&self, b: usize) -> bool {
        self.cycle_now.is_some() && self.missing_on(b) > 0
    }

    /// Frames expected per cycle over all buses (two per joint).
    #[must_use]
    pub fn expected_frames(&self) -> usize {
        self.buses.iter().map(|b| b.expected).sum()
    }

    /// Step 4, at `now` (when the wait ended): control, command frames, one state per joint into `states`
    /// (extra entries are left alone), flush. The decisions are taken at the `now` of [`Self::begin`]; without a
    /// `begin`, at this `now`.
    pub fn finish<B: CanBus>(
        &mut self,
        now: Nanos,
        buses: &mut [B],
        states: &mut [JointState],
    ) -> CycleReport {
        let at = self.cycle_now.take().unwrap_or(now);
        let started = *self.started.get_or_insert(at);
        let mut report = CycleReport {
            seq: self.seq,
            rx_wait_ns: now.saturating_sub(at).as_nanos(),
            ..CycleReport::default()
        };
        let overruns = self.timing.window(at);
        let mut totals = ControlTotals::default();
        let mut faults = FaultSet::default();
        for (j, slot) in self.joints.iter_mut().enumerate() {
            let bus_index = slot.settings.bus;
            let condition = self
                .buses
                .get(bus_index)
                .map(|b| b.condition_for(slot.motor_node, at))
                .unwrap_or_default();
            let inputs = CycleInputs {
                now: at,
                seq: self.seq,
                started,
                bus: condition,
                overruns,
                joint: j,
            };
            slot.control(inputs, &mut faults, &self.policy, &mut totals);
            let cmd = slot.command_frame();
            if let (Some(bus), Some(bslot)) = (buses.get_mut(bus_index), self.buses.get_mut(bus_index)) {
                let sent = cmd.is_some_and(|frame| bslot.send(bus, &frame));
                slot.after_send(at, sent, &self.policy, &mut report.new_faults);
            }
            if let Some(state) = states.get_mut(j) {
                slot.fill_state(self.seq, at, state);
            }
        }
        report.new_faults = report.new_faults.saturating_add(totals.new_faults);
        report.missed_frames = totals.missed;
        report.homing_changed = totals.homing_changed;
        // rtd's own CANopen heartbeat, after the commands (it does not delay the replies in the receive window).
        for (bus, slot) in buses.iter_mut().zip(&mut self.buses) {
            if let Some(heartbeat) = slot.master.as_mut().and_then(cia402::master::MasterBeat::tick) {
                slot.send(bus, &heartbeat);
            }
        }
        // Batching transports (CAN over UDP) send the cycle's commands now, not next cycle.
        self.flush(buses);
        report
    }

    /// One whole cycle at `now` without waiting: [`Self::begin`], [`Self::read_bus`] on every bus until every
    /// expected frame arrived or nothing more is pending (bounded), [`Self::finish`]. For buses that answer at
    /// once (a replayed recording, a benchmark); a caller with real buses waits on them between the steps.
    pub fn cycle<B: CanBus>(
        &mut self,
        now: Nanos,
        buses: &mut [B],
        states: &mut [JointState],
    ) -> CycleReport {
        self.begin(now, buses);
        for _ in 0..self.expected_frames() + EXTRA_PASSES {
            let mut got = 0;
            for (b, bus) in buses.iter_mut().enumerate().take(self.buses.len()) {
                got += self.read_bus(now, b, bus);
            }
            if got == 0 || self.poll_deadline().is_none() {
                break;
            }
        }
        self.finish(now, buses, states)
    }

    /// Flush every bus once (a no-op for transports that send each frame at once).
    fn flush<B: CanBus>(&mut self, buses: &mut [B]) {
        for (bus, bslot) in buses.iter_mut().zip(self.buses.iter_mut()) {
            bslot.flush(bus);
        }
    }

    /// Command zero current and disable on every motor board (shutdown, or SIGTERM). Latches nothing.
    pub fn shutdown<B: CanBus>(&mut self, _now: Nanos, buses: &mut [B]) {
        for slot in &mut self.joints {
            slot.force_disable();
            let bus_index = slot.settings.bus;
            if let (Some(frame), Some(bus), Some(bslot)) = (
                slot.command_frame(),
                buses.get_mut(bus_index),
                self.buses.get_mut(bus_index),
            ) {
                bslot.send(bus, &frame);
            }
        }
        self.flush(buses);
    }

    fn missing_on(&self, b: usize) -> usize {
        self.joints
            .iter()
            .filter(|j| j.settings.bus == b)
            .map(JointRuntime::missing)
            .sum()
    }
}
