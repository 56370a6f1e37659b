//! A binary run with standard output or standard error a pipe whose reader has gone (`rtd ... | head
//! -0`, a log collector that died): every write to that stream fails with `EPIPE`. The closed-stdout
//! and closed-stderr tests of every binary run it through [`into_closed_pipe`].

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The standard stream that gets the closed pipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Closed {
    /// Standard output (`cmd | head -0`); standard error is captured.
    Stdout,
    /// Standard error (`cmd 2>&1 >/dev/null | head -0`); standard output is captured.
    Stderr,
}

/// How long a run may take before it is killed and reported as hung (`None` exit code).
pub const DEADLINE: Duration = Duration::from_secs(60);

/// Runs `cmd` with `stream` a pipe whose read end is already closed, standard input empty: its exit
/// code (`None` if it was killed by a signal, or after [`DEADLINE`]) and the other stream's text.
///
/// # Panics
/// If the pipe or the process cannot be made (a broken test machine).
#[must_use]
pub fn into_closed_pipe(cmd: &mut Command, stream: Closed) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    cmd.stdin(Stdio::null());
    match stream {
        Closed::Stdout => cmd.stdout(writer).stderr(Stdio::piped()),
        Closed::Stderr => cmd.stderr(writer).stdout(Stdio::piped()),
    };
    let mut child = cmd.spawn().expect("spawn the binary");
    let mut captured = match stream {
        Closed::Stdout => child
            .stderr
            .take()
            .map(Box::new)
            .map(|r| r as Box<dyn std::io::Read + Send>),
        Closed::Stderr => child
            .stdout
            .take()
            .map(Box::new)
            .map(|r| r as Box<dyn std::io::Read + Send>),
    }
    .expect("the captured stream");
    let text = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = captured.read_to_end(&mut s);
        String::from_utf8_lossy(&s).into_owned()
    });
    let end = Instant::now() + DEADLINE;
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for the binary") {
            break Some(status);
        }
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (status.and_then(|s| s.code()), text.join().unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closed_stream_breaks_and_the_other_is_captured() {
        // sh dies of SIGPIPE (the child gets SIGPIPE's default action back) at its write to the closed
        // stream; what it wrote to the other stream before is captured.
        let sh = |script: &str| {
            let mut c = Command::new("sh");
            c.args(["-c", script]);
            c
        };
        let (code, text) = into_closed_pipe(&mut sh("echo y >&2; echo x; echo z >&2"), Closed::Stdout);
        assert_eq!((code, text.as_str()), (None, "y\n"));
        let (code, text) = into_closed_pipe(&mut sh("echo x; echo y >&2; echo z"), Closed::Stderr);
        assert_eq!((code, text.as_str()), (None, "x\n"));
        let (code, _) = into_closed_pipe(&mut sh("exit 3"), Closed::Stderr);
        assert_eq!(code, Some(3));
    }
}
