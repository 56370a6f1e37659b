//! `joint-design`: the paper's design framework as a command-line tool. See the library docs.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = joint_design::cli::Cli::parse();
    match joint_design::run(&cli) {
        Ok(code) => code,
        Err(e) if rtd_cli_support::closed_stdout(e.as_ref()) => {
            ExitCode::from(rtd_cli_support::CLOSED_STDOUT_EXIT)
        }
        Err(e) => {
            rtd_cli_support::errln!(
                "joint-design: {}",
                rtd_cli_support::escape_lines(&format!("{e:#}"))
            );
            ExitCode::from(2)
        }
    }
}
