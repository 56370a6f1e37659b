//! User input quoted in messages, with its control and non-printable characters escaped.
//!
//! A config value, a key, a file path, a command-line argument or a joint name received over IPC can
//! hold ESC sequences, NULs, carriage returns or bidirectional overrides; printed raw in an error
//! message they move the cursor, retitle or clear the terminal, or hide text. [`escape`] writes each
//! such character as Rust's `char::escape_debug` does (`\u{1b}`, `\0`, `\r`, `\t`, `\u{202e}`) and
//! invalid UTF-8 (paths) as `\xNN`; everything printable passes unchanged, including quotes and
//! backslashes, so a message that already quotes a value with `{:?}` is not escaped twice.
//!
//! Where: each binary escapes the whole message once where it prints an error ([`escape_lines`], which
//! keeps the message's own line breaks), and the config's violations escape their key, value and
//! message themselves (a value's newline must not start a line that looks like another violation).
//! What it does not do: make text reversible (a literal `\u{1b}` typed in a file looks the same as an
//! escaped ESC), or decide what is user input.

use core::fmt::{self, Write};
use std::path::Path;

/// Text that displays with its control and non-printable characters escaped (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Escaped<'a> {
    bytes: &'a [u8],
    keep_newlines: bool,
}

/// Every control and non-printable character of `s` escaped, line breaks included: for one value.
#[must_use]
pub fn escape(s: &str) -> Escaped<'_> {
    Escaped {
        bytes: s.as_bytes(),
        keep_newlines: false,
    }
}

/// As [`escape`], but `\n` is kept: for a whole message of several lines.
#[must_use]
pub fn escape_lines(s: &str) -> Escaped<'_> {
    Escaped {
        bytes: s.as_bytes(),
        keep_newlines: true,
    }
}

/// A path's bytes, escaped as [`escape`] does; bytes that are not UTF-8 become `\xNN` (nothing is lost,
/// unlike `Path::display`).
#[must_use]
pub fn escape_path(p: &Path) -> Escaped<'_> {
    Escaped {
        bytes: p.as_os_str().as_encoded_bytes(),
        keep_newlines: false,
    }
}

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for chunk in self.bytes.utf8_chunks() {
            for c in chunk.valid().chars() {
                match c {
                    '\n' if self.keep_newlines => f.write_char(c)?,
                    // Printable, and what messages quote with: left alone (no double escaping).
                    '"' | '\'' | '\\' => f.write_char(c)?,
                    _ => write!(f, "{}", c.escape_debug())?,
                }
            }
            for b in chunk.invalid() {
                write!(f, "\\x{b:02x}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;

    #[test]
    fn control_and_non_printable_characters_are_escaped() {
        let s = "a\u{1b}[31mred\u{0}x\r\t\u{7f}\u{9b}\u{202e}é";
        let out = escape(s).to_string();
        assert_eq!(out, r"a\u{1b}[31mred\0x\r\t\u{7f}\u{9b}\u{202e}é");
        assert!(!out.chars().any(char::is_control), "{out:?}");
    }

    #[test]
    fn quotes_backslashes_and_printable_text_pass_unchanged() {
        let s = r#"joint[0].name = "wrist \ 1": ok 'x'"#;
        assert_eq!(escape(s).to_string(), s);
    }

    #[test]
    fn newlines_are_escaped_in_a_value_and_kept_in_a_message() {
        assert_eq!(escape("a\nb").to_string(), r"a\nb");
        assert_eq!(escape_lines("a\nb\u{1b}").to_string(), "a\nb\\u{1b}");
    }

    #[test]
    fn a_path_that_is_not_utf8_keeps_its_bytes() {
        let p = Path::new(OsStr::from_bytes(b"/tmp/\xff\x1b[2J.toml"));
        assert_eq!(escape_path(p).to_string(), r"/tmp/\xff\u{1b}[2J.toml");
    }
}
