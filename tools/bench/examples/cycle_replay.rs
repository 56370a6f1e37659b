//! Replays the cost measurement's experiment (`rtd_bench::cost::Recording`) for one joint count: the
//! program to run under `valgrind --tool=callgrind` for instruction counts of `Engine::cycle`, which do not
//! vary with the machine's load as its timings do (docs/benchmarks.md, "The cycle's cost in instructions").
//!
//! Usage: `cycle_replay JOINTS CYCLES`. Only the replay is worth counting: collect with
//! `--toggle-collect='*Recording*replay*'`, and difference two runs of different `CYCLES` to remove the
//! engine's construction.

use std::time::Duration;

use rtd_bench::cost::Recording;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: cycle_replay JOINTS CYCLES";
    let joints: usize = args.next().ok_or_else(|| anyhow::anyhow!(usage))?.parse()?;
    let cycles: usize = args.next().ok_or_else(|| anyhow::anyhow!(usage))?.parse()?;
    let recording = Recording::new(joints, Duration::from_millis(1), cycles)?;
    let (elapsed, mismatches) = recording.replay(cycles)?;
    anyhow::ensure!(mismatches == 0, "{mismatches} replay mismatches");
    println!("{joints} joints, {cycles} cycles replayed in {elapsed:?}");
    Ok(())
}
