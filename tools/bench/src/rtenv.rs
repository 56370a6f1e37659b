//! Running a measurement on a thread set up by rtd's own RT code (`rtd::rt::setup`).
//!
//! Every timed loop of the harness runs on a fresh thread that first applies the requested scheduling
//! through [`rtd::rt::setup::apply_to_current_thread`] (the function the daemon's RT thread calls), in
//! `Warn` strictness: a refusal (no root / `CAP_SYS_NICE`) is recorded and the run continues under
//! `SCHED_OTHER`, labelled as such. It does not decide which settings to use; the CLI does.

use std::thread;

use rtd::rt::setup::{RT_STACK_BYTES, apply_to_current_thread, current_policy, set_affinity};
use rtd::rt::{RtThreadSettings, Strictness};
use serde::Serialize;

/// Scheduling wanted for a measurement thread.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sched {
    /// `Some(prio)`: `SCHED_FIFO` at `prio` (1..=99); `None`: stay `SCHED_OTHER`.
    pub fifo_priority: Option<u8>,
    /// CPU to pin to; `None` leaves the affinity alone.
    pub cpu: Option<usize>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` first (as `cyclictest -m` and the daemon do).
    pub lock_memory: bool,
}

/// What the kernel actually gave the thread (read back), for the report's labels.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SchedLabel {
    /// `"SCHED_FIFO"` or `"SCHED_OTHER"`.
    pub policy: String,
    /// Priority read back (0 under `SCHED_OTHER`).
    pub priority: i32,
    /// CPU pinned to, if any and if it stuck.
    pub cpu: Option<usize>,
    /// Memory locked.
    pub memory_locked: bool,
    /// Refusals from rtd's RT setup (their `Display`, which names the fix); empty when all applied.
    pub refused: Vec<String>,
}

impl SchedLabel {
    /// Short human label, e.g. `SCHED_FIFO 80, CPU 1` or `SCHED_OTHER (FIFO refused)`.
    #[must_use]
    pub fn short(&self) -> String {
        let mut s = if self.policy == "SCHED_FIFO" {
            format!("SCHED_FIFO {}", self.priority)
        } else {
            "SCHED_OTHER".to_owned()
        };
        if let Some(c) = self.cpu {
            s.push_str(&format!(", CPU {c}"));
        }
        if !self.refused.is_empty() {
            s.push_str(" (refused: ");
            s.push_str(&self.refused.join("; "));
            s.push(')');
        }
        s
    }
}

/// Applies `sched` to the calling thread with rtd's setup code and reports what stuck.
pub fn apply(sched: &Sched) -> SchedLabel {
    let mut refused = Vec::new();
    let cpus: Vec<usize> = sched.cpu.into_iter().collect();
    let (fifo, memory_locked, affinity) = match sched.fifo_priority {
        Some(priority) => {
            let settings = RtThreadSettings {
                priority,
                cpus,
                lock_memory: sched.lock_memory,
            };
            match apply_to_current_thread(&settings, Strictness::Warn, |e| refused.push(e.to_string())) {
                Ok(st) => (st.fifo, st.memory_locked, st.affinity),
                Err(e) => {
                    refused.push(e.to_string());
                    (false, false, false)
                }
            }
        }
        None => {
            let mut locked = false;
            if sched.lock_memory {
                match rtd::rt::setup::lock_memory() {
                    Ok(()) => locked = true,
                    Err(e) => refused.push(e.to_string()),
                }
            }
            rtd::rt::setup::prefault_stack();
            let aff = match set_affinity(&cpus) {
                Ok(()) => true,
                Err(e) if !cpus.is_empty() => {
                    refused.push(e.to_string());
                    false
                }
                Err(_) => true,
            };
            (false, locked, aff)
        }
    };
    let (policy, priority) = current_policy().unwrap_or((libc::SCHED_OTHER, 0));
    let policy = if fifo && policy == libc::SCHED_FIFO {
        "SCHED_FIFO"
    } else {
        "SCHED_OTHER"
    };
    SchedLabel {
        policy: policy.to_owned(),
        priority,
        cpu: if affinity { sched.cpu } else { None },
        memory_locked,
        refused,
    }
}

/// Runs `f` on a new thread (rtd's RT stack size) after applying `sched`, and returns its result with
/// the label of what was applied.
///
/// # Errors
/// The thread could not be spawned, or `f` panicked.
pub fn run_on<T: Send + 'static>(
    sched: &Sched,
    f: impl FnOnce() -> T + Send + 'static,
) -> anyhow::Result<(SchedLabel, T)> {
    let sched = sched.clone();
    let handle = thread::Builder::new()
        .name("rtd-bench-rt".into())
        .stack_size(RT_STACK_BYTES.max(2 * 1024 * 1024))
        .spawn(move || {
            let label = apply(&sched);
            (label, f())
        })?;
    handle
        .join()
        .map_err(|_| anyhow::anyhow!("the measurement thread panicked"))
}
