//! The `rtd` binary: command line → configuration → [`rtd::run::run`] → exit code.
//! Everything else lives in the library; see `rtd --help`.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = rtd::cli::Cli::parse();
    rtd::cli::init_tracing();
    cli.execute()
}
