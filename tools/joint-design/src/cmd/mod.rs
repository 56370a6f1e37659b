//! The subcommands: each reads its parameters, calls the library, and returns a [`Report`].
//!
//! This layer owns the I/O conventions only (TOML in; text, JSON or PNG out). The physics and
//! the algorithms live in the library modules it calls.

pub mod analyze;
pub mod compensator;
pub mod discretize;
pub mod identify;
pub mod mu;
pub mod oil_loss;
pub mod seal;
pub mod viscosity;

use std::path::Path;

use anyhow::Context as _;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::plot::Panel;

/// What a subcommand produces: a serializable result with a text form and, optionally, a figure.
pub trait Report: Serialize {
    /// The human-readable form.
    fn text(&self) -> String;
    /// Panels for `--plot`; `None` when the command has nothing to draw.
    fn panels(&self) -> Option<Vec<Panel>>;
}

/// Reads a TOML parameter file (unknown keys are errors; missing keys take the defaults), or the
/// defaults when `path` is `None`.
///
/// # Errors
/// The file cannot be read or does not parse.
pub fn load_params<T: DeserializeOwned + Default>(path: Option<&Path>) -> anyhow::Result<T> {
    let Some(path) = path else { return Ok(T::default()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("parse {}", path.display()))
}

/// The parameters in effect as TOML (for `--print-params`).
///
/// # Errors
/// Serialization fails (a parameter type TOML cannot express).
pub fn params_toml<T: Serialize>(params: &T) -> anyhow::Result<String> {
    toml::to_string_pretty(params).context("serialize parameters")
}
