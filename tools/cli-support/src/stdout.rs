//! Standard output that reports a closed reader as an error instead of panicking.
//!
//! Rust programs ignore SIGPIPE, so a write to a pipe whose reader has gone (`jog watch | head -1`) fails
//! with `EPIPE`, and `println!` turns that into a panic (an abort in release builds). The binaries
//! write with [`out!`](crate::out)/[`outln!`](crate::outln) or [`write_stdout`], which return a
//! [`StdoutError`], and pass it up with `?` like any other error; where the run ends, their `main` asks
//! [`closed_stdout`] whether the error was a closed standard output, and if so exits with
//! [`CLOSED_STDOUT_EXIT`] and no message.
//!
//! # Why exit status 0
//! A reader closes the pipe when it has read what it wanted (`head -1`, `grep -m1`, a pager quit early),
//! so the run did its job as far as anyone reads it. The alternative, 141 (128 + SIGPIPE, what a shell
//! reports for a C program the signal killed), would make a `set -o pipefail` script or a unit's
//! `ExecStartPre=` pipeline fail for a run that did nothing wrong, and it is none of the exit codes the
//! binaries document (0 done, 1 failed, 2 usage or configuration). ripgrep makes the same choice. Any
//! other write error (a full disk behind `> file`, `EIO`) is a real failure: [`closed_stdout`] is false
//! for it and the binary reports it like any error.
//!
//! What this does not do: handle standard error ([`crate::stderr`]), or restore SIGPIPE's default action (that needs `unsafe` and would also kill the
//! daemon on a closed socket).

use core::fmt;
use std::error::Error;
use std::io::{self, Write};

/// The exit status of a binary whose standard output was closed by its reader (see the module docs).
pub const CLOSED_STDOUT_EXIT: u8 = 0;

/// Writing to standard output failed.
#[derive(Debug)]
pub struct StdoutError(io::Error);

impl StdoutError {
    /// Wraps the error of a write to standard output (for code that writes through
    /// [`std::io::Stdout`] itself, e.g. a generator that takes a `&mut dyn Write`).
    #[must_use]
    pub fn new(e: io::Error) -> Self {
        StdoutError(e)
    }

    /// Whether the reader closed the pipe (`EPIPE`): the quiet end, not a failure.
    #[must_use]
    pub fn is_closed(&self) -> bool {
        self.0.kind() == io::ErrorKind::BrokenPipe
    }
}

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot write to standard output: {}", self.0)
    }
}

impl Error for StdoutError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        Some(&self.0)
    }
}

/// Writes `args` to standard output (what [`out!`](crate::out) and [`outln!`](crate::outln) expand to).
///
/// # Errors
/// The write's error as a [`StdoutError`].
pub fn write_stdout(args: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    io::stdout().lock().write_fmt(args).map_err(StdoutError)
}

/// Runs `f` with standard output locked, then flushes it; any error of either is a [`StdoutError`].
///
/// # Errors
/// The first write or flush error.
pub fn with_stdout<T>(
    f: impl FnOnce(&mut io::StdoutLock<'static>) -> io::Result<T>,
) -> Result<T, StdoutError> {
    let mut out = io::stdout().lock();
    let value = f(&mut out).map_err(StdoutError)?;
    out.flush().map_err(StdoutError)?;
    Ok(value)
}

/// Whether `err`, or any error in its `source()` chain, is a [`StdoutError`] for a closed standard
/// output. For an `anyhow::Error` pass `e.as_ref()`.
#[must_use]
pub fn closed_stdout(err: &(dyn Error + 'static)) -> bool {
    let mut next = Some(err);
    while let Some(e) = next {
        if let Some(s) = e.downcast_ref::<StdoutError>() {
            return s.is_closed();
        }
        next = e.source();
    }
    false
}

/// `print!` that returns `Result<(), StdoutError>` instead of panicking.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::write_stdout(::core::format_args!($($arg)*))
    };
}

/// `println!` that returns `Result<(), StdoutError>` instead of panicking.
#[macro_export]
macro_rules! outln {
    () => {
        $crate::write_stdout(::core::format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::write_stdout(::core::format_args!("{}\n", ::core::format_args!($($arg)*)))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Wrapper(StdoutError);
    impl fmt::Display for Wrapper {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("while printing the report")
        }
    }
    impl Error for Wrapper {
        fn source(&self) -> Option<&(dyn Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn only_a_closed_stdout_is_the_quiet_end() {
        let closed = StdoutError::new(io::Error::from(io::ErrorKind::BrokenPipe));
        assert!(closed.is_closed());
        assert!(closed_stdout(&closed));
        assert!(closed_stdout(&Wrapper(closed)), "found through the source chain");
        let full = StdoutError::new(io::Error::from(io::ErrorKind::StorageFull));
        assert!(!closed_stdout(&full), "a full disk is a failure");
        // A broken pipe that is not standard output's (a socket, a child's stdin) is not the quiet end.
        assert!(!closed_stdout(&io::Error::from(io::ErrorKind::BrokenPipe)));
    }
}
