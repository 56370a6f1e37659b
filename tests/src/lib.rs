//! rtd-tests: workspace-level checks that span several components (see `tests/`).
//!
//! The tests that spawn the `rtd` binary live in `rtd/tests/daemon_*.rs`, where cargo provides the
//! binary's path (`CARGO_BIN_EXE_rtd`) and builds it first; this crate holds the checks across the
//! deployment files: that `systemd/rtd.service` starts `rtd` with flags it accepts, grants the rights
//! the shipped configurations ask for, and agrees with the daemon's exit codes.
