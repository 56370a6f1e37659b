//! The publishing RT cycle allocates nothing past the RT pool: 10 000 cycles after warm-up with real
//! iceoryx2 ports (a temporary root and instance) serving commands (a move, a jog, a clear, a re-enable),
//! setpoint samples and two stop events from a client thread, a subscriber joining mid-run, a latched fault and
//! overruns, on the simulated joint with a manual clock. The global allocator is the daemon's pool
//! (`rtd_rt_alloc::RtAlloc`) over a counting allocator: every call that gets past the pool on this thread is
//! counted. The client thread allocates on its own and is not counted.

use std::sync::atomic::AtomicUsize;
use std::time::Duration;

use super::*;
use crate::config::Config;
use crate::logging;
use crate::persist;
use crate::rt::Wake;
use crate::rt::periodic::CycleEnd;
use ringbuf::traits::Consumer;
use rtd_ipc::{Client, IpcConfig, SidePorts};
use rtd_ipc_types::{
    CommandRequest, DaemonInfo, JointCommand, JointMode, JointSetpoint, MoveTarget, SetpointSample,
};
use rtd_time::{Clock, ManualClock};

#[global_allocator]
static GLOBAL: rtd_rt_alloc::RtAlloc<rtd_alloc_count::CountingAllocator> =
    rtd_rt_alloc::RtAlloc::new(rtd_alloc_count::CountingAllocator);

fn sim_of(cycle: &mut RtCycle) -> &mut rtd_joint_sim::SimBus {
    match cycle.buses_mut().first_mut() {
        Some(AnyBus::Sim(b)) => b,
        _ => panic!("the sim default has one sim bus"),
    }
}

/// What the client thread does at a cycle.
#[derive(Clone, Copy)]
enum Act {
    Command(JointCommand),
    Setpoints,
    Subscribe,
    Stop,
}

