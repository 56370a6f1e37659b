//! Applying and verifying the RT settings: `mlockall`, a prefaulted stack, `SCHED_FIFO` at a priority, CPU
//! affinity — on the calling (RT) thread only.
//!
//! Order matters (api-notes §3–5): `mlockall(MCL_CURRENT | MCL_FUTURE)` locks every mapping that exists
//! *and every later one*, including thread stacks. Under a small `RLIMIT_MEMLOCK` a thread spawned after it
//! fails with `EAGAIN`. `run` therefore spawns every non-RT thread first and calls [`lock_memory`] from the
//! RT thread, which itself has a small explicit stack ([`RT_STACK_BYTES`]).
//!
//! `set_current_thread_priority` of thread-priority keeps the current policy (under `SCHED_OTHER` it only
//! renices), so the policy is set explicitly with `set_thread_priority_and_policy` and then read back with
//! `sched_getscheduler`/`sched_getparam`/`sched_getaffinity`: a success code is not trusted.

use nix::errno::Errno;
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit};
use nix::unistd::Pid;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

use super::sys;

/// Stack size of the RT thread, bytes. Small on purpose: under `MCL_FUTURE` the whole stack is locked.
pub const RT_STACK_BYTES: usize = 512 * 1024;

/// How much of the RT thread's stack [`prefault_stack`] touches, bytes (the rest of it is never used by
/// the cycle; the engine keeps its state on the heap, allocated at startup).
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// What to do when the kernel refuses an RT setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Strictness {
    /// Refuse to run: the daemon exits with a message naming the fix. The default with real buses.
    Fail,
    /// Run anyway without the refused setting and label the daemon as degraded in its logs and status.
    /// The default only under `--sim`.
    Warn,
}

/// The RT settings of the control thread (already validated by the config).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RtThreadSettings {
    /// `SCHED_FIFO` priority, 1..=99.
    pub priority: u8,
    /// CPUs the RT thread may run on (indices as in `/proc/cpuinfo`); empty = leave the affinity alone.
    pub cpus: Vec<usize>,
    /// Lock all memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    pub lock_memory: bool,
}

/// Why an RT setting could not be applied or did not stick. `Display` names the fix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RtSetupError {
    /// `mlockall` failed (`ENOMEM`: the mappings exceed `RLIMIT_MEMLOCK`; `EPERM`: no right to lock).
    #[error(
        "mlockall(MCL_CURRENT|MCL_FUTURE) failed: {errno}; raise the limit (systemd: LimitMEMLOCK=infinity, \
         shell: ulimit -l unlimited) or grant CAP_IPC_LOCK"
    )]
    MemoryLock {
        /// The errno of `mlockall`.
        errno: Errno,
    },
    /// `pthread_setschedparam(SCHED_FIFO)` was refused.
    #[error(
        "SCHED_FIFO priority {priority} refused: {errno}; grant it with systemd LimitRTPRIO={priority} \
         (or ulimit -r {priority}) or CAP_SYS_NICE (AmbientCapabilities=CAP_SYS_NICE)"
    )]
    Scheduler {
        /// The requested priority.
        priority: u8,
        /// The errno returned (`EPERM` without the right).
        errno: Errno,
    },
    /// `RLIMIT_MEMLOCK` is finite and `CAP_IPC_LOCK` is missing. `mlockall(MCL_FUTURE)` might still succeed,
    /// but then every later mapping (heap growth, thread stacks, iceoryx2 segments) counts against the
    /// limit and fails once it is reached (api-notes: the mlockall trap), so it is not attempted.
    #[error(
        "memory locking needs RLIMIT_MEMLOCK unlimited or CAP_IPC_LOCK (the limit is {limit_kib} KiB): set \
         systemd LimitMEMLOCK=infinity (shell: ulimit -l unlimited) or grant CAP_IPC_LOCK"
    )]
    MemoryLockLimit {
        /// The soft limit, KiB.
        limit_kib: u64,
    },
    /// The priority is outside what `SCHED_FIFO` accepts on this kernel.
    #[error("SCHED_FIFO priority {priority} is outside 1..=99; set rt.priority in the config within 1..=99")]
    PriorityOutOfRange {
        /// The requested priority.
        priority: u8,
    },
    /// Reading the policy back showed something else than what was set.
    #[error(
        "the RT thread runs with policy {policy} priority {priority} instead of SCHED_FIFO {expected}; \
         check for a supervisor resetting it (systemd CPUSchedulingPolicy=) and grant LimitRTPRIO/CAP_SYS_NICE"
    )]
    SchedulerNotApplied {
        /// The policy the kernel reports (`SCHED_*` number; `SCHED_FIFO` = 1).
        policy: i32,
        /// The priority the kernel reports.
        priority: i32,
        /// The priority that was requested.
        expected: u8,
    },
    /// A configured CPU does not exist on this machine (or exceeds the CPU set size).
    #[error("CPU {cpu} in rt.cpu_affinity does not exist here; list CPUs this machine has (see nproc)")]
    NoSuchCpu {
        /// The configured CPU index.
        cpu: usize,
    },
    /// `sched_setaffinity`/`sched_getaffinity` failed (`EINVAL`: none of the CPUs is allowed, e.g. by a cpuset).
    #[error(
        "setting the RT thread's CPU affinity failed: {errno}; pick CPUs allowed by the cgroup cpuset (AllowedCPUs=)"
    )]
    Affinity {
        /// The errno.
        errno: Errno,
    },
    /// The affinity read back differs from the configured set.
    #[error(
        "the RT thread's CPU affinity did not stick (CPU {cpu} differs); check the cgroup cpuset (AllowedCPUs=)"
    )]
    AffinityNotApplied {
        /// The first CPU whose membership differs.
        cpu: usize,
    },
}

