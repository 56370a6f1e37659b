//! The daemon's own bus, decoded by a third party: `rtd --config` with one CST joint on CAN over UDP, and
//! `joint-sim --protocol cia402` (node 5) as its drive, with a tap between them that records every frame either
//! side sends ([`cia402_trace`]). The daemon boots the drive, enables it over iceoryx2 and runs the paper's
//! 3π/2 move; the record, written as a SocketCAN pcap, goes through Wireshark's CANopen dissector (`tshark`):
//!
//! - every frame decodes, none is flagged malformed or with a warning, and each decodes as what its sender
//!   meant (rtd-canopen's reading of the same bytes: function, node, NMT command, SDO object, PDO bytes);
//! - nobody sent a frame that is not theirs to send: rtd only NMT to node 5, SDO requests, SYNC, RPDO1 and its
//!   own heartbeat; the drive only its heartbeat, SDO answers, TPDO1, TPDO2 and EMCY;
//! - the boot as rtd-canopen's plan has it: NMT reset communication, the boot-up, the device type, every SDO
//!   write of the plan in order and each acknowledged, NMT start, an operational heartbeat; only then SYNC;
//! - SYNC at the configured period: the median interval within 2 % of it (the p99 is printed);
//! - the PDOs agree with the state the daemon published for the same cycles: the target torque in each RPDO is
//!   the published current command, and the position actual in TPDO1 moves as the published position does;
//! - a fault and its reset: the tap keeps rtd's heartbeat from the drive for 150 ms, the enabled drive faults on
//!   its own (EMCY 0x8130), rtd latches `drive-emcy`, and the clear's fault reset (controlword bit 7) and the
//!   drive's error-reset EMCY are on the bus, then the enable brings it back.
//!
//! Needs Debian's `tshark`; skips without it, fails under CI.

mod cia402_trace;
mod daemon_support;

use std::f64::consts::{PI, TAU};
use std::time::Duration;

use cia402_trace::{
    Captured, Decoded, GEAR, KT, NODE, Tap, config, free_addr, have_tshark, median_p99, spawn_joint_sim,
    tshark, write_pcap,
};
use daemon_support::{Daemon, collect, command_ok, home_once_positioned, temp_dir, write_config};
use nix::sys::signal::Signal;
use rtd_can::CanFrame;
use rtd_canopen::boot::{BootConfig, BootTimeouts, MasterWatch};
use rtd_canopen::cia402::Mode;
use rtd_canopen::message::{self, Message};
use rtd_canopen::sdo::{SdoRequest, SdoResponse};
use rtd_ipc_types::{FaultBits, JointCommand, JointMode, MoveTarget, StateSample};
use rtd_joint_sim::SimDriveConfig;

const PERIOD_US: u32 = 2000;
const DRIVE_HEARTBEAT_MS: u16 = 20;
const TARGET: f64 = 1.5 * PI;

/// One cycle on the bus: the TPDO1 answering its SYNC, and rtd's RPDO1 (raw bytes).
type Cycle = (Option<[u8; 8]>, Option<[u8; 8]>);

/// What the sender meant by `f`, in [`Decoded`]'s terms (rtd-canopen's decoder).
fn meant(f: &CanFrame) -> Decoded {
    let m = message::decode(f).unwrap_or_else(|e| panic!("{f}: a frame nobody means: {e}"));
    let hex = |d: &[u8]| d.iter().map(|b| format!("{b:02x}")).collect::<String>();
    let mut d = Decoded::default();
    match m {
        Message::Nmt(c, t) => d.nmt = Some((c as u8, t.map_or(0, |n| n.get()))),
        Message::Sync(_) => d.function = 1,
        Message::Emcy(n, e) => {
            (d.function, d.node, d.emcy) = (1, n.get(), Some((e.error_code, e.error_register)))
        }
        Message::Tpdo(i, n, f) => (d.function, d.node, d.pdo) = (1 + 2 * i, n.get(), Some(hex(f.data()))),
        Message::Rpdo(i, n, f) => (d.function, d.node, d.pdo) = (2 + 2 * i, n.get(), Some(hex(f.data()))),
        Message::SdoRequest(n, r) => {
            (d.function, d.node) = (12, n.get());
            if let SdoRequest::DownloadExpedited(a, _) | SdoRequest::UploadInitiate(a) = r {
                d.sdo = Some((a.index, a.sub));
            }
        }
        Message::SdoResponse(n, r) => {
            (d.function, d.node) = (11, n.get());
            if let SdoResponse::DownloadAck(a) | SdoResponse::UploadExpedited(a, _) = r {
                d.sdo = Some((a.index, a.sub));
            }
        }
        Message::Heartbeat(n, s) => (d.function, d.node, d.state) = (14, n.get(), Some(s as u8)),
    }
    d
}

