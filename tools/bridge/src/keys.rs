//! The Zenoh key space of one daemon instance, every key defined here once: `rtd/<instance>/…`.
//!
//! | key | who declares it | what travels ([`crate::wire`]) |
//! |---|---|---|
//! | `rtd/<i>/state` | bridge publishes | every state the rate policy admits ([`crate::rate`]) |
//! | `rtd/<i>/stats` | bridge publishes | the daemon's statistics, as the daemon publishes them (a few Hz) |
//! | `rtd/<i>/info` | bridge answers (queryable) and publishes on (re)connect | the daemon's info |
//! | `rtd/<i>/bridge/stats` | bridge publishes (2 Hz) | the bridge's own counters ([`crate::counters`]) |
//! | `rtd/<i>/command` | bridge answers (queryable) | a command → the daemon's reply, or an error reply |
//! | `rtd/<i>/stop` | bridge answers (queryable) | a stop event → an empty reply, or an error reply |
//! | `rtd/<i>/setpoint` | bridge subscribes | setpoint samples of remote planners |
//! | `rtd/<i>/alive` | bridge's liveliness token | present while the bridge runs |
//!
//! Watching is `state`, `stats`, `info`, `bridge/stats`, `alive`; commanding is `command`, `stop`,
//! `setpoint` ([`COMMAND_SUFFIXES`]): the ACL of `config/zenoh/` allows the second group to authenticated
//! users only. The ROS 2 layer adds its own keys beside these (rmw_zenoh's), not under them.

/// The first chunk of every key.
pub const ROOT: &str = "rtd";

/// The keys a peer needs permission to command with (relative to `rtd/<instance>/`).
pub const COMMAND_SUFFIXES: [&str; 3] = ["command", "stop", "setpoint"];

/// The keys of one instance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The keys of `instance` (a valid rtd instance name: letters, digits, `-`, `_`; no key-expression
    /// wildcards or separators can occur in it).
    pub fn new(instance: &str) -> Self {
        Self {
            prefix: format!("{ROOT}/{instance}"),
        }
    }

    fn key(&self, suffix: &str) -> String {
        format!("{}/{suffix}", self.prefix)
    }

    /// Per-cycle state.
    pub fn state(&self) -> String {
        self.key("state")
    }
    /// Daemon statistics.
    pub fn stats(&self) -> String {
        self.key("stats")
    }
    /// Daemon info.
    pub fn info(&self) -> String {
        self.key("info")
    }
    /// The bridge's counters.
    pub fn bridge_stats(&self) -> String {
        self.key("bridge/stats")
    }
    /// Commands (queries).
    pub fn command(&self) -> String {
        self.key(COMMAND_SUFFIXES[0])
    }
    /// Stops (queries).
    pub fn stop(&self) -> String {
        self.key(COMMAND_SUFFIXES[1])
    }
    /// Setpoint samples (puts).
    pub fn setpoint(&self) -> String {
        self.key(COMMAND_SUFFIXES[2])
    }
    /// The bridge's liveliness token.
    pub fn alive(&self) -> String {
        self.key("alive")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_under_the_instance_and_distinct() {
        let k = Keys::new("arm-1");
        let all = [
            k.state(),
            k.stats(),
            k.info(),
            k.bridge_stats(),
            k.command(),
            k.stop(),
            k.setpoint(),
            k.alive(),
        ];
        for (i, a) in all.iter().enumerate() {
            assert!(a.starts_with("rtd/arm-1/"), "{a}");
            assert!(all.iter().skip(i + 1).all(|b| b != a), "{a} twice");
        }
        assert_eq!(k.command(), "rtd/arm-1/command");
    }
}
