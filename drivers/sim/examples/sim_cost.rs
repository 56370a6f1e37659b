//! What one control cycle of `SimBus` costs: N joints (default 6), one SYNC + N commands per cycle,
//! replies drained, the exact lag model, a jittered clock (every interval length differs).
//!
//! `cargo run --release -p rtd-joint-sim --example sim_cost [-- JOINTS CYCLES]`

use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::protocol::{self, MotorCommand, NodeId};
use rtd_joint_sim::{SimBus, SimJoint, SimJointConfig};
use rtd_time::{ManualClock, Nanos};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let joints: u8 = args.next().and_then(|a| a.parse().ok()).unwrap_or(6).clamp(1, 63);
    let cycles: u32 = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let base = SimJointConfig::default();
    let sims = (0..joints)
        .filter_map(|i| base.for_index(i))
        .filter_map(|c| SimJoint::new(c).ok())
        .collect();
    let mut bus = SimBus::new(clock.clone(), sims);
    let start = Instant::now();
    let mut frames = 0u64;
    let mut worst = 0u128;
    for k in 0..cycles {
        let t0 = Instant::now();
        #[allow(clippy::cast_possible_truncation)]
        let counter = k as u8;
        let _ = bus.send(&protocol::Sync { counter }.encode());
        while let Ok(Some(ev)) = bus.try_recv() {
            if matches!(ev, BusEvent::Frame(_)) {
                frames += 1;
            }
        }
        clock.advance(150_000 + u64::from(k % 13) * 997);
        for j in 0..joints {
            let Some(node) = NodeId::new(2 * j + 2) else {
                continue;
            };
            #[allow(clippy::cast_possible_truncation)]
            let iq = (0.5 * (f64::from(k) * 1e-3 + f64::from(j)).sin()) as f32;
            let cmd = MotorCommand {
                iq_a: iq,
                enable: true,
                clear_faults: false,
                watchdog_ms: 20,
                counter,
            };
            if let Ok(f) = cmd.encode(node) {
                let _ = bus.send(&f);
            }
        }
        worst = worst.max(t0.elapsed().as_nanos());
        clock.advance(850_000);
    }
    let per_cycle = start.elapsed().as_nanos() / u128::from(cycles.max(1));
    println!(
        "{joints} joints, {cycles} cycles: {per_cycle} ns per cycle ({} ns per joint), worst {worst} ns, {frames} frames",
        per_cycle / u128::from(joints)
    );
}