impl RtSetupError {
    /// Whether the failure concerns memory locking (as opposed to scheduling or affinity).
    #[must_use]
    pub fn is_memory(&self) -> bool {
        matches!(self, Self::MemoryLock { .. } | Self::MemoryLockLimit { .. })
    }
}

/// What was actually applied to the RT thread, as read back from the kernel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtStatus {
    /// All memory is locked.
    pub memory_locked: bool,
    /// The thread runs under `SCHED_FIFO` at the configured priority.
    pub fifo: bool,
    /// The priority read back (0 under `SCHED_OTHER`).
    pub priority: i32,
    /// The CPU affinity matches the configuration (true when none is configured).
    pub affinity: bool,
}

impl RtStatus {
    /// Whether any configured RT setting is missing (the daemon runs "degraded").
    #[must_use]
    pub fn degraded(&self, settings: &RtThreadSettings) -> bool {
        (settings.lock_memory && !self.memory_locked) || !self.fifo || !self.affinity
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`, only when nothing can run into the lock limit later: the
/// `RLIMIT_MEMLOCK` soft limit is unlimited or the process has `CAP_IPC_LOCK`.
///
/// # Errors
/// [`RtSetupError::MemoryLockLimit`] when the limit would apply; [`RtSetupError::MemoryLock`] with the
/// errno of `mlockall`.
pub fn lock_memory() -> Result<(), RtSetupError> {
    let (soft, _) =
        getrlimit(Resource::RLIMIT_MEMLOCK).map_err(|errno| RtSetupError::MemoryLock { errno })?;
    if soft != RLIM_INFINITY && !has_effective_capability(CAP_IPC_LOCK) {
        return Err(RtSetupError::MemoryLockLimit {
            limit_kib: soft / 1024,
        });
    }
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE)
        .map_err(|errno| RtSetupError::MemoryLock { errno })
}

/// `CAP_IPC_LOCK`'s bit number (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;

/// Whether the calling thread's effective capability set has `cap`, from `/proc/thread-self/status`
/// (`CapEff`, hex). Unreadable means no.
fn has_effective_capability(cap: u32) -> bool {
    let Ok(status) = std::fs::read_to_string("/proc/thread-self/status") else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .is_some_and(|bits| bits & (1u64 << cap) != 0)
}

/// Touches [`PREFAULT_STACK_BYTES`] of the calling thread's stack so that, after [`lock_memory`], the
/// cycle never page-faults on its stack.
#[inline(never)]
pub fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    // black_box keeps the writes (and so the page faults) from being optimized away.
    std::hint::black_box(&mut buf);
    for page in buf.chunks_mut(4096) {
        if let Some(b) = page.first_mut() {
            *b = 1;
        }
    }
    std::hint::black_box(&buf);
}

/// Switches the calling thread to `SCHED_FIFO` at `priority`, with `SCHED_RESET_ON_FORK` (threads and processes it
/// creates start under `SCHED_OTHER`), and verifies it by reading it back.
///
/// # Errors
/// [`RtSetupError::PriorityOutOfRange`], [`RtSetupError::Scheduler`] (refused) or
/// [`RtSetupError::SchedulerNotApplied`] (read back differently).
pub fn set_fifo(priority: u8) -> Result<i32, RtSetupError> {
    let value =
        ThreadPriorityValue::try_from(priority).map_err(|_| RtSetupError::PriorityOutOfRange { priority })?;
    if priority == 0 {
        return Err(RtSetupError::PriorityOutOfRange { priority });
    }
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| match e {
        thread_priority::Error::OS(code) => RtSetupError::Scheduler {
            priority,
            errno: Errno::from_raw(code),
        },
        _ => RtSetupError::PriorityOutOfRange { priority },
    })?;
    sys::set_fifo_reset_on_fork(i32::from(priority))
        .map_err(|errno| RtSetupError::Scheduler { priority, errno })?;
    let (policy, got) = sys::current_thread_policy_and_priority()
        .map_err(|errno| RtSetupError::Scheduler { priority, errno })?;
    if policy != libc::SCHED_FIFO || got != i32::from(priority) {
        return Err(RtSetupError::SchedulerNotApplied {
            policy,
            priority: got,
            expected: priority,
        });
    }
    Ok(got)
}

/// The calling thread's policy and priority as the kernel reports them (`SCHED_*`, priority).
///
/// # Errors
/// The errno of `sched_getscheduler`/`sched_getparam`.
pub fn current_policy() -> Result<(i32, i32), Errno> {
    sys::current_thread_policy_and_priority()
}

/// Pins the calling thread to `cpus` and verifies it with `sched_getaffinity`.
///
/// # Errors
/// [`RtSetupError::NoSuchCpu`], [`RtSetupError::Affinity`] or [`RtSetupError::AffinityNotApplied`].
pub fn set_affinity(cpus: &[usize]) -> Result<(), RtSetupError> {
    let mut set = CpuSet::new();
    for &cpu in cpus {
        set.set(cpu).map_err(|_| RtSetupError::NoSuchCpu { cpu })?;
    }
    sched_setaffinity(Pid::from_raw(0), &set).map_err(|errno| RtSetupError::Affinity { errno })?;
    let got = sched_getaffinity(Pid::from_raw(0)).map_err(|errno| RtSetupError::Affinity { errno })?;
    for cpu in 0..CpuSet::count() {
        if got.is_set(cpu).unwrap_or(false) != set.is_set(cpu).unwrap_or(false) {
            return Err(RtSetupError::AffinityNotApplied { cpu });
        }
    }
    Ok(())
}

/// The calling thread's CPU affinity as a sorted list.
///
/// # Errors
/// The errno of `sched_getaffinity`.
pub fn current_affinity() -> Result<Vec<usize>, Errno> {
    let got = sched_getaffinity(Pid::from_raw(0))?;
    Ok((0..CpuSet::count())
        .filter(|&c| got.is_set(c).unwrap_or(false))
        .collect())
}

/// Applies every RT setting to the calling thread: memory lock (if configured), stack prefault, affinity,
/// `SCHED_FIFO`. Each refusal goes to `on_error` in order; under [`Strictness::Fail`] the first refusal
/// is returned as the error, under [`Strictness::Warn`] setup continues and the returned status says what
/// is missing.
///
/// # Errors
/// The first refusal, under [`Strictness::Fail`] only.
pub fn apply_to_current_thread(
    settings: &RtThreadSettings,
    strictness: Strictness,
    mut on_error: impl FnMut(RtSetupError),
) -> Result<RtStatus, RtSetupError> {
    let mut status = RtStatus {
        affinity: true,
        ..RtStatus::default()
    };
    let mut check = |r: Result<(), RtSetupError>| -> Result<bool, RtSetupError> {
        match r {
            Ok(()) => Ok(true),
            Err(e) => {
                on_error(e);
                match strictness {
                    Strictness::Fail => Err(e),
                    Strictness::Warn => Ok(false),
                }
            }
        }
    };
    if settings.lock_memory {
        status.memory_locked = check(lock_memory())?;
    }
    prefault_stack();
    if !settings.cpus.is_empty() {
        status.affinity = check(set_affinity(&settings.cpus))?;
    }
    let mut prio = 0;
    status.fifo = check(set_fifo(settings.priority).map(|p| prio = p))?;
    status.priority = if status.fifo {
        prio
    } else {
        current_policy().map(|(_, p)| p).unwrap_or(0)
    };
    Ok(status)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_fix() {
        let e = RtSetupError::Scheduler {
            priority: 80,
            errno: Errno::EPERM,
        };
        let s = e.to_string();
        assert!(s.contains("LimitRTPRIO=80") && s.contains("CAP_SYS_NICE"), "{s}");
        let s = RtSetupError::MemoryLock { errno: Errno::ENOMEM }.to_string();
        assert!(s.contains("LimitMEMLOCK") && s.contains("CAP_IPC_LOCK"), "{s}");
    }

    #[test]
    fn the_memory_lock_limit_error_names_the_fix() {
        let s = RtSetupError::MemoryLockLimit { limit_kib: 8192 }.to_string();
        assert!(
            s.contains("8192 KiB") && s.contains("LimitMEMLOCK=infinity") && s.contains("CAP_IPC_LOCK"),
            "{s}"
        );
    }

    #[test]
    fn capabilities_are_read_from_proc() {
        // Root in CI has CAP_IPC_LOCK; an unprivileged user does not. Either way the answer must agree
        // with the CapEff line.
        let status = std::fs::read_to_string("/proc/thread-self/status").unwrap();
        let line = status.lines().find(|l| l.starts_with("CapEff:")).unwrap();
        let bits = u64::from_str_radix(line["CapEff:".len()..].trim(), 16).unwrap();
        assert_eq!(has_effective_capability(CAP_IPC_LOCK), bits & (1 << 14) != 0);
    }

    #[test]
    fn priority_zero_is_out_of_range() {
        assert_eq!(set_fifo(0), Err(RtSetupError::PriorityOutOfRange { priority: 0 }));
        assert_eq!(
            set_fifo(100),
            Err(RtSetupError::PriorityOutOfRange { priority: 100 })
        );
    }

    #[test]
    fn a_nonexistent_cpu_is_reported() {
        // Runs in a scratch thread so the test harness thread keeps its affinity.
        let r = std::thread::spawn(|| set_affinity(&[100_000])).join().unwrap();
        assert_eq!(r, Err(RtSetupError::NoSuchCpu { cpu: 100_000 }));
    }

    #[test]
    fn affinity_is_applied_and_read_back() {
        let got = std::thread::spawn(|| {
            set_affinity(&[0]).unwrap();
            current_affinity().unwrap()
        })
        .join()
        .unwrap();
        assert_eq!(got, vec![0]);
    }

    #[test]
    fn fifo_is_applied_and_verified_or_refused_with_a_typed_error() {
        // Privileged runs (root, CI) get SCHED_FIFO and must read it back; unprivileged runs must get the
        // typed refusal, never a silent success.
        let r = std::thread::spawn(|| set_fifo(10).map(|p| (p, current_policy().unwrap())))
            .join()
            .unwrap();
        match r {
            Ok((p, (policy, prio))) => {
                assert_eq!(p, 10);
                assert_eq!((policy, prio), (libc::SCHED_FIFO, 10));
            }
            Err(RtSetupError::Scheduler { errno, .. }) => assert_eq!(errno, Errno::EPERM),
            Err(e) => panic!("unexpected {e:?}"),
        }
    }

    #[test]
    fn what_the_rt_thread_spawns_does_not_inherit_sched_fifo() {
        let r = std::thread::spawn(|| {
            set_fifo(10)?;
            let resets = sys::current_thread_resets_on_fork().unwrap();
            let child = std::thread::spawn(|| current_policy().unwrap()).join().unwrap();
            Ok::<_, RtSetupError>((resets, child))
        })
        .join()
        .unwrap();
        match r {
            Ok((resets, (policy, prio))) => {
                assert!(resets, "SCHED_RESET_ON_FORK not set on the RT thread");
                assert_eq!(
                    (policy, prio),
                    (libc::SCHED_OTHER, 0),
                    "a thread spawned by the RT thread"
                );
            }
            Err(RtSetupError::Scheduler { errno, .. }) => {
                assert_eq!(errno, Errno::EPERM);
                rtd_test_support::skip(
                    "a thread spawned by the RT thread runs SCHED_OTHER",
                    "SCHED_FIFO refused here (not root)",
                );
            }
            Err(e) => panic!("unexpected {e:?}"),
        }
    }

    #[test]
    fn warn_strictness_continues_and_reports_what_is_missing() {
        let settings = RtThreadSettings {
            priority: 10,
            cpus: vec![100_000],
            lock_memory: false,
        };
        let mut errors = Vec::new();
        let status = std::thread::spawn(move || {
            let s = apply_to_current_thread(&settings, Strictness::Warn, |e| errors.push(e));
            (s, errors, settings)
        })
        .join()
        .unwrap();
        let (s, errors, settings) = status;
        let s = s.unwrap();
        assert!(!s.affinity);
        assert!(s.degraded(&settings));
        assert!(errors.contains(&RtSetupError::NoSuchCpu { cpu: 100_000 }));
    }

    #[test]
    fn fail_strictness_stops_at_the_first_refusal() {
        let settings = RtThreadSettings {
            priority: 10,
            cpus: vec![100_000],
            lock_memory: false,
        };
        let r = std::thread::spawn(move || apply_to_current_thread(&settings, Strictness::Fail, |_| {}))
            .join()
            .unwrap();
        assert_eq!(r, Err(RtSetupError::NoSuchCpu { cpu: 100_000 }));
    }
}
