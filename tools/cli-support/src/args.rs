//! The command line: clap's parse with what it echoes escaped, the exit codes every binary shares, and
//! the error report they print.
//!
//! clap quotes the offending argument in its usage errors (`error: unexpected argument '…' found`) and
//! an environment variable's value in `--help`; an argument such as `$'\e]0;pwned\a'` reached the
//! terminal raw and retitled it. [`parse`] leaves a command line without control characters to clap
//! (colours and all, so ordinary errors look as before); for one with them it prints clap's message for
//! the escaped arguments ([`escape_path`]) and exits with clap's code. An environment variable's value
//! that clap shows in `--help` is not escaped.
//!
//! What it does not do: define arguments (each binary's `cli` module does), or map a binary's own
//! errors to exit codes beyond [`EXIT_FAILED`] and [`EXIT_USAGE`].

use std::error::Error;
use std::ffi::OsString;
use std::path::Path;

use crate::escape::{escape_lines, escape_path};
use crate::stderr::write_stderr;
use crate::stdout::write_stdout;

/// Done.
pub const EXIT_OK: u8 = 0;
/// Failed at run time (no daemon, a rejected command, an unreadable file, a fault).
pub const EXIT_FAILED: u8 = 1;
/// Bad command line or configuration (clap's own usage errors exit 2 as well): repeating the same
/// call will not help, so a unit can keep systemd from restarting into it.
pub const EXIT_USAGE: u8 = 2;

/// `P::parse()` with what clap echoes escaped (see the module docs): exits on a usage error, `--help`
/// or `--version`.
#[must_use]
pub fn parse<P: clap::Parser>() -> P {
    let args: Vec<OsString> = std::env::args_os().collect();
    match P::try_parse_from(&args) {
        Ok(p) => p,
        Err(e) => exit::<P>(&e, &args),
    }
}

/// Prints clap's `e` as [`parse`] does and exits with its code.
fn exit<P: clap::Parser>(e: &clap::Error, args: &[OsString]) -> ! {
    match escaped::<P>(e, args) {
        None => e.exit(),
        Some(text) => {
            // Errors go to stderr; --help and --version to stdout (a closed stdout is the quiet end).
            if e.use_stderr() {
                write_stderr(format_args!("{text}"));
            } else {
                let _ = write_stdout(format_args!("{text}"));
            }
            std::process::exit(e.exit_code())
        }
    }
}

/// What to print for clap's error `e` on `args` instead of clap's own message, or `None` if no argument
/// holds a character that [`escape`] changes (clap may print its message itself, coloured).
///
/// clap writes its message through a stream that strips escape sequences only when the terminal gets
/// no colours; on a terminal the argument goes out raw. Here the command line is parsed again with
/// every argument escaped, so the message names the argument as `\u{1b}]0;…`, and it is printed
/// without colours.
#[must_use]
pub fn escaped<P: clap::Parser>(e: &clap::Error, args: &[OsString]) -> Option<String> {
    let safe: Vec<String> = args
        .iter()
        .map(|a| escape_path(Path::new(a)).to_string())
        .collect();
    if args
        .iter()
        .zip(&safe)
        .all(|(a, s)| a.as_encoded_bytes() == s.as_bytes())
    {
        return None;
    }
    let text = match P::try_parse_from(&safe) {
        Err(again) => again.render().to_string(),
        // Escaped, the arguments parse: the message is the first one, stripped of colours.
        Ok(_) => e.render().to_string(),
    };
    Some(escape_lines(&text).to_string())
}

/// `err` and its `source()` chain as one line, `outer: inner: …` (anyhow's `{:#}`), control characters
/// escaped: the message a binary prints for a failed run.
#[must_use]
pub fn error_message(err: &(dyn Error + 'static)) -> String {
    let mut text = err.to_string();
    let mut next = err.source();
    while let Some(e) = next {
        text.push_str(": ");
        text.push_str(&e.to_string());
        next = e.source();
    }
    escape_lines(&text).to_string()
}

/// Prints `program: <message>` on stderr ([`error_message`]).
pub fn report_error(program: &str, err: &(dyn Error + 'static)) {
    write_stderr(format_args!("{program}: {}\n", error_message(err)));
}

/// The clap value parser of `--instance`: the daemon's instance name rule (`rtd-ipc-types`), with the
/// rule in the message.
///
/// # Errors
/// The rule, for a name that breaks it.
#[cfg(feature = "instance")]
pub fn parse_instance(s: &str) -> Result<String, String> {
    use rtd_ipc_types::service::{MAX_INSTANCE_LEN, is_valid_instance};
    if is_valid_instance(s) {
        Ok(s.to_owned())
    } else {
        Err(format!(
            "must be 1..={MAX_INSTANCE_LEN} characters of [A-Za-z0-9_-]"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::escape;
    use clap::Parser;

    #[derive(Debug, Parser)]
    #[command(name = "t")]
    struct Cli {
        #[arg(long)]
        name: Option<String>,
        #[arg(long)]
        count: Option<u32>,
    }

    fn message(args: &[&str]) -> (clap::Error, Option<String>) {
        let e = Cli::try_parse_from(args).unwrap_err();
        let args: Vec<OsString> = args.iter().map(OsString::from).collect();
        let text = escaped::<Cli>(&e, &args);
        (e, text)
    }

    #[test]
    fn what_clap_echoes_of_an_argument_is_escaped() {
        for args in [
            &["t", "--count", "1", "x\u{1b}]0;pwned\u{7}"][..],
            &["t", "--count", "\u{1b}[2J1"],
            &["t", "--name", "a", "\u{9b}31m"],
        ] {
            let (e, text) = message(args);
            // What clap writes to a terminal (with colours): the argument raw.
            let raw = e.render().ansi().to_string();
            assert!(
                raw.contains(args[args.len() - 1]),
                "clap echoes the argument raw: {raw:?}"
            );
            let text = text.expect("escaped");
            assert!(!text.chars().any(|c| c != '\n' && c.is_control()), "{text:?}");
            assert!(
                text.contains(&escape(args[args.len() - 1]).to_string()),
                "{text:?}"
            );
            assert_eq!(e.exit_code(), i32::from(EXIT_USAGE));
        }
    }

    #[test]
    fn an_ordinary_error_is_left_to_clap() {
        assert!(message(&["t", "--bogus"]).1.is_none());
        assert!(message(&["t", "--count", "x"]).1.is_none());
    }

    #[derive(Debug)]
    struct Outer(std::io::Error);
    impl std::fmt::Display for Outer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("reading \u{1b}[2Jx")
        }
    }
    impl Error for Outer {
        fn source(&self) -> Option<&(dyn Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn an_error_message_is_the_escaped_chain() {
        let e = Outer(std::io::Error::other("gone"));
        assert_eq!(error_message(&e), r"reading \u{1b}[2Jx: gone");
    }

    #[cfg(feature = "instance")]
    #[test]
    fn instance_names_follow_the_ipc_rule() {
        assert_eq!(parse_instance("a-1_b"), Ok("a-1_b".to_owned()));
        assert!(parse_instance("a/b").unwrap_err().contains("[A-Za-z0-9_-]"));
    }
}
