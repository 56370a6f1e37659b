//! The simulated CiA 402 drive against rtd-canopen's master: the boot sequence configures it, the
//! power state machine enables it, a CST torque moves its joint, and each fault knob shows up as the
//! master would see it (SDO abort naming the object, heartbeat lost, EMCY, drop out of "operation
//! enabled", a missing TPDO).

use rtd_canopen::boot::{Boot, BootErrorKind, BootPoll};
use rtd_canopen::cia402::State;
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::Target;
use rtd_canopen::emcy::Emcy;
use rtd_canopen::heartbeat::{HeartbeatConsumer, HeartbeatStatus};
use rtd_canopen::sdo::AbortCode;
use rtd_canopen::sdo::client::SdoErrorKind;
use rtd_joint_sim::{SimDrive, SimDriveConfig};
use rtd_time::{Clock, Nanos};

mod cia402_rig;
use cia402_rig::{Rig, boot_config, feedback};

fn booted() -> Rig {
    let mut rig = Rig::new(SimDriveConfig::default());
    assert_eq!(rig.boot(boot_config(5)), BootPoll::Done);
    rig
}

/// Enables the drive with the master's state machine; returns the cycles it took.
fn enable(rig: &mut Rig, master: &mut PowerMaster) -> usize {
    let mut state = State::SwitchOnDisabled;
    for k in 0..20 {
        let cw = master.next(state, Want::Enabled);
        let (t1, _) = feedback(&rig.cycle(cw, Target::Torque(0)));
        state = State::from_statusword(t1.unwrap().statusword).unwrap();
        if state == State::OperationEnabled {
            return k;
        }
    }
    panic!("not enabled: {state:?}");
}

#[test]
fn the_master_boots_enables_and_moves_the_drive_in_cst() {
    let mut rig = booted();
    let od = rig.drive.od();
    assert_eq!((od.mode, od.heartbeat_ms, od.cycle_period_us), (10, 10, 1000));
    assert_eq!(od.tpdo[0].count, 3, "rtd's TPDO1 map replaced the default");
    let mut master = PowerMaster::new();
    let k = enable(&mut rig, &mut master);
    // Three steps; each controlword acts at the next SYNC and shows in the TPDO sampled at the one after.
    assert!(k <= 9, "enabled after {k} cycles");
    // +200 ‰ of 132 mN·m = 0.2 A of i_q for 200 ms: the joint turns forward.
    let mut last = None;
    for _ in 0..200 {
        let frames = rig.cycle(
            master.next(State::OperationEnabled, Want::Enabled),
            Target::Torque(200),
        );
        let (t1, t2) = feedback(&frames);
        last = Some((t1.unwrap(), t2.unwrap()));
    }
    let (t1, t2) = last.unwrap();
    assert!(rig.drive.state().position_rad > 0.05, "{:?}", rig.drive.state());
    assert!(t1.position > 0 && t2.velocity > 0, "{t1:?} {t2:?}");
    assert!(
        (180..=200).contains(&t1.torque),
        "torque actual {} ‰ follows 200 ‰",
        t1.torque
    );
    assert_eq!(t2.mode_display, 10);
    assert_eq!(
        State::from_statusword(t1.statusword),
        Some(State::OperationEnabled)
    );
}

#[test]
fn an_sdo_abort_names_the_object_and_the_code() {
    let mut config = SimDriveConfig::default();
    config.faults.sdo_abort_object = Some((0x6060, 0));
    let mut rig = Rig::new(config);
    let BootPoll::Failed(e) = rig.boot(boot_config(5)) else {
        panic!()
    };
    assert!(
        matches!(e.kind, BootErrorKind::Sdo(s) if s.kind == SdoErrorKind::Aborted(AbortCode::INVALID_VALUE))
    );
    assert!(e.to_string().contains("0x6060:00 (modes of operation)"), "{e}");
    assert!(e.to_string().contains("invalid value for parameter"), "{e}");
}

