//! The raw syscalls that `nix` and `thread-priority` do not wrap (reading the calling thread's scheduling
//! policy and priority back). All of `rtd`'s `unsafe` lives here.
#![allow(unsafe_code)]

use nix::errno::Errno;

/// The calling thread's scheduling policy (`SCHED_*`) and static priority, as the kernel reports them.
///
/// # Errors
/// The errno of `sched_getscheduler(2)` or `sched_getparam(2)`.
pub(crate) fn current_thread_policy_and_priority() -> Result<(i32, i32), Errno> {
    // SAFETY: sched_getscheduler takes a pid by value (0 = the calling thread on Linux) and touches no
    // memory of ours; it returns -1 and sets errno on failure.
    let policy = unsafe { libc::sched_getscheduler(0) };
    if policy < 0 {
        return Err(Errno::last());
    }
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable, properly aligned `sched_param` that outlives the call; pid 0 is
    // the calling thread. The kernel writes only that struct.
    let ret = unsafe { libc::sched_getparam(0, &mut param) };
    if ret < 0 {
        return Err(Errno::last());
    }
    Ok((policy, param.sched_priority))
}
