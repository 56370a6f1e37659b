//! `joint-design`: the paper's design framework as a command-line tool. See the library docs.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = joint_design::cli::Cli::parse();
    match joint_design::run(&cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("joint-design: {e:#}");
            ExitCode::from(2)
        }
    }
}
