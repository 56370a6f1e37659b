//! The CAN-over-UDP transport's own counters reach the operator: a real daemon (`rtd --config`, one joint on a
//! UDP bus) receives malformed datagrams, a sequence gap and an extended-id frame from its peer (this test
//! plays the peer: nobody answers the SYNCs, so the joint faults on lost feedback, which does not matter
//! here), and `jog status --json` and `jog status` show exactly those counts.
//!
//! The daemon is the shared harness's (`support::sim`; `RTD_BIN`, else `rtd` next to `jog`).

mod support;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use support::sim::Sim;
use support::{jog, json, stdout};

/// A cannelloni datagram: version 2, op DATA, `seq`, then `records` (already encoded).
fn datagram(seq: u8, count: u16, records: &[u8]) -> Vec<u8> {
    let mut d = vec![2, 0, seq];
    d.extend_from_slice(&count.to_be_bytes());
    d.extend_from_slice(records);
    d
}

#[test]
fn malformed_datagrams_a_sequence_gap_and_skipped_frames_show_in_jog_status() {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    let daemon_addr = loop {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
        if a != peer.local_addr().unwrap() {
            break a;
        }
    };
    let config = rtd_test_support::daemon::sim_config_on_udp(daemon_addr, peer.local_addr().unwrap());
    let mut d = Sim::with_config("udp-status", &config, &["--duration", "60"]);

    peer.connect(daemon_addr).unwrap();
    // In order, then 2, 3 and 4 never sent: 3 lost.
    for seq in [0u8, 1, 5] {
        peer.send(&datagram(seq, 0, &[])).unwrap();
    }
    // One extended-id frame (CAN_EFF_FLAG | 0x123, 2 bytes): skipped, not delivered.
    let mut eff = 0x8000_0123u32.to_be_bytes().to_vec();
    eff.extend_from_slice(&[2, 0xAA, 0xBB]);
    peer.send(&datagram(6, 1, &eff)).unwrap();
    // Four malformed datagrams: too short, wrong version, a record missing, a trailing byte.
    let mut bad_version = datagram(7, 0, &[]);
    bad_version[0] = 9;
    let mut trailing = datagram(7, 0, &[]);
    trailing.push(0);
    for bad in [vec![2, 0, 7], bad_version, datagram(7, 1, &[]), trailing] {
        peer.send(&bad).unwrap();
    }

    let want = [
        ("udp_malformed", 4u64),
        ("udp_lost", 3),
        ("udp_skipped_frames", 1),
        ("udp_late", 0),
        ("udp_duplicates", 0),
        ("udp_resyncs", 0),
    ];
    let deadline = Instant::now() + Duration::from_secs(10);
    let bus = loop {
        let v = json(&jog(&d.instance, &["status", "--json"]));
        let bus = v["stats"]["buses"][0].clone();
        if want.iter().all(|(k, n)| bus[*k].as_u64() == Some(*n)) {
            break bus;
        }
        assert!(
            Instant::now() < deadline,
            "jog status --json never showed {want:?}: {bus}\n{}",
            d.log()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    eprintln!("jog status --json, UDP bus: {bus}");
    let text = stdout(&jog(&d.instance, &["status"]));
    for label in ["udp malformed 4", "udp lost 3", "udp skipped frames 1"] {
        assert!(text.contains(label), "{label:?} not in `jog status`:\n{text}");
    }
    // Counters that stayed zero are left out of the text line (they are in the JSON).
    assert!(!text.contains("udp duplicates"), "{text}");
    if let Some(status) = d.exited() {
        panic!("rtd exited with {status}:\n{}", d.log());
    }
}
