//! A drive side that goes away and comes back on a `tcp` bus: `rtd --config` connects (cannelloni's TCP mode)
//! to a gateway played by this test, which bridges to `joint-sim --protocol cia402` over CAN over UDP. With the
//! drive enabled, the gateway drops the connection: the joint latches its faults with zero current (the drive's
//! feedback and heartbeat lost), and they stay latched after rtd has connected again on its own (backoff from
//! 10 ms); then a clear and an enable bring the drive back to operation enabled.

mod cia402_trace;
mod daemon_support;

use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use cia402_trace::{NODE, free_addr, spawn_joint_sim};
use daemon_support::{
    Daemon, clear_and_enable, collect, command_ok, home_once_positioned, temp_dir, write_config,
};
use nix::sys::signal::Signal;
use rtd_can::bus::tcp::TcpBus;
use rtd_can::bus::udp::{UdpBus, UdpOptions};
use rtd_can::bus::{BusEvent, CanBus};
use rtd_ipc_types::{FaultBits, JointCommand, JointMode};

/// The gateway: serves one TCP client at a time, bridging it to the drive's UDP bus, until `up` is cleared (then
/// it drops the client and waits for `up` again). `sessions` counts the clients served.
fn gateway(
    listener: TcpListener,
    mut udp: UdpBus,
    up: Arc<AtomicBool>,
    sessions: Arc<AtomicU32>,
    stop: Arc<AtomicBool>,
) {
    cia402_trace::fifo(45);
    while !stop.load(Ordering::Relaxed) {
        if !up.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        }
        let Ok(mut tcp) = TcpBus::accept(&listener, Duration::from_millis(200)) else {
            continue;
        };
        sessions.fetch_add(1, Ordering::Relaxed);
        while up.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
            let mut moved = false;
            while let Ok(Some(BusEvent::Frame(f))) = tcp.try_recv() {
                let _ = udp.send(&f);
                moved = true;
            }
            if moved {
                let _ = udp.flush();
            }
            while let Ok(Some(BusEvent::Frame(f))) = udp.try_recv() {
                let _ = tcp.send(&f);
            }
            let _ = udp.wait_rx(Duration::from_micros(200));
        }
        drop(tcp);
    }
}

fn config(gateway: SocketAddr) -> String {
    format!(
        r#"period_us = 4000
rx_window_us = 3000

[rt]
strictness = "warn"

[[bus]]
name = "tcp0"
transport = {{ kind = "tcp", connect = "{gateway}", timeout_ms = 10000 }}

[[joint]]
name = "wrist"
bus = "tcp0"
gear_ratio = 80.0
feedback_timeout_ms = 40.0
drive = {{ kind = "cia402", node = {NODE}, mode = "cst", counts_per_turn = 65536, rated_torque_nm = 0.132, heartbeat_ms = 20, pdo_miss_cycles = 3 }}

[joint.limits]
position_min_rad = -10.0
position_max_rad = 10.0
max_velocity_rad_s = 3.0
max_acceleration_rad_s2 = 40.0
max_current_a = 10.0
"#
    )
}

#[test]
fn a_tcp_drive_side_that_goes_away_and_comes_back_is_reconnected_with_the_faults_latched_meanwhile() {
    let (sim_addr, gw_udp) = (free_addr(), UdpSocket::bind("127.0.0.1:0").unwrap());
    let _sim = spawn_joint_sim(sim_addr, gw_udp.local_addr().unwrap());
    let udp = UdpBus::from_socket(gw_udp, sim_addr, UdpOptions::default()).unwrap();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let gw_addr = listener.local_addr().unwrap();
    let (up, sessions, stop) = (
        Arc::new(AtomicBool::new(true)),
        Arc::new(AtomicU32::new(0)),
        Arc::new(AtomicBool::new(false)),
    );
    let gw = {
        let (up, sessions, stop) = (up.clone(), sessions.clone(), stop.clone());
        std::thread::spawn(move || gateway(listener, udp, up, sessions, stop))
    };
    let dir = temp_dir("cia402tcp");
    let cfg = write_config(&dir, &config(gw_addr));
    let mut d = Daemon::spawn_in("cia402tcp", dir, &["--config", cfg.to_str().unwrap()], &[]);
    let client = d.client(Duration::from_secs(30));
    let sub = client.subscribe_state().unwrap();
    home_once_positioned(&client);
    command_ok(&client, JointCommand::enable());
    let s = collect(&sub, Duration::from_millis(300));
    let j = s.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{}", j.faults);

    // The drive side goes away for 500 ms.
    up.store(false, Ordering::Relaxed);
    let down = collect(&sub, Duration::from_millis(500));
    let j = down.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Fault), "{}", j.faults);
    assert!(j.faults.contains(FaultBits::DRIVE_FEEDBACK_LOST), "{}", j.faults);
    assert_eq!(j.iq_command_a, 0.0);
    let outage = j.faults;

    // It comes back: rtd connects again by itself; the faults stay latched, the drive's frames flow again.
    up.store(true, Ordering::Relaxed);
    let back = Instant::now();
    while sessions.load(Ordering::Relaxed) < 2 {
        assert!(
            back.elapsed() < Duration::from_secs(3),
            "rtd did not connect again"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    eprintln!(
        "reconnected {:?} after the gateway came back; faults during the outage: {outage}",
        back.elapsed()
    );
    let after = collect(&sub, Duration::from_millis(300));
    let j = after.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Fault), "latched: {}", j.faults);
    assert!(
        j.faults.contains(FaultBits::DRIVE_FEEDBACK_LOST),
        "latched: {}",
        j.faults
    );
    assert_eq!(j.iq_command_a, 0.0);

    // Clear (the drive's own fault, from losing rtd's heartbeat, is reset with it) and enable.
    clear_and_enable(&client, &sub);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    stop.store(true, Ordering::Relaxed);
    gw.join().unwrap();
}