#[test]
fn the_drive_refuses_what_a_real_drive_refuses() {
    // A wrong node id: no boot-up, the boot names the timeout.
    let mut rig = Rig::new(SimDriveConfig::default());
    let BootPoll::Failed(e) = rig.boot(boot_config(6)) else {
        panic!()
    };
    assert!(matches!(e.kind, BootErrorKind::NoBootUp { .. }), "{e}");
}

#[test]
fn heartbeat_loss_emcy_drop_out_and_a_missing_tpdo_are_seen() {
    let mut rig = booted();
    let mut master = PowerMaster::new();
    enable(&mut rig, &mut master);
    let node = rig.drive.node();
    let mut hb = HeartbeatConsumer::new(node, Nanos::from_millis(25));
    let cw = |m: &mut PowerMaster, s| m.next(s, Want::Enabled);

    // Heartbeats arrive every 10 ms; stopping them is a loss after 25 ms.
    for _ in 0..30 {
        let c = cw(&mut master, State::OperationEnabled);
        for f in rig.cycle(c, Target::Torque(0)) {
            hb.handle_frame(rig.now, &f);
        }
    }
    assert!(matches!(hb.check(rig.now), HeartbeatStatus::Alive(_)));
    rig.drive.faults_mut().heartbeat_stopped = true;
    for _ in 0..30 {
        let c = cw(&mut master, State::OperationEnabled);
        for f in rig.cycle(c, Target::Torque(0)) {
            hb.handle_frame(rig.now, &f);
        }
    }
    assert!(matches!(hb.check(rig.now), HeartbeatStatus::Lost { .. }));
    rig.drive.faults_mut().heartbeat_stopped = false;

    // A missing TPDO1 every 5th SYNC.
    rig.drive.faults_mut().skip_tpdo_every_nth = 5;
    let missing = (0..20)
        .filter(|_| {
            let c = cw(&mut master, State::OperationEnabled);
            feedback(&rig.cycle(c, Target::Torque(0))).0.is_none()
        })
        .count();
    assert_eq!(missing, 4);
    rig.drive.faults_mut().skip_tpdo_every_nth = 0;

    // EMCY: the drive faults, says why, and a fault reset clears it with EMCY 0000.
    rig.drive.faults_mut().emcy_error_code = 0x2310;
    let frames = rig.cycle(cw(&mut master, State::OperationEnabled), Target::Torque(100));
    let (_, emcy) = frames.iter().find_map(Emcy::decode).unwrap();
    assert_eq!((emcy.error_code, emcy.error_register), (0x2310, 0x03));
    let (t1, _) = feedback(&frames);
    assert_eq!(State::from_statusword(t1.unwrap().statusword), Some(State::Fault));
    assert_eq!(
        rig.drive.model().current_loop().command_a(),
        0.0,
        "torque off in the fault"
    );
    let reset = master.next(State::Fault, Want::FaultReset);
    let frames = rig.cycle(reset, Target::Torque(0));
    let frames = [
        frames,
        rig.cycle(master.next(State::Fault, Want::Enabled), Target::Torque(0)),
    ]
    .concat();
    assert!(
        frames.iter().filter_map(Emcy::decode).any(|(_, e)| e.is_reset()),
        "EMCY error reset"
    );
    assert_eq!(rig.drive.power_state(), State::SwitchOnDisabled);
    enable(&mut rig, &mut master);

    // Dropping out of "operation enabled" on its own.
    rig.drive.faults_mut().drop_out_of_operation = true;
    let (t1, _) = feedback(&rig.cycle(cw(&mut master, State::OperationEnabled), Target::Torque(100)));
    assert_eq!(
        State::from_statusword(t1.unwrap().statusword),
        Some(State::SwitchOnDisabled)
    );
}

#[test]
fn a_persistent_fault_refuses_the_reset() {
    let mut rig = booted();
    let mut master = PowerMaster::new();
    enable(&mut rig, &mut master);
    rig.drive.faults_mut().persistent_error_code = 0x4310;
    for _ in 0..6 {
        let c = master.next(State::Fault, Want::FaultReset);
        rig.cycle(c, Target::Torque(0));
    }
    assert_eq!(rig.drive.power_state(), State::Fault);
    rig.drive.faults_mut().persistent_error_code = 0;
    for _ in 0..2 {
        let c = master.next(rig.drive.power_state(), Want::FaultReset);
        rig.cycle(c, Target::Torque(0));
    }
    assert_eq!(rig.drive.power_state(), State::SwitchOnDisabled);
}

