//! [`UdpBus`] against a raw UDP peer on loopback that sends hand-built datagrams: malformed input is
//! counted and ignored, sequence numbers are checked (loss, reordering, duplicates, restart), foreign and
//! error frames are handled, batching and flushing put several frames in one datagram in cannelloni's
//! format, and a peer that is not listening yet does not break the bus.

use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_can::bus::udp::wire::{self, MalformedDatagram};
use rtd_can::bus::udp::{Batching, UdpBus, UdpConfig, UdpOptions};
use rtd_can::bus::{BusErrorEvent, BusEvent, CanBus};
use std::net::UdpSocket;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(2);

/// A bus and a raw socket as its peer.
fn bus_and_peer(options: UdpOptions) -> (UdpBus, UdpSocket) {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(WAIT)).unwrap();
    let mut cfg = UdpConfig::new("127.0.0.1:0".parse().unwrap(), peer.local_addr().unwrap());
    cfg.options = options;
    let bus = UdpBus::open(&cfg).unwrap();
    peer.connect(bus.local_addr()).unwrap();
    (bus, peer)
}

fn datagram(seq: u8, frames: &[CanFrame]) -> Vec<u8> {
    let mut out = vec![0u8; 5 + 13 * frames.len()];
    let n = wire::encode_datagram(seq, frames, &mut out).unwrap();
    out.truncate(n);
    out
}

fn f(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).unwrap()
}

/// Everything the bus delivers until it has been quiet for a moment.
fn drain(bus: &mut UdpBus) -> Vec<BusEvent> {
    let mut got = Vec::new();
    while bus.wait_rx(Duration::from_millis(100)).unwrap() {
        got.push(bus.try_recv().unwrap().unwrap());
    }
    got
}

fn frames_of(events: &[BusEvent]) -> Vec<u16> {
    events
        .iter()
        .filter_map(|e| match e {
            BusEvent::Frame(fr) => Some(fr.id()),
            BusEvent::Error(_) => None,
        })
        .collect()
}

#[test]
fn malformed_datagrams_are_counted_and_ignored() {
    let (mut bus, peer) = bus_and_peer(UdpOptions::default());
    let bad: [&[u8]; 5] = [
        &[2, 0, 0],                                                           // short header
        &[3, 0, 0, 0, 1, 0, 0, 0, 1, 0],                                      // wrong version
        &[2, 0, 1, 0, 2, 0, 0, 0, 1, 0],                                      // count 2, one record
        &[2, 0, 2, 0, 1, 0, 0, 0, 1, 4, 9],                                   // truncated data
        &[2, 0, 3, 0, 1, 0, 0, 0, 1, 12, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], // len 12
    ];
    for b in bad {
        peer.send(b).unwrap();
    }
    // Nothing deliverable: wait_rx reads them all and times out.
    assert!(!bus.wait_rx(Duration::from_millis(200)).unwrap());
    assert_eq!(bus.try_recv().unwrap(), None);
    let s = bus.stats();
    assert_eq!((s.malformed, s.datagrams_received), (5, 0));
    assert_eq!(
        s.last_malformed,
        Some(MalformedDatagram::OversizeLength {
            index: 0,
            len: 12,
            fd: false
        })
    );
    // The bus still works, and a malformed datagram's valid-looking first record was not delivered.
    peer.send(&datagram(0, &[f(0x101, &[1])])).unwrap();
    assert_eq!(frames_of(&drain(&mut bus)), [0x101]);
    // Malformed datagrams do not take part in sequence checking.
    assert_eq!(bus.stats().sequence.lost(), 0);
}

#[test]
fn loss_reordering_duplicates_and_restart_are_counted() {
    let (mut bus, peer) = bus_and_peer(UdpOptions::default());
    // Datagram i carries frame 0x100 + i. Order on the wire: 0 1 2 5 3 3 6 9 ... then a restart at 0.
    let order: [u8; 9] = [0, 1, 2, 5, 3, 3, 6, 9, 10];
    for &s in &order {
        peer.send(&datagram(s, &[f(0x100 + u16::from(s), &[s])])).unwrap();
        // Loopback keeps order; pace a little so no receive buffer can overflow.
        std::thread::sleep(Duration::from_millis(1));
    }
    let ids = frames_of(&drain(&mut bus));
    // The duplicate 3 is dropped; late 3 is delivered where it arrived.
    assert_eq!(ids, [0x100, 0x101, 0x102, 0x105, 0x103, 0x106, 0x109, 0x10A]);
    let c = bus.stats().sequence;
    // Gaps: 3, 4 (after 2 -> 5), 7, 8 (after 6 -> 9) = 4; 3 came late: lost 3 (4, 7, 8).
    assert_eq!((c.gaps, c.late, c.duplicates, c.lost()), (4, 1, 1, 3));
    // The sender restarts: its numbers begin again at 0, which were seen. The first looks like a
    // duplicate and is dropped; the second, consecutive "duplicate" reveals the restart.
    for s in 0..4u8 {
        peer.send(&datagram(s, &[f(0x200 + u16::from(s), &[])])).unwrap();
    }
    assert_eq!(frames_of(&drain(&mut bus)), [0x201, 0x202, 0x203]);
    let c = bus.stats().sequence;
    assert_eq!((c.duplicates, c.resyncs, c.lost()), (2, 1, 3));
}

