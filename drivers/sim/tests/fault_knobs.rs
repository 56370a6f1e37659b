//! Each fault knob does what it says, seen from the controller's side of the bus.

mod common;

use common::{Rig, samples, statuses};
use rtd_can::protocol::{self, DecodeError, Message, MotorFaults, MotorState, ResolverFaults};
use rtd_joint_sim::{FaultKnobs, SimJointConfig};
use rtd_time::{Clock, Nanos};

fn with(faults: FaultKnobs) -> SimJointConfig {
    SimJointConfig {
        faults,
        ..SimJointConfig::default()
    }
}

/// Frames received over `n` SYNCs (health frames included).
fn count_over(rig: &mut Rig, n: u32) -> usize {
    (0..n)
        .map(|_| {
            let k = rig.sync_raw().len();
            rig.tick();
            k
        })
        .sum()
}

#[test]
fn drop_every_nth_removes_exactly_those_frames() {
    let mut clean = Rig::one(SimJointConfig::default());
    let mut lossy = Rig::one(with(FaultKnobs {
        drop_every_nth: 4,
        ..FaultKnobs::default()
    }));
    let all = count_over(&mut clean, 200);
    let kept = count_over(&mut lossy, 200);
    assert_eq!(kept, all - all / 4);
    let stats = lossy.bus.joints()[0].stats();
    assert_eq!(stats.frames_dropped as usize, all / 4);
    assert_eq!(stats.frames_generated as usize, all);
}

#[test]
fn dropped_frames_leave_gaps_in_the_counters() {
    // Every 3rd frame: with 2-3 frames per SYNC the drops fall on samples now and then.
    let mut rig = Rig::one(with(FaultKnobs {
        drop_every_nth: 3,
        ..FaultKnobs::default()
    }));
    let mut counters = Vec::new();
    for _ in 0..40 {
        counters.extend(samples(&rig.sync()).iter().map(|s| s.counter));
        rig.tick();
    }
    assert!(
        counters.windows(2).any(|w| w[1] != w[0].wrapping_add(1)),
        "a gap shows the loss"
    );
    assert!(counters.windows(2).all(|w| w[1] != w[0]), "no counter repeats");
}

#[test]
fn drop_probability_drops_about_that_share_and_one_drops_everything() {
    let mut rig = Rig::one(with(FaultKnobs {
        drop_probability: 0.3,
        ..FaultKnobs::default()
    }));
    let kept = count_over(&mut rig, 2000);
    let generated = rig.bus.joints()[0].stats().frames_generated as f64;
    let share = 1.0 - kept as f64 / generated;
    assert!((share - 0.3).abs() < 0.03, "dropped share {share}");
    let mut mute = Rig::one(with(FaultKnobs {
        drop_probability: 1.0,
        ..FaultKnobs::default()
    }));
    assert_eq!(count_over(&mut mute, 50), 0);
}

#[test]
fn reply_delay_holds_frames_until_due() {
    let mut rig = Rig::one(with(FaultKnobs {
        reply_delay_ns: 300_000,
        ..FaultKnobs::default()
    }));
    assert!(rig.sync_raw().is_empty());
    rig.clock.advance(299_999);
    assert!(rig.drain().is_empty());
    rig.clock.advance(1);
    let late = rig.drain();
    assert_eq!(late.len(), 2);
    assert!(matches!(
        protocol::decode(&late[0]),
        Ok(Message::ResolverSample(..))
    ));
}

#[test]
fn corrupt_every_nth_breaks_exactly_that_crc() {
    let mut rig = Rig::one(with(FaultKnobs {
        corrupt_every_nth: 2,
        ..FaultKnobs::default()
    }));
    let mut bad = 0u64;
    let mut good = 0u64;
    for _ in 0..100 {
        for f in rig.sync_raw() {
            match protocol::decode(&f) {
                Err(DecodeError::BadCrc { .. }) => bad += 1,
                Ok(_) => good += 1,
                Err(e) => panic!("{e:?}"),
            }
        }
        rig.tick();
    }
    assert!(bad > 0 && bad.abs_diff(good) <= 1, "bad {bad} good {good}");
    assert_eq!(rig.bus.joints()[0].stats().frames_corrupted, bad);
}

