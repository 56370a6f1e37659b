//! rtd-can: the CAN side of rtd (placeholder docs, expanded below once the buses land).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]
#![deny(missing_docs)]

pub mod bus;
pub mod frame;
pub mod protocol;
pub mod time;

pub use frame::{CanFrame, FrameError};
