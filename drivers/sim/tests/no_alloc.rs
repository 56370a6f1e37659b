//! `SimBus::send`/`try_recv` and the joints' physics do not allocate after construction.
//!
//! A counting global allocator (armed per thread) watches 10 000 cycles of six joints with noise,
//! random drops, a reply delay, the exact lag model and a jittered clock (so the lag's transition
//! matrix is recomputed every cycle).

use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::protocol::{self, MotorCommand, NodeId};
use rtd_joint_sim::{FaultKnobs, SimBus, SimJoint, SimJointConfig};
use rtd_model::resolver::ResolverConfig;
use rtd_time::{ManualClock, Nanos};
use std::sync::Arc;

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

fn cycle(bus: &mut SimBus, clock: &ManualClock, k: u32, counters: &mut [u8; 2]) -> usize {
    let mut frames = 0;
    bus.send(&protocol::Sync { counter: counters[0] }.encode()).ok();
    counters[0] = counters[0].wrapping_add(1);
    clock.advance(200_000);
    while let Ok(Some(ev)) = bus.try_recv() {
        if let BusEvent::Frame(_) = ev {
            frames += 1;
        }
    }
    for j in 0..6u8 {
        let node = NodeId::new(2 * j + 2).unwrap();
        let iq = 0.3 * (f64::from(k) * 0.01 + f64::from(j)).sin();
        #[allow(clippy::cast_possible_truncation)]
        let cmd = MotorCommand {
            iq_a: iq as f32,
            enable: true,
            clear_faults: false,
            watchdog_ms: 20,
            counter: counters[1],
        };
        bus.send(&cmd.encode(node).unwrap()).ok();
    }
    counters[1] = counters[1].wrapping_add(1);
    clock.advance(800_000 + u64::from(k % 7) * 1_000);
    frames
}

#[test]
fn ten_thousand_cycles_of_six_joints_allocate_nothing() {
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let base = SimJointConfig {
        resolver: ResolverConfig {
            angle_noise_rad: 1e-3,
            velocity_noise_rad_s: 0.1,
            ..ResolverConfig::default()
        },
        faults: FaultKnobs {
            drop_probability: 0.05,
            reply_delay_ns: 100_000,
            corrupt_every_nth: 17,
            ..FaultKnobs::default()
        },
        ..SimJointConfig::default()
    };
    let joints = (0..6)
        .map(|i| SimJoint::new(base.for_index(i).unwrap()).unwrap())
        .collect();
    let mut bus = SimBus::new(clock.clone(), joints);
    let mut counters = [0u8; 2];
    for k in 0..100 {
        cycle(&mut bus, &clock, k, &mut counters);
    }
    let (frames, counted) = rtd_alloc_count::count(|| {
        (100..10_100)
            .map(|k| cycle(&mut bus, &clock, k, &mut counters))
            .sum::<usize>()
    });
    assert!(rtd_alloc_count::is_installed());
    assert_eq!(counted.allocations, 0, "{counted:?}");
    assert!(frames > 10_000 * 6 * 2 * 9 / 10, "{frames} frames went through");
}
