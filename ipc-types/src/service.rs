//! Service names, instance naming and QoS of every rtd iceoryx2 service, defined once.
//!
//! QoS is fixed when the daemon creates a service; clients open with the same figures (on open they
//! are minimum requirements). Instances are separated by the iceoryx2 config, not by the service
//! names, so names are the same for every instance and tests can run several daemons side by side:
//! each daemon keeps its iceoryx2 metadata under a root directory (the system service's
//! [`SYSTEM_IPC_ROOT`], a user's `$XDG_RUNTIME_DIR/`[`USER_IPC_ROOT_DIR`], else
//! [`FALLBACK_IPC_ROOT_PREFIX`]`<uid>`, or [`IPC_ROOT_ENV`]) and names its files and shared memory
//! with the prefix `rtd_<instance>_<root hash>_` ([`INSTANCE_PREFIX`]; the hash keeps two users'
//! instances of the same name apart in the one flat `/dev/shm`).

/// Per-cycle joint state, payload [`crate::StateSample`].
pub const STATE: &str = "rtd/state";
/// Daemon statistics, payload [`crate::DaemonStats`].
pub const STATS: &str = "rtd/stats";
/// Daemon and joint metadata, payload [`crate::DaemonInfo`].
pub const INFO: &str = "rtd/info";
/// Commands, request [`crate::CommandRequest`], response [`crate::CommandReply`].
pub const COMMAND: &str = "rtd/command";
/// Planners' setpoint streams, payload [`crate::SetpointSample`] (many publishers, the daemon subscribes).
pub const SETPOINT: &str = "rtd/setpoint";
/// Quick-stop and disable that no client limit can close: an event service, ids [`crate::StopEvent`].
pub const STOP: &str = "rtd/stop";

/// iceoryx2 node name of the daemon.
pub const DAEMON_NODE_NAME: &str = "rtd";
/// Start of the iceoryx2 resource prefix of an instance: the full prefix is `rtd_<instance>_`.
pub const INSTANCE_PREFIX: &str = "rtd_";
/// Instance used when none is given.
pub const DEFAULT_INSTANCE: &str = "default";
/// Environment variable naming the instance (the daemon's `--instance` overrides it).
pub const INSTANCE_ENV: &str = "RTD_INSTANCE";
/// Environment variable naming the iceoryx2 root directory explicitly (an absolute path); it wins
/// over the search described in the module doc, for the daemon and for every client.
pub const IPC_ROOT_ENV: &str = "RTD_IPC_ROOT";
/// The system service's iceoryx2 root: systemd's `RuntimeDirectory=rtd` (`systemd/rtd.service`).
/// Clients look here after their own user's root.
pub const SYSTEM_IPC_ROOT: &str = "/run/rtd";
/// Directory under `$XDG_RUNTIME_DIR` that is an ordinary user's iceoryx2 root.
pub const USER_IPC_ROOT_DIR: &str = "rtd";
/// A user's iceoryx2 root when `$XDG_RUNTIME_DIR` is unset: this followed by the numeric uid
/// (`/tmp/rtd-1000`), created mode 0700 and used only if the user owns it.
pub const FALLBACK_IPC_ROOT_PREFIX: &str = "/tmp/rtd-";
/// Longest iceoryx2 root path, bytes: iceoryx2 0.10 limits every file path to 255 bytes and puts up to
/// about 150 bytes of directories and names (node ids, prefix, hashes, suffixes) below the root.
pub const MAX_IPC_ROOT_LEN: usize = 96;
/// Longest instance name, bytes; only ASCII letters, digits, `-` and `_` are allowed (it becomes
/// part of file names in `/dev/shm`).
pub const MAX_INSTANCE_LEN: usize = 32;

