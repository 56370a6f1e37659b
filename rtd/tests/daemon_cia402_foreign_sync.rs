//! Another CANopen master's SYNC (`0x080`, no data) on the daemon's bus, at any time: rtd receives none of its
//! own frames back, so such a frame is someone else's. Before the first SYNC (the 50 ms listen) it stops the
//! start (exit 2, naming it); while running it latches `foreign-master` with zero current, on a bus of the
//! paper's boards too (where the boards' decoder alone counted it as an unclaimed frame). The boot's own case is
//! `boot_cia402.rs`'s. The far end of the CAN-over-UDP bus is this test.

mod daemon_support;

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use daemon_support::{Daemon, temp_dir, write_config};
use rtd_can::bus::udp::wire;
use rtd_ipc_types::{FaultBits, JointMode};

fn canopen_sync(seq: u8) -> Vec<u8> {
    let mut out = [0u8; 64];
    let n = wire::encode_datagram(seq, &[rtd_canopen::sync::encode(None)], &mut out).unwrap();
    out[..n].to_vec()
}

fn addrs() -> (UdpSocket, SocketAddr) {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    let rtd = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    (peer, rtd)
}

#[test]
fn a_canopen_sync_before_the_first_sync_stops_the_start() {
    let (peer, rtd) = addrs();
    let dir = temp_dir("cosync-start");
    let cfg = write_config(
        &dir,
        &rtd_test_support::daemon::sim_config_on_udp(rtd, peer.local_addr().unwrap()),
    );
    // The other master runs at 200 Hz from before rtd starts.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let sender = {
        let (peer, stop) = (peer.try_clone().unwrap(), stop.clone());
        std::thread::spawn(move || {
            let mut seq = 0u8;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = peer.send_to(&canopen_sync(seq), rtd);
                seq = seq.wrapping_add(1);
                std::thread::sleep(Duration::from_millis(5));
            }
        })
    };
    let mut d = Daemon::spawn_in("cosync-start", dir, &["--config", cfg.to_str().unwrap()], &[]);
    let status = d.wait(Duration::from_secs(20));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    sender.join().unwrap();
    let err = d.stderr();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("another master is driving it: a CANopen SYNC (CAN id 0x080)"),
        "{err}"
    );
}

#[test]
fn a_canopen_sync_while_running_latches_foreign_master_on_a_bus_of_boards() {
    let (peer, rtd) = addrs();
    let dir = temp_dir("cosync-run");
    let cfg = write_config(
        &dir,
        &rtd_test_support::daemon::sim_config_on_udp(rtd, peer.local_addr().unwrap()),
    );
    let mut d = Daemon::spawn_in("cosync-run", dir, &["--config", cfg.to_str().unwrap()], &[]);
    let client = d.client(Duration::from_secs(20));
    let sub = client.subscribe_state().unwrap();
    let end = Instant::now() + Duration::from_secs(5);
    let mut seq = 0u8;
    let latched = loop {
        peer.send_to(&canopen_sync(seq), rtd).unwrap();
        seq = seq.wrapping_add(1);
        std::thread::sleep(Duration::from_millis(5));
        let j = sub.latest().unwrap().unwrap().joints()[0];
        if j.faults.contains(FaultBits::FOREIGN_MASTER) {
            break j;
        }
        assert!(
            Instant::now() < end,
            "no foreign-master: {}\n{}",
            j.faults,
            d.stderr()
        );
    };
    // Nobody answers the daemon's SYNCs: the joint's feedback is lost too, which does not matter here.
    assert_eq!(latched.mode(), Ok(JointMode::Fault));
    assert_eq!(latched.iq_command_a, 0.0);
    d.signal(nix::sys::signal::Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}
