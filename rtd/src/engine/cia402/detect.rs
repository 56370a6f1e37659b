//! A CiA 402 joint's supervision checks, beside the boards' (`super::super::detect`): the heartbeat consumer,
//! EMCY, the drive's power state against the joint's, and TPDOs missing from the cycle. Each only fills the
//! cycle's [`FaultSet`]; the decision and the action are the cycle's, as for every fault.

use rtd_time::Nanos;

use super::super::detectors::FaultSet;
use super::super::runtime::JointRuntime;
use super::super::safety::Fault;
use super::wire::{self, PowerState};

impl JointRuntime {
    /// The drive's heartbeat silent for longer than its consumer timeout (since `started` before the first).
    pub(in crate::engine) fn drive_heartbeat_silent_ns(&self, now: Nanos, started: Nanos) -> Option<u64> {
        let link = self.cia402.as_ref()?;
        let last = link.last_heartbeat.map_or(started, |(at, _)| at);
        let silent = now.saturating_sub(last);
        (silent.as_duration() > link.settings.heartbeat_timeout).then_some(silent.as_nanos())
    }

    /// The CiA 402 checks of this cycle (nothing for a joint on the paper's boards).
    pub(in crate::engine) fn detect_drive(&mut self, now: Nanos, started: Nanos, faults: &mut FaultSet) {
        if self.cia402.is_none() {
            return;
        }
        if let Some(silent_ns) = self.drive_heartbeat_silent_ns(now, started) {
            faults.push(Fault::DriveHeartbeatLost { silent_ns });
        }
        let closed_loop = self.drive.is_closed_loop();
        // The fault reset's cycles (a clear): the drive's fault is not judged until they are over.
        let judged = self.output.board_clear_cycles == 0;
        let (resolver_fresh, motor_fresh) = (self.feedback.resolver_fresh, self.feedback.motor_fresh);
        let Some(link) = self.cia402.as_mut() else {
            return;
        };
        if let Some((code, register)) = link.pending_emcy.take()
            && judged
        {
            faults.push(Fault::DriveEmcy { code, register });
            link.latched_emcy.get_or_insert((code, register));
        }
        let state = link.power_state();
        // A clear's fault reset may take a slow drive longer than the boards' clearing cycles: its fault state
        // is judged again once it has left fault or the enable timeout has passed (then it latches again).
        let reset_over = !link.resetting(now);
        if reset_over {
            link.reset_until = None;
        }
        let out_of_operation = closed_loop
            && state != PowerState::OperationEnabled
            && (link.reached_enabled
                || link.enabled_since.is_some_and(|since| {
                    now.saturating_sub(since).as_duration() > link.settings.enable_timeout
                }));
        if (judged && reset_over && wire::is_fault(state)) || out_of_operation {
            faults.push(Fault::DriveState {
                statusword: link.statusword,
            });
        }
        if resolver_fresh && motor_fresh {
            link.missed_cycles = 0;
        } else if closed_loop {
            link.missed_cycles = link.missed_cycles.saturating_add(1);
            if link.missed_cycles >= link.settings.pdo_miss_cycles {
                faults.push(Fault::PdoMissing {
                    tpdo: if resolver_fresh { 2 } else { 1 },
                    cycles: link.missed_cycles,
                });
            }
        }
    }
}
