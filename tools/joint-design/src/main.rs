//! `joint-design`: the paper's design framework as a command-line tool. See the library docs.

use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = rtd_cli_support::parse::<joint_design::cli::Cli>();
    match joint_design::run(&cli) {
        Ok(code) => code,
        Err(e) if rtd_cli_support::closed_stdout(e.as_ref()) => {
            ExitCode::from(rtd_cli_support::CLOSED_STDOUT_EXIT)
        }
        Err(e) => {
            rtd_cli_support::report_error("joint-design", e.as_ref());
            ExitCode::from(rtd_cli_support::EXIT_USAGE)
        }
    }
}
