//! The disturbance observer in the engine's loop (issue 8), on the deterministic rig (SimBus, ManualClock):
//! the paper's 3π/2 rad move with K_r alone and with K_r + observer, and a step load during hold.
//!
//! Measured figures for all 42 runs are in `docs/robustness.md` (`plant_sweep --observer 800`, `--scan`), also
//! with resolver noise and a slower board current loop (what the observer's model omits).

use core::time::Duration;

use rtd::engine::JointSettings;
use rtd::engine::settings::ObserverSettings;
use rtd::rig::{self as experiment, MoveMetrics, OilCase, Rig};
use rtd_ipc_types::{Command, FaultBits, MoveTarget};
use rtd_joint_sim::SimJointConfig;
use rtd_model::DisturbanceTorques;
use rtd_model::current_loop::CurrentLoopModel;

const PERIOD: Duration = Duration::from_millis(1);
/// One LSB of the 16-bit resolver (motor shaft), rad.
const LSB_RAD: f64 = core::f64::consts::TAU / 65536.0;

/// The wrist with the default observer (on, 800 rad/s).
fn with_observer(oil: OilCase) -> JointSettings {
    let s = experiment::wrist_settings(oil);
    assert_eq!(s.observer, ObserverSettings::paper_default());
    s
}

/// The wrist with the observer at `bandwidth_rad_s`.
fn at_bandwidth(oil: OilCase, bandwidth_rad_s: f64) -> JointSettings {
    let mut s = experiment::wrist_settings(oil);
    s.observer = ObserverSettings {
        enabled: true,
        bandwidth_rad_s,
    };
    s
}

/// K_r and the feedforward alone.
fn kr_alone(oil: OilCase) -> JointSettings {
    let mut s = experiment::wrist_settings(oil);
    s.observer = ObserverSettings::off();
    s
}

fn paper_move(s: JointSettings, oil: OilCase, plant: Option<u64>, run_s: u64) -> MoveMetrics {
    paper_move_on(s, experiment::wrist_sim(oil, plant), run_s)
}

fn paper_move_on(s: JointSettings, sim: SimJointConfig, run_s: u64) -> MoveMetrics {
    experiment::paper_move(s, sim, PERIOD, Duration::from_secs(run_s)).unwrap()
}

/// The simulated joint with `noise_lsb` rms of resolver angle noise and a first-order current loop of `tau_s`.
fn imperfect_sim(oil: OilCase, plant: Option<u64>, noise_lsb: f64, tau_s: f64) -> SimJointConfig {
    let mut sim = experiment::wrist_sim(oil, plant);
    sim.resolver.angle_noise_rad = noise_lsb * LSB_RAD;
    sim.current_loop.model = CurrentLoopModel::FirstOrderLag {
        time_constant_s: tau_s,
    };
    sim
}

fn meets(m: &MoveMetrics) -> bool {
    let limit = JointSettings::paper_wrist("w").limits.current_a;
    m.faults.is_empty()
        && m.overshoot_pct <= 0.5
        && m.settling_time_s.is_some_and(|t| t <= 0.76)
        && m.max_abs_iq_a <= limit
}

#[test]
fn nominal_plant_meets_the_papers_figure_with_the_observer() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        let m = paper_move(with_observer(oil), oil, None, 3);
        println!("{oil:?}: {m:?}");
        assert!(meets(&m), "{oil:?}: {m:?}");
    }
}

/// The observer must make the ensemble better, never worse: more runs meet the figure than with K_r alone,
/// every run stays fault-free, within the current limit, and settled by the end of the record.
#[test]
fn observer_improves_the_random_plants_and_keeps_them_fault_free() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        let (mut met_kr, mut met_dob) = (0, 0);
        for plant in 0..20 {
            let kr = paper_move(kr_alone(oil), oil, Some(plant), 3);
            let dob = paper_move(with_observer(oil), oil, Some(plant), 3);
            println!("{oil:?} plant {plant}: K_r {kr:?}\n  +DOB {dob:?}");
            met_kr += usize::from(meets(&kr));
            met_dob += usize::from(meets(&dob));
            assert!(dob.faults.is_empty(), "{oil:?} plant {plant}: {dob:?}");
            assert!(dob.max_abs_iq_a <= 10.0, "{oil:?} plant {plant}: {dob:?}");
            assert!(dob.overshoot_pct < 1.0, "{oil:?} plant {plant}: {dob:?}");
            assert!(
                dob.settling_time_s.is_some_and(|t| t < 1.0),
                "{oil:?} plant {plant}: {dob:?}"
            );
        }
        println!("{oil:?}: K_r meets on {met_kr}/20, K_r + observer on {met_dob}/20");
        assert!(met_dob > met_kr, "{oil:?}: {met_dob} vs {met_kr}");
    }
}

