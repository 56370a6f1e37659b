//! Standard error that never panics: a message that cannot be written is dropped.
//!
//! `eprintln!` panics when its write fails, and it can fail: standard error is a pipe whose reader has
//! gone (`rtd ... 2>&1 | head -1`, a log collector that died), or `/dev/full`. The binary then ended
//! with a panic (101, or an abort in release builds) instead of its own exit code, and the message was
//! lost anyway. The binaries write their messages with [`errln!`](crate::errln) or [`write_stderr`],
//! which ignore a failed write: a message has nowhere else to go, and the exit code still tells a caller
//! what happened. (A *closed* standard error, `2>&-`, never panicked: Rust's runtime opens `/dev/null`
//! on a standard descriptor that is closed at start, so nothing the program opens later lands on fd 2.)
//!
//! What this does not do: report the failure (there is nowhere to report it), or handle standard
//! output, whose readers want the data ([`crate::stdout`]). `tracing`'s formatter already ignores its
//! write errors.

use core::fmt;
use std::io::{self, Write};

/// Writes `args` to standard error; a failed write is ignored (see the module docs).
pub fn write_stderr(args: fmt::Arguments<'_>) {
    let _ = io::stderr().lock().write_fmt(args);
}

/// `eprintln!` that drops the message instead of panicking when standard error cannot be written.
#[macro_export]
macro_rules! errln {
    () => {
        $crate::write_stderr(::core::format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::write_stderr(::core::format_args!("{}\n", ::core::format_args!($($arg)*)))
    };
}
