//! `rtd-bridge`: serve one daemon instance on Zenoh (see the library's docs and docs/topside.md), and with
//! `--ros2` also as a ROS 2 node in rmw_zenoh's conventions (docs/ros2.md), on its own thread.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::Parser;
use rtd_bridge::ros2::Ros2Args;
use rtd_bridge::{Bridge, BridgeOptions, Rate, ZenohOpts};
use rtd_ipc_types::service::{DEFAULT_INSTANCE, INSTANCE_ENV};

/// rtd-bridge: the daemon's state, stats and info on Zenoh under rtd/<instance>/..., and remote commands,
/// stops and setpoint streams into the daemon (commanding as the Zenoh ACL allows).
#[derive(Debug, Parser)]
#[command(name = "rtd-bridge", version, about, long_about)]
struct Cli {
    /// The daemon instance (as given to `rtd --instance`); also the key space rtd/<instance>/.
    #[arg(long, env = INSTANCE_ENV, default_value = DEFAULT_INSTANCE)]
    instance: String,
    /// Which states cross the tether: full, every:N (seq a multiple of N), or on-change (with a 1 s heartbeat).
    #[arg(long, default_value = "full")]
    rate: Rate,
    /// A setpoint answering a state older than this is dropped (a backlog after a link came back), ms.
    #[arg(long, value_name = "MS", default_value_t = 50)]
    setpoint_max_age_ms: u64,
    /// A Zenoh configuration file (JSON5: transports, TLS, users, ACL; see config/zenoh/).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<std::path::PathBuf>,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable; retried for ever).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    #[command(flatten)]
    ros2: Ros2Args,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let session = rtd_bridge::zconf::open(&ZenohOpts {
        config: cli.zenoh_config,
        listen: cli.listen,
        connect: cli.connect,
    })?;
    let mut bridge = Bridge::new(
        &session,
        BridgeOptions {
            instance: cli.instance.clone(),
            rate: cli.rate,
            setpoint_max_age: Duration::from_millis(cli.setpoint_max_age_ms),
        },
    )?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))?;
    // The ROS 2 side plays trajectories one setpoint per cycle: on its own thread (and its own daemon
    // client: iceoryx2 ports are !Send), so the bridge's wait for a command reply never holds it.
    let ros2 = match cli.ros2.options(&cli.instance, Duration::from_secs(2))? {
        Some(options) => {
            let (session, stop, instance) = (session.clone(), Arc::clone(&stop), cli.instance.clone());
            Some(
                std::thread::Builder::new()
                    .name("ros2".into())
                    .spawn(move || rtd_bridge::ros2::serve(&session, &instance, options, &stop))?,
            )
        }
        None => None,
    };
    tracing::info!(
        "rtd-bridge serving instance '{}' at rate {} (zenoh id {})",
        cli.instance,
        cli.rate,
        session.zid()
    );
    bridge.run(&stop);
    tracing::info!("rtd-bridge stopping: {:?}", bridge.counters());
    if let Some(thread) = ros2 {
        thread
            .join()
            .map_err(|_| anyhow::anyhow!("the ROS 2 side panicked"))?
            .map_err(|e| e.context("the ROS 2 side"))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtd-bridge: {e:#}");
            ExitCode::from(1)
        }
    }
}
