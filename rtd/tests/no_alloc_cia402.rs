//! The engine's cycle with a CiA 402 joint does not allocate: a counting global allocator over 10 000 cycles of
//! enabling through the power state machine, the paper's move in CST and back, each drive fault (EMCY with the
//! drive's fault state, a TPDO missing, the drive dropping out, a silent heartbeat) latched, cleared (with the
//! fault reset) and enabled again, against the test drive (`cia402_support`, which allocates nothing per frame
//! once its queue is reserved and its RPDO log is off).

mod cia402_support;

use cia402_support::{DriveBus, TestDrive};
use rtd::engine::{Cia402Settings, DriveSettings, Engine, EngineSettings, JointSettings};
use rtd_ipc_types::{Command, FaultBits, JointState, MoveTarget};
use rtd_time::Nanos;

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

#[test]
fn ten_thousand_cycles_of_a_cia402_joint_with_its_faults_allocate_nothing() {
    let drive = Cia402Settings::cst(5);
    let mut joint = JointSettings::paper_wrist("drive");
    (joint.resolver_node, joint.motor_node, joint.drive) = (5, 5, DriveSettings::Cia402(drive));
    let settings = EngineSettings {
        joints: vec![joint],
        ..EngineSettings::paper_sim()
    };
    let mut engine = Engine::new(&settings.validate().unwrap());
    let mut test_drive = TestDrive::new(drive);
    test_drive.record = false;
    let mut buses = vec![DriveBus {
        drive: test_drive,
        now: Nanos::from_secs(1),
    }];
    let mut states = vec![JointState::ZERO];
    let mut now = Nanos::from_secs(1);
    let mut step = |engine: &mut Engine, buses: &mut Vec<DriveBus>, n: u32| {
        for _ in 0..n {
            buses[0].now = now;
            engine.cycle(now, buses, &mut states);
            now = now.saturating_add_duration(settings.period);
        }
        (now, states[0])
    };
    let (t, _) = step(&mut engine, &mut buses, 10);
    engine.handle_command(t, 0, &Command::Enable).unwrap();
    engine
        .handle_command(t, 0, &Command::SetZero { position_rad: 0.0 })
        .unwrap();
    step(&mut engine, &mut buses, 10);

    assert!(rtd_alloc_count::is_installed());
    let (latched, counted) = rtd_alloc_count::count(|| {
        let mut latched = FaultBits::empty();
        let mv = |target| Command::MoveTo {
            target: MoveTarget::Absolute(target),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        };
        let (t, _) = step(&mut engine, &mut buses, 1);
        engine.handle_command(t, 0, &mv(4.712)).unwrap();
        step(&mut engine, &mut buses, 1500);
        let (t, _) = step(&mut engine, &mut buses, 1);
        engine.handle_command(t, 0, &mv(0.0)).unwrap();
        step(&mut engine, &mut buses, 1500);
        for fault in 0..4 {
            let d = &mut buses[0].drive;
            match fault {
                0 => d.fault(0x2310, 0x03),
                1 => d.drop_tpdos = 1,
                2 => d.drop_out(),
                _ => d.heartbeat_silent = true,
            }
            let (_, s) = step(&mut engine, &mut buses, 100);
            latched.insert(s.faults);
            buses[0].drive.heartbeat_silent = false;
            let (t, _) = step(&mut engine, &mut buses, 1000);
            engine.handle_command(t, 0, &Command::ClearFaults).unwrap();
            let (t, _) = step(&mut engine, &mut buses, 10);
            engine.handle_command(t, 0, &Command::Enable).unwrap();
            step(&mut engine, &mut buses, 100);
        }
        // 7 842 cycles so far: the rest of 10 042 holding.
        step(&mut engine, &mut buses, 4200);
        latched
    });
    let all = FaultBits::DRIVE_EMCY
        .union(FaultBits::PDO_MISSING)
        .union(FaultBits::DRIVE_STATE)
        .union(FaultBits::DRIVE_HEARTBEAT_LOST);
    assert!(latched.contains(all), "every fault latched once: {latched}");
    assert_eq!(counted.allocations, 0, "{} bytes", counted.bytes);
}
