//! A capture decoded by a third party: see the test's doc.

mod cia402_rig;

use cia402_rig::{Rig, boot_config};
use rtd_can::CanFrame;
use rtd_canopen::NodeId;
use rtd_canopen::boot::{Boot, BootPoll};
use rtd_canopen::cia402::State;
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::sync;
use rtd_joint_sim::SimDriveConfig;
use rtd_time::Nanos;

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