/// Whose frame `d` may be: the daemon's (master) or the drive's.
fn allowed(d: &Decoded, from_rtd: bool, master_node: u8) -> bool {
    match (from_rtd, d.function) {
        (true, 0) => d.nmt.is_some_and(|(_, n)| n == NODE),
        (true, 1) => d.node == 0,
        (true, 4) | (true, 12) => d.node == NODE,
        (true, 14) => d.node == master_node && d.state == Some(0x05),
        (false, 1) => d.node == NODE && d.emcy.is_some(),
        (false, 3) | (false, 5) | (false, 11) | (false, 14) => d.node == NODE,
        _ => false,
    }
}

#[test]
fn the_daemons_bus_decodes_in_tshark_as_what_was_meant() {
    if !have_tshark("daemon_cia402_trace") {
        return;
    }
    let (rtd_addr, sim_addr) = (free_addr(), free_addr());
    let tap = Tap::start(rtd_addr, sim_addr);
    let _sim = spawn_joint_sim(sim_addr, tap.sim_side);
    let dir = temp_dir("cia402trace");
    let cfg = write_config(
        &dir,
        &config(rtd_addr, tap.rtd_side, PERIOD_US, DRIVE_HEARTBEAT_MS),
    );
    let mut d = Daemon::spawn_in(
        "cia402trace",
        dir.clone(),
        &["--config", cfg.to_str().unwrap()],
        &[],
    );
    let client = d.client(Duration::from_secs(30));
    let sub = client.subscribe_state().unwrap();
    let stats = client.subscribe_stats().unwrap();
    // Home where the drive stands once its first TPDO is in.
    home_once_positioned(&client);
    command_ok(&client, JointCommand::enable());
    let mut states = collect(&sub, Duration::from_millis(300));
    let j = states.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{}", j.faults);
    command_ok(
        &client,
        JointCommand::move_to(MoveTarget::Absolute(TARGET), 0.0, 0.0),
    );
    let moved = collect(&sub, Duration::from_millis(2500));
    if moved
        .first()
        .is_some_and(|m| states.last().is_some_and(|s| m.seq == s.seq + 1))
    {
        states.extend(moved);
    } else {
        states = moved;
    }
    // A fault and its reset: rtd's heartbeat does not reach the drive for 150 ms (the tap drops it), so the enabled
    // drive faults on its own (EMCY 0x8130); rtd latches it; a clear sends the fault reset, an enable brings it back.
    tap.drop_from_rtd(0x77F);
    let lost = collect(&sub, Duration::from_millis(150));
    tap.drop_from_rtd(0);
    let j = lost.last().unwrap().joints()[0];
    assert!(
        j.faults.contains(FaultBits::DRIVE_EMCY),
        "the drive's own fault: {}",
        j.faults
    );
    assert_eq!(j.drive_emcy().map(|(code, _)| code), Some(0x8130));
    assert_eq!(j.iq_command_a, 0.0);
    command_ok(&client, JointCommand::clear_faults());
    collect(&sub, Duration::from_millis(200));
    command_ok(&client, JointCommand::enable());
    let again = collect(&sub, Duration::from_millis(300));
    let j = again.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{}", j.faults);
    // The daemon's own count of the frames that missed their cycle (a TPDO1 that reached the tap before the
    // RPDO but the daemon after its window: that cycle's published position is not the TPDO's).
    let mut missed = None;
    let stats_deadline = std::time::Instant::now() + Duration::from_secs(2);
    while missed.is_none() && std::time::Instant::now() < stats_deadline {
        while let Some(s) = stats.try_recv().unwrap() {
            missed = Some(s.joints[0].missed);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let missed = missed.expect("a statistics sample");
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    std::thread::sleep(Duration::from_millis(50));
    let mut tap = tap;
    tap.stop();
    let frames: Vec<Captured> = tap.frames();
    let mut faults = FaultBits::empty();
    for s in &states {
        faults.insert(s.joints()[0].faults);
    }
    if !faults.is_empty() {
        let at = states
            .iter()
            .position(|s| !s.joints()[0].faults.is_empty())
            .unwrap();
        for s in &states[at.saturating_sub(30)..(at + 3).min(states.len())] {
            let j = s.joints()[0];
            eprintln!(
                "seq {} t {} late {} pos {:.4} sp {:.4} err {:.4} v {:.3} iq {:.3} meas {:.3} {}",
                s.seq,
                s.t_ns,
                s.lateness_ns,
                j.position_rad,
                j.setpoint_position_rad,
                j.following_error_rad,
                j.velocity_rad_s,
                j.iq_command_a,
                j.iq_measured_a,
                j.faults
            );
        }
    }
    assert!(faults.is_empty(), "the run faulted: {faults}");
    let last = states.last().unwrap().joints()[0];
    assert!(
        (last.position_rad - TARGET).abs() <= 0.005 * TARGET,
        "ended at {} rad",
        last.position_rad
    );
    assert_eq!(*tap.malformed.lock().unwrap(), 0, "datagrams that did not parse");

    let pcap = dir.join("daemon-cia402.pcap");
    write_pcap(&pcap, &frames);
    let decoded = tshark(&pcap);
    let master_node = rtd_master_node(&d);
    check_decoded(&frames, &decoded, master_node);
    check_boot(&frames, &decoded, master_node);
    check_sync(&frames, &decoded, master_node);
    check_pdos(&frames, &states, missed);
    check_fault_and_reset(&frames, &decoded);
}

/// The fault and its reset on the bus, as tshark read them: the drive's EMCY 0x8130 (heartbeat error), then an
/// RPDO with the fault reset bit (0x0080) from rtd, then the drive's EMCY 0x0000 (error reset).
fn check_fault_and_reset(frames: &[Captured], decoded: &[Decoded]) {
    let emcy = |code: u16| {
        decoded
            .iter()
            .position(|t| t.emcy.is_some_and(|(c, _)| c == code))
    };
    let fault = emcy(0x8130).expect("the drive's EMCY 0x8130 on the bus");
    let reset = frames
        .iter()
        .enumerate()
        .skip(fault)
        .find(|(_, c)| c.from_rtd && c.frame.id() == 0x200 + u16::from(NODE) && c.frame.data()[0] & 0x80 != 0)
        .map(|(k, _)| k)
        .expect("rtd's fault reset after the EMCY");
    let cleared = decoded
        .iter()
        .skip(reset)
        .position(|t| t.emcy == Some((0, 0)))
        .expect("the drive's error reset EMCY after the fault reset");
    eprintln!(
        "EMCY 0x8130 at frame {}, fault reset at {}, EMCY 0x0000 at {}",
        fault + 1,
        reset + 1,
        reset + cleared + 1
    );
}

/// tshark read every frame, flagged none, and read each as its sender meant it; each was its sender's to send.
fn check_decoded(frames: &[Captured], decoded: &[Decoded], master_node: u8) {
    assert_eq!(decoded.len(), frames.len(), "tshark saw every frame");
    let mut differ = vec![];
    let mut unintended = vec![];
    for (k, (c, t)) in frames.iter().zip(decoded).enumerate() {
        if let Some(why) = &t.flagged {
            differ.push(format!("frame {}: {} flagged by tshark: {why}", k + 1, c.frame));
        }
        let mut t = t.clone();
        t.flagged = None;
        let m = meant(&c.frame);
        if m != t {
            differ.push(format!("frame {}: {} meant {m:?}, tshark {t:?}", k + 1, c.frame));
        }
        if !allowed(&t, c.from_rtd, master_node) {
            unintended.push(format!(
                "frame {} from {}: {} ({t:?})",
                k + 1,
                if c.from_rtd { "rtd" } else { "the drive" },
                c.frame
            ));
        }
    }
    assert!(
        differ.is_empty(),
        "{} of {} frames differ:\n{}",
        differ.len(),
        frames.len(),
        differ.join("\n")
    );
    assert!(
        unintended.is_empty(),
        "{} frames nobody meant to send:\n{}",
        unintended.len(),
        unintended.join("\n")
    );
}

/// The boot, as rtd-canopen's plan has it, before the first SYNC.
fn check_boot(frames: &[Captured], decoded: &[Decoded], master_node: u8) {
    let first_sync = decoded
        .iter()
        .position(|t| t.function == 1 && t.node == 0)
        .expect("a SYNC");
    let boot: Vec<(bool, &Decoded)> = frames[..first_sync]
        .iter()
        .zip(&decoded[..first_sync])
        .map(|(c, t)| (c.from_rtd, t))
        .filter(|(_, t)| !(t.function == 14 && t.node == master_node))
        .collect();
    let plan = BootConfig {
        node: rtd_canopen::NodeId::new(NODE).unwrap(),
        mode: Mode::CyclicSyncTorque,
        sync_period_us: PERIOD_US,
        heartbeat_ms: DRIVE_HEARTBEAT_MS,
        master: Some(MasterWatch {
            node: rtd_canopen::NodeId::new(master_node).expect("rtd names its master node"),
            timeout_ms: 50,
        }),
        timeouts: BootTimeouts::default(),
    };
    let mut want: Vec<String> = vec![
        "rtd nmt 0x82".into(),
        "drive state 0x00".into(),
        "rtd sdo 0x1000:0".into(),
        "drive sdo 0x1000:0".into(),
    ];
    for w in plan.writes() {
        want.push(format!("rtd sdo {:#06x}:{}", w.addr.index, w.addr.sub));
        want.push(format!("drive sdo {:#06x}:{}", w.addr.index, w.addr.sub));
    }
    want.push("rtd nmt 0x01".into());
    want.push("drive state 0x05".into());
    let seen: Vec<String> = boot
        .iter()
        .map(|(rtd, t)| {
            let who = if *rtd { "rtd" } else { "drive" };
            match (t.nmt, t.sdo, t.state) {
                (Some((cd, _)), ..) => format!("{who} nmt {cd:#04x}"),
                (_, Some((i, s)), _) => format!("{who} sdo {i:#06x}:{s}"),
                (.., Some(s)) => format!("{who} state {s:#04x}"),
                _ => format!("{who} {t:?}"),
            }
        })
        .collect();
    // The drive's power-up boot-up and its heartbeats while rtd listens may come first: the boot is from
    // rtd's reset on.
    let reset = seen
        .iter()
        .position(|s| s == "rtd nmt 0x82")
        .expect("NMT reset communication");
    let mut boot_seen: Vec<String> = seen[reset..].to_vec();
    // Heartbeats of the drive between the writes (its producer time takes effect mid-boot) are not steps.
    let operational = boot_seen
        .iter()
        .position(|s| s == "drive state 0x05")
        .map_or(boot_seen.len(), |i| i + 1);
    boot_seen.truncate(operational);
    boot_seen
        .retain(|s| !(s.starts_with("drive state") && s != "drive state 0x00" && s != "drive state 0x05"));
    assert_eq!(boot_seen, want, "the boot");
}

/// SYNC at the configured period: the median interval within 2 % of it; rtd's heartbeat every 10 ms (the default
/// `canopen.heartbeat_ms`), its median interval within 2 % too.
fn check_sync(frames: &[Captured], decoded: &[Decoded], master_node: u8) {
    let beats: Vec<f64> = frames
        .iter()
        .zip(decoded)
        .filter(|(c, t)| c.from_rtd && t.function == 14 && t.node == master_node)
        .map(|(c, _)| c.at.as_secs_f64())
        .collect();
    let mut gaps: Vec<f64> = beats.windows(2).map(|w| (w[1] - w[0]) * 1e3).collect();
    assert!(gaps.len() >= 200, "{} heartbeats of rtd", beats.len());
    let (median, p99) = median_p99(&mut gaps);
    eprintln!(
        "rtd's heartbeat (node {master_node}): {} sent, interval median {median:.2} ms, p99 {p99:.2} ms",
        beats.len()
    );
    assert!(
        (median - 10.0).abs() <= 0.2,
        "median heartbeat interval {median} ms"
    );
    let syncs: Vec<f64> = frames
        .iter()
        .zip(decoded)
        .filter(|(c, t)| c.from_rtd && t.function == 1 && t.node == 0)
        .map(|(c, _)| c.at.as_secs_f64())
        .collect();
    let mut gaps: Vec<f64> = syncs.windows(2).map(|w| (w[1] - w[0]) * 1e6).collect();
    let (median, p99) = median_p99(&mut gaps);
    eprintln!(
        "{} frames ({} SYNC); SYNC interval median {median:.1} us, p99 {p99:.1} us, max {:.1} us (period {PERIOD_US} us)",
        frames.len(),
        syncs.len(),
        gaps.last().unwrap()
    );
    assert!(
        (median - f64::from(PERIOD_US)).abs() <= 0.02 * f64::from(PERIOD_US),
        "median SYNC interval {median} us"
    );
}

/// The PDOs against the published state: cycle k is SYNC k, the drive's TPDO1 answering it, then rtd's RPDO1.
/// Every RPDO's target torque is the published current command; the published position is TPDO1's, except in at
/// most as many cycles as the daemon counted frames missing their cycle.
fn check_pdos(frames: &[Captured], states: &[StateSample], missed: u64) {
    let mut cycles: Vec<Cycle> = vec![];
    for c in frames {
        let id = c.frame.id();
        if c.from_rtd && id == 0x080 {
            cycles.push((None, None));
        } else if let Some(cur) = cycles.last_mut() {
            let mut raw = [0u8; 8];
            raw[..c.frame.len()].copy_from_slice(c.frame.data());
            if id == 0x180 + u16::from(NODE) && cur.1.is_none() {
                cur.0 = Some(raw);
            } else if id == 0x200 + u16::from(NODE) && c.from_rtd {
                cur.1 = Some(raw);
            }
        }
    }
    let rated = f64::from(SimDriveConfig::default().rated_torque_mnm) / 1000.0;
    let cpt = f64::from(SimDriveConfig::default().increments_per_motor_rev);
    let torque = |r: &[u8; 8]| i16::from_le_bytes([r[2], r[3]]);
    let position = |t: &[u8; 8]| i32::from_le_bytes([t[2], t[3], t[4], t[5]]);
    let enabled = |t: &[u8; 8]| u16::from_le_bytes([t[0], t[1]]) & 0x6F == 0x27;
    // The one seq of cycle 0 (the first SYNC) that makes the torques agree.
    let cycle = |seq: u64, base: i64| {
        usize::try_from(i64::try_from(seq).unwrap() - base)
            .ok()
            .filter(|&k| k < cycles.len())
    };
    let (lo, hi) = (states[0].seq, states.last().unwrap().seq);
    let span = i64::try_from(cycles.len()).unwrap();
    let (hits, base) = (i64::try_from(lo).unwrap() - span..=i64::try_from(hi).unwrap())
        .map(|base| {
            let hits = states
                .iter()
                .filter(|s| {
                    let j = s.joints()[0];
                    j.iq_command_a != 0.0
                        && cycle(s.seq, base).and_then(|k| cycles[k].1).is_some_and(|r| {
                            (f64::from(torque(&r)) - j.iq_command_a * KT / rated * 1000.0).abs() <= 1.0
                        })
                })
                .count();
            (hits, base)
        })
        .max()
        .unwrap();
    eprintln!("seq {base} is the first SYNC's cycle ({hits} torques agree)");
    let (mut compared, mut mismatched, mut stale) = (0, vec![], vec![]);
    let first = states.iter().find_map(|s| {
        let k = cycle(s.seq, base)?;
        cycles[k]
            .0
            .filter(enabled)
            .map(|t| (s.joints()[0].position_rad, position(&t)))
    });
    let (p0, c0) = first.expect("a cycle with TPDO1 in operation enabled");
    for s in states {
        let j = s.joints()[0];
        let Some(k) = cycle(s.seq, base) else { continue };
        let (Some(t), Some(r)) = cycles[k] else { continue };
        if !enabled(&t) || j.mode() != Ok(JointMode::Enabled) {
            continue;
        }
        compared += 1;
        let want_torque = j.iq_command_a * KT / rated * 1000.0;
        let moved_bus = f64::from(position(&t) - c0) * TAU / cpt / GEAR;
        let moved_state = j.position_rad - p0;
        if (moved_bus - moved_state).abs() > 1e-6 {
            stale.push(s.seq);
        }
        if (f64::from(torque(&r)) - want_torque).abs() > 1.0 {
            mismatched.push(format!(
                "seq {}: RPDO torque {} ‰ vs i_q {:.4} A ({want_torque:.1} ‰); TPDO1 moved {moved_bus:.6} vs state {moved_state:.6} rad",
                s.seq,
                torque(&r),
                j.iq_command_a
            ));
        }
    }
    eprintln!(
        "{compared} enabled cycles compared with the published state: torque differs in {}, position in {} \
         (the daemon counted {missed} frames missing their cycle)",
        mismatched.len(),
        stale.len()
    );
    assert!(
        stale.len() as u64 <= missed,
        "the published position is not the TPDO1's in {} cycles ({stale:?}), more than the {missed} the daemon \
         counted missing",
        stale.len()
    );
    assert!(compared >= 1000, "{compared} cycles compared");
    assert!(mismatched.is_empty(), "{}", mismatched.join("\n"));
}

/// The master node id rtd reports at startup (its heartbeat's node), or 0 when it sends none.
fn rtd_master_node(d: &Daemon) -> u8 {
    let err = d.stderr();
    err.split("CANopen master node ")
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// The check above can fail: frames a CANopen node would not send (an NMT command of one byte, an SDO request
/// of four) are flagged by tshark, and a heartbeat of the right shape is not. A heartbeat of two bytes passes
/// tshark (it reads the first), which is why the trace is also read by rtd-canopen's decoder, which refuses it.
#[test]
fn tshark_flags_frames_no_canopen_node_sends() {
    if !have_tshark("tshark_flags_frames_no_canopen_node_sends") {
        return;
    }
    let dir = temp_dir("cia402flag");
    let pcap = dir.join("bad.pcap");
    let frames: Vec<Captured> = [
        (0x000, &[0x01u8][..]),
        (0x605, &[0x40, 0x00, 0x10, 0x00][..]),
        (0x705, &[0x05, 0x00][..]),
        (0x705, &[0x05][..]),
    ]
    .iter()
    .map(|&(id, data)| Captured {
        at: Duration::ZERO,
        from_rtd: true,
        injected: false,
        frame: CanFrame::new(id, data).unwrap(),
    })
    .collect();
    write_pcap(&pcap, &frames);
    let flagged: Vec<bool> = tshark(&pcap).iter().map(|d| d.flagged.is_some()).collect();
    assert_eq!(flagged, [true, true, false, false], "{:?}", tshark(&pcap));
    assert!(rtd_canopen::message::decode(&frames[2].frame).is_err());
}
