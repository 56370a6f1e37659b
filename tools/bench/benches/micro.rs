//! Criterion micro-benchmarks of what one control cycle is made of (`cargo bench -p rtd-bench`):
//! the paper's K_r step (`rtd_control::DiscreteController`, Tustin at 1 kHz, clamped as the engine
//! clamps it), a motion-profile sample (trapezoid and jerk-limited, the paper's 3π/2 rad move), the
//! boards' codecs (encode and decode of every frame of `rtd_can::protocol`), and `Engine::cycle` for 1
//! and 6 joints replaying a recorded run of the paper's move (so the simulator is not timed; see
//! `rtd_bench::cost`).
//!
//! These are steady-state costs on a warm cache, the lower bound of what `rtd-bench cost` measures
//! per cycle inside the loop; they do not replace it. Under `cargo test --all-targets` each
//! benchmark runs once as a smoke test.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rtd::rig::PAPER_MOVE_RAD;
use rtd_bench::cost::Recording;
use rtd_can::CanFrame;
use rtd_can::protocol::{
    self, MotorCommand, MotorFaults, MotorHealth, MotorState, MotorStatus, NodeId, ResolverFaults,
    ResolverSample, Sync,
};
use rtd_control::profile::{JerkLimitedProfile, TrapezoidProfile};
use rtd_control::{DiscreteController, TransferFunction};

/// Control period, s.
const PERIOD_S: f64 = 1e-3;
/// Current limit the engine clamps K_r's output to, A (the daemon's default).
const LIMIT_A: f64 = 10.0;

fn controller(c: &mut Criterion) {
    let mut kr =
        DiscreteController::tustin(&TransferFunction::paper_kr(), PERIOD_S).expect("K_r discretizes");
    let mut g = c.benchmark_group("controller");
    // A slowly varying error (a few mrad), so the output stays inside the limit as in tracking.
    let mut k = 0u32;
    g.bench_function("kr_step_clamped", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let e = 1e-3 * f64::from(k % 64) / 64.0;
            black_box(kr.step_clamped(black_box(e), -LIMIT_A, LIMIT_A))
        });
    });
    g.bench_function("kr_step_unclamped", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let e = 1e-3 * f64::from(k % 64) / 64.0;
            black_box(kr.step(black_box(e)))
        });
    });
    g.finish();
}

fn profile(c: &mut Criterion) {
    let trap = TrapezoidProfile::plan(0.0, 0.0, PAPER_MOVE_RAD, 8.0, 200.0).expect("plans");
    let jerk = JerkLimitedProfile::plan(0.0, 0.0, PAPER_MOVE_RAD, 8.0, 200.0, 4000.0).expect("plans");
    let mut g = c.benchmark_group("profile");
    for (name, duration) in [("trapezoid", trap.duration()), ("jerk_limited", jerk.duration())] {
        // Sample times sweep the whole move (every segment) one period at a time.
        let steps = (duration / PERIOD_S).ceil() as u32 + 1;
        let mut k = 0u32;
        g.bench_function(BenchmarkId::new("sample", name), |b| {
            b.iter(|| {
                k = (k + 1) % steps;
                let t = black_box(f64::from(k) * PERIOD_S);
                if name == "trapezoid" {
                    black_box(trap.sample(t))
                } else {
                    black_box(jerk.sample(t))
                }
            });
        });
        g.bench_function(BenchmarkId::new("plan", name), |b| {
            b.iter(|| {
                if name == "trapezoid" {
                    black_box(TrapezoidProfile::plan(0.0, 0.0, black_box(PAPER_MOVE_RAD), 8.0, 200.0).is_ok())
                } else {
                    black_box(
                        JerkLimitedProfile::plan(0.0, 0.0, black_box(PAPER_MOVE_RAD), 8.0, 200.0, 4000.0)
                            .is_ok(),
                    )
                }
            });
        });
    }
    g.finish();
}

fn codecs(c: &mut Criterion) {
    let resolver = NodeId::new(1).expect("node 1");
    let motor = NodeId::new(2).expect("node 2");
    let sync = Sync { counter: 7 };
    let rs = ResolverSample {
        angle_raw: 0x1234,
        velocity_raw: -321,
        faults: ResolverFaults::empty(),
        counter: 7,
    };
    let ms = MotorStatus {
        iq_a: 1.234,
        id_a: -0.01,
        state: MotorState::Enabled,
        faults: MotorFaults::empty(),
        counter: 7,
    };
    let mc = MotorCommand {
        iq_a: -2.5,
        enable: true,
        clear_faults: false,
        watchdog_ms: 20,
        counter: 7,
    };
    let mh = MotorHealth {
        vbus_v: 48.2,
        temperature_c: 31.5,
        counter: 7,
    };
    let frames: [(&str, CanFrame); 5] = [
        ("sync", sync.encode()),
        ("resolver_sample", rs.encode(resolver)),
        ("motor_status", ms.encode(motor).expect("encodes")),
        ("motor_command", mc.encode(motor).expect("encodes")),
        ("motor_health", mh.encode(motor).expect("encodes")),
    ];
    let mut g = c.benchmark_group("codec");
    g.bench_function("encode/sync", |b| b.iter(|| black_box(black_box(sync).encode())));
    g.bench_function("encode/resolver_sample", |b| {
        b.iter(|| black_box(black_box(rs).encode(resolver)))
    });
    g.bench_function("encode/motor_status", |b| {
        b.iter(|| black_box(black_box(ms).encode(motor)))
    });
    g.bench_function("encode/motor_command", |b| {
        b.iter(|| black_box(black_box(mc).encode(motor)))
    });
    g.bench_function("encode/motor_health", |b| {
        b.iter(|| black_box(black_box(mh).encode(motor)))
    });
    for (name, frame) in &frames {
        assert!(protocol::decode(frame).is_ok(), "{name} decodes");
        g.bench_function(format!("decode/{name}"), |b| {
            b.iter(|| black_box(protocol::decode(black_box(frame))))
        });
    }
    g.finish();
}

fn engine(c: &mut Criterion) {
    let period = Duration::from_secs_f64(PERIOD_S);
    let mut g = c.benchmark_group("engine_cycle");
    for n in [1usize, 6] {
        // 2 s of the paper's move: the move (~0.6 s) and the hold after it, every code path of a cycle.
        let rec = Recording::new(n, period, 2000).expect("records");
        assert_eq!(rec.replay(rec.cycles()).expect("replays").1, 0, "replay matches");
        g.bench_function(BenchmarkId::new("replay", format!("{n}_joints")), |b| {
            b.iter_custom(|iters| {
                // Whole recordings (a fresh engine each, built outside the timing) until `iters` cycles.
                let mut left = usize::try_from(iters).unwrap_or(usize::MAX);
                let mut total = Duration::ZERO;
                while left > 0 {
                    let cycles = left.min(rec.cycles());
                    total += rec.replay(cycles).expect("replays").0;
                    left -= cycles;
                }
                total
            });
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = controller, profile, codecs, engine
}
criterion_main!(benches);
