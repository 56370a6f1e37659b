//! The bridge's own counters, published on `rtd/<i>/bridge/stats` ([`crate::keys`]) so that a topside sees
//! what the bridge refused and dropped. Each counter is listed once ([`bridge_counters!`] below): its field,
//! and so its name on the wire, in `jog`'s view and in the tests.
//!
//! Wire (kind `BridgeStats`): a list of `(name, value)` pairs, string and u64, in table order: a reader of
//! another build finds its counters by name.

use crate::wire::codec::{Reader, Writer};
use crate::wire::{Kind, WireError};

macro_rules! bridge_counters {
    ($($field:ident: $doc:literal;)*) => {
        /// The bridge's counters, cumulative since it started.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct BridgeCounters {
            $( #[doc = $doc] pub $field: u64, )*
        }

        impl BridgeCounters {
            /// The counters' names, in table order.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];

            /// The values, in table order.
            pub fn values(&self) -> Vec<u64> {
                vec![$(self.$field),*]
            }

            fn set(&mut self, name: &str, value: u64) -> bool {
                match name {
                    $( stringify!($field) => { self.$field = value; true } )*
                    _ => false,
                }
            }
        }
    };
}

bridge_counters! {
    states_in: "States received from the daemon.";
    states_published: "States published on the tether (the last one's bridge_seq).";
    states_skipped: "States the rate policy did not send.";
    stats_published: "Daemon statistics published.";
    publish_errors: "Puts Zenoh refused (the session closed).";
    commands: "Commands passed to the daemon (accepted or rejected by it).";
    commands_refused: "Commands the bridge answered with an error (daemon unreachable, too many remote clients).";
    stops: "Stop events passed to the daemon.";
    setpoints_forwarded: "Setpoint samples passed to the daemon.";
    setpoints_stale: "Setpoint samples dropped as too old for the daemon's latest state (a backlog after a link came back).";
    setpoints_refused: "Setpoint samples from a remote id the bridge could not serve (no daemon, no client slot).";
    malformed_commands: "Payloads on the command key that are no command message.";
    malformed_stops: "Payloads on the stop key that are no stop message.";
    malformed_setpoints: "Payloads on the setpoint key that are no setpoint message.";
    remote_clients: "Remote client ids served now (each with a daemon command client of its own).";
    daemon_connects: "Connections to the daemon made (1 at start, +1 after each restart of the daemon).";
}

impl BridgeCounters {
    /// The counter `name`, if there is one.
    pub fn get(&self, name: &str) -> Option<u64> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .and_then(|i| self.values().get(i).copied())
    }

    /// Encode into `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        let mut w = Writer::new(buf, Kind::BridgeStats);
        w.len(Self::NAMES.len());
        for (name, value) in Self::NAMES.iter().zip(self.values()) {
            w.str(name);
            w.u64(value);
        }
    }

    /// Decode; names this build does not know are skipped.
    ///
    /// # Errors
    /// [`WireError`] for anything but a complete bridge-stats message.
    pub fn decode(data: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::new(data, Kind::BridgeStats)?;
        let mut c = Self::default();
        for _ in 0..r.len(256, "counter count")? {
            let name = r.str("counter name")?;
            let value = r.u64()?;
            let _known = c.set(name, value);
        }
        r.finish()?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_round_trip_by_name() {
        let c = BridgeCounters {
            malformed_commands: 3,
            states_published: 1000,
            ..Default::default()
        };
        let mut buf = Vec::new();
        c.encode(&mut buf);
        assert_eq!(BridgeCounters::decode(&buf), Ok(c));
        assert_eq!(c.get("malformed_commands"), Some(3));
        assert_eq!(c.get("nope"), None);
    }
}
