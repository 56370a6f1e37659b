//! The host's description for the report: kernel, preemption model, CPU, governor, privileges.
//!
//! Read from `/proc` and `/sys` (`/proc/sys/kernel/*` is what `uname` reports); a missing file gives `"unknown"`. Nothing is changed.

use serde::Serialize;

/// What the figures were measured on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// `uname -sr`.
    pub kernel: String,
    /// `uname -v` (carries `PREEMPT_RT` / `PREEMPT_DYNAMIC`).
    pub kernel_version: String,
    /// `PREEMPT_RT` if `/sys/kernel/realtime` is 1, else the model named in `uname -v`, and the
    /// `preempt=` mode of `/sys/kernel/debug/sched/preempt` when readable.
    pub preemption: String,
    /// `model name` of `/proc/cpuinfo`.
    pub cpu_model: String,
    /// Online CPUs.
    pub cpus: usize,
    /// cpufreq governor of CPU 0 (`none` without cpufreq, e.g. in a VM).
    pub governor: String,
    /// Effective uid is 0 or `CAP_SYS_NICE` is held (SCHED_FIFO allowed).
    pub can_fifo: bool,
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok().map(|s| s.trim().to_owned())
}

/// Describes this machine.
#[must_use]
pub fn describe() -> Machine {
    let field = |name: &str| read(&format!("/proc/sys/kernel/{name}")).unwrap_or_else(|| "unknown".into());
    let version = field("version");
    let rt = read("/sys/kernel/realtime").is_some_and(|s| s == "1");
    let mut preemption = if rt || version.contains("PREEMPT_RT") {
        "PREEMPT_RT".to_owned()
    } else if version.contains("PREEMPT_DYNAMIC") {
        "PREEMPT_DYNAMIC (not PREEMPT_RT)".to_owned()
    } else if version.contains("PREEMPT") {
        "PREEMPT (not PREEMPT_RT)".to_owned()
    } else {
        "none/voluntary (not PREEMPT_RT)".to_owned()
    };
    if let Some(mode) = read("/sys/kernel/debug/sched/preempt") {
        preemption.push_str(&format!("; sched/preempt: {mode}"));
    }
    let cpu_model = read("/proc/cpuinfo")
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown".into());
    let status = read("/proc/self/status").unwrap_or_default();
    let caps = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|h| u64::from_str_radix(h.trim(), 16).ok())
        .unwrap_or(0);
    let euid_root = status
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1))
        == Some("0");
    const CAP_SYS_NICE: u32 = 23;
    Machine {
        kernel: format!("{} {}", field("ostype"), field("osrelease")),
        kernel_version: version,
        preemption,
        cpu_model,
        cpus: std::thread::available_parallelism().map_or(1, usize::from),
        governor: read("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor")
            .unwrap_or_else(|| "none (no cpufreq)".into()),
        can_fifo: euid_root || caps & (1 << CAP_SYS_NICE) != 0,
    }
}
