//! The simulated CiA 402 drive against rtd-canopen's master: the boot sequence configures it, the
//! power state machine enables it, a CST torque moves its joint, and each fault knob shows up as the
//! master would see it (SDO abort naming the object, heartbeat lost, EMCY, drop out of "operation
//! enabled", a missing TPDO).

use rtd_can::CanFrame;
use rtd_canopen::boot::{Boot, BootConfig, BootErrorKind, BootPoll, BootTimeouts};
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::cia402::{Mode, State};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::heartbeat::{HeartbeatConsumer, HeartbeatStatus};
use rtd_canopen::sdo::AbortCode;
use rtd_canopen::sdo::client::SdoErrorKind;
use rtd_canopen::{NodeId, sync};
use rtd_joint_sim::{SimDrive, SimDriveConfig};
use rtd_time::{Clock, Nanos};

struct Rig {
    drive: SimDrive,
    now: Nanos,
    rx: Vec<CanFrame>,
}

impl Rig {
    fn new(config: SimDriveConfig) -> Rig {
        // Powered up before the master starts: its power-on boot-up is past.
        let mut drive = SimDrive::new(config).unwrap();
        drive.advance_to(Nanos::ZERO);
        while drive.poll_transmit().is_some() {}
        Rig {
            drive,
            now: Nanos::from_millis(1),
            rx: vec![],
        }
    }

    fn send(&mut self, f: &CanFrame) {
        self.drive.handle_frame(self.now, f);
        self.drain();
    }

    fn drain(&mut self) {
        while let Some(f) = self.drive.poll_transmit() {
            self.rx.push(f);
        }
    }

    fn advance(&mut self, to: Nanos) {
        while let Some(d) = self.drive.poll_deadline().filter(|d| *d <= to) {
            self.now = d.max(self.now);
            self.drive.advance_to(self.now);
            self.drain();
        }
        self.now = to;
        self.drive.advance_to(to);
        self.drain();
    }

    fn boot(&mut self, config: BootConfig) -> BootPoll {
        let mut boot = Boot::new(config);
        for _ in 0..10_000 {
            match boot.poll(self.now) {
                BootPoll::Send(f) => {
                    self.send(&f);
                    self.now += Nanos::from_micros(200);
                    self.drive.advance_to(self.now);
                    self.drain();
                    for f in std::mem::take(&mut self.rx) {
                        boot.handle_frame(self.now, &f);
                    }
                }
                BootPoll::Wait(t) => {
                    let step = (self.now + Nanos::from_millis(1)).min(t);
                    self.advance(step);
                    for f in std::mem::take(&mut self.rx) {
                        boot.handle_frame(self.now, &f);
                    }
                }
                end => return end,
            }
        }
        panic!("boot did not end");
    }

    /// One cycle: SYNC, the drive's replies, RPDO1. Returns the frames the drive sent.
    fn cycle(&mut self, cw: u16, target: Target) -> Vec<CanFrame> {
        self.send(&sync::encode(None));
        let node = self.drive.node();
        self.now += Nanos::from_micros(300);
        self.drive.advance_to(self.now);
        self.drain();
        self.send(
            &Rpdo1 {
                controlword: cw,
                target,
            }
            .encode(node),
        );
        let t = self.now + Nanos::from_micros(700);
        self.advance(t);
        std::mem::take(&mut self.rx)
    }
}

fn boot_config(node: u8) -> BootConfig {
    BootConfig {
        node: NodeId::new(node).unwrap(),
        mode: Mode::CyclicSyncTorque,
        sync_period_us: 1000,
        heartbeat_ms: 10,
        timeouts: BootTimeouts::default(),
    }
}

fn feedback(frames: &[CanFrame]) -> (Option<Tpdo1>, Option<Tpdo2>) {
    let t1 = frames.iter().find_map(|f| Tpdo1::decode(f).ok()).map(|(_, t)| t);
    let t2 = frames.iter().find_map(|f| Tpdo2::decode(f).ok()).map(|(_, t)| t);
    (t1, t2)
}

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

