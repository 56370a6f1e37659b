//! The `rtd` binary: command line → configuration → [`rtd::run::run`] → exit code.
//! Everything else lives in the library; see `rtd --help`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = rtd_cli_support::parse::<rtd::cli::Cli>();
    rtd::cli::init_tracing();
    cli.execute()
}
