//! `jog`: the operator CLI of the rtd daemon. Everything is in the `rtd_jog` library.

use std::process::ExitCode;

use rtd_jog::cli::Cli;

fn main() -> ExitCode {
    let cli: Cli = rtd_cli_support::parse();
    let json = cli.global.json;
    rtd_jog::run(cli).unwrap_or_else(|e| {
        if rtd_cli_support::closed_stdout(e.as_ref()) {
            return ExitCode::from(rtd_cli_support::CLOSED_STDOUT_EXIT);
        }
        rtd_jog::report_error(&e, json);
        rtd_jog::exit_code(&e)
    })
}
