//! `rtd-soak`: see the library's documentation.

use std::process::ExitCode;

fn main() -> ExitCode {
    match rtd_soak::run(rtd_cli_support::parse::<rtd_soak::Cli>()) {
        Ok(code) => code,
        Err(e) => {
            rtd_cli_support::report_error("rtd-soak", e.as_ref());
            ExitCode::from(rtd_cli_support::EXIT_USAGE)
        }
    }
}
