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
use rtd_ipc_types::{JointState, MAX_BUSES};
use rtd_time::Nanos;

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

#[cfg(test)]
mod tests {
    //! The wait against a board on another thread, over rtd-can's loopback pair (its eventfd is the
    //! descriptor): answers that come 2 ms after the SYNC are waited for and used; a silent board ends the
    //! wait at the window's end, not earlier and not much later. Generous margins: the VM stalls threads.

    use super::*;
    use crate::engine::{EngineSettings, JointSettings, OverrunBudget};
    use core::time::Duration;
    use rtd_can::bus::loopback::{self, LoopbackBus};
    use rtd_joint_sim::{SimJoint, SimJointConfig};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    const PERIOD: Duration = Duration::from_millis(20);
    const WINDOW: Duration = Duration::from_millis(10);
    const ANSWER_AFTER: Duration = Duration::from_millis(2);

    fn engine() -> Engine {
        let mut joint = JointSettings::paper_wrist("j");
        // Slow enough for the turn counting at a 20 ms period.
        joint.limits.velocity_rad_s = 0.5;
        joint.observer = crate::engine::settings::ObserverSettings::off();
        let settings = EngineSettings {
            period: PERIOD,
            rx_window: WINDOW,
            joints: vec![joint],
            overrun_budget: OverrunBudget::DEFAULT,
        };
        Engine::new(&settings.validate().unwrap())
    }

    /// The boards on the far end: each frame goes to a simulated joint; its answers leave `ANSWER_AFTER`
    /// later, unless `silent`.
    fn board(mut far: LoopbackBus, silent: Arc<AtomicBool>, stop: Arc<AtomicBool>) {
        let mut joint = SimJoint::new(SimJointConfig::default()).unwrap();
        while !stop.load(Ordering::Acquire) {
            if !far.wait_rx(Duration::from_millis(1)).unwrap_or(false) {
                continue;
            }
            while let Ok(Some(rtd_can::bus::BusEvent::Frame(f))) = far.try_recv() {
                joint.handle_frame(Nanos(monotonic_now()), &f);
            }
            std::thread::sleep(ANSWER_AFTER);
            joint.advance_to(Nanos(monotonic_now()));
            while let Some(f) = joint.poll_transmit() {
                if !silent.load(Ordering::Acquire) {
                    let _ = far.send(&f);
                }
            }
        }
    }

    #[test]
    fn waits_for_answers_on_the_descriptor_and_gives_up_at_the_deadline() {
        let (near, far) = loopback::pair(64);
        assert!(near.poll_fd().is_some(), "the loopback end has a descriptor");
        let (silent, stop) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
        let thread = {
            let (silent, stop) = (silent.clone(), stop.clone());
            std::thread::spawn(move || board(far, silent, stop))
        };
        let mut engine = engine();
        let mut buses = [near];
        let mut states = [JointState::ZERO];
        let mut answered = 0;
        let mut allocations = 0;
        for _ in 0..20 {
            let now = Nanos(monotonic_now());
            let before = rtd_alloc_count::this_thread();
            let r = cycle(&mut engine, now, &mut buses, &mut states);
            allocations += (rtd_alloc_count::this_thread() - before).allocations;
            answered += u32::from(r.missed_frames == 0);
            assert!(r.rx_wait_ns < 2 * WINDOW.as_nanos() as u64, "{r:?}");
            std::thread::sleep(PERIOD - WINDOW);
            // What came after the window (a stalled board thread) is drained as late at the next begin.
        }
        // The answers come 2 ms after the SYNC, inside the 10 ms window: waited for, not missed (a few may
        // miss when the VM stalls the board thread).
        assert!(answered >= 15, "{answered} of 20 cycles had every frame");
        // The counting allocator of `rt_loop`'s tests is this test binary's global allocator.
        assert!(rtd_alloc_count::is_installed());
        assert_eq!(allocations, 0, "the ppoll wait allocates nothing");

        silent.store(true, Ordering::Release);
        std::thread::sleep(PERIOD);
        let now = Nanos(monotonic_now());
        let r = cycle(&mut engine, now, &mut buses, &mut states);
        assert_eq!(r.missed_frames, 2, "{r:?}");
        assert!(
            r.rx_wait_ns >= WINDOW.as_nanos() as u64,
            "waited out the window: {r:?}"
        );
        stop.store(true, Ordering::Release);
        thread.join().unwrap();
    }
}
