//! Two daemons on one bus (issue 14): daemon A runs one joint on a CAN-over-UDP bus whose far end is this test,
//! playing a hub that forwards A's datagrams to a second daemon B configured for the same bus and node ids, as a
//! shared CAN bus would. B hears A's SYNC in the time it listens before its own first SYNC and refuses to start:
//! exit 2, a message naming the bus, the frame id and the fix. Then a SYNC that A did not send arrives on A's
//! bus while A runs: A latches `foreign-master` with zero current. Nobody answers A's SYNCs (no boards: its
//! joint also faults on lost feedback, which does not matter here).

mod daemon_support;

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use daemon_support::{Daemon, temp_dir, write_config};
use rtd_can::bus::udp::wire::{self, Header};
use rtd_ipc_types::{FaultBits, JointMode};

/// A free 127.0.0.1 address that is none of `taken`.
fn free_addr(taken: &[SocketAddr]) -> SocketAddr {
    loop {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
        if !taken.contains(&a) {
            return a;
        }
    }
}

/// One datagram (sequence number `seq`) holding a SYNC.
fn sync_datagram(seq: u8) -> Vec<u8> {
    let frame = rtd_can::protocol::Sync { counter: seq }.encode();
    let mut d = vec![0u8; wire::HEADER_LEN + wire::MAX_CLASSIC_RECORD_LEN];
    wire::write_header(&mut d, Header { seq, count: 1 }).unwrap();
    let n = wire::write_record(&mut d[wire::HEADER_LEN..], &frame).unwrap();
    d.truncate(wire::HEADER_LEN + n);
    d
}

#[test]
fn a_second_daemon_on_the_bus_refuses_to_start_and_a_foreign_sync_latches_foreign_master() {
    // The hub: one socket facing each daemon.
    let hub_a = UdpSocket::bind("127.0.0.1:0").unwrap();
    let hub_b = UdpSocket::bind("127.0.0.1:0").unwrap();
    let hubs = [hub_a.local_addr().unwrap(), hub_b.local_addr().unwrap()];
    let a_addr = free_addr(&hubs);
    let b_addr = free_addr(&[hubs[0], hubs[1], a_addr]);

    let dir_a = temp_dir("foreign-a");
    let config_a = write_config(
        &dir_a,
        &rtd_test_support::daemon::sim_config_on_udp(a_addr, hubs[0]),
    );
    let mut a = Daemon::spawn_in("foreign-a", dir_a, &["--config", config_a.to_str().unwrap()], &[]);
    let client = a.client(Duration::from_secs(20));
    let sub = client.subscribe_state().unwrap();

    // A is running: its datagrams reach the hub. Forward them to B's side from now on, renumbered per link.
    hub_a.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    hub_b.connect(b_addr).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let forward = {
        let (hub_a, hub_b, stop) = (
            hub_a.try_clone().unwrap(),
            hub_b.try_clone().unwrap(),
            stop.clone(),
        );
        std::thread::spawn(move || {
            let (mut buf, mut seq, mut forwarded) = ([0u8; 2048], 0u8, 0u64);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok((n, _)) = hub_a.recv_from(&mut buf) {
                    buf[2] = seq;
                    seq = seq.wrapping_add(1);
                    // B's port is closed until B binds it, and again once B exits.
                    let _ = hub_b.send(&buf[..n]);
                    forwarded += 1;
                }
            }
            forwarded
        })
    };

    let dir_b = temp_dir("foreign-b");
    let config_b = write_config(
        &dir_b,
        &rtd_test_support::daemon::sim_config_on_udp(b_addr, hubs[1]),
    );
    let mut b = Daemon::spawn_in("foreign-b", dir_b, &["--config", config_b.to_str().unwrap()], &[]);
    let status = b.wait(Duration::from_secs(20));
    let b_err = b.stderr();
    eprintln!("second daemon on the bus: {status}\n{b_err}");
    assert_eq!(status.code(), Some(2), "B must refuse to start:\n{b_err}");
    for needle in [
        "bus sim0",
        "another master",
        "SYNC",
        "0x080",
        "Stop the other rtd instance",
    ] {
        assert!(b_err.contains(needle), "{needle:?} not in B's message:\n{b_err}");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert!(forward.join().unwrap() > 0, "A's datagrams never reached the hub");

    // A foreign SYNC on A's bus while A runs.
    assert!(
        !sub.latest().unwrap().unwrap().joints()[0]
            .faults
            .contains(FaultBits::FOREIGN_MASTER),
        "A detected a foreign master before there was one (its own frames?)"
    );
    hub_a.connect(a_addr).unwrap();
    let end = Instant::now() + Duration::from_secs(5);
    let latched = loop {
        hub_a.send(&sync_datagram(200)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        let j = sub.latest().unwrap().unwrap().joints()[0];
        if j.faults.contains(FaultBits::FOREIGN_MASTER) {
            break j;
        }
        assert!(
            Instant::now() < end,
            "no foreign-master fault: {j:?}\n{}",
            a.stderr()
        );
    };
    assert_eq!(latched.mode(), Ok(JointMode::Fault), "{latched:?}");
    assert_eq!(latched.iq_command_a, 0.0, "{latched:?}");
    a.signal(nix::sys::signal::Signal::SIGTERM);
    assert_eq!(a.wait(Duration::from_secs(5)).code(), Some(0), "{}", a.stderr());
}
