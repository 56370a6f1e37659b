//! What one joint sends: the current of this cycle, the motor command frame (enable, watchdog, clear request,
//! rolling counter) and the account of its sends.
//!
//! It does not decide the current (the loop and the fault reaction do) or whether the joint is enabled (the
//! drive state does); it encodes what they decided, and reports a joint whose commands the bus keeps refusing.

use core::time::Duration;

use rtd_can::CanFrame;
use rtd_can::protocol::{MotorCommand, NodeId};
use rtd_time::Nanos;

/// Command frames that carry `clear_faults` after a clear, during which the board's (not yet cleared) fault
/// bits are not re-latched: the command of the next cycle asks, the status of the one after shows the result.
pub(super) const BOARD_CLEAR_CYCLES: u8 = 3;

/// One joint's output side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Output {
    /// The current to command while closed loop, A.
    pub iq_a: f64,
    /// Whether the last command frame asked the motor board to enable.
    pub commanded_enable: bool,
    /// Cycles left during which commands carry `clear_faults` (see [`BOARD_CLEAR_CYCLES`]).
    pub board_clear_cycles: u8,
    counter: u8,
    last_tx_ok: Option<Nanos>,
}

impl Output {
    /// Nothing sent yet, zero current.
    pub(super) const fn new() -> Self {
        Self {
            iq_a: 0.0,
            commanded_enable: false,
            board_clear_cycles: 0,
            counter: 0,
            last_tx_ok: None,
        }
    }

    /// The command frame of this cycle for `node`: the current and enable if `closed_loop`, else zero current
    /// and disabled.
    pub(super) fn command_frame(
        &mut self,
        node: NodeId,
        closed_loop: bool,
        watchdog_ms: u16,
    ) -> Option<CanFrame> {
        self.commanded_enable = closed_loop;
        let iq = if closed_loop { self.iq_a } else { 0.0 };
        let clear = self.board_clear_cycles > 0;
        self.board_clear_cycles = self.board_clear_cycles.saturating_sub(1);
        #[allow(clippy::cast_possible_truncation)] // the wire carries f32 at 1 mA resolution
        let cmd = MotorCommand {
            iq_a: iq as f32,
            enable: closed_loop,
            clear_faults: clear,
            watchdog_ms,
            counter: self.counter,
        };
        self.counter = self.counter.wrapping_add(1);
        cmd.encode(node).ok()
    }

    /// Account for the command frame's send at `now`; true if the joint's commands have not gone out for longer
    /// than `timeout` (the `TxFailed` fault).
    pub(super) fn after_send(&mut self, now: Nanos, sent: bool, timeout: Duration) -> bool {
        if sent {
            self.last_tx_ok = Some(now);
            false
        } else {
            let since = now.saturating_sub(*self.last_tx_ok.get_or_insert(now));
            since.as_duration() > timeout
        }
    }
}
