//! `jog`: the operator CLI of the rtd daemon. Everything is in the `rtd_jog` library.

use std::process::ExitCode;

use clap::Parser;
use rtd_jog::cli::Cli;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = cli.global.json;
    rtd_jog::run(cli).unwrap_or_else(|e| {
        rtd_jog::report_error(&e, json);
        rtd_jog::exit_code(&e)
    })
}
