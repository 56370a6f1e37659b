//! The paper's experiment on the engine: a 3π/2 rad move on the simulated wrist joint (SimBus, ManualClock,
//! deterministic), nominal plant and 20 seeded ±20 % plants, with K_d = 0 and with the rated-depth oil loss.

use core::time::Duration;

use rtd::rig::{self as experiment, MoveMetrics, OilCase};

const PERIOD_1KHZ: Duration = Duration::from_millis(1);

fn nominal(oil: OilCase, period: Duration) -> MoveMetrics {
    experiment::paper_move(
        experiment::wrist_settings(oil),
        experiment::wrist_sim(oil, None),
        period,
        Duration::from_secs(3),
    )
    .unwrap()
}

fn assert_meets_the_experiment(m: &MoveMetrics, what: &str) {
    let limit = rtd::engine::JointSettings::paper_wrist("w").limits.current_a;
    assert!(m.faults.is_empty(), "{what}: faults {}", m.faults);
    assert!(
        m.overshoot_pct <= 0.5,
        "{what}: overshoot {:.3} %",
        m.overshoot_pct
    );
    let ts = m.settling_time_s.unwrap_or(f64::INFINITY);
    assert!(ts <= 0.76, "{what}: settling time {ts:.3} s");
    assert!(m.max_abs_iq_a <= limit, "{what}: |i_q| {:.2} A", m.max_abs_iq_a);
}

#[test]
fn nominal_plant_dry_meets_the_papers_figure() {
    let m = nominal(OilCase::Dry, PERIOD_1KHZ);
    println!("{m:?}");
    assert_meets_the_experiment(&m, "nominal, K_d = 0");
}

#[test]
fn nominal_plant_with_oil_loss_meets_the_papers_figure() {
    let m = nominal(OilCase::RatedDepth, PERIOD_1KHZ);
    println!("{m:?}");
    assert_meets_the_experiment(&m, "nominal, rated-depth K_d");
}

#[test]
fn closed_loop_at_500_hz_meets_the_papers_figure() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        let m = nominal(oil, Duration::from_millis(2));
        println!("{oil:?} {m:?}");
        assert_meets_the_experiment(&m, "500 Hz");
    }
}

#[test]
fn twenty_random_plants_stay_stable_and_fault_free() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for plant in 0..20 {
            let m = experiment::paper_move(
                experiment::wrist_settings(oil),
                experiment::wrist_sim(oil, Some(plant)),
                PERIOD_1KHZ,
                Duration::from_secs(15),
            )
            .unwrap();
            println!("{oil:?} plant {plant}: {m:?}");
            assert!(m.faults.is_empty(), "{oil:?} plant {plant}: faults {}", m.faults);
            // Stable: bounded overshoot, and the slow tail has converged into the ±0.5 % band within 15 s (no
            // divergence, no limit cycle); the paper's 0.76 s is not expected here (issue 8).
            assert!(m.overshoot_pct < 10.0, "{oil:?} plant {plant}: {m:?}");
            assert!(
                m.settling_time_s.is_some(),
                "{oil:?} plant {plant}: not settled in 15 s: {m:?}"
            );
            assert!(
                m.final_error_rad.abs() < experiment::SETTLING_BAND * experiment::PAPER_MOVE_RAD,
                "{oil:?} plant {plant}: {m:?}"
            );
        }
    }
}