/// True if `name` is a valid instance name (1..=[`MAX_INSTANCE_LEN`] of `[A-Za-z0-9_-]`).
pub fn is_valid_instance(name: &str) -> bool {
    (1..=MAX_INSTANCE_LEN).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

/// Quality-of-service figures. Sizes are sample counts.
pub mod qos {
    /// Publishers per daemon pub/sub service (state, stats, info): the daemon only, so a second daemon on the same
    /// instance fails.
    pub const MAX_PUBLISHERS: usize = 1;
    /// Subscribers per daemon pub/sub service: 64 viewers (`jog watch`, planners) and 8 more for recorders and
    /// bridges. Each costs the state service's shared memory `STATE_SUBSCRIBER_MAX_BUFFER_SIZE + 2` samples.
    pub const MAX_SUBSCRIBERS: usize = 72;
    /// Nodes that may open one service: every viewer and command client is a node of its own.
    pub const MAX_NODES: usize = 128;
    /// Samples the daemon's publisher may hold loaned at once.
    pub const PUBLISHER_MAX_LOANED_SAMPLES: usize = 2;
    /// Samples a subscriber may hold borrowed at once.
    pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;

    /// State: a late joiner gets the latest sample.
    pub const STATE_HISTORY_SIZE: usize = 1;
    /// State: a subscriber's queue, 256 cycles (256 ms at 1 kHz) before the oldest samples are
    /// overwritten (safe overflow: the daemon never waits). As deep as the daemon's RT → IPC state
    /// ring (`rtd::ipc::RingCapacities::state`, 256): after a stall of the daemon's non-RT IPC thread
    /// it publishes the whole ring at once, and a subscriber must hold that burst until it next
    /// polls. With 64, `rtd-log` at SCHED_FIFO 10 still lost 31 samples in one gap in 60 s at 1 kHz ×
    /// 6 joints on a loaded machine while the daemon dropped none, which is what such a burst does
    /// (docs/recorder.md); with 256, none in any run. Cost: the state publisher's shared memory holds
    /// `MAX_SUBSCRIBERS × (this + SUBSCRIBER_MAX_BORROWED_SAMPLES) + history + loans` samples: with 72
    /// subscribers of 5680-byte samples, 106.5 MB of `/dev/shm` per daemon (measured 2026-12-18: `rtd --sim`'s
    /// state data segment; the 11.8 MB once written here was for 8 subscribers), mapped and locked by the daemon
    /// (most of its 128 MB RSS in the one-hour soak).
    pub const STATE_SUBSCRIBER_MAX_BUFFER_SIZE: usize = 256;
    // Since issue 12 the RT cycle publishes every sample itself, so the burst above no longer happens: a queue now
    // only has to hold what arrives while its own subscriber does not poll (the longest stall seen on the loaded
    // 2-core VM: 38.5 ms of the RT thread's lateness in the one-hour soak). 128 would halve the 106.5 MB and still
    // hold 3× that; not changed until a soak with it shows the recorder's files without gaps. The 16-subscriber
    // p99 tail of `rtd-bench e2e` (19–44 ms) was not this buffer but the harness's backlog (docs/benchmarks.md).
    /// Stats: a late joiner gets the latest snapshot.
    pub const STATS_HISTORY_SIZE: usize = 1;
    /// Stats: a subscriber's queue.
    pub const STATS_SUBSCRIBER_MAX_BUFFER_SIZE: usize = 4;
    /// Info: published once; a late joiner gets it.
    pub const INFO_HISTORY_SIZE: usize = 1;
    /// Info: a subscriber's queue.
    pub const INFO_SUBSCRIBER_MAX_BUFFER_SIZE: usize = 1;

    /// Command servers: the daemon only.
    pub const COMMAND_MAX_SERVERS: usize = 1;
    /// Command clients at once (viewers open none). When all are taken, stops still travel on [`super::STOP`].
    pub const COMMAND_MAX_CLIENTS: usize = 32;
    /// Requests one client may have in flight.
    pub const COMMAND_MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
    /// Responses buffered per request.
    pub const COMMAND_MAX_RESPONSE_BUFFER_SIZE: usize = 2;

    /// Setpoint publishers at once (planners; one holds a joint's stream at a time).
    pub const SETPOINT_MAX_PUBLISHERS: usize = 8;
    /// Setpoint subscribers: the daemon, and recorders.
    pub const SETPOINT_MAX_SUBSCRIBERS: usize = 8;
    /// Setpoint: no history (a setpoint is for its cycle only).
    pub const SETPOINT_HISTORY_SIZE: usize = 0;
    /// Setpoint: the daemon's queue; it takes the newest each cycle and counts the ones it passed over.
    pub const SETPOINT_SUBSCRIBER_MAX_BUFFER_SIZE: usize = 8;

    /// Stop notifiers at once: opened only for the moment of a stop.
    pub const STOP_MAX_NOTIFIERS: usize = 128;
    /// Stop listeners: the daemon only.
    pub const STOP_MAX_LISTENERS: usize = 1;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_names() {
        assert!(is_valid_instance(DEFAULT_INSTANCE));
        assert!(is_valid_instance("test-42_a"));
        assert!(!is_valid_instance(""));
        assert!(!is_valid_instance("a/b"));
        assert!(!is_valid_instance("a b"));
        assert!(!is_valid_instance(&"x".repeat(MAX_INSTANCE_LEN + 1)));
    }
}
