//! rtd-fuzz-targets: the bodies of rtd's fuzz targets, one function per target. Each decodes its input,
//! checks the invariants of the code under test (round trips, consistent classification, safety limits)
//! and panics with a message naming the invariant when one breaks; none only checks "no panic".
//!
//! Two callers run the very same functions: the cargo-fuzz targets in `fuzz/fuzz_targets/` (libFuzzer,
//! nightly flags; see `fuzz/README.md`), and `tests/replay.rs`, which replays every committed corpus file
//! under `fuzz/corpus/<target>/` on stable, so `cargo test --workspace` proves the corpora still pass.
//!
//! | target            | code under test                                                            |
//! |-------------------|----------------------------------------------------------------------------|
//! | `can_frame`       | `rtd_can::protocol`: decode and encode of SYNC, resolver, motor command/status/health |
//! | `canopen_frame`   | `rtd_canopen`: any frame's decode and re-encode, the SDO server and client fed any frames |
//! | `udp_datagram`    | `rtd_can::bus::udp::wire`: cannelloni datagram validation, records, encoding |
//! | `udp_sequence`    | `rtd_can::bus::udp::sequence`: the receiver's loss/reorder/duplicate tracker |
//! | `config`          | `rtd::config`: TOML parse and validation                                    |
//! | `command_request` | `rtd_ipc_types::CommandRequest::validate`                                   |
//! | `engine_commands` | `rtd::engine` command handling and safety on the simulated paper wrist      |
//! | `state_file`      | `rtd::persist`: the homing state file's loader (and saver, round trip)      |
//! | `mcap_reader`     | `rtd_log::reader` on arbitrary, truncated and corrupted recordings          |
//!
//! What it does not do: fuzz the I/O shells (sockets, iceoryx2, the RT thread), which have their own
//! integration tests.

pub mod can;
pub mod canopen;
pub mod command;
pub mod config;
pub mod engine;
pub mod input;
pub mod mcap;
pub mod state_file;
pub mod udp;

/// A target's body: one input, panics when an invariant breaks.
pub type Target = fn(&[u8]);

/// Every target by name (the name of its `fuzz/fuzz_targets/<name>.rs` and of its corpus directory).
pub const TARGETS: [(&str, Target); 9] = [
    ("can_frame", can::can_frame),
    ("canopen_frame", canopen::canopen_frame),
    ("udp_datagram", udp::udp_datagram),
    ("udp_sequence", udp::udp_sequence),
    ("config", config::config),
    ("command_request", command::command_request),
    ("engine_commands", engine::engine_commands),
    ("state_file", state_file::state_file),
    ("mcap_reader", mcap::mcap_reader),
];

/// The target called `name`.
#[must_use]
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|&(_, f)| f)
}
