//! SimJoint + SimBus behaviour over real protocol frames: replies, counters, watchdog, determinism.

mod common;

use common::{Rig, samples, statuses};
use rtd_can::bus::CanBus;
use rtd_can::protocol::{self, Message, MotorCommand, MotorFaults, MotorState, NodeId};
use rtd_joint_sim::SimJointConfig;
use rtd_model::current_loop::{CurrentLoopConfig, CurrentLoopModel};
use rtd_model::resolver::ResolverConfig;

fn ideal_loop() -> CurrentLoopConfig {
    CurrentLoopConfig {
        model: CurrentLoopModel::Ideal,
        limit_a: 10.0,
    }
}

#[test]
fn every_sync_gets_a_sample_and_a_status_with_rolling_counters_and_health_on_its_slot() {
    let mut rig = Rig::one(SimJointConfig::default());
    let motor = NodeId::new(2).unwrap();
    let mut health = 0;
    for k in 0..300u32 {
        let sync_counter = rig.sync_counter;
        let msgs = rig.sync();
        let s = samples(&msgs);
        let st = statuses(&msgs);
        assert_eq!(s.len(), 1);
        assert_eq!(st.len(), 1);
        assert_eq!(u32::from(s[0].counter), k % 256);
        assert_eq!(u32::from(st[0].counter), k % 256);
        assert_eq!(st[0].state, MotorState::Disabled);
        let h: Vec<_> = msgs
            .iter()
            .filter(|m| matches!(m, Message::MotorHealth(..)))
            .collect();
        assert_eq!(h.len(), usize::from(protocol::health_due(sync_counter, motor)));
        if let Some(Message::MotorHealth(n, hm)) = h.first() {
            assert_eq!(*n, motor);
            assert_eq!(u32::from(hm.counter), health % 256);
            assert_eq!(hm.vbus_v, 48.0);
            health += 1;
        }
        rig.tick();
    }
    assert!(health >= 300 / 8);
}

