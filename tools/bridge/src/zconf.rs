//! Opening a Zenoh session from the command line's options, the same way for the bridge and every topside
//! tool (`jog --remote`, `rtd-log record --remote`, `rtd-bench topside`).
//!
//! The base is a Zenoh configuration file (`--zenoh-config`, JSON5, Zenoh's own format: transports, TLS,
//! user/password, ACL; examples in `config/zenoh/`), else Zenoh's defaults. On top of it, `--listen` and
//! `--connect` endpoints, and multicast scouting **off** (whatever the file says): on a tether the peers are
//! known, and a test must not find another test's bridge. A peer whose `--connect` endpoint is not
//! there yet keeps trying (Zenoh's `connect/retry`, never giving up), so either side may start first and a
//! cut link comes back on its own.

use std::path::PathBuf;

/// Where and how to meet the other side.
#[derive(Clone, Debug, Default)]
pub struct ZenohOpts {
    /// A Zenoh configuration file (JSON5).
    pub config: Option<PathBuf>,
    /// Endpoints to listen on (e.g. `tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to (e.g. `tcp/10.77.0.1:7447`).
    pub connect: Vec<String>,
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".to_owned())
}

/// The configuration `opts` describe.
///
/// # Errors
/// A file that does not parse, an endpoint Zenoh refuses (each message names the file or endpoint).
pub fn config(opts: &ZenohOpts) -> anyhow::Result<zenoh::Config> {
    let mut c = match &opts.config {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("zenoh config {}: {e}", path.display()))?,
        None => zenoh::Config::default(),
    };
    c.insert_json5("scouting/multicast/enabled", "false")
        .map_err(|e| anyhow::anyhow!("scouting: {e}"))?;
    if !opts.listen.is_empty() {
        c.insert_json5("listen/endpoints", &json_list(&opts.listen))
            .map_err(|e| anyhow::anyhow!("--listen {:?}: {e}", opts.listen))?;
    }
    if !opts.connect.is_empty() {
        c.insert_json5("connect/endpoints", &json_list(&opts.connect))
            .map_err(|e| anyhow::anyhow!("--connect {:?}: {e}", opts.connect))?;
        // Keep trying, whichever mode: the other side may start later or the link may be down now.
        for (key, value) in [
            ("connect/timeout_ms", "{ router: -1, peer: -1, client: -1 }"),
            (
                "connect/exit_on_failure",
                "{ router: false, peer: false, client: false }",
            ),
            // The whole object: Zenoh's config has no `retry` to descend into until it is set.
            (
                "connect/retry",
                "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }",
            ),
        ] {
            c.insert_json5(key, value)
                .map_err(|e| anyhow::anyhow!("{key}: {e}"))?;
        }
    }
    Ok(c)
}

/// Open a session.
///
/// # Errors
/// As [`config`]; Zenoh's own (an endpoint that cannot be bound).
pub fn open(opts: &ZenohOpts) -> anyhow::Result<zenoh::Session> {
    use zenoh::Wait;
    zenoh::open(config(opts)?)
        .wait()
        .map_err(|e| anyhow::anyhow!("zenoh session: {e}"))
}
