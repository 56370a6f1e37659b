//! The RT loop's waiting: one control cycle of the sans-I/O engine with the receive wait around it.
//!
//! [`cycle`] drives the engine's steps ([`Engine::begin`] → [`Engine::read_bus`] / `handle_frame` →
//! [`Engine::poll_deadline`] → [`Engine::finish`]) and owns the only wait of a cycle: one `ppoll(2)` over the
//! descriptors ([`CanBus::poll_fd`]) of every bus that still owes frames, with the time left to the engine's
//! deadline. Buses without a descriptor (the simulated bus) answer at once after the SYNC or not at all, so
//! they are drained and never waited for. Each event is stamped with the monotonic time read after the wake-up
//! that found it.
//!
//! Bounded: at most the expected frames + 8 wake-ups per cycle (a babbling bus cannot hold the cycle past its
//! window or spin it without end), and never past the deadline. No allocation (the descriptors sit in a
//! `MAX_BUSES` array on the stack), no lock, no log. It does not decide anything about frames: that is the
//! engine's.

use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use rtd_can::bus::CanBus;
use rtd_can::time::Nanos;
use rtd_ipc_types::{JointState, MAX_BUSES};

use crate::engine::{CycleReport, Engine};
use crate::rt::monotonic_now;

/// Wake-ups per cycle beyond the expected frames.
const EXTRA_WAKEUPS: usize = 8;

/// One control cycle at `now` (the cycle's wake-up) on `buses`, writing one state per joint into `states`.
pub fn cycle<B: CanBus>(
    engine: &mut Engine,
    now: Nanos,
    buses: &mut [B],
    states: &mut [JointState],
) -> CycleReport {
    engine.begin(now, buses);
    receive(engine, buses, now);
    engine.finish(Nanos(monotonic_now()), buses, states)
}

/// Hand the engine what arrives until every expected frame is in or its deadline passed.
fn receive<B: CanBus>(engine: &mut Engine, buses: &mut [B], mut at: Nanos) {
    for _ in 0..engine.expected_frames() + EXTRA_WAKEUPS {
        for (b, bus) in buses.iter_mut().enumerate() {
            engine.read_bus(at, b, bus);
        }
        let Some(deadline) = engine.poll_deadline() else {
            return;
        };
        let left = deadline.saturating_sub(Nanos(monotonic_now()));
        if left == Nanos::ZERO || !wait(engine, buses, left) {
            return;
        }
        at = Nanos(monotonic_now());
    }
}

/// One `ppoll` for at most `left` over the descriptors of the buses that still owe frames. False if there is
/// nothing to wait on (no such bus has a descriptor) or the wait failed: the caller stops waiting this cycle.
/// A timeout or `EINTR` is true: the caller drains and looks at the deadline again.
fn wait<B: CanBus>(engine: &Engine, buses: &[B], left: Nanos) -> bool {
    let mut fds = [None; MAX_BUSES];
    let mut n = 0;
    for (b, bus) in buses.iter().enumerate() {
        if let (true, Some(fd), Some(slot)) = (engine.awaits(b), bus.poll_fd(), fds.get_mut(n)) {
            *slot = Some(fd);
            n += 1;
        }
    }
    let Some(first) = fds.first().copied().flatten() else {
        return false;
    };
    // Unused entries repeat the first descriptor; only the first `n` are passed to the kernel.
    let mut poll: [PollFd<'_>; MAX_BUSES] = core::array::from_fn(|i| {
        PollFd::new(fds.get(i).copied().flatten().unwrap_or(first), PollFlags::POLLIN)
    });
    let Some(active) = poll.get_mut(..n) else {
        return false;
    };
    match ppoll(active, Some(TimeSpec::from_duration(left.as_duration())), None) {
        Ok(_) | Err(nix::errno::Errno::EINTR) => true,
        Err(_) => false,
    }
}