#[test]
fn resolver_reports_the_motor_shaft_angle_of_the_model() {
    let cfg = SimJointConfig {
        current_loop: ideal_loop(),
        initial_position_rad: 0.01,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::one(cfg);
    let first = samples(&rig.sync())[0];
    // 0.01 rad joint = 0.8 rad motor.
    assert_eq!(
        first.angle_raw,
        rtd_model::resolver::quantize_motor_angle(0.8, 16)
    );
    rig.command(2, 0.1, true, 100);
    for _ in 0..50 {
        rig.tick();
        let msgs = rig.sync();
        let joint = &rig.bus.joints()[0];
        let expected = rtd_model::resolver::quantize_motor_angle(joint.model().motor_angle_rad(), 16);
        assert_eq!(samples(&msgs)[0].angle_raw, expected);
        assert!((statuses(&msgs)[0].iq_a - 0.1).abs() < 1e-6);
        assert_eq!(statuses(&msgs)[0].state, MotorState::Enabled);
        rig.command(2, 0.1, true, 100);
    }
    let v = samples(&rig.sync())[0].velocity_rad_s();
    let joint = &rig.bus.joints()[0];
    assert!(
        (v - joint.model().motor_velocity_rad_s()).abs()
            <= rtd_can::protocol::scaling::VELOCITY_RAD_S_PER_LSB
    );
    assert!(v > 1.0, "the motor turns: {v} rad/s");
}

#[test]
fn watchdog_cuts_the_current_when_commands_stop() {
    let cfg = SimJointConfig {
        current_loop: ideal_loop(),
        ..SimJointConfig::default()
    };
    let mut rig = Rig::one(cfg);
    rig.sync();
    rig.command(2, 1.0, true, 20);
    for ms in 1..=40u32 {
        rig.tick();
        let st = statuses(&rig.sync())[0];
        if ms < 20 {
            assert_eq!(st.state, MotorState::Enabled, "at {ms} ms");
            assert!((st.iq_a - 1.0).abs() < 1e-6);
        } else {
            assert_eq!(st.state, MotorState::Fault, "at {ms} ms");
            assert!(st.faults.contains(MotorFaults::WATCHDOG_EXPIRED));
            assert_eq!(st.iq_a, 0.0);
        }
    }
    let joint = &rig.bus.joints()[0];
    assert_eq!(joint.stats().watchdog_trips, 1);
    // Coasting after the cut: the velocity decays from the value reached at exactly 20 ms.
    let c = joint.model().coefficients();
    let v20 = c.b_rad_s2_per_a / c.a_per_s * (1.0 - (-c.a_per_s * 0.020f64).exp());
    let v40 = v20 * (-c.a_per_s * 0.020f64).exp();
    assert!((joint.state().velocity_rad_s / v40 - 1.0).abs() < 1e-9);
    // Enabling again needs clear_faults.
    rig.command(2, 1.0, true, 20);
    assert_eq!(statuses(&rig.sync())[0].state, MotorState::Fault);
    let cmd = MotorCommand {
        iq_a: 1.0,
        enable: true,
        clear_faults: true,
        watchdog_ms: 20,
        counter: 200,
    };
    rig.send(cmd, 2);
    let st = statuses(&rig.sync())[0];
    assert_eq!(st.state, MotorState::Enabled);
    assert!(st.faults.is_empty());
}

#[test]
fn a_zero_watchdog_never_drives_the_motor() {
    let mut rig = Rig::one(SimJointConfig::default());
    rig.command(2, 1.0, true, 0);
    let st = statuses(&rig.sync())[0];
    assert_eq!(st.state, MotorState::Fault);
    assert!(st.faults.contains(MotorFaults::WATCHDOG_EXPIRED));
}

#[test]
fn disable_zeroes_current_and_duplicates_and_bad_crcs_are_ignored() {
    let cfg = SimJointConfig {
        current_loop: ideal_loop(),
        ..SimJointConfig::default()
    };
    let mut rig = Rig::one(cfg);
    let node = NodeId::new(2).unwrap();
    rig.send(
        MotorCommand {
            iq_a: 2.0,
            enable: true,
            clear_faults: false,
            watchdog_ms: 50,
            counter: 7,
        },
        2,
    );
    // Same counter again: a duplicate, ignored.
    rig.send(
        MotorCommand {
            iq_a: -2.0,
            enable: true,
            clear_faults: false,
            watchdog_ms: 50,
            counter: 7,
        },
        2,
    );
    assert!((statuses(&rig.sync())[0].iq_a - 2.0).abs() < 1e-6);
    // A corrupted command: ignored and counted.
    let good = MotorCommand {
        iq_a: -3.0,
        enable: true,
        clear_faults: false,
        watchdog_ms: 50,
        counter: 8,
    }
    .encode(node)
    .unwrap();
    let mut data = *good.raw_data();
    data[7] ^= 0x55;
    rig.bus
        .send(&rtd_can::CanFrame::from_array(good.id(), data, 8).unwrap())
        .unwrap();
    assert!((statuses(&rig.sync())[0].iq_a - 2.0).abs() < 1e-6);
    assert_eq!(rig.bus.joints()[0].stats().rejected_commands, 2);
    rig.send(
        MotorCommand {
            iq_a: 2.0,
            enable: false,
            clear_faults: false,
            watchdog_ms: 50,
            counter: 9,
        },
        2,
    );
    let st = statuses(&rig.sync())[0];
    assert_eq!((st.state, st.iq_a), (MotorState::Disabled, 0.0));
}

#[test]
fn commands_for_other_nodes_do_not_move_this_joint() {
    let base = SimJointConfig {
        current_loop: ideal_loop(),
        ..SimJointConfig::default()
    };
    let configs: Vec<_> = (0..3).map(|i| base.for_index(i).unwrap()).collect();
    let mut rig = Rig::new(&configs);
    rig.sync();
    rig.command(4, 1.0, true, 100); // joint 1's motor board
    for _ in 0..10 {
        rig.tick();
        let msgs = rig.sync();
        assert_eq!(samples(&msgs).len(), 3);
        assert_eq!(statuses(&msgs).len(), 3);
    }
    let j = rig.bus.joints();
    assert_eq!(j[0].state().position_rad, 0.0);
    assert!(j[1].state().position_rad > 0.0);
    assert_eq!(j[2].state().position_rad, 0.0);
}

/// A scripted session: commands, noise, random drops. Returns every frame's bytes in order.
fn session(seed: u64) -> Vec<(u16, Vec<u8>)> {
    let mut cfg = SimJointConfig {
        seed,
        resolver: ResolverConfig {
            angle_noise_rad: 2e-3,
            velocity_noise_rad_s: 0.05,
            ..ResolverConfig::default()
        },
        ..SimJointConfig::default()
    };
    cfg.faults.drop_probability = 0.1;
    let mut rig = Rig::one(cfg);
    let mut out = Vec::new();
    for k in 0..500u32 {
        for f in rig.sync_raw() {
            out.push((f.id(), f.data().to_vec()));
        }
        let iq = 0.5 * (f64::from(k) * 0.02).sin();
        #[allow(clippy::cast_possible_truncation)]
        rig.command(2, iq as f32, true, 20);
        rig.tick();
    }
    out
}

#[test]
fn same_seed_gives_byte_identical_frames() {
    let a = session(11);
    assert_eq!(a, session(11));
    assert_ne!(a, session(12));
    assert!(a.len() > 800, "{} frames", a.len());
}

#[test]
fn bus_off_is_reported_and_refuses_sends_until_restart() {
    let mut rig = Rig::one(SimJointConfig::default());
    rig.bus.set_bus_off(true);
    assert_eq!(
        rig.bus.try_recv().unwrap(),
        Some(rtd_can::bus::BusEvent::Error(rtd_can::bus::BusErrorEvent::BusOff))
    );
    assert_eq!(
        rig.bus.send(&protocol::Sync { counter: 0 }.encode()),
        Err(rtd_can::bus::BusError::BusOff)
    );
    assert_eq!(rig.bus.try_recv().unwrap(), None);
    rig.bus.set_bus_off(false);
    assert_eq!(
        rig.bus.try_recv().unwrap(),
        Some(rtd_can::bus::BusEvent::Error(
            rtd_can::bus::BusErrorEvent::Restarted
        ))
    );
    assert_eq!(rig.sync().len(), 2);
}

#[test]
fn oil_condition_and_uncertainty_shape_the_effective_parameters() {
    use rtd_model::JointParams;
    use rtd_model::oil::OilCondition;
    let oil = SimJointConfig {
        oil: Some(OilCondition::default()),
        ..SimJointConfig::default()
    };
    let p = oil.effective_params();
    assert_eq!(
        p.oil_damping_nms_per_rad,
        rtd_model::oil::rated_depth_oil_damping(80.0)
    );
    let sampled = SimJointConfig {
        uncertainty_rel: 0.2,
        seed: 4,
        ..SimJointConfig::default()
    };
    assert_eq!(sampled.effective_params(), JointParams::sample(4, 0, 0.2));
    // The simulated joint runs with them: with oil the same current gives a lower top speed.
    let run = |cfg: SimJointConfig| {
        let mut rig = Rig::one(SimJointConfig {
            current_loop: ideal_loop(),
            ..cfg
        });
        rig.command(2, 0.2, true, 1000);
        for _ in 0..500 {
            rig.tick();
            rig.sync();
            rig.command(2, 0.2, true, 1000);
        }
        rig.bus.joints()[0].state().velocity_rad_s
    };
    assert!(run(oil) < 0.5 * run(SimJointConfig::default()));
    let bad = SimJointConfig {
        uncertainty_rel: 2.0,
        ..SimJointConfig::default()
    };
    assert!(matches!(
        rtd_joint_sim::SimJoint::new(bad),
        Err(rtd_joint_sim::SimConfigError::Uncertainty(_))
    ));
}

#[test]
fn a_load_torque_that_balances_the_drive_holds_the_joint_still() {
    // With sampled parameters: the disturbance must be scaled with the parameters the joint runs with.
    let mut cfg = SimJointConfig {
        current_loop: ideal_loop(),
        uncertainty_rel: 0.2,
        seed: 3,
        ..SimJointConfig::default()
    };
    let p = cfg.effective_params();
    let iq = 0.5;
    cfg.disturbance.load_nm = p.torque_constant_nm_per_a * iq;
    let mut rig = Rig::one(cfg.clone());
    rig.command(2, iq as f32, true, 1000);
    for _ in 0..200 {
        rig.tick();
        rig.sync();
    }
    assert!(rig.bus.joints()[0].state().velocity_rad_s.abs() < 1e-9);
    // The same load without current drives the joint backwards.
    let mut idle = Rig::one(cfg);
    idle.sync();
    idle.tick();
    idle.sync();
    assert!(idle.bus.joints()[0].state().velocity_rad_s < 0.0);
}
