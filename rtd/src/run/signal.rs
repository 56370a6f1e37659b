//! SIGTERM / SIGINT → a stop flag, without a signal handler.
//!
//! [`block_termination_signals`] blocks both signals in the calling thread *before any other thread is
//! spawned*, so every thread inherits the mask and no thread (in particular not the RT thread, and not
//! iceoryx2's own handlers) ever runs in signal context. A dedicated thread then takes them
//! synchronously with `sigwait` and sets the flag that the RT loop checks once per cycle. This needs
//! no `unsafe` and no async-signal-safety reasoning.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::thread::JoinHandle;

use nix::sys::signal::{SigSet, Signal};

fn termination_set() -> SigSet {
    let mut set = SigSet::empty();
    set.add(Signal::SIGTERM);
    set.add(Signal::SIGINT);
    set
}

/// Blocks SIGTERM and SIGINT in the calling thread (and so in every thread it spawns afterwards).
///
/// # Errors
/// `pthread_sigmask` failed.
pub fn block_termination_signals() -> nix::Result<()> {
    termination_set().thread_block()
}

/// Spawns the thread that waits for SIGTERM/SIGINT, records which one arrived in `last` and sets `stop`.
/// It stays parked in `sigwait` after that; it is not joined (the process exits around it).
///
/// # Errors
/// The thread could not be spawned.
pub fn spawn_waiter(stop: Arc<AtomicBool>, last: Arc<AtomicI32>) -> io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("rtd-signal".into())
        .stack_size(128 * 1024)
        .spawn(move || {
            let set = termination_set();
            loop {
                if let Ok(sig) = set.wait() {
                    last.store(sig as i32, Ordering::Release);
                    stop.store(true, Ordering::Release);
                }
            }
        })
}