/// Issue 8's goal on every run: the nominal plant and 20 random ones, dry and with the oil loss, each within
/// 0.5 % overshoot and ±0.5 % in 0.76 s with |i_q| within the limit (3 s records; the 15 s records of
/// `plant_sweep --observer 800` give the same figures).
#[test]
fn every_plant_meets_the_papers_figure_with_the_observer() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for plant in std::iter::once(None).chain((0..20).map(Some)) {
            let m = paper_move(with_observer(oil), oil, plant, 3);
            assert!(meets(&m), "{oil:?} plant {plant:?}: {m:?}");
        }
    }
}

/// Hold at 0, step load on the motor shaft at 0.5 s; returns (peak |error| rad, |error| 2 s later, faults).
fn hold_against_load(s: JointSettings, load_nm: f64) -> (f64, f64, FaultBits) {
    let mut rig = Rig::single(s, experiment::wrist_sim(OilCase::Dry, None), PERIOD).unwrap();
    rig.run(5);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(500);
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(DisturbanceTorques {
        load_nm,
        ..DisturbanceTorques::default()
    });
    let (mut peak, mut faults) = (0.0_f64, FaultBits::empty());
    for _ in 0..2000 {
        rig.step();
        peak = peak.max(rig.state(0).position_rad.abs());
        faults.insert(rig.state(0).faults);
    }
    (peak, rig.state(0).position_rad.abs(), faults)
}

#[test]
fn observer_stiffens_the_hold_against_a_step_load() {
    // 0.01 N·m (0.076 A worth): K_r alone sags, the observer cancels it within a few tens of ms.
    let (peak_kr, late_kr, f_kr) = hold_against_load(kr_alone(OilCase::Dry), 0.01);
    let (peak_dob, late_dob, f_dob) = hold_against_load(with_observer(OilCase::Dry), 0.01);
    println!("K_r: peak {peak_kr} late {late_kr} {f_kr}; +DOB: peak {peak_dob} late {late_dob} {f_dob}");
    assert!(f_dob.is_empty());
    assert!(peak_dob < 0.2 * peak_kr, "{peak_dob} vs {peak_kr}");
    assert!(late_dob < 1e-3, "{late_dob}");
    // 0.1 N·m drags K_r alone into a following-error fault (engine_faults.rs); with the observer it holds.
    let (_, _, f_kr) = hold_against_load(kr_alone(OilCase::Dry), 0.1);
    let (peak_dob, late_dob, f_dob) = hold_against_load(with_observer(OilCase::Dry), 0.1);
    assert!(f_kr.contains(FaultBits::FOLLOWING_ERROR), "{f_kr}");
    assert!(f_dob.is_empty(), "{f_dob}");
    // Held, and recovering; the last millimetres are K_r's slow tail (docs/robustness.md), not asserted here.
    assert!(peak_dob < 0.05 && late_dob < peak_dob, "{peak_dob} {late_dob}");
}

/// What the observer's model omits: a resolver with 2 LSB rms of angle noise (the AD2S1210 at 16 bit; see
/// `docs/robustness.md`) and a board current loop four times slower than the default (τ = 5 ms, ~20 ms
/// settling). With the default observer every run still meets the paper's figure, and the current noise it
/// makes of the resolver's LSBs stays a few mA.
#[test]
fn every_plant_meets_the_figure_with_resolver_noise_and_a_slow_current_loop() {
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for plant in std::iter::once(None).chain((0..20).map(Some)) {
            let m = paper_move_on(with_observer(oil), imperfect_sim(oil, plant, 2.0, 5e-3), 3);
            assert!(meets(&m), "{oil:?} plant {plant:?}: {m:?}");
            assert!(m.hold_iq_rms_a < 5e-3, "{oil:?} plant {plant:?}: {m:?}");
        }
    }
}

/// Why the default is 800 rad/s and not 600: with the slow current loop the worst plant (16: J +18 %,
/// k_t −20 %) overshoots past 0.5 % at 600 rad/s, and meets the figure at 800.
#[test]
fn the_slow_current_loop_needs_the_default_bandwidth() {
    let sim = || imperfect_sim(OilCase::Dry, Some(16), 0.0, 5e-3);
    let at_600 = paper_move_on(at_bandwidth(OilCase::Dry, 600.0), sim(), 3);
    let at_default = paper_move_on(with_observer(OilCase::Dry), sim(), 3);
    println!("600 rad/s: {at_600:?}\ndefault: {at_default:?}");
    assert!(at_600.overshoot_pct > 0.5, "{at_600:?}");
    assert!(meets(&at_default), "{at_default:?}");
}

/// The price of bandwidth: on a noisy resolver the observer turns LSBs into current, more the faster it is
/// (K_r alone passes less than the 1 mA command resolution). Nominal plant, 4 LSB rms.
#[test]
fn current_noise_at_hold_grows_with_the_observer_bandwidth() {
    let noisy = || imperfect_sim(OilCase::Dry, None, 4.0, 1.25e-3);
    let kr = paper_move_on(kr_alone(OilCase::Dry), noisy(), 3).hold_iq_rms_a;
    let rms: Vec<f64> = [300.0, 800.0, 2000.0]
        .into_iter()
        .map(|bw| paper_move_on(at_bandwidth(OilCase::Dry, bw), noisy(), 3).hold_iq_rms_a)
        .collect();
    println!("i_q rms at hold, 4 LSB: K_r {kr} A, observer 300/800/2000 rad/s {rms:?} A");
    assert!(kr < 1e-3, "{kr}");
    assert!(rms[0] < rms[1] && rms[1] < rms[2], "{rms:?}");
    // 800 rad/s: a few mA, i.e. well under 0.1 % of the 10 A range.
    assert!(rms[1] > kr && rms[1] < 1e-2, "{rms:?}");
}

