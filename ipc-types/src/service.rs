//! Service names, instance naming and QoS of every rtd iceoryx2 service, defined once.
//!
//! QoS is fixed when the daemon creates a service; clients open with the same figures (on open they
//! are minimum requirements). Instances are separated by the iceoryx2 config prefix
//! `rtd_<instance>_` ([`INSTANCE_PREFIX`]), not by the service names, so names are the same for every
//! instance and tests can run several daemons side by side.

/// Per-cycle joint state, payload [`crate::StateSample`].
pub const STATE: &str = "rtd/state";
/// Daemon statistics, payload [`crate::DaemonStats`].
pub const STATS: &str = "rtd/stats";
/// Daemon and joint metadata, payload [`crate::DaemonInfo`].
pub const INFO: &str = "rtd/info";
/// Commands, request [`crate::CommandRequest`], response [`crate::CommandReply`].
pub const COMMAND: &str = "rtd/command";

/// iceoryx2 node name of the daemon.
pub const DAEMON_NODE_NAME: &str = "rtd";
/// Start of the iceoryx2 resource prefix of an instance: the full prefix is `rtd_<instance>_`.
pub const INSTANCE_PREFIX: &str = "rtd_";
/// Instance used when none is given.
pub const DEFAULT_INSTANCE: &str = "default";
/// Environment variable naming the instance (the daemon's `--instance` overrides it).
pub const INSTANCE_ENV: &str = "RTD_INSTANCE";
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
    /// Publishers per pub/sub service: the daemon only, so a second daemon on the same instance fails.
    pub const MAX_PUBLISHERS: usize = 1;
    /// Subscribers per pub/sub service (tools, loggers, tests).
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Nodes that may open one service.
    pub const MAX_NODES: usize = 16;
    /// Samples the daemon's publisher may hold loaned at once.
    pub const PUBLISHER_MAX_LOANED_SAMPLES: usize = 2;
    /// Samples a subscriber may hold borrowed at once.
    pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;

    /// State: a late joiner gets the latest sample.
    pub const STATE_HISTORY_SIZE: usize = 1;
    /// State: a subscriber's queue, 64 cycles (64 ms at 1 kHz) of polling slack before the oldest
    /// samples are overwritten (safe overflow: the daemon never waits).
    pub const STATE_SUBSCRIBER_MAX_BUFFER_SIZE: usize = 64;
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
    /// Command clients at once.
    pub const COMMAND_MAX_CLIENTS: usize = 8;
    /// Requests one client may have in flight.
    pub const COMMAND_MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
    /// Responses buffered per request.
    pub const COMMAND_MAX_RESPONSE_BUFFER_SIZE: usize = 2;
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
