//! The full validation sweep of `joint-design identify` on rtd-model's joint, the accuracy table in
//! `docs/design.md`: plants 0–2 of the ±20 % family with the paper's current lag and plant 7 with its 5 ms dead
//! time, both oil cases, `jog excite`'s default plan (20 s multisine and the sweeps), 16-bit resolver with 2 LSB
//! of noise. Exits 1 when a row fails the check of `tests/identify_sim.rs` (which runs a shorter subset).
//!
//! `cargo run --release -p joint-design --example identify_sweep`

use joint_design::identify::simulate::Experiment;
use joint_design::identify::validate::{evaluate, plant};
use rtd_control::excitation::{ExcitationOptions, ExcitationPlan};
use rtd_model::current_loop::{CurrentLoopConfig, CurrentLoopModel};
use rtd_model::oil::OilCase;

fn main() -> anyhow::Result<()> {
    let plan = ExcitationPlan::new(ExcitationOptions::default())?;
    let mut failed = 0;
    println!("| case | plant | current loop | result | check |");
    println!("|---|---|---|---|---|");
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for (index, dead_time) in [(0, false), (1, false), (2, false), (7, true)] {
            let mut e = Experiment::paper(plant(oil, index), u64::from(index));
            if dead_time {
                e.current_loop = CurrentLoopConfig {
                    model: CurrentLoopModel::PAPER_DELAY,
                    ..CurrentLoopConfig::default()
                };
            }
            let o = evaluate(&e, &plan)?;
            let check = o.check();
            failed += usize::from(check.is_err());
            println!(
                "| {oil:?} | {index} | {} | {} | {} |",
                if dead_time {
                    "5 ms dead time"
                } else {
                    "1.25 ms lag"
                },
                o.row(),
                check.err().unwrap_or_else(|| "ok".into())
            );
        }
    }
    anyhow::ensure!(failed == 0, "{failed} rows failed");
    Ok(())
}