#[test]
fn ten_thousand_publishing_cycles_allocate_nothing_past_the_pool() {
    let dir = std::env::temp_dir().join(format!("rtd-noalloc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ipc_config = IpcConfig::new("noalloc").unwrap().with_root(dir.join("ipc"));
    let setup = rtd_ipc::DaemonSetup::prepare(&ipc_config).unwrap();
    let mut info = DaemonInfo::EMPTY;
    info.joint_count = 1;
    let _side = SidePorts::create(&setup, &info).unwrap();
    let ports = rtd_ipc::RtPorts::create(&setup).unwrap();

    let cfg = Config::sim_default().unwrap();
    let manual = Arc::new(ManualClock::new(Nanos(1_000_000_000)));
    let clock: Arc<dyn Clock> = manual.clone();
    let buses = super::super::bus::open_buses(&cfg, &clock).unwrap();
    let engine = Engine::new(cfg.engine_settings());
    let (stats_tx, mut stats_rx) = crate::ipc::stats_ring(4);
    let (log, mut drain) = logging::ring(256);
    let stop = Arc::new(AtomicBool::new(false));
    let target = persist::Target {
        path: dir.join("state.toml"),
        instance: "noalloc".into(),
    };
    let wrist = persist::JointIdentity {
        name: "wrist".into(),
        bus: "sim0".into(),
        resolver_node: 1,
        motor_node: 2,
    };
    let (homing, writer) =
        persist::spawn_writer(target, vec![wrist], Default::default(), Arc::clone(&stop)).unwrap();
    let heartbeat = Arc::new(AtomicU64::new(0));
    let parts = CycleParts {
        engine,
        buses,
        stats: stats_tx,
        log,
        homing,
        heartbeat: Arc::clone(&heartbeat),
        start_ns: manual.now().0,
    };
    let mut cycle = RtCycle::new(parts, ports);

    let script: Vec<(u64, Act)> = vec![
        (10, Act::Command(JointCommand::set_zero(0.0))),
        (20, Act::Command(JointCommand::enable())),
        (
            30,
            Act::Command(JointCommand::move_to(MoveTarget::Absolute(1.0), 0.0, 0.0)),
        ),
        (2_500, Act::Subscribe),
        (3_000, Act::Command(JointCommand::jog(0.5, 10.0, 200))),
        (3_100, Act::Command(JointCommand::jog(0.5, 10.0, 200))),
        (4_000, Act::Setpoints),
        (
            5_000,
            Act::Command(JointCommand::move_to(MoveTarget::Relative(-0.5), 2.0, 20.0)),
        ),
        (7_200, Act::Command(JointCommand::clear_faults())),
        (7_300, Act::Command(JointCommand::enable())),
        (
            7_400,
            Act::Command(JointCommand::move_to(MoveTarget::Absolute(0.0), 0.0, 0.0)),
        ),
        (10_500, Act::Stop),
        (11_000, Act::Stop),
    ];
    // The client thread does act `i` once `want` is i + 1 and sets `done` to i + 1 when its request (or
    // sample, or event) is on its way; the cycle waits for that by spinning on atomics (no allocation).
    let want = Arc::new(AtomicUsize::new(0));
    let done = Arc::new(AtomicUsize::new(0));
    let accepted = Arc::new(AtomicUsize::new(0));
    let client_thread = {
        let (want, done, accepted, acts) = (
            Arc::clone(&want),
            Arc::clone(&done),
            Arc::clone(&accepted),
            script.iter().map(|(_, a)| *a).collect::<Vec<_>>(),
        );
        let config = ipc_config.clone();
        std::thread::spawn(move || {
            let client = Client::connect(&config).unwrap();
            let mut setpoints = client.setpoint_publisher().unwrap();
            let mut subscription = None;
            for (i, act) in acts.into_iter().enumerate() {
                while want.load(Ordering::Acquire) <= i {
                    std::thread::yield_now();
                }
                match act {
                    Act::Command(cmd) => {
                        let pending = client.submit(&CommandRequest::new(0, cmd)).unwrap();
                        done.store(i + 1, Ordering::Release);
                        if pending.wait(Duration::from_secs(10)).unwrap().is_accepted() {
                            accepted.fetch_add(1, Ordering::Relaxed);
                        }
                        continue;
                    }
                    Act::Setpoints => {
                        for n in 0..4 {
                            let mut s = SetpointSample::new(client.id(), n);
                            s.set(0, JointSetpoint::new(0.5, 0.0));
                            setpoints.publish(&s).unwrap();
                        }
                    }
                    Act::Subscribe => subscription = Some(client.subscribe_state().unwrap()),
                    Act::Stop => {
                        client
                            .viewer()
                            .send_stop(rtd_ipc_types::StopEvent {
                                target: rtd_ipc_types::StopTarget::All,
                                action: rtd_ipc_types::StopAction::QuickStop,
                            })
                            .unwrap();
                    }
                }
                done.store(i + 1, Ordering::Release);
            }
            let subscription = subscription.unwrap();
            let mut received = 0u64;
            while subscription.try_recv().unwrap().is_some() {
                received += 1;
            }
            received
        })
    };

    let mut next = 0;
    let mut saw_fault = false;
    let mut mode_at_10k = None;
    let warmup = 2_000;
    let total = warmup + 10_000;
    let mut counted_from = rtd_alloc_count::Allocations::default();
    let mut inner_from = 0;
    assert!(rtd_alloc_count::is_installed());
    // As in the daemon: the thread is marked before its first cycle (its ports were made before), so what a
    // client's connection allocates on it comes from the pool, and is freed there when the client leaves.
    let rt_guard = rtd_rt_alloc::enter_rt();
    for k in 1..=total {
        if k == warmup {
            counted_from = rtd_alloc_count::this_thread();
            inner_from = rtd_rt_alloc::stats().inner_calls();
        }
        if k == 6_500 {
            sim_of(&mut cycle).joints_mut()[0].faults_mut().resolver_silent = true;
        }
        if k == 7_000 {
            sim_of(&mut cycle).joints_mut()[0].faults_mut().resolver_silent = false;
        }
        while let Some((at, _)) = script.get(next) {
            if *at != k {
                break;
            }
            next += 1;
            want.store(next, Ordering::Release);
            while done.load(Ordering::Acquire) < next {
                std::hint::spin_loop();
            }
        }
        manual.advance(1_000_000);
        let now = manual.now().0;
        let wake = Wake {
            deadline_ns: now,
            now_ns: now,
            lateness_ns: 0,
        };
        cycle.step(wake, 0);
        // Three overruns (within the budget): counted, logged and judged by the engine, allocation-free.
        let skipped = u64::from((8_000..8_003).contains(&k));
        cycle.end(
            &wake,
            CycleEnd {
                busy_ns: 100_000 + skipped * 1_000_000,
                skipped,
            },
        );
        if k == 8_003 {
            let w = cycle.engine.overruns(Nanos(now));
            assert_eq!((w.overruns, w.skipped_periods, w.over_budget), (3, 3, false));
        }
        let j = cycle.sample.joints[0];
        saw_fault |= j.mode() == Ok(JointMode::Fault);
        if k == 10_000 {
            mode_at_10k = j.mode().ok();
        }
        while stats_rx.try_pop().is_some() {}
        drain.drain_with(|_| {});
    }
    let allocations = (rtd_alloc_count::this_thread() - counted_from).allocations;
    let pool = rtd_rt_alloc::stats();
    let inner = pool.inner_calls() - inner_from;
    drop(rt_guard);
    let report = super::super::alloc_report();
    println!(
        "RT pool over {} publishing cycles: high-water {} blocks ({} bytes), {} pool allocations, {} calls past \
         the pool; DaemonStats: rt_heap_allocations {}, rt_pool_high_water {}",
        total - warmup,
        pool.high_water(),
        pool.high_water_bytes(),
        pool.pool_allocs,
        inner,
        cycle.stats.current().rt_heap_allocations,
        cycle.stats.current().rt_pool_high_water,
    );
    let received = client_thread.join().unwrap();
    stop.store(true, Ordering::Release);
    writer.join().unwrap();
    let counters = cycle.port_counters();
    let stats = *cycle.stats.current();
    drop(cycle);
    let _ = std::fs::remove_dir_all(&dir);

    assert_eq!(allocations, 0, "allocations past the pool in 10 000 RT cycles");
    assert_eq!(inner, 0, "calls into the system allocator past the pool");
    assert!(
        pool.pool_allocs > 10_000,
        "the loans came from the pool: {}",
        pool.pool_allocs
    );
    assert_eq!(report.high_water, pool.high_water());
    assert_eq!(counters.state_published, total);
    assert_eq!(counters.publish_errors, 0);
    assert_eq!(counters.commands_served, 9);
    assert_eq!(counters.setpoints_received, 4);
    assert_eq!(counters.stop_events, 2);
    assert!(received > 0, "the subscriber that joined mid-run received state");
    assert_eq!(accepted.load(Ordering::Relaxed), 9, "every command accepted");
    assert_eq!(heartbeat.load(Ordering::Acquire), total);
    assert!(saw_fault, "the silenced resolver must latch a fault");
    assert_eq!(stats.overruns, 3);
    assert_eq!(stats.stop_events, 2);
    assert_eq!(stats.rt_heap_allocations, 0);
    assert!(
        stats.rt_pool_high_water > 0,
        "the pool's high-water mark reaches DaemonStats"
    );
    assert_eq!(mode_at_10k, Some(JointMode::Enabled), "cleared and re-enabled");
}
