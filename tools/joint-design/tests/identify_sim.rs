//! `joint-design identify` validated on rtd-model's joint in process: random plants (±20 % J, k_t, k_b), both
//! oil cases (the paper's K_d = 0 and the oil loss at 1000 m), the resolver's 16-bit quantization and 2 LSB of
//! noise, the paper's current lag and its 5 ms dead time. The identified J and total viscous coefficient are
//! within 2 % of the truth, their 95 % intervals cover it, and the current loop's delay or lag comes within one
//! period. The excitation is `jog excite`'s (rtd-control's `ExcitationPlan`, its defaults).

use joint_design::identify::estimate::{Given, identify};
use joint_design::identify::simulate::{Experiment, run};
use rtd_control::excitation::{ExcitationOptions, ExcitationPlan};
use rtd_model::JointParams;
use rtd_model::current_loop::{CurrentLoopConfig, CurrentLoopModel};
use rtd_model::oil::OilCase;

fn check(e: &Experiment, label: &str) {
    let plan = ExcitationPlan::new(ExcitationOptions::default()).unwrap();
    let series = run(e, &plan).unwrap();
    let given = Given {
        torque_constant_nm_per_a: e.plant.torque_constant_nm_per_a,
        viscous_damping_nms_per_rad: e.plant.viscous_damping_nms_per_rad,
    };
    let id = identify(&series, given).unwrap();
    let s = &id.snippet.identified;
    let p = e.plant;
    let total = p.viscous_damping_nms_per_rad * p.gear_ratio + p.oil_damping_nms_per_rad;
    let j_err = s.inertia_kgm2.value / p.inertia_kgm2 - 1.0;
    let b_err = s.viscous_total_nms_per_rad.value / total - 1.0;
    eprintln!(
        "{label}: J {:+.3} % (±{:.3} %), viscous {:+.3} % (±{:.3} %), delay {:.3} ms lag {:.3} ms, coulomb {:.2e} [{:.2e}, {:.2e}]",
        100.0 * j_err,
        100.0 * s.inertia_kgm2.rel_half_width(),
        100.0 * b_err,
        100.0 * s.viscous_total_nms_per_rad.rel_half_width(),
        1e3 * s.current_delay_s.value,
        1e3 * s.current_lag_s.value,
        s.coulomb_nm.value,
        s.coulomb_nm.low,
        s.coulomb_nm.high,
    );
    assert!(j_err.abs() < 0.02, "{label}: J off by {j_err}");
    assert!(b_err.abs() < 0.02, "{label}: viscous off by {b_err}");
    assert!(
        s.inertia_kgm2.covers(p.inertia_kgm2),
        "{label}: J {:?} vs {}",
        s.inertia_kgm2,
        p.inertia_kgm2
    );
    assert!(
        s.viscous_total_nms_per_rad.covers(total),
        "{label}: viscous {:?} vs {total}",
        s.viscous_total_nms_per_rad
    );
    assert!(s.coulomb_nm.covers(0.0), "{label}: coulomb {:?}", s.coulomb_nm);
    let (delay, lag) = match e.current_loop.model {
        CurrentLoopModel::FirstOrderLag { time_constant_s } => (e.command_latency_s, time_constant_s),
        CurrentLoopModel::Delay { delay_s } => (e.command_latency_s + delay_s, 0.0),
        CurrentLoopModel::Ideal => (e.command_latency_s, 0.0),
    };
    assert!(
        (s.current_delay_s.value - delay).abs() < e.period_s
            && (s.current_lag_s.value - lag).abs() < e.period_s,
        "{label}: delay {:?} lag {:?}, truth {delay} {lag}",
        s.current_delay_s,
        s.current_lag_s
    );
}

fn plant(oil: OilCase, index: u32) -> JointParams {
    let base = JointParams::paper_nominal();
    base.with_oil_damping(oil.oil_damping(base.gear_ratio))
        .sample_around(17, index, 0.2)
}

#[test]
fn random_plants_in_both_oil_cases_with_the_lag() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for index in 0..3 {
            check(
                &Experiment::paper(plant(oil, index), u64::from(index)),
                &format!("{oil:?} plant {index}"),
            );
        }
    }
}

#[test]
fn the_paper_dead_time_current_loop() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        let e = Experiment {
            current_loop: CurrentLoopConfig {
                model: CurrentLoopModel::PAPER_DELAY,
                ..CurrentLoopConfig::default()
            },
            ..Experiment::paper(plant(oil, 7), 7)
        };
        check(&e, &format!("{oil:?} plant 7, 5 ms dead time"));
    }
}
