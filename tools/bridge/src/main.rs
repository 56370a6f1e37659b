//! rtd-bridge: carries rtd's iceoryx2 services to Zenoh (issue 15). This main is the ROS 2 side's
//! (`--ros2`, `src/ros2/`) until the topside part (rtd's own topics, commands, setpoints: helper bridge's)
//! lands; that main takes over this file and keeps the two `ros2` lines.

mod ros2;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::Parser;
use zenoh::Wait;

/// rtd-bridge: rtd's joints on Zenoh.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The daemon's instance.
    #[arg(long, env = "RTD_INSTANCE", default_value = "default")]
    instance: String,
    /// Zenoh endpoints to listen on (e.g. tcp/0.0.0.0:7447).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Zenoh endpoints to connect to (e.g. a zenoh router: tcp/127.0.0.1:7447).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    #[command(flatten)]
    ros2: ros2::Ros2Args,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let timeout = Duration::from_secs(2);
    let ros2 = args.ros2.options(&args.instance, timeout)?;
    let mut config = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
    config
        .insert_json5("listen/endpoints", &json(&args.listen))
        .map_err(anyhow::Error::msg)?;
    config
        .insert_json5("connect/endpoints", &json(&args.connect))
        .map_err(anyhow::Error::msg)?;
    // Discovery through the configured endpoints only (rmw_zenoh's default too): no multicast on a vehicle's LAN.
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .map_err(anyhow::Error::msg)?;
    let session = zenoh::open(config).wait().map_err(anyhow::Error::msg)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))?;
    }
    let config = rtd_ipc::IpcConfig::new(&args.instance)?;
    let client = rtd_ipc::Client::connect(&config)?;
    match ros2 {
        Some(options) => ros2::run(&session, &client, options, &stop)?,
        None => {
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    session.close().wait().map_err(anyhow::Error::msg)?;
    Ok(())
}
