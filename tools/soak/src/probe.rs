//! What the soak reads about the daemon from the outside: `/proc/<pid>` (resident memory, open file
//! descriptors, threads), `/proc/loadavg`, the instance's files in `/dev/shm` and under its iceoryx2
//! root. Reading only; the goals are judged in `report`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// One sample of the daemon process.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct ProcSample {
    /// Seconds since the soak's load started.
    pub t_s: f64,
    /// Resident set size (`VmRSS`), KiB.
    pub rss_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
    /// Threads.
    pub threads: u64,
    /// The machine's 1-minute load average.
    pub load1: f64,
}

/// Read `/proc/<pid>/status` and `/proc/<pid>/fd`; `None` once the process is gone.
pub fn sample(pid: i32, t_s: f64) -> Option<ProcSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
    Some(ProcSample {
        t_s,
        rss_kib: field("VmRSS:"),
        fds,
        threads: field("Threads:"),
        load1: loadavg()[0],
    })
}

/// The load averages (1, 5, 15 minutes).
pub fn loadavg() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut it = s.split_whitespace().map(|v| v.parse().unwrap_or(0.0));
    [
        it.next().unwrap_or(0.0),
        it.next().unwrap_or(0.0),
        it.next().unwrap_or(0.0),
    ]
}

/// The targets of the daemon's open file descriptors, counted by kind: a path, or `socket`,
/// `pipe`, `anon_inode:[…]` with the inode number left out (so a like-for-like replacement
/// compares equal).
pub fn fd_targets(pid: i32) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return out;
    };
    for e in dir.flatten() {
        let t = std::fs::read_link(e.path()).map_or_else(|_| "?".into(), |p| p.display().to_string());
        let kind = match t.split_once(":[") {
            Some((k, _)) if k == "socket" || k == "pipe" => k.to_owned(),
            _ => t,
        };
        *out.entry(kind).or_insert(0) += 1;
    }
    out
}

/// The instance's files in `/dev/shm` (names starting with `prefix`) with their sizes.
pub fn shm_files(prefix: &str) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(prefix) {
                out.insert(name, e.metadata().map_or(0, |m| m.len()));
            }
        }
    }
    out
}

/// Every file below `root` (the instance's iceoryx2 root: node and service files), relative paths.
pub fn tree(root: &Path) -> Vec<String> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else if let Ok(rel) = p.strip_prefix(base) {
                out.push(rel.display().to_string());
            }
        }
    }
    let mut out = Vec::new();
    walk(root, root, &mut out);
    out.sort();
    out
}

/// The instance's resources at one moment.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Resources {
    /// `/dev/shm` files of the instance, name → bytes.
    pub shm: BTreeMap<String, u64>,
    /// Files under the iceoryx2 root (nodes, services).
    pub root_files: Vec<String>,
    /// The daemon's open fds by target kind (empty once it exited).
    pub fds: BTreeMap<String, u64>,
}

impl Resources {
    /// Take the snapshot.
    pub fn take(prefix: &str, root: &Path, pid: Option<i32>) -> Self {
        Self {
            shm: shm_files(prefix),
            root_files: tree(root),
            fds: pid.map(fd_targets).unwrap_or_default(),
        }
    }

    /// Total of the fd counts.
    pub fn fd_count(&self) -> u64 {
        self.fds.values().sum()
    }
}

/// What differs between two listings: (only in `a`, only in `b`).
pub fn diff<T: Ord + Clone>(a: &[T], b: &[T]) -> (Vec<T>, Vec<T>) {
    let only_a = a.iter().filter(|x| !b.contains(x)).cloned().collect();
    let only_b = b.iter().filter(|x| !a.contains(x)).cloned().collect();
    (only_a, only_b)
}
