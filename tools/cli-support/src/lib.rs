//! What every rtd binary (`rtd`, `jog`, `rtd-log`, `joint-design`, `rtd-bench`, `joint-sim`) does the same
//! way where it meets the terminal, defined once:
//!
//! - [`args`]: clap's parse with what it echoes of an argument escaped, the exit codes (0 done, 1
//!   failed, 2 usage or configuration), the error report, and the `--instance` value parser;
//! - [`stdout`]: writing to standard output returns an error instead of panicking, and a closed
//!   standard output (`jog watch | head -1`) ends the program quietly with [`CLOSED_STDOUT_EXIT`];
//! - [`stderr`]: messages on standard error never panic: one that cannot be written (a reader that has
//!   gone, a full disk) is dropped and the exit code stays the binary's own;
//! - [`escape`]: user input quoted in a message (config keys and values, file paths, command-line
//!   arguments, names received over IPC) has its control and non-printable characters escaped, so a file
//!   cannot move the cursor, retitle the terminal or hide text in an error message.
//!
//! It depends on clap only (and, with the feature `instance`, on rtd-ipc-types for the instance name
//! rule), so the daemon, the drivers' binaries and the tools can all use it without bending the one-way
//! dependency graph. What it does not do: define a binary's arguments, format its output, or map its
//! own errors to exit codes.

#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod args;
pub mod escape;
pub mod stderr;
pub mod stdout;

#[cfg(feature = "instance")]
pub use args::parse_instance;
pub use args::{EXIT_FAILED, EXIT_OK, EXIT_USAGE, error_message, parse, report_error};
pub use escape::{escape, escape_lines, escape_path};
pub use stderr::write_stderr;
pub use stdout::{CLOSED_STDOUT_EXIT, StdoutError, closed_stdout, with_stdout, write_stdout};
