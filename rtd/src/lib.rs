//! rtd: the real-time joint controller daemon (being written).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)
)]

pub mod config;
pub mod engine;
pub mod ipc;
pub mod rt;
