//! rtd-jog: `jog`, the operator's command line for a running rtd daemon, as a library so that its
//! pieces are tested without a terminal.
//!
//! Everything goes through `rtd-ipc` (iceoryx2 services named in `rtd_ipc_types::service`): `status` and
//! `watch` as a viewer (no command port), the commands as a client; `stop` and `disable` fall back to the
//! stop event service when every command slot is taken ([`stop`]), and `stream` plays a trajectory file
//! through the setpoint service ([`stream`]).
//! jog never talks to CAN and decides nothing about control: a command is sent, and the daemon's typed
//! verdict is printed. Modules: [`cli`] (clap definitions), [`session`] (connection, joint selection),
//! [`render`] (tables and JSON), [`metrics`] (what a move achieved, pure), and the commands themselves.
//!
//! Exit codes: [`EXIT_OK`] done, [`EXIT_FAILED`] rejected, faulted, or no daemon, [`EXIT_USAGE`]
//! usage (clap's own errors exit 2 as well).
//!
//! What it deliberately does not do: no retries (a rejected command is reported, not repeated), no
//! configuration of the daemon, no recording to files (that is `rtd-log`).

#![deny(missing_docs)]

pub mod cli;
mod commands;
pub mod excite;
mod interrupt;
pub mod link;
pub mod metrics;
mod remote;
pub mod render;
pub mod session;
pub mod status;
pub mod stop;
pub mod stream;
mod wait;
mod watch;

use std::process::ExitCode;

use clap::CommandFactory;
use rtd_ipc_types::Command;

use crate::cli::{Cli, JogCommand, Shell};
pub use crate::session::UsageError;

/// Done.
pub const EXIT_OK: u8 = rtd_cli_support::EXIT_OK;
/// A command was rejected, a joint faulted, or the daemon could not be reached.
pub const EXIT_FAILED: u8 = rtd_cli_support::EXIT_FAILED;
/// Bad command line (including a joint the daemon does not have).
pub const EXIT_USAGE: u8 = rtd_cli_support::EXIT_USAGE;

/// Run one parsed command line.
///
/// # Errors
/// Anything that kept the command from getting a verdict from the daemon: not running, timeouts,
/// [`UsageError`]s. Map it to an exit code with [`exit_code`].
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let g = &cli.global;
    match &cli.command {
        JogCommand::Completions { shell } => {
            rtd_cli_support::with_stdout(|out| completions(*shell, out))?;
            Ok(ExitCode::from(EXIT_OK))
        }
        JogCommand::Man => {
            rtd_cli_support::with_stdout(|out| man(out))?;
            Ok(ExitCode::from(EXIT_OK))
        }
        JogCommand::Status => commands::status(g),
        JogCommand::Watch { for_ } => watch::watch(g, *for_),
        JogCommand::Enable(j) => commands::simple(g, j, Command::Enable),
        JogCommand::Disable(j) => commands::simple(g, j, Command::Disable),
        JogCommand::Stop(j) => commands::simple(g, j, Command::QuickStop),
        JogCommand::Clear(j) => commands::simple(g, j, Command::ClearFaults),
        JogCommand::Home { at } => commands::home(g, *at),
        JogCommand::Move(m) => commands::move_to(g, m),
        JogCommand::Jog(j) => commands::jog(g, j),
        JogCommand::Stream(s) => stream::stream(g, s),
        JogCommand::Excite(a) => excite::excite(g, a),
    }
}

/// The exit code for an error returned by [`run`]: [`EXIT_USAGE`] for [`UsageError`]s and bad trajectory
/// files ([`stream::FileError`]), else [`EXIT_FAILED`].
pub fn exit_code(e: &anyhow::Error) -> ExitCode {
    if e.downcast_ref::<UsageError>().is_some()
        || e.downcast_ref::<stream::FileError>().is_some()
        || e.downcast_ref::<excite::OptionError>().is_some()
    {
        ExitCode::from(EXIT_USAGE)
    } else {
        ExitCode::from(EXIT_FAILED)
    }
}

/// Print an error returned by [`run`]: `jog: <message>` on stderr, and with `json` also
/// `{"error": "<message>"}` on stdout so that scripts reading stdout always get an object. The message's
/// control characters (a joint name or argument that carried them) are escaped. A closed standard
/// output is not reported: the caller ends quietly ([`rtd_cli_support::closed_stdout`]).
pub fn report_error(e: &anyhow::Error, json: bool) {
    let message = rtd_cli_support::error_message(e.as_ref());
    rtd_cli_support::errln!("jog: {message}");
    if json {
        // Nothing more can be said if stdout fails too: stderr has the message.
        let _ = rtd_cli_support::outln!("{}", serde_json::json!({ "error": message }));
    }
}

/// Write the completion script for `shell`.
///
/// # Errors
/// Write errors.
pub fn completions(shell: Shell, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    let mut cmd = Cli::command();
    let shell = match shell {
        Shell::Bash => clap_complete::Shell::Bash,
        Shell::Zsh => clap_complete::Shell::Zsh,
        Shell::Fish => clap_complete::Shell::Fish,
    };
    let mut buf = Vec::new();
    clap_complete::generate(shell, &mut cmd, "jog", &mut buf);
    out.write_all(&buf)
}

/// Write the man page (roff).
///
/// # Errors
/// Write errors.
pub fn man(out: &mut dyn std::io::Write) -> std::io::Result<()> {
    let mut buf = Vec::new();
    clap_mangen::Man::new(Cli::command()).render(&mut buf)?;
    out.write_all(&buf)?;
    out.flush()
}
