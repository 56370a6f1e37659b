//! `rtd-soak`: see the library's documentation.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match rtd_soak::run(rtd_soak::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            rtd_cli_support::errln!("rtd-soak: {e:#}");
            ExitCode::from(2)
        }
    }
}
