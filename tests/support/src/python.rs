//! Whether `python3` can import the modules an independent-peer test needs (python-canopen, …).
//!
//! It only answers; the caller decides to [`crate::skip`] with the reason it returns.

use std::process::Command;

/// `Ok` if `python3 -c "import <modules>"` succeeds; else why not, with `install` (the command that
/// installs them) and python's own message.
///
/// # Errors
/// `python3` cannot be run, or one of the modules does not import.
pub fn modules(modules: &[&str], install: &str) -> Result<(), String> {
    let import = format!("import {}", modules.join(", "));
    let out = Command::new("python3")
        .args(["-c", &import])
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "python3 lacks {} ({install}): {}",
            modules.join("/"),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}