#[test]
fn foreign_frames_are_skipped_and_error_frames_delivered() {
    let (mut bus, peer) = bus_and_peer(UdpOptions::default());
    #[rustfmt::skip]
    let d = [
        0x02, 0x00, 0x00, 0x00, 0x04,
        0x80, 0x00, 0x12, 0x34, 0x01, 0xAA,                     // extended
        0x00, 0x00, 0x01, 0x80, 0x01, 0x01,                     // classic 0x180
        0x20, 0x00, 0x00, 0x40, 0x08, 0, 0, 0, 0, 0, 0, 0, 0,   // bus-off
        0x40, 0x00, 0x01, 0x23, 0x02,                           // remote
    ];
    peer.send(&d).unwrap();
    let got = drain(&mut bus);
    assert_eq!(
        got,
        [
            BusEvent::Frame(f(0x180, &[1])),
            BusEvent::Error(BusErrorEvent::BusOff)
        ]
    );
    let s = bus.stats();
    assert_eq!((s.foreign_frames, s.records_received), (2, 4));
    // A datagram of foreign frames only is not "readable" for wait_rx.
    #[rustfmt::skip]
    let only_foreign = [0x02, 0x00, 0x01, 0x00, 0x01, 0x80, 0x00, 0x00, 0x01, 0x00];
    peer.send(&only_foreign).unwrap();
    assert!(!bus.wait_rx(Duration::from_millis(200)).unwrap());
    assert_eq!(bus.stats().foreign_frames, 3);
}