/// A paper joint (resolver 1, motor 2) and a drive (node 5) on one `SimBus`: the drive boots over the
/// `CanBus` interface and both answer the paper's SYNC (the drive takes any 0x080 frame as SYNC).
#[test]
fn a_drive_and_a_paper_joint_share_a_sim_bus() {
    use rtd_can::bus::{BusEvent, CanBus};
    use rtd_joint_sim::{SimBus, SimJoint, SimJointConfig};
    use rtd_time::ManualClock;
    use std::sync::Arc;

    let clock = Arc::new(ManualClock::new(Nanos::from_millis(1)));
    let mut bus = SimBus::new(
        clock.clone(),
        vec![SimJoint::new(SimJointConfig::default()).unwrap()],
    );
    bus.add_drive(SimDrive::new(SimDriveConfig::default()).unwrap());
    while let Ok(Some(_)) = bus.try_recv() {}
    let mut boot = Boot::new(boot_config(5));
    let end = loop {
        match boot.poll(clock.now()) {
            BootPoll::Send(f) => bus.send(&f).unwrap(),
            BootPoll::Wait(t) => {
                clock.set(t.min(clock.now() + Nanos::from_millis(1)));
                while let Ok(Some(BusEvent::Frame(f))) = bus.try_recv() {
                    boot.handle_frame(clock.now(), &f);
                }
            }
            end => break end,
        }
    };
    assert_eq!(end, BootPoll::Done);
    bus.send(&rtd_can::protocol::Sync { counter: 0 }.encode())
        .unwrap();
    let mut ids = vec![];
    while let Ok(Some(BusEvent::Frame(f))) = bus.try_recv() {
        ids.push(f.id());
    }
    assert!(
        ids.contains(&0x101) && ids.contains(&0x182),
        "the paper boards answered: {ids:x?}"
    );
    assert!(
        ids.contains(&0x185) && ids.contains(&0x285),
        "the drive's TPDOs: {ids:x?}"
    );
}

/// The simulated drive's EDS (drivers/canopen/eds/rtd-sim-drive.eds) describes its dictionary: every
/// object in the file reads with its type's length, read-only ones refuse a write, and nothing the
/// drive serves is missing from the file.
#[test]
fn the_sim_drive_matches_its_eds() {
    use rtd_canopen::eds::Eds;
    use rtd_canopen::od::DataType;
    use rtd_canopen::sdo::Addr;
    use rtd_canopen::sdo::server::ObjectDictionary;

    let eds = Eds::parse(include_str!("../../canopen/eds/rtd-sim-drive.eds")).unwrap();
    let drive = SimDrive::new(SimDriveConfig::default()).unwrap();
    let mut od = drive.od().clone();
    let mut buf = [0u8; 64];
    for (addr, e) in &eds.entries {
        let len = od
            .read(*addr, &mut buf)
            .unwrap_or_else(|c| panic!("{addr} {}: {c}", e.name));
        let t = DataType::from_code(e.data_type.unwrap()).unwrap();
        assert_eq!(Some(len * 8), t.bits().map(usize::from), "{addr} {}", e.name);
        if e.access == "ro" {
            assert_eq!(od.write(*addr, &buf[..len]), Err(AbortCode::READ_ONLY), "{addr}");
        }
    }
    for index in 0x1000..=0x6FFFu16 {
        for sub in 0..=8 {
            let addr = Addr::new(index, sub);
            if od.read(addr, &mut buf).is_ok() {
                assert!(
                    eds.entries.contains_key(&addr),
                    "{addr} is served but not in the EDS"
                );
            }
        }
    }
}

