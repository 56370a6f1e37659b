//! `--remote ENDPOINT`: a session through the daemon's `rtd-bridge` over Zenoh instead of iceoryx2 (see
//! docs/topside.md). Built with the `remote` cargo feature (on by default; `--no-default-features` gives a
//! local-only jog without Zenoh in it, for a vehicle's image).
//!
//! What it does not do: anything a command does differently remotely: the session's [`crate::link::Link`]
//! hides the way, so output and exit codes are the local ones.

use rtd_ipc_types::DaemonInfo;

use crate::cli::GlobalArgs;
use crate::link::Link;

/// The remote link `g` asks for and the daemon's info through it (`None` without `--remote`).
///
/// # Errors
/// No bridge answering within `--timeout`; a bad Zenoh configuration; a jog built without the feature.
#[cfg(feature = "remote")]
pub fn open(g: &GlobalArgs) -> anyhow::Result<Option<(Link, DaemonInfo)>> {
    let Some(endpoint) = &g.remote else {
        return Ok(None);
    };
    let opts = rtd_bridge::ZenohOpts {
        config: g.zenoh_config.clone(),
        listen: Vec::new(),
        connect: vec![endpoint.clone()],
    };
    let remote = rtd_bridge::Remote::open(&opts, &g.instance)?;
    let info = remote
        .info(g.timeout)
        .map_err(|e| anyhow::anyhow!("daemon '{}' through {endpoint}: {e}", g.instance))?;
    Ok(Some((Link::Remote(remote), info)))
}

/// Without the `remote` feature: `--remote` is refused, saying how to get it.
///
/// # Errors
/// When `--remote` is given.
#[cfg(not(feature = "remote"))]
pub fn open(g: &GlobalArgs) -> anyhow::Result<Option<(Link, DaemonInfo)>> {
    match &g.remote {
        None => Ok(None),
        Some(_) => anyhow::bail!(
            "this jog was built without the `remote` feature: build it with `cargo build -p rtd-jog --features remote`"
        ),
    }
}