#[test]
fn a_batch_is_one_cannelloni_datagram_and_sequence_numbers_count_up() {
    let opts = UdpOptions {
        batching: Batching::UntilFlush,
        ..UdpOptions::default()
    };
    let (mut bus, peer) = bus_and_peer(opts);
    let mut buf = [0u8; 2048];
    for seq in 0..=300u32 {
        let a = f(0x080, &[seq as u8]);
        let b = f(0x201, &[1, 2, 3, 4, 5, 6, 7, 8]);
        bus.send(&a).unwrap();
        bus.send(&b).unwrap();
        bus.flush().unwrap();
        bus.flush().unwrap(); // nothing queued: no empty datagram
        let n = peer.recv(&mut buf).unwrap();
        let mut expected = vec![2, 0, seq as u8, 0, 2, 0, 0, 0, 0x80, 1, seq as u8];
        expected.extend_from_slice(&[0, 0, 0x02, 0x01, 8, 1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(&buf[..n], &expected[..], "datagram {seq}");
    }
    peer.set_nonblocking(true).unwrap();
    assert!(peer.recv(&mut buf).is_err(), "no extra (empty) datagram");
    assert_eq!((bus.stats().datagrams_sent, bus.stats().frames_sent), (301, 602));
}

#[test]
fn per_frame_batching_sends_one_datagram_per_frame() {
    let (mut bus, peer) = bus_and_peer(UdpOptions::default());
    let mut buf = [0u8; 64];
    for i in 0..3u8 {
        bus.send(&f(0x7FF, &[i])).unwrap();
        let n = peer.recv(&mut buf).unwrap();
        assert_eq!(&buf[..n], &[2, 0, i, 0, 1, 0, 0, 0x07, 0xFF, 1, i]);
    }
    assert_eq!(bus.queued_frames(), 0);
}

#[test]
fn a_peer_that_is_not_listening_yet_does_not_break_the_bus() {
    // Another process may take the released port before the peer binds it: then the whole sequence runs
    // again on a fresh port (it once skipped its second half instead).
    const ATTEMPTS: usize = 10;
    for attempt in 1..=ATTEMPTS {
        // A port that was free a moment ago and is closed now: datagrams to it draw ICMP port unreachable.
        let gone = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = gone.local_addr().unwrap();
        drop(gone);
        let cfg = UdpConfig::new("127.0.0.1:0".parse().unwrap(), addr);
        let mut bus = UdpBus::open(&cfg).unwrap();
        for i in 0..20u8 {
            bus.send(&f(0x080, &[i])).unwrap();
            assert_eq!(bus.try_recv().unwrap(), None);
        }
        assert!(!bus.wait_rx(Duration::from_millis(20)).unwrap());
        assert!(bus.stats().peer_unreachable > 0, "{:?}", bus.stats());
        // The peer comes up on that port: frames flow.
        let peer = match UdpSocket::bind(addr) {
            Ok(peer) => peer,
            Err(e) if attempt < ATTEMPTS => {
                eprintln!("port {addr} was taken meanwhile ({e}): again on a fresh port");
                continue;
            }
            Err(e) => panic!("the released port was taken {ATTEMPTS} times in a row (last {addr}: {e})"),
        };
        peer.set_read_timeout(Some(WAIT)).unwrap();
        bus.send(&f(0x081, &[7])).unwrap();
        let mut buf = [0u8; 64];
        let n = peer.recv(&mut buf).unwrap();
        assert_eq!(&buf[..n], &[2, 0, 20, 0, 1, 0, 0, 0, 0x81, 1, 7]);
        return;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// Random frames in random batch sizes and datagram limits arrive complete and in order.
    #[test]
    fn batches_round_trip_between_two_buses(
        frames in proptest::collection::vec((0u16..=0x7FF, proptest::collection::vec(any::<u8>(), 0..=8)), 1..200),
        batch in 1usize..40,
        max_datagram in 18usize..300,
    ) {
        let opts = UdpOptions { batching: Batching::UntilFlush, max_datagram };
        let a_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let b_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let (a_addr, b_addr) = (a_sock.local_addr().unwrap(), b_sock.local_addr().unwrap());
        let mut a = UdpBus::from_socket(a_sock, b_addr, opts).unwrap();
        let mut b = UdpBus::from_socket(b_sock, a_addr, opts).unwrap();
        let frames: Vec<CanFrame> = frames.iter().map(|(id, d)| f(*id, d)).collect();
        let mut got = Vec::new();
        for chunk in frames.chunks(batch) {
            for fr in chunk {
                a.send(fr).unwrap();
            }
            a.flush().unwrap();
            // Read as we go so no socket buffer can overflow.
            while b.wait_rx(Duration::ZERO).unwrap() {
                if let Some(BusEvent::Frame(fr)) = b.try_recv().unwrap() {
                    got.push(fr);
                }
            }
        }
        while got.len() < frames.len() && b.wait_rx(WAIT).unwrap() {
            if let Some(BusEvent::Frame(fr)) = b.try_recv().unwrap() {
                got.push(fr);
            }
        }
        prop_assert_eq!(&got, &frames);
        let (sa, sb) = (a.stats(), b.stats());
        prop_assert_eq!(sa.datagrams_sent, sb.datagrams_received);
        prop_assert_eq!(sb.sequence.lost(), 0);
        prop_assert_eq!(sb.malformed, 0);
    }
}

/// Not a check: prints the round-trip time of one frame out and one back between two `UdpBus`es on
/// loopback (the other end echoes in its own thread). Run with
/// `cargo test -p rtd-can --release --test udp_bus -- --ignored --nocapture round_trip`.
#[test]
#[ignore = "measurement, prints figures"]
fn round_trip_time_on_loopback() {
    let a_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let b_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (a_addr, b_addr) = (a_sock.local_addr().unwrap(), b_sock.local_addr().unwrap());
    let mut a = UdpBus::from_socket(a_sock, b_addr, UdpOptions::default()).unwrap();
    let mut b = UdpBus::from_socket(b_sock, a_addr, UdpOptions::default()).unwrap();
    const N: usize = 20_000;
    let echo = std::thread::spawn(move || {
        for _ in 0..N {
            assert!(b.wait_rx(WAIT).unwrap());
            let Some(BusEvent::Frame(fr)) = b.try_recv().unwrap() else {
                panic!("no frame")
            };
            b.send(&fr).unwrap();
        }
    });
    let mut rtt_ns: Vec<u64> = Vec::with_capacity(N);
    for i in 0..N {
        let fr = f(0x080, &(i as u32).to_le_bytes());
        let t0 = std::time::Instant::now();
        a.send(&fr).unwrap();
        assert!(a.wait_rx(WAIT).unwrap());
        assert_eq!(a.try_recv().unwrap(), Some(BusEvent::Frame(fr)));
        rtt_ns.push(t0.elapsed().as_nanos() as u64);
    }
    echo.join().unwrap();
    rtt_ns.sort_unstable();
    let q = |p: f64| rtt_ns[((N as f64 - 1.0) * p) as usize] as f64 / 1000.0;
    println!(
        "UDP loopback round trip over {N} frames: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        q(0.5),
        q(0.99),
        q(0.999),
        q(1.0)
    );
}
