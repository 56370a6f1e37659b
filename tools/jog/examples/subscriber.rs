//! Example: print the state of a running rtd daemon's joints.
//!
//! The smallest useful client: connect to an instance, read the joint names once (`DaemonInfo`), then
//! take every per-cycle `StateSample` and print one line every `--every` cycles; count lost cycles
//! (gaps in `seq`). Run it next to `rtd --sim`:
//!
//! ```text
//! rtd --sim &
//! cargo run -p rtd-jog --example subscriber -- --count 10 --every 100
//! ```

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use rtd_ipc::{IpcConfig, Viewer};

/// Print joint states.
#[derive(Debug, Parser)]
struct Args {
    /// Daemon instance (as given to `rtd --instance`).
    #[arg(long, env = "RTD_INSTANCE", default_value = "default")]
    instance: String,
    /// Stop after printing this many lines (0 = until killed).
    #[arg(long, default_value_t = 0)]
    count: u64,
    /// Print one line per this many cycles.
    #[arg(long, default_value_t = 100)]
    every: u64,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("subscriber: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    // A viewer: no command port.
    let client = Viewer::connect(&IpcConfig::new(&args.instance)?)?;
    let info = client.info(Duration::from_secs(2))?;
    let states = client.subscribe_state()?;
    println!("# seq t_s joint mode position_rad setpoint_rad error_rad iq_a faults");
    let (mut printed, mut last_seq, mut lost) = (0u64, None::<u64>, 0u64);
    let every = args.every.max(1);
    while args.count == 0 || printed < args.count {
        // A sample per control cycle; the queue holds 64 of them, so poll well within 64 cycles.
        let s = states.recv_timeout(Duration::from_secs(2))?;
        if let Some(prev) = last_seq {
            lost += s.seq.saturating_sub(prev + 1);
        }
        last_seq = Some(s.seq);
        if !s.seq.is_multiple_of(every) {
            continue;
        }
        for (j, ji) in s.joints().iter().zip(info.joints()) {
            let mode = j.mode().map_or("?", |m| m.as_str());
            println!(
                "{} {:.3} {} {} {:.6} {:.6} {:.3e} {:.3} {}",
                s.seq,
                s.t_ns as f64 * 1e-9,
                ji.name,
                mode,
                j.position_rad,
                j.setpoint_position_rad,
                j.following_error_rad,
                j.iq_measured_a,
                j.faults
            );
        }
        printed += 1;
    }
    println!("# {printed} lines, {lost} cycles lost");
    Ok(())
}
