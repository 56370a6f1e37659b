//! `rtd-soak`: see the library's documentation.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match rtd_soak::run(rtd_soak::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rtd-soak: {e:#}");
            ExitCode::from(2)
        }
    }
}
