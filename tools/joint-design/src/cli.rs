//! Command-line arguments (clap derive). Parsing only validates; the commands run in [`crate::run`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// The paper's design procedure for an oil-filled underwater joint.
#[derive(Debug, Parser)]
#[command(name = "joint-design", version, about)]
pub struct Cli {
    /// Print the result as JSON (for scripts) instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    /// The step to run.
    #[command(subcommand)]
    pub command: Command,
}

/// Options every subcommand has.
#[derive(Debug, Args)]
pub struct Common {
    /// TOML file with the parameters (missing keys take the paper's values; see --print-params).
    #[arg(long, value_name = "TOML")]
    pub params: Option<PathBuf>,
    /// Print the parameters in effect as TOML and exit.
    #[arg(long)]
    pub print_params: bool,
    /// Also draw the result into this PNG file.
    #[arg(long, value_name = "PNG")]
    pub plot: Option<PathBuf>,
}

/// The subcommands: one step of the design procedure each.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Barus viscosity of the silicone oil at a depth and temperature, or a table over depth.
    Viscosity {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// Depth (m); overrides the parameter file.
        #[arg(long)]
        depth_m: Option<f64>,
        /// Oil temperature (°C); overrides the parameter file.
        #[arg(long)]
        temperature_c: Option<f64>,
    },
    /// Compensator dynamics over a dive (Eqs. 5–9): p_j(t), piston travel, Δp at the target depth.
    Compensator {
        /// Shared options.
        #[command(flatten)]
        common: Common,
    },
    /// Rotary lip seal: p_c, q, Q over the interference, NSGA-II Pareto set and the selected point.
    Seal {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// Selection rule; overrides the parameter file.
        #[arg(long)]
        rule: Option<SelectionRuleArg>,
        /// Weights ω1,ω2,ω3 for `--rule weights`.
        #[arg(long, value_delimiter = ',')]
        weights: Option<Vec<f64>>,
        /// NSGA-II seed; overrides the parameter file.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Oil-stirring damping K_d from the motor/resolver geometry and the viscosity at depth.
    OilLoss {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// Depth (m); overrides the parameter file.
        #[arg(long)]
        depth_m: Option<f64>,
    },
    /// Closed-loop analysis of a controller with the joint plant (nominal + random plants).
    Analyze {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// Number of random plants; overrides the parameter file.
        #[arg(long)]
        random: Option<u32>,
        /// Seed of the random plants; overrides the parameter file.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Structured singular value of a controller's loop: robust stability and performance over frequency.
    Mu {
        /// Shared options.
        #[command(flatten)]
        common: Common,
    },
    /// The controller discretized for a period, as rtd realizes it, plus a config snippet.
    Discretize {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// Control period (µs); overrides the parameter file.
        #[arg(long)]
        period_us: Option<u32>,
    },
    /// The joint's model (J, viscous, Coulomb, current loop) fitted to an rtd-log recording of `jog excite`.
    Identify {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// The recording (rtd-log's MCAP file).
        recording: PathBuf,
        /// The joint in the recording, by name or index; overrides the parameter file.
        #[arg(long)]
        joint: Option<String>,
        /// The motor's torque constant k_t (N·m/A); overrides the parameter file.
        #[arg(long)]
        torque_constant: Option<f64>,
        /// The motor's own viscous damping k_b (N·m·s/rad), subtracted to give K_d; overrides the file.
        #[arg(long)]
        viscous_damping: Option<f64>,
        /// Also write the [joint] snippet to this file.
        #[arg(long, value_name = "TOML")]
        snippet: Option<PathBuf>,
    },
    /// A robust controller for the joint (H∞ mixed sensitivity, order reduction), its rtd snippet and
    /// analyze's report beside K_r.
    Synthesize {
        /// Shared options.
        #[command(flatten)]
        common: Common,
        /// The synthesis method.
        #[arg(long, value_enum, default_value_t = SynthesisMethod::Hinf)]
        method: SynthesisMethod,
        /// identify's `[joint]` snippet: the joint to design for (overrides the parameter file's).
        #[arg(long, value_name = "TOML")]
        joint: Option<PathBuf>,
        /// Controller order after balanced truncation (0: full order); overrides the parameter file.
        #[arg(long)]
        order: Option<usize>,
        /// Control period (µs); overrides the parameter file.
        #[arg(long)]
        period_us: Option<u32>,
        /// Number of random plants in the analysis; overrides the parameter file.
        #[arg(long)]
        random: Option<u32>,
    },
}

/// `--method` values of `synthesize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SynthesisMethod {
    /// H∞ mixed sensitivity, γ-iteration on the two-Riccati formulas.
    Hinf,
    /// μ-synthesis by D-K iteration against the ±20 % on J, k_t, k_b ([mu] in the parameters).
    Dk,
}

/// `--rule` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SelectionRuleArg {
    /// Minimize the weighted sum of the normalized objectives (the paper's f(δ)).
    Weights,
    /// The knee: the Pareto point farthest from the line through the extremes.
    Knee,
    /// Closest to the ideal point in normalized objective space.
    Ideal,
}

impl Command {
    /// The shared options of any subcommand.
    pub fn common(&self) -> &Common {
        match self {
            Self::Viscosity { common, .. }
            | Self::Compensator { common }
            | Self::Seal { common, .. }
            | Self::OilLoss { common, .. }
            | Self::Analyze { common, .. }
            | Self::Mu { common }
            | Self::Discretize { common, .. }
            | Self::Identify { common, .. }
            | Self::Synthesize { common, .. } => common,
        }
    }
}