/// Why a hardware joint opts in instead of getting the observer by default: if the board's current loop is a
/// 5 ms dead time (the paper's own model of it) rather than the simulated lag, 800 rad/s is unstable — the
/// joint oscillates until a fault stops it — while K_r alone and a low bandwidth stay stable
/// (`joint-design analyze` gives the margins).
#[test]
fn a_dead_time_current_loop_destabilizes_the_default_bandwidth() {
    let delayed = || {
        let mut sim = experiment::wrist_sim(OilCase::Dry, None);
        sim.current_loop.model = CurrentLoopModel::Delay { delay_s: 5e-3 };
        sim
    };
    let fast = paper_move_on(with_observer(OilCase::Dry), delayed(), 3);
    println!("800 rad/s, 5 ms delay: {fast:?}");
    // The oscillation grows until a fault stops the joint (or, if none did, it would still be oscillating).
    assert!(!meets(&fast), "{fast:?}");
    assert!(!fast.faults.is_empty() || fast.hold_iq_rms_a > 1.0, "{fast:?}");
    for s in [kr_alone(OilCase::Dry), at_bandwidth(OilCase::Dry, 200.0)] {
        let m = paper_move_on(s, delayed(), 3);
        assert!(
            m.faults.is_empty() && m.max_abs_iq_a < 3.0 && m.hold_iq_rms_a < 0.01,
            "{m:?}"
        );
        assert!(m.settling_time_s.is_some_and(|t| t < 3.0), "{m:?}");
    }
}

/// The paper's move (oil case, nominal plant) with one stall of the control thread of `stall_ms` at 0.3 s:
/// the clock jumps, the plant runs on with the last command, as under a real-time stall. Returns overshoot
/// (%) and settling time of a 3 s record.
fn move_with_stall(s: JointSettings, stall_ms: u32) -> (f64, Option<f64>) {
    let mut rig = Rig::single(s, experiment::wrist_sim(OilCase::RatedDepth, None), PERIOD).unwrap();
    rig.run(5);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(5);
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(experiment::PAPER_MOVE_RAD),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    let t0 = rig.now();
    let mut samples = Vec::new();
    for k in 0..3000 {
        if k == 300 {
            rig.clock.advance_by(PERIOD * stall_ms);
        }
        rig.step();
        samples.push((
            rig.now().saturating_sub(t0).as_secs_f64(),
            rig.state(0).position_rad,
        ));
    }
    experiment::analyse(&samples, 0.0, experiment::PAPER_MOVE_RAD)
}

/// A hazard the 42 runs do not show: the observer's model assumes every cycle is one period long, and its
/// delay margin is a few ms, so a stall of the control thread during a move (the plant runs on for several
/// periods with the last command) would turn the position jump into a disturbance kick. The loop's
/// innovation gate (`OBSERVER_INNOVATION_GATE_RAD`) re-seeds the estimate instead. Measured: without the gate
/// a 2 ms stall raised the overshoot from 0.04 % to 0.46 % and a 5 ms stall took 1.95 s to settle; with it
/// the 2 ms stall changes nothing and the 5 ms one settles in 1.02 s (K_r alone: 0.15 % unchanged, 0.94 s).
#[test]
fn a_stall_of_the_control_thread_is_ridden_through_like_k_r_alone() {
    let (kr0, _) = move_with_stall(kr_alone(OilCase::RatedDepth), 0);
    let (kr2, _) = move_with_stall(kr_alone(OilCase::RatedDepth), 2);
    let (_, kr5_ts) = move_with_stall(kr_alone(OilCase::RatedDepth), 5);
    let (dob0, _) = move_with_stall(with_observer(OilCase::RatedDepth), 0);
    let (dob2, _) = move_with_stall(with_observer(OilCase::RatedDepth), 2);
    let (_, dob5_ts) = move_with_stall(with_observer(OilCase::RatedDepth), 5);
    println!("K_r {kr0} -> {kr2} % (5 ms: {kr5_ts:?}); +DOB {dob0} -> {dob2} % (5 ms: {dob5_ts:?})");
    assert!((kr2 - kr0).abs() < 0.02, "{kr0} {kr2}");
    assert!((dob2 - dob0).abs() < 0.02 && dob2 <= 0.5, "{dob0} {dob2}");
    let (kr5, dob5) = (kr5_ts.unwrap(), dob5_ts.unwrap());
    assert!(dob5 < kr5 + 0.2, "{dob5} vs {kr5}");
}