#[test]
fn silent_boards_stop_answering_and_come_back() {
    let mut rig = Rig::one(with(FaultKnobs {
        resolver_silent: true,
        ..FaultKnobs::default()
    }));
    let msgs = rig.sync();
    assert!(samples(&msgs).is_empty());
    assert_eq!(statuses(&msgs).len(), 1);
    let knobs = rig.bus.joints_mut()[0].faults_mut();
    knobs.resolver_silent = false;
    knobs.motor_silent = true;
    rig.tick();
    let msgs = rig.sync();
    assert_eq!(samples(&msgs).len(), 1);
    assert!(msgs.iter().all(|m| matches!(m, Message::ResolverSample(..))));
    // A silent motor board still obeys commands.
    rig.command(2, 1.0, true, 50);
    rig.tick();
    rig.sync();
    assert_eq!(rig.bus.joints()[0].motor_state(), MotorState::Enabled);
}

#[test]
fn forced_motor_fault_bits_take_the_drive_down_until_cleared() {
    let mut rig = Rig::one(SimJointConfig::default());
    rig.command(2, 1.0, true, 100);
    rig.tick();
    assert_eq!(statuses(&rig.sync())[0].state, MotorState::Enabled);
    rig.bus.joints_mut()[0].faults_mut().motor_fault_bits = MotorFaults::OVER_TEMPERATURE.bits();
    rig.tick();
    let st = statuses(&rig.sync())[0];
    assert_eq!(st.state, MotorState::Fault);
    assert!(st.faults.contains(MotorFaults::OVER_TEMPERATURE));
    assert_eq!(rig.bus.joints()[0].model().current_loop().output_a(), 0.0);
    // Clearing while the cause persists keeps the fault.
    let clear = |counter| protocol::MotorCommand {
        iq_a: 1.0,
        enable: true,
        clear_faults: true,
        watchdog_ms: 100,
        counter,
    };
    rig.send(clear(100), 2);
    assert_eq!(statuses(&rig.sync())[0].state, MotorState::Fault);
    rig.bus.joints_mut()[0].faults_mut().motor_fault_bits = 0;
    rig.send(clear(101), 2);
    let st = statuses(&rig.sync())[0];
    assert_eq!(st.state, MotorState::Enabled);
    assert!(st.faults.is_empty());
}

#[test]
fn forced_resolver_fault_bits_are_reported() {
    let bits = ResolverFaults::LOS.bits() | ResolverFaults::DOS_OVERRANGE.bits();
    let mut rig = Rig::one(with(FaultKnobs {
        resolver_fault_bits: bits,
        ..FaultKnobs::default()
    }));
    let s = samples(&rig.sync())[0];
    assert_eq!(s.faults.bits(), bits);
}

#[test]
fn wait_rx_never_sleeps_and_a_delayed_frame_is_released_by_the_clock() {
    use rtd_can::bus::CanBus;
    use std::time::{Duration, Instant};
    let mut rig = Rig::one(SimJointConfig::default());
    // Nothing in flight: no wait even with a long timeout.
    assert!(!rig.bus.wait_rx(Duration::from_secs(10)).unwrap());
    assert_eq!(rig.bus.next_event_at(), None);
    rig.bus.joints_mut()[0].faults_mut().reply_delay_ns = 300_000;
    let sent_at = rig.clock.now();
    assert!(rig.sync_raw().is_empty());
    assert_eq!(rig.bus.next_event_at(), Some(sent_at + Nanos(300_000)));
    // A frame in flight and a ManualClock that does not move: the bus answers at once instead of sleeping
    // out the timeout in real time (it used to sleep the whole 10 s here, on the daemon's RT thread under --sim).
    let t0 = Instant::now();
    assert!(!rig.bus.wait_rx(Duration::from_secs(10)).unwrap());
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    rig.clock.advance(300_000);
    assert!(rig.bus.wait_rx(Duration::ZERO).unwrap());
    assert_eq!(rig.drain().len(), 2);
    assert_eq!(rig.bus.next_event_at(), None);
}
