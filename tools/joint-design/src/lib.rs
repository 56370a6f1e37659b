//! joint-design: the design framework of the paper (Wu, Wang, Wang, "Ambient pressure compensation
//! and robust position control of oil-filled electric joint systems for underwater manipulators")
//! as a library and a command-line tool.
//!
//! The procedure, one subcommand per step: `viscosity` (Barus equation at depth), `compensator`
//! (Eqs. 5–9: the pressure the seal must hold), `seal` (lip-seal indicators, NSGA-II, selection),
//! `oil-loss` (K_d and the plant pole), `analyze` (closed loop of a controller with the joint
//! plant, nominal and random plants, margins, poles, continuous and discrete), `discretize` (the
//! controller as rtd runs it, and the config snippet), `synthesize` (an H∞ mixed-sensitivity
//! controller for a joint, reduced in order, as an rtd snippet with analyze's report beside K_r). Each reads a TOML file whose missing keys
//! take the paper's values; `--json` prints machine-readable results, `--plot` draws a PNG.
//!
//! Physics shared with the simulator and the daemon comes from `rtd-model` (viscosity, K_d, joint
//! parameters) and control math from `rtd-control` (transfer functions, discretization); this
//! crate only holds what no other crate uses: the compensator, the seal, the optimizer, the
//! integrator, and the analysis.
//!
//! What it deliberately does not do: the synthesis math itself (rtd-control's `hinf`, `balred`), or
//! tune any parameter to make a sentence of the paper true. Where
//! the model and the paper's prose disagree, both are printed side by side.

pub mod analysis;
pub mod cli;
pub mod cmd;
pub mod compensator;
pub mod identify;
pub mod nsga2;
pub mod ode;
pub mod plot;
pub mod seal;
pub mod selection;
pub mod synthesize;
pub mod table;

use rtd_cli_support::{out, outln};
use std::process::ExitCode;

use anyhow::Context as _;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::cli::{Cli, Command, SelectionRuleArg, SynthesisMethod};
use crate::cmd::Report;

/// Runs the parsed command line; the exit code is 0 on success.
///
/// # Errors
/// Parameter files that do not parse or validate, failed computations, or a plot that cannot be
/// written (the binary maps these to exit code 2).
pub fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Command::Compensator { .. } => {
            let Some(params) = params::<compensator::CompensatorParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            emit(cli, &cmd::compensator::run(params)?)?;
        }
        Command::Seal {
            rule, weights, seed, ..
        } => {
            let Some(mut params) = params::<cmd::seal::SealCommandParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(r) = rule {
                params.selection.rule = match r {
                    SelectionRuleArg::Weights => cmd::seal::RuleName::Weights,
                    SelectionRuleArg::Knee => cmd::seal::RuleName::Knee,
                    SelectionRuleArg::Ideal => cmd::seal::RuleName::Ideal,
                };
            }
            if let Some(w) = weights {
                params.selection.weights =
                    <[f64; 3]>::try_from(w.as_slice()).context("--weights needs three values")?;
            }
            if let Some(s) = seed {
                params.nsga2.seed = *s;
            }
            let dp = model_overpressure(params.seal.overpressure_pa)?;
            emit(cli, &cmd::seal::run(params, dp)?)?;
        }
        Command::Viscosity {
            depth_m,
            temperature_c,
            ..
        } => {
            let Some(mut params) = params::<cmd::viscosity::ViscosityParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(d) = depth_m {
                params.depth_m = *d;
            }
            if let Some(t) = temperature_c {
                params.temperature_c = *t;
            }
            emit(cli, &cmd::viscosity::run(&params)?)?;
        }
        Command::OilLoss { depth_m, .. } => {
            let Some(mut params) = params::<cmd::oil_loss::OilLossParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(d) = depth_m {
                params.depth_m = *d;
            }
            emit(cli, &cmd::oil_loss::run(params)?)?;
        }
        Command::Analyze { random, seed, .. } => {
            let Some(mut params) = params::<cmd::analyze::AnalyzeParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(n) = random {
                params.random_plants = *n;
            }
            if let Some(s) = seed {
                params.seed = *s;
            }
            emit(cli, &cmd::analyze::run(params)?)?;
        }
        Command::Mu { .. } => {
            let Some(params) = params::<cmd::mu::MuParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            emit(cli, &cmd::mu::run(params)?)?;
        }
        Command::Discretize { period_us, .. } => {
            let Some(mut params) = params::<cmd::discretize::DiscretizeParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(p) = period_us {
                params.period_us = *p;
            }
            emit(cli, &cmd::discretize::run(params)?)?;
        }
        Command::Identify {
            recording,
            joint,
            torque_constant,
            viscous_damping,
            snippet,
            ..
        } => {
            let Some(mut params) = params::<cmd::identify::IdentifyParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(j) = joint {
                params.joint.clone_from(j);
            }
            if let Some(k) = torque_constant {
                params.torque_constant_nm_per_a = *k;
            }
            if let Some(k) = viscous_damping {
                params.viscous_damping_nms_per_rad = *k;
            }
            let report = cmd::identify::run(recording, &params)?;
            if let Some(path) = snippet {
                std::fs::write(path, &report.snippet_toml)
                    .with_context(|| format!("write {}", path.display()))?;
            }
            emit(cli, &report)?;
        }
        Command::Synthesize {
            method,
            joint,
            order,
            period_us,
            random,
            ..
        } => {
            let Some(mut params) = params::<synthesize::SynthesizeParams>(cli)? else {
                return Ok(ExitCode::SUCCESS);
            };
            if let Some(o) = order {
                params.order = *o;
            }
            if let Some(p) = period_us {
                params.period_us = *p;
            }
            if let Some(n) = random {
                params.random_plants = *n;
            }
            let method = match method {
                SynthesisMethod::Hinf => synthesize::Method::Hinf,
                SynthesisMethod::Dk => synthesize::Method::Dk,
            };
            emit(cli, &synthesize::run(params, method, joint.as_deref())?)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Δp at the target depth from the compensator model with its default parameters, unless the
/// seal's parameters give one (then the compensator is not run).
fn model_overpressure(given: Option<f64>) -> anyhow::Result<f64> {
    if let Some(v) = given {
        return Ok(v);
    }
    let p = compensator::CompensatorParams::default();
    let dive = compensator::simulate(&p, p.rtol)?;
    dive.end()
        .map(|e| e.delta_p_pa)
        .ok_or_else(|| anyhow::anyhow!("empty compensator trajectory"))
}

/// Loads the parameters, or prints them and returns `None` for `--print-params`.
fn params<T: DeserializeOwned + Default + Serialize>(cli: &Cli) -> anyhow::Result<Option<T>> {
    let common = cli.command.common();
    let p: T = cmd::load_params(common.params.as_deref())?;
    if common.print_params {
        out!("{}", cmd::params_toml(&p)?)?;
        return Ok(None);
    }
    Ok(Some(p))
}

fn emit<R: Report>(cli: &Cli, report: &R) -> anyhow::Result<()> {
    if cli.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(report).context("serialize report")?
        )?;
    } else {
        out!("{}", report.text())?;
    }
    if let Some(path) = &cli.command.common().plot {
        let panels = report
            .panels()
            .ok_or_else(|| anyhow::anyhow!("this command has nothing to plot"))?;
        plot::write_png(path, &panels, 1000, 330).with_context(|| format!("plot {}", path.display()))?;
        if !cli.json {
            outln!("plot written to {}", path.display())?;
        }
    }
    Ok(())
}
