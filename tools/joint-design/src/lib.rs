//! joint-design: the design framework of the paper (Wu, Wang, Wang, "Ambient pressure compensation
//! and robust position control of oil-filled electric joint systems for underwater manipulators")
//! as a library and a command-line tool.
//!
//! The procedure, one subcommand per step: `viscosity` (Barus equation at depth), `compensator`
//! (Eqs. 5–9: the pressure the seal must hold), `seal` (lip-seal indicators, NSGA-II, selection),
//! `oil-loss` (K_d and the plant pole), `analyze` (closed loop of a controller with the joint
//! plant, nominal and random plants, margins, poles, continuous and discrete), `discretize` (the
//! controller as rtd runs it, and the config snippet). Each reads a TOML file whose missing keys
//! take the paper's values; `--json` prints machine-readable results, `--plot` draws a PNG.
//!
//! Physics shared with the simulator and the daemon comes from `rtd-model` (viscosity, K_d, joint
//! parameters) and control math from `rtd-control` (transfer functions, discretization); this
//! crate only holds what no other crate uses: the compensator, the seal, the optimizer, the
//! integrator, and the analysis.
//!
//! What it deliberately does not do: synthesize controllers (μ-synthesis is out of scope: the
//! tool analyses a given K), or tune any parameter to make a sentence of the paper true. Where
//! the model and the paper's prose disagree, both are printed side by side.

pub mod cli;
pub mod cmd;
pub mod compensator;
pub mod ode;
pub mod plot;
pub mod table;

use std::process::ExitCode;

use anyhow::Context as _;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::cli::{Cli, Command};
use crate::cmd::Report;

/// Runs the parsed command line; the exit code is 0 on success.
///
/// # Errors
/// Parameter files that do not parse or validate, failed computations, or a plot that cannot be
/// written (the binary maps these to exit code 2).
pub fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    let common = cli.command.common();
    match &cli.command {
        Command::Compensator { .. } => {
            let Some(params) = params::<compensator::CompensatorParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            emit(cli, &cmd::compensator::run(params)?)?;
        }
        other => anyhow::bail!("subcommand {other:?} is not available in this build yet"),
    }
    let _ = common;
    Ok(ExitCode::SUCCESS)
}

/// Loads the parameters, or prints them and returns `None` for `--print-params`.
fn params<T: DeserializeOwned + Default + Serialize>(cli: &Cli) -> anyhow::Result<Option<T>> {
    let common = cli.command.common();
    let p: T = cmd::load_params(common.params.as_deref())?;
    if common.print_params {
        print!("{}", cmd::params_toml(&p)?);
        return Ok(None);
    }
    Ok(Some(p))
}

fn emit<R: Report>(cli: &Cli, report: &R) -> anyhow::Result<()> {
    if cli.json {
        println!(
            "{}",
            serde_json::to_string_pretty(report).context("serialize report")?
        );
    } else {
        print!("{}", report.text());
    }
    if let Some(path) = &cli.command.common().plot {
        let panels = report
            .panels()
            .ok_or_else(|| anyhow::anyhow!("this command has nothing to plot"))?;
        plot::write_png(path, &panels, 1000, 330).with_context(|| format!("plot {}", path.display()))?;
        if !cli.json {
            println!("plot written to {}", path.display());
        }
    }
    Ok(())
}
