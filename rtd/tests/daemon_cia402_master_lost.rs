//! The dead-daemon path on a drive: rtd sends its own heartbeat as the drives' CANopen master and at boot tells
//! each drive to watch it (0x1016:01, `canopen.drive_timeout_ms`) and to fault when it falls silent (0x6007 = 1).
//! `rtd --config` drives `joint-sim --protocol cia402` over CAN over UDP through the recording tap
//! ([`cia402_trace`]); the daemon is SIGKILLed in the middle of the paper's 3π/2 move. The drive must, on its own:
//!
//! - send EMCY 0x8130 (heartbeat error) more than its consumer time (50 ms) and at most 60 ms after rtd's last
//!   heartbeat on the bus;
//! - have its torque at zero and stay in "fault" while a master (this test, through the tap) sends SYNCs, its
//!   heartbeat and RPDOs that ask for operation enabled with torque;
//! - come back only through the next boot: a new rtd boots it, latches `drive-state` (the drive is in fault) with
//!   zero current, and `clear` (the fault reset) and `enable` bring it to operation enabled.

mod cia402_trace;
mod daemon_support;

use std::f64::consts::PI;
use std::time::Duration;

use cia402_trace::{NODE, Tap, config, free_addr, spawn_joint_sim};
use daemon_support::{
    Daemon, clear_and_enable, collect, command_ok, home_once_positioned, temp_dir, write_config,
};
use nix::sys::signal::Signal;
use rtd_can::CanFrame;
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1};
use rtd_canopen::cia402::{Command, State};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::nmt::NmtState;
use rtd_canopen::{NodeId, heartbeat, sync};
use rtd_ipc_types::{FaultBits, JointCommand, JointMode, MoveTarget};

const PERIOD_US: u32 = 2000;
/// `canopen.drive_timeout_ms`'s default: 5 × the default 10 ms heartbeat.
const CONSUMER_MS: u64 = 50;

#[test]
fn a_drive_whose_daemon_is_killed_quenches_its_torque_and_latches_until_the_next_boot() {
    let (rtd_addr, sim_addr) = (free_addr(), free_addr());
    let tap = Tap::start(rtd_addr, sim_addr);
    let _sim = spawn_joint_sim(sim_addr, tap.sim_side);
    let dir = temp_dir("cia402kill");
    let cfg = write_config(&dir, &config(rtd_addr, tap.rtd_side, PERIOD_US, 20));
    let mut d = Daemon::spawn_in(
        "cia402kill",
        dir.clone(),
        &["--config", cfg.to_str().unwrap()],
        &[],
    );
    let client = d.client(Duration::from_secs(30));
    let sub = client.subscribe_state().unwrap();
    home_once_positioned(&client);
    command_ok(&client, JointCommand::enable());
    command_ok(
        &client,
        JointCommand::move_to(MoveTarget::Absolute(1.5 * PI), 0.0, 0.0),
    );
    let moving = collect(&sub, Duration::from_millis(300));
    let j = moving.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{}", j.faults);
    assert!(
        j.velocity_rad_s.abs() > 1.0,
        "mid-move: {} rad/s",
        j.velocity_rad_s
    );
    d.signal(Signal::SIGKILL);
    let killed = tap.now();
    let status = d.wait(Duration::from_secs(5));
    assert_eq!(status.code(), None, "killed by the signal");
    drop(d);
    std::thread::sleep(Duration::from_millis(300));

    let node = NodeId::new(NODE).unwrap();
    let master = NodeId::new(127).unwrap();
    let frames = tap.frames();
    let last_beat = frames
        .iter()
        .filter(|c| c.from_rtd && heartbeat::decode(&c.frame) == Some((master, NmtState::Operational)))
        .map(|c| c.at)
        .next_back()
        .expect("rtd's heartbeat on the bus");
    let last_rtd = frames
        .iter()
        .filter(|c| c.from_rtd)
        .map(|c| c.at)
        .next_back()
        .unwrap();
    assert!(
        last_rtd <= killed + Duration::from_millis(5),
        "rtd sent after the kill"
    );
    let emcy = frames
        .iter()
        .filter(|c| !c.from_rtd && c.at > last_beat)
        .find_map(|c| Emcy::decode(&c.frame).map(|(n, e)| (c.at, n, e.error_code)));
    let (at, from, code) = emcy.expect("the drive sent an EMCY after the master fell silent");
    assert_eq!((from, code), (node, 0x8130), "heartbeat error from the drive");
    let after = at - last_beat;
    eprintln!(
        "rtd killed {:.1} ms after its last heartbeat; the drive's EMCY 0x8130 {:.1} ms after it (consumer time {CONSUMER_MS} ms)",
        (killed.as_secs_f64() - last_beat.as_secs_f64()) * 1e3,
        after.as_secs_f64() * 1e3
    );
    assert!(
        after > Duration::from_millis(CONSUMER_MS) && after <= Duration::from_millis(CONSUMER_MS + 10),
        "detected {after:?} after the last heartbeat"
    );

    // A master asks for torque: the drive stays in fault with zero torque (latched).
    let beat = heartbeat::encode(master, NmtState::Operational);
    let mut seen = 0;
    for k in 0..30u16 {
        let mark = tap.frames().len();
        let cw = if k % 2 == 0 {
            Command::Shutdown
        } else {
            Command::EnableOperation
        }
        .word();
        let rpdo = Rpdo1 {
            controlword: cw,
            target: Target::Torque(300),
        }
        .encode(node);
        let out: Vec<CanFrame> = if k % 5 == 0 {
            vec![sync::encode(None), beat]
        } else {
            vec![sync::encode(None)]
        };
        tap.inject(&out);
        std::thread::sleep(Duration::from_millis(2));
        tap.inject(&[rpdo]);
        std::thread::sleep(Duration::from_millis(3));
        for c in &tap.frames()[mark..] {
            if let Ok((_, t1)) = Tpdo1::decode(&c.frame) {
                seen += 1;
                assert_eq!(
                    State::from_statusword(t1.statusword),
                    Some(State::Fault),
                    "latched: {t1:?}"
                );
                assert_eq!(t1.torque, 0, "torque actual with the master gone");
            }
        }
    }
    assert!(seen >= 20, "{seen} TPDO1 answered the test's SYNCs");

    // The next boot (the same instance and state file, as systemd would restart it): a new daemon finds the drive
    // in fault, latched as drive-state; clear and enable recover it.
    let mut d = Daemon::spawn_in("cia402kill", dir, &["--config", cfg.to_str().unwrap()], &[]);
    let client = d.client(Duration::from_secs(30));
    let sub = client.subscribe_state().unwrap();
    let booted = collect(&sub, Duration::from_millis(300));
    let j = booted.last().unwrap().joints()[0];
    assert!(
        j.faults.contains(FaultBits::DRIVE_STATE),
        "a drive in fault: {}",
        j.faults
    );
    assert_eq!(j.iq_command_a, 0.0);
    clear_and_enable(&client, &sub);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}
