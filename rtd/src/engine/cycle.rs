//! One joint's control step, top to bottom as the README's architecture diagram draws it:
//!
//! 1. **Detect the conditions** ([`JointRuntime::detect_conditions`]): the loop's timing, missed frames, feedback
//!    silence, board faults and state, frame errors, the bus, into this cycle's [`FaultSet`] and warnings.
//! 2. **The stream's setpoint** of this cycle, if one is pending, through its gate (refused while a fault was
//!    found or the joint is not enabled).
//! 3. **The loop** ([`JointRuntime::run_loop`]), only while closed loop and nothing was found: reference,
//!    K_r + feedforward + observer, then the loop checks ([`JointRuntime::detect_loop`]).
//! 4. **One decision, one action** ([`JointRuntime::react`]): the policy's reaction to the set; every fault
//!    latches, and (today, for every fault) the drive faults and the current of *this* cycle's command is zero.
//! 5. **An open loop rests**: disabled or faulted, no current, the reference follows the measurement (bumpless
//!    re-enable), the loop checks' history restarts.
//! 6. **Bookkeeping**: the stream claim's lapse, the warnings, the homing record to persist.
//!
//! The command frame and the state follow in [`JointRuntime::command_frame`] and [`JointRuntime::fill_state`].

use rtd_ipc_types::{MotionKind, WarningBits};
use rtd_time::Nanos;

use super::bus::BusCondition;
use super::cia402::Cia402Mode;
use super::detectors::FaultSet;
use super::joint::LoopOutput;
use super::runtime::JointRuntime;
use super::safety::{FaultPolicy, Reaction};
use super::timing::OverrunWindow;

/// What the joints' [`JointRuntime::control`] steps of one cycle report to the engine, summed in place.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct ControlTotals {
    /// Faults newly latched.
    pub new_faults: u32,
    /// Expected frames missing this cycle.
    pub missed: u32,
    /// Bit `j` set: joint `j`'s homing changed (restore decided, set-zero).
    pub homing_changed: u64,
}

/// What the engine knows of this cycle that the joint does not.
#[derive(Clone, Copy, Debug)]
pub(super) struct CycleInputs {
    /// The cycle's time.
    pub now: Nanos,
    /// The cycle's sequence number (the one its states carry).
    pub seq: u64,
    /// The engine's first cycle time (feedback ages count from it until the first frame).
    pub started: Nanos,
    /// The joint's bus now.
    pub bus: BusCondition,
    /// The loop's overruns within the window now.
    pub overruns: OverrunWindow,
    /// The joint's index (its bit in [`ControlTotals::homing_changed`]).
    pub joint: usize,
}

impl JointRuntime {
    /// Step 4 of the engine's cycle for this joint (see the module's list): its new faults, missed frames and
    /// homing change are added to `totals` in place. (Returned as a small struct and added by the caller, the
    /// two `u32` counts were read back as one 8-byte load over two 4-byte stores, a store-to-load forwarding stall
    /// on every joint of every cycle: 2 % of `Engine::cycle` in `perf`, issue 13.)
    ///
    /// `faults` is the engine's scratch set, emptied here: one set for every joint instead of a fresh one per step,
    /// whose 16 slots were initialised on every step (17 instructions per joint and cycle in callgrind; 10 fewer
    /// per joint and cycle in all at 64 joints, docs/benchmarks.md, issue 13).
    pub(super) fn control(
        &mut self,
        cycle: CycleInputs,
        faults: &mut FaultSet,
        policy: &FaultPolicy,
        totals: &mut ControlTotals,
    ) {
        let now = cycle.now;
        (self.cycle_at, self.overruns) = (now, cycle.overruns);
        faults.clear();
        let mut warnings = WarningBits::empty();

        let missed = self.detect_conditions(now, cycle.started, cycle.bus, faults, &mut warnings);
        if let Some(pending) = self.stream.take_pending() {
            if faults.is_empty() {
                self.apply_setpoint(now, cycle.seq, pending);
            } else {
                self.counters.setpoints_refused = self.counters.setpoints_refused.wrapping_add(1);
            }
        }
        if self.drive.is_closed_loop() && faults.is_empty() {
            self.run_loop(now, cycle.started, faults, &mut warnings);
        }
        let new_faults = self.react(faults, policy);
        if !self.drive.is_closed_loop() {
            self.rest(now);
        }

        self.stream.check_lapse(now, self.motion.is_moving());
        if !self.tracker.is_homed() {
            warnings.insert(WarningBits::NOT_HOMED);
        }
        self.warnings = warnings;
        totals.new_faults = totals.new_faults.saturating_add(new_faults);
        totals.missed = totals.missed.saturating_add(missed);
        if self.take_homing_changed() {
            totals.homing_changed |= 1u64
                .checked_shl(u32::try_from(cycle.joint).unwrap_or(u32::MAX))
                .unwrap_or(0);
        }
    }

