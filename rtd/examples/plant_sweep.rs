//! The paper's experiment (a 3π/2 rad move) on the engine with the simulated wrist joint: the nominal plant
//! and 20 seeded random plants (±20 % on J, k_t, k_b, as `JointParams::sample(seed, 0, 0.2)`), each with
//! K_d = 0 and with the rated-depth oil loss, at 1 kHz. Prints one markdown table per oil case.
//!
//! `cargo run --release -p rtd --example plant_sweep` (deterministic: ManualClock, no noise).

use core::time::Duration;

use rtd::engine::experiment::{self, MoveMetrics, OilCase};
use rtd_model::JointParams;

const RUN: Duration = Duration::from_secs(15);
const PLANTS: u64 = 20;

fn row(label: &str, p: &JointParams, m: &MoveMetrics) -> String {
    let n = JointParams::paper_nominal();
    let settle = m
        .settling_time_s
        .map_or_else(|| "> 15".to_owned(), |t| format!("{t:.3}"));
    let meets = m.faults.is_empty() && m.overshoot_pct <= 0.5 && m.settling_time_s.is_some_and(|t| t <= 0.76);
    format!(
        "| {label} | {:.3} | {:.3} | {:.3} | {:.2} | {settle} | {:.2} | {:.3} | {} | {} |",
        p.inertia_kgm2 / n.inertia_kgm2,
        p.torque_constant_nm_per_a / n.torque_constant_nm_per_a,
        p.viscous_damping_nms_per_rad / n.viscous_damping_nms_per_rad,
        m.overshoot_pct,
        m.max_abs_iq_a,
        m.max_following_error_rad,
        m.faults,
        if meets { "yes" } else { "no" },
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        let kd = oil.oil_damping(JointParams::paper_nominal().gear_ratio);
        println!("### K_d = {kd:.4} N·m·s/rad ({oil:?})\n");
        println!(
            "| plant | J/J₀ | k_t/k_t₀ | k_b/k_b₀ | overshoot % | settling ±0.5 % (s) | max abs(i_q) (A) | max following error (rad) | faults | meets 0.5 % / 0.76 s |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
        let mut met = 0;
        let mut settled = Vec::new();
        for plant in std::iter::once(None).chain((0..PLANTS).map(Some)) {
            let sim = experiment::wrist_sim(oil, plant);
            let params = sim.effective_params();
            let m = experiment::paper_move(
                experiment::wrist_settings(oil),
                sim,
                Duration::from_millis(1),
                RUN,
            )?;
            let label = plant.map_or_else(|| "nominal".to_owned(), |p| format!("{p}"));
            println!("{}", row(&label, &params, &m));
            if plant.is_some() {
                if m.faults.is_empty()
                    && m.overshoot_pct <= 0.5
                    && m.settling_time_s.is_some_and(|t| t <= 0.76)
                {
                    met += 1;
                }
                settled.push(m.settling_time_s.unwrap_or(f64::INFINITY));
            }
        }
        settled.sort_by(f64::total_cmp);
        let median = settled.get(settled.len() / 2).copied().unwrap_or(f64::NAN);
        let worst = settled.last().copied().unwrap_or(f64::NAN);
        println!(
            "\n{met} of {PLANTS} random plants meet the paper's figure; settling time median {median:.2} s, worst {worst:.2} s.\n"
        );
    }
    Ok(())
}