/// 0x1016 and 0x6007 as rtd's boot writes them: a drive in operation enabled that hears no heartbeat of its master
/// for its consumer time goes to "fault" (EMCY 0x8130) with zero torque, and stays there, heartbeats back or not,
/// until a fault reset; a drive whose power stage is off only disarms.
#[test]
fn a_drive_that_loses_its_masters_heartbeat_faults_and_latches() {
    use rtd_canopen::NodeId;
    use rtd_canopen::boot::MasterWatch;
    use rtd_canopen::heartbeat;
    use rtd_canopen::nmt::NmtState;
    let master = NodeId::new(127).unwrap();
    let hb = heartbeat::encode(master, NmtState::Operational);
    let mut rig = Rig::new(SimDriveConfig::default());
    let config = rtd_canopen::boot::BootConfig {
        master: Some(MasterWatch {
            node: master,
            timeout_ms: 30,
        }),
        ..boot_config(5)
    };
    assert_eq!(rig.boot(config), BootPoll::Done);
    assert_eq!(rig.drive.od().consumer_heartbeat, 0x007F_001E);
    assert_eq!(rig.drive.od().abort_connection, 1);
    let mut pm = PowerMaster::new();
    rig.send(&hb);
    enable(&mut rig, &mut pm);
    // Moving, the master's heartbeat every 10 ms.
    let mut last_hb = rig.now;
    for k in 0..100 {
        if k % 10 == 0 {
            rig.send(&hb);
            last_hb = rig.now;
        }
        let cw = pm.next(State::OperationEnabled, Want::Enabled);
        rig.cycle(cw, Target::Torque(300));
    }
    assert_eq!(rig.drive.power_state(), State::OperationEnabled);
    assert!(
        rig.drive.model().current_loop().output_a() > 0.2,
        "300 ‰ of 0.132 N·m: 0.3 A"
    );
    // The master is gone: its RPDOs too, but a drive sees no SYNC then either; the time passes.
    let mut emcy_at = None;
    while emcy_at.is_none() && rig.now < last_hb + Nanos::from_millis(100) {
        let t = rig.now + Nanos::from_millis(1);
        rig.advance(t);
        for f in std::mem::take(&mut rig.rx) {
            if let Some((_, e)) = Emcy::decode(&f) {
                emcy_at = Some((rig.now, e.error_code));
            }
        }
    }
    let (at, code) = emcy_at.expect("an EMCY after the master fell silent");
    assert_eq!(code, 0x8130, "heartbeat error");
    let after = at.saturating_sub(last_hb);
    assert!(
        after > Nanos::from_millis(30) && after <= Nanos::from_millis(32),
        "detected {after:?} after the last heartbeat (consumer time 30 ms)"
    );
    assert_eq!(rig.drive.power_state(), State::Fault);
    assert_eq!(
        rig.drive.model().current_loop().output_a(),
        0.0,
        "torque off at once"
    );
    assert_eq!(rig.drive.stats().master_lost, 1);
    // A master back with heartbeats and enable commands: the fault holds until a fault reset.
    for _ in 0..20 {
        rig.send(&hb);
        let cw = pm.next(State::OperationEnabled, Want::Enabled);
        let (t1, _) = feedback(&rig.cycle(cw, Target::Torque(300)));
        assert_eq!(State::from_statusword(t1.unwrap().statusword), Some(State::Fault));
        assert_eq!(t1.unwrap().torque, 0);
    }
    let mut state = State::Fault;
    for _ in 0..4 {
        let cw = pm.next(state, Want::FaultReset);
        let (t1, _) = feedback(&rig.cycle(cw, Target::Torque(0)));
        state = State::from_statusword(t1.unwrap().statusword).unwrap();
    }
    assert_eq!(state, State::SwitchOnDisabled, "a fault reset clears it");
    // Disabled, the loss only disarms.
    rig.send(&hb);
    let t = rig.now + Nanos::from_millis(100);
    rig.advance(t);
    assert_eq!(rig.drive.power_state(), State::SwitchOnDisabled);
    assert_eq!(rig.drive.stats().master_lost, 2);
}
