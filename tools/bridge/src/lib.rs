//! rtd-bridge: the daemon's state, statistics and info on Zenoh for the topside, and the topside's
//! commands, stops and setpoint streams back into the daemon, through a tether of a few Mbit/s.
//!
//! ```text
//!  rtd (RT) ══ iceoryx2 ══ rtd-bridge ── Zenoh (tcp/udp/quic/tls, ACL) ── topside: jog --remote, rtd-log, planners
//!                          ├─ daemon: Viewer + a Client per remote id (rtd-ipc)
//!                          ├─ serve: the loop (states out by rate policy, queries and setpoints in)
//!                          └─ ros2: with --ros2, a ROS 2 node on the same session (its own thread)
//! ```
//! Modules: [`keys`] (the key space, each key once), [`wire`] (the payload encoding, versioned), [`rate`]
//! (full, every Nth, on change), [`counters`] (the bridge's own, published), [`daemon`] (the iceoryx2 side),
//! [`serve`] (the loop), [`zconf`] (sessions from the command line), [`remote`] (the topside's client),
//! [`ros2`] (the ROS 2 side, rmw_zenoh's conventions).
//!
//! What it deliberately does not do: control (the daemon decides, the bridge passes replies on unchanged),
//! authorization (Zenoh's authentication and ACL: `config/zenoh/`), or keep a joint moving when the link is
//! lost (setpoints are passed on once; the daemon's stream timeout and jog deadman stop the joint).

#![deny(missing_docs)]

pub mod counters;
pub mod daemon;
pub mod keys;
pub mod rate;
pub mod remote;
pub mod ros2;
pub mod serve;
pub mod wire;
pub mod zconf;

pub use counters::BridgeCounters;
pub use keys::Keys;
pub use rate::Rate;
pub use remote::{Remote, RemoteError, RemoteSetpointPublisher, RemoteStream};
pub use serve::{Bridge, BridgeOptions};
pub use zconf::ZenohOpts;