/// A capture of boot, enable, move, fault (EMCY) and fault reset between rtd-canopen's master and the
/// simulated drive, written as a SocketCAN pcap and decoded by Wireshark's CANopen dissector (tshark):
/// every frame decodes as the NMT, SYNC, SDO, PDO, EMCY or heartbeat frame it was meant to be, with
/// its node, NMT command or state, SDO object, EMCY code and register, and PDO bytes; 0 frames differ.
/// Needs Debian's `tshark`; skips without it, fails under CI.
#[test]
fn a_capture_decodes_in_tshark_as_what_was_meant() {
    use rtd_canopen::message::{self, Message};
    use rtd_canopen::sdo::{SdoRequest, SdoResponse};

    if std::process::Command::new("tshark")
        .arg("--version")
        .output()
        .is_err()
    {
        rtd_test_support::skip(
            "a_capture_decodes_in_tshark_as_what_was_meant",
            "tshark is not installed (apt-get install tshark)",
        );
        return;
    }
    // Record everything on the wire, in order.
    let mut rig = Rig::new(SimDriveConfig::default());
    let mut wire: Vec<CanFrame> = vec![];
    let mut boot = Boot::new(boot_config(5));
    let end = loop {
        match boot.poll(rig.now) {
            BootPoll::Send(f) => {
                wire.push(f);
                rig.send(&f);
                rig.now += Nanos::from_micros(200);
                rig.drive.advance_to(rig.now);
                rig.drain();
                for f in std::mem::take(&mut rig.rx) {
                    wire.push(f);
                    boot.handle_frame(rig.now, &f);
                }
            }
            BootPoll::Wait(t) => {
                let step = (rig.now + Nanos::from_millis(1)).min(t);
                rig.advance(step);
                for f in std::mem::take(&mut rig.rx) {
                    wire.push(f);
                    boot.handle_frame(rig.now, &f);
                }
            }
            end => break end,
        }
    };
    assert_eq!(end, BootPoll::Done);
    let node = rig.drive.node();
    let mut master = PowerMaster::new();
    let mut state = State::SwitchOnDisabled;
    let mut cycle = |rig: &mut Rig, wire: &mut Vec<CanFrame>, want: Want, torque: i16, state: &mut State| {
        let cw = master.next(*state, want);
        wire.push(sync::encode(None));
        let frames = rig.cycle(cw, Target::Torque(torque));
        // The cycle sent SYNC, then RPDO1 after the drive's TPDOs.
        let (tpdos, rest): (Vec<CanFrame>, Vec<CanFrame>) = frames
            .into_iter()
            .partition(|f| Tpdo1::decode(f).is_ok() || Tpdo2::decode(f).is_ok());
        wire.extend(&tpdos);
        wire.push(
            Rpdo1 {
                controlword: cw,
                target: Target::Torque(torque),
            }
            .encode(node),
        );
        wire.extend(&rest);
        if let Some((_, t1)) = tpdos.iter().find_map(|f| Tpdo1::decode(f).ok()) {
            *state = State::from_statusword(t1.statusword).unwrap_or(*state);
        }
    };
    for _ in 0..12 {
        cycle(&mut rig, &mut wire, Want::Enabled, 0, &mut state);
    }
    assert_eq!(state, State::OperationEnabled);
    for _ in 0..50 {
        cycle(&mut rig, &mut wire, Want::Enabled, 300, &mut state);
    }
    rig.drive.faults_mut().emcy_error_code = 0x2310;
    for _ in 0..4 {
        cycle(&mut rig, &mut wire, Want::Enabled, 0, &mut state);
    }
    assert_eq!(state, State::Fault);
    for _ in 0..4 {
        cycle(&mut rig, &mut wire, Want::FaultReset, 0, &mut state);
    }
    assert_eq!(state, State::SwitchOnDisabled);

    // What each frame was meant to be, as tshark prints it.
    let meant: Vec<String> = wire
        .iter()
        .map(|f| {
            let m = message::decode(f)
                .unwrap_or_else(|e| panic!("{f}: rtd sent or got a frame it does not mean: {e}"));
            let hex = |d: &[u8]| d.iter().map(|b| format!("{b:02x}")).collect::<String>();
            match m {
                Message::Nmt(c, t) => format!("0|{}|nmt {:#04x}", t.map_or(0, NodeId::get), c as u8),
                Message::Sync(_) => "1|0|sync".into(),
                Message::Emcy(n, e) => format!("1|{n}|emcy {:#06x} {:#04x}", e.error_code, e.error_register),
                Message::Tpdo(i, n, f) => format!("{}|{n}|pdo {}", 1 + 2 * i, hex(f.data())),
                Message::Rpdo(i, n, f) => format!("{}|{n}|pdo {}", 2 + 2 * i, hex(f.data())),
                Message::SdoRequest(n, r) => match r {
                    SdoRequest::DownloadExpedited(a, _) | SdoRequest::UploadInitiate(a) => {
                        format!("12|{n}|sdo {:#06x}:{:#04x}", a.index, a.sub)
                    }
                    _ => format!("12|{n}|sdo"),
                },
                Message::SdoResponse(n, r) => match r {
                    SdoResponse::DownloadAck(a) | SdoResponse::UploadExpedited(a, _) => {
                        format!("11|{n}|sdo {:#06x}:{:#04x}", a.index, a.sub)
                    }
                    _ => format!("11|{n}|sdo"),
                },
                Message::Heartbeat(n, s) => format!("14|{n}|state {:#04x}", s as u8),
            }
        })
        .collect();

    // The capture: pcap, LINKTYPE_CAN_SOCKETCAN (227), one 16-byte SocketCAN frame per packet.
    let dir = std::env::temp_dir().join(format!("rtd-canopen-capture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("boot-enable-move-fault-reset.pcap");
    let mut pcap = vec![];
    for w in [
        0xa1b2_c3d4u32.to_le_bytes().to_vec(),
        vec![2, 0, 4, 0],
        vec![0; 8],
        65535u32.to_le_bytes().to_vec(),
        227u32.to_le_bytes().to_vec(),
    ] {
        pcap.extend(w);
    }
    for (k, f) in wire.iter().enumerate() {
        let mut pkt = u32::from(f.id()).to_be_bytes().to_vec();
        pkt.extend([f.len() as u8, 0, 0, 0]);
        pkt.extend(f.raw_data());
        let us = k as u32 * 100;
        for v in [us / 1_000_000, us % 1_000_000, 16, 16] {
            pcap.extend(v.to_le_bytes());
        }
        pcap.extend(pkt);
    }
    std::fs::write(&path, pcap).unwrap();
    let out = std::process::Command::new("tshark")
        .args([
            "-r",
            path.to_str().unwrap(),
            "-d",
            "can.subdissector,canopen",
            "-T",
            "fields",
            "-E",
            "separator=|",
        ])
        .args([
            "-e",
            "canopen.function_code",
            "-e",
            "canopen.node_id",
            "-e",
            "canopen.nmt_ctrl.cd",
        ])
        .args([
            "-e",
            "canopen.nmt_guard.state",
            "-e",
            "canopen.sdo.main_idx",
            "-e",
            "canopen.sdo.sub_idx",
        ])
        .args([
            "-e",
            "canopen.em.err_code",
            "-e",
            "canopen.em.err_reg",
            "-e",
            "canopen.pdo.data.bytes",
        ])
        .args(["-e", "canopen.nmt_ctrl.node_id"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "tshark: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let seen: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split('|').collect();
            let num = |s: &str| u64::from_str_radix(s.trim_start_matches("0x"), 16).unwrap_or(u64::MAX);
            let (fc, n) = (num(c[0]), num(c[1]));
            let what = match fc {
                0 => format!("nmt {}", c[2]),
                1 if n == 0 => "sync".to_owned(),
                1 => format!("emcy {} {}", c[6], c[7]),
                3..=10 => format!("pdo {}", c[8]),
                11 | 12 if !c[4].is_empty() => format!("sdo {}:{}", c[4], c[5]),
                11 | 12 => "sdo".to_owned(),
                14 => format!("state {}", c[3]),
                _ => format!("unexpected function code {fc}: {l}"),
            };
            // NMT's node is its target (byte 1), not its COB-ID's.
            let node = if fc == 0 {
                num(c[9]).to_string()
            } else {
                n.to_string()
            };
            format!("{fc}|{node}|{what}")
        })
        .collect();
    assert_eq!(seen.len(), wire.len(), "tshark saw every frame");
    let differ: Vec<String> = meant
        .iter()
        .zip(&seen)
        .enumerate()
        .filter(|(_, (m, s))| m != s)
        .map(|(k, (m, s))| format!("frame {}: {} meant {m}, tshark {s}", k + 1, wire[k]))
        .collect();
    assert!(
        differ.is_empty(),
        "{} of {} frames differ:\n{}",
        differ.len(),
        wire.len(),
        differ.join("\n")
    );
    let kinds = |p: &str| meant.iter().filter(|m| m.contains(p)).count();
    assert!(
        kinds("nmt") == 2 && kinds("sync") >= 70 && kinds("emcy") == 2 && kinds("sdo") >= 60,
        "{meant:?}"
    );
    assert!(
        kinds("state 0x00") == 1 && kinds("state 0x05") >= 1,
        "boot-up and operational heartbeats"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
