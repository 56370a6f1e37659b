//! The engine's cycle does not allocate: a counting global allocator over 10 000+ cycles (after warm-up) of
//! moves, jog, a setpoint stream, a fault and its clear, on the simulated joint (SimBus + ManualClock).
//! Commands go through `Engine::handle_command` in the same thread, as the daemon's RT thread does.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use rtd::engine::JointSettings;
use rtd::engine::experiment::Rig;
use rtd_ipc_types::{Command, FaultBits, MoveTarget};
use rtd_joint_sim::SimJointConfig;

struct Counting;

thread_local! {
    // Per thread: only the counting test's own thread is counted (the harness and the other tests allocate in
    // theirs, concurrently).
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

fn note(size: usize) {
    if ARMED.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        BYTES.with(|b| b.set(b.get() + size as u64));
    }
}

// SAFETY: forwards every call unchanged to the system allocator; the counting touches only const-initialised
// thread-locals without destructors, which do not allocate.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    let a0 = ALLOCATIONS.with(Cell::get);
    let b0 = BYTES.with(Cell::get);
    ARMED.with(|c| c.set(true));
    let r = f();
    ARMED.with(|c| c.set(false));
    (r, ALLOCATIONS.with(Cell::get) - a0, BYTES.with(Cell::get) - b0)
}

#[test]
fn ten_thousand_cycles_of_moves_jog_stream_and_a_fault_allocate_nothing() {
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .expect("rig");
    // Warm-up: first cycles, enable, homing, one short move.
    rig.run(10);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Relative(0.1),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    rig.run(300);

    let ((cycles, saw_fault), allocations, bytes) = counted(|| {
        let mut cycles = 0u32;
        let mut saw_fault = false;
        let mut cycle = |rig: &mut Rig, n: u32| {
            for _ in 0..n {
                rig.step();
                cycles += 1;
            }
        };
        // The paper's move and back.
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(4.712),
                max_velocity_rad_s: None,
                max_acceleration_rad_s2: None,
            },
        )
        .unwrap();
        cycle(&mut rig, 1500);
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(0.0),
                max_velocity_rad_s: Some(4.0),
                max_acceleration_rad_s2: Some(50.0),
            },
        )
        .unwrap();
        cycle(&mut rig, 2000);
        // Jog with renewals, then let the deadman expire.
        for _ in 0..10 {
            rig.command(
                0,
                Command::Jog {
                    velocity_rad_s: 1.5,
                    max_acceleration_rad_s2: None,
                    deadman_ms: 150,
                },
            )
            .unwrap();
            cycle(&mut rig, 100);
        }
        cycle(&mut rig, 500);
        // A stream of setpoints from the held position, then silence (timeout → ramp to rest).
        let mut p = rig.state(0).setpoint_position_rad;
        for _ in 0..1000 {
            p += 0.5e-3;
            rig.command(
                0,
                Command::Stream {
                    position_rad: p,
                    velocity_rad_s: 0.5,
                    acceleration_rad_s2: 0.0,
                    timeout_ms: None,
                },
            )
            .unwrap();
            cycle(&mut rig, 1);
        }
        cycle(&mut rig, 500);
        // A fault (resolver silent), latched, then cleared and re-enabled.
        rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = true;
        cycle(&mut rig, 100);
        saw_fault = saw_fault || rig.state(0).faults.contains(FaultBits::RESOLVER_FEEDBACK_LOST);
        rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = false;
        cycle(&mut rig, 2000);
        rig.command(0, Command::ClearFaults).unwrap();
        cycle(&mut rig, 10);
        rig.command(0, Command::Enable).unwrap();
        rig.command(0, Command::QuickStop).unwrap();
        cycle(&mut rig, 100);
        rig.command(0, Command::Enable).unwrap();
        cycle(&mut rig, 2500);
        (cycles, saw_fault)
    });
    assert!(cycles >= 10_000, "{cycles} cycles");
    assert!(saw_fault, "the run must include a latched fault");
    assert!(rig.state(0).faults.is_empty(), "cleared at the end");
    assert_eq!((allocations, bytes), (0, 0), "allocations in {cycles} cycles");
}

#[test]
fn the_counter_sees_allocations() {
    let (v, allocations, bytes) = counted(|| vec![0u8; 100]);
    assert_eq!(v.len(), 100);
    assert!(allocations >= 1 && bytes >= 100, "{allocations} {bytes}");
}