    /// The closed loop: the reference of this cycle, the loop's current, its checks.
    fn run_loop(&mut self, now: Nanos, started: Nanos, faults: &mut FaultSet, warnings: &mut WarningBits) {
        let Some(position) = self.tracker.position_rad() else {
            // Enabled without a position cannot happen (enable needs one); treat it as lost feedback.
            let silent_ns = now.saturating_sub(started).as_nanos();
            faults.push(self.position_lost(silent_ns));
            return;
        };
        let (reference, w) = self.motion.update(now, &self.motion_limits());
        warnings.insert(w);
        let torque_a = if self.motion.kind() == MotionKind::Stream {
            self.stream.torque_current_a
        } else {
            0.0
        };
        let out = match self.cia402.as_mut() {
            // CSP: the drive closes the loop on the reference; rtd's K_r does not run.
            Some(link) if link.settings.mode == Cia402Mode::Csp => {
                link.position_error_rad = reference.position_rad - position;
                LoopOutput::idle(reference.is_finite())
            }
            _ => self.control.step_with_current(&reference, position, torque_a),
        };
        self.output.iq_a = out.iq_a;
        self.detect_loop(now, &reference, position, &out, faults, warnings);
    }

    /// One policy decision over `faults` and its action; every fault latches. Returns the faults newly latched.
    pub(super) fn react(&mut self, faults: &FaultSet, policy: &FaultPolicy) -> u32 {
        // Nearly every cycle finds nothing: skip the latch walk and the policy (callgrind: 36 instructions per
        // joint and cycle of the replayed move, issue 13).
        if faults.is_empty() {
            return 0;
        }
        let mut new = 0;
        for fault in faults.iter() {
            new += u32::from(self.latch.latch(fault, self.cycle_at, self.overruns));
        }
        match policy.decide_all(faults.iter()) {
            Some(Reaction::Disable) => {
                self.drive = self.drive.fault();
                self.output.iq_a = 0.0;
            }
            None => {}
        }
        new
    }

    /// Disabled or faulted: no current, the reference follows the measurement, the loop checks restart.
    fn rest(&mut self, now: Nanos) {
        self.output.iq_a = 0.0;
        self.motion.reset_to(self.tracker.position_rad().unwrap_or(0.0));
        self.detectors.restart_loop_checks(now);
    }

    /// Whether the homing record should be persisted now. The persisted record holds the turn count: report it
    /// again whenever the joint comes to rest on another turn, so a restart finds the current count (a crash in
    /// the middle of a move leaves the count of the last rest; the restore check then sees a different motor
    /// angle and starts unhomed).
    fn take_homing_changed(&mut self) -> bool {
        if let Some(record) = self.tracker.record()
            && self.persisted_turns != Some(record.turns)
            && (self.homing_changed || !self.motion.is_moving())
        {
            self.persisted_turns = Some(record.turns);
            self.homing_changed = true;
        }
        core::mem::take(&mut self.homing_changed)
    }
}
