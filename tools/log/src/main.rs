//! `rtd-log`: the rtd daemon's state recorder. Everything is in the `rtd_log` library.

use std::process::ExitCode;

use rtd_log::cli::Cli;

fn main() -> ExitCode {
    let cli: Cli = rtd_cli_support::parse();
    let json = cli.json;
    rtd_log::run(cli).unwrap_or_else(|e| {
        if rtd_cli_support::closed_stdout(e.as_ref()) {
            return ExitCode::from(rtd_cli_support::CLOSED_STDOUT_EXIT);
        }
        rtd_log::report_error(&e, json);
        rtd_log::exit_code(&e)
    })
}
