//! Unit tests of [`UdpBus`] on loopback sockets: options, batching and flushing, the conformance suite.

use super::*;

fn loopback(options: UdpOptions) -> (UdpBus, UdpBus) {
    let a = UdpSocket::bind("127.0.0.1:0").unwrap();
    let b = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (aa, ba) = (a.local_addr().unwrap(), b.local_addr().unwrap());
    (
        UdpBus::from_socket(a, ba, options).unwrap(),
        UdpBus::from_socket(b, aa, options).unwrap(),
    )
}

#[test]
fn options_are_checked() {
    let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
    let mut c = UdpConfig::new(any, "127.0.0.1:9".parse().unwrap());
    c.options.max_datagram = MIN_MAX_DATAGRAM - 1;
    assert_eq!(
        UdpBus::open(&c).unwrap_err(),
        OpenUdpError::MaxDatagramOutOfRange(17)
    );
    c.options.max_datagram = wire::MAX_UDP_PAYLOAD + 1;
    assert!(matches!(
        UdpBus::open(&c),
        Err(OpenUdpError::MaxDatagramOutOfRange(_))
    ));
    let c = UdpConfig::new(any, "[::1]:9".parse().unwrap());
    assert!(matches!(
        UdpBus::open(&c),
        Err(OpenUdpError::MixedFamilies { .. })
    ));
}

#[test]
fn batching_names_round_trip() {
    for b in [Batching::PerFrame, Batching::UntilFlush] {
        assert_eq!(Batching::from_name(b.name()), Some(b));
    }
    assert_eq!(Batching::from_name("PerFrame"), None);
    assert_eq!(Batching::default(), Batching::PerFrame);
}

#[test]
fn the_remote_cannot_be_the_bus_itself() {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let own = sock.local_addr().unwrap();
    assert_eq!(
        UdpBus::from_socket(sock, own, UdpOptions::default()).unwrap_err(),
        OpenUdpError::RemoteIsLocal(own)
    );
}

#[test]
fn a_port_in_use_is_a_bind_error() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap();
    let c = UdpConfig::new(addr, "127.0.0.1:9".parse().unwrap());
    assert_eq!(
        UdpBus::open(&c).unwrap_err(),
        OpenUdpError::Bind {
            addr,
            errno: libc::EADDRINUSE
        }
    );
}

#[test]
fn batching_queues_until_flush_and_wait_rx_flushes() {
    let opts = UdpOptions {
        batching: Batching::UntilFlush,
        ..UdpOptions::default()
    };
    let (mut a, mut b) = loopback(opts);
    let f = CanFrame::new(0x80, &[1]).unwrap();
    a.send(&f).unwrap();
    a.send(&f).unwrap();
    assert_eq!(a.queued_frames(), 2);
    assert!(!b.wait_rx(Duration::from_millis(20)).unwrap());
    a.flush().unwrap();
    assert_eq!(a.queued_frames(), 0);
    assert!(b.wait_rx(Duration::from_secs(2)).unwrap());
    assert_eq!(b.try_recv().unwrap(), Some(BusEvent::Frame(f)));
    assert_eq!(b.try_recv().unwrap(), Some(BusEvent::Frame(f)));
    assert_eq!(b.try_recv().unwrap(), None);
    assert_eq!((a.stats().datagrams_sent, a.stats().frames_sent), (1, 2));
    // A queued request leaves when its sender waits for the answer.
    a.send(&f).unwrap();
    assert!(!a.wait_rx(Duration::ZERO).unwrap());
    assert_eq!(a.queued_frames(), 0);
    assert!(b.wait_rx(Duration::from_secs(2)).unwrap());
    assert_eq!(b.stats().sequence, SequenceCounters::default());
}

#[test]
fn a_full_datagram_goes_out_by_itself() {
    let opts = UdpOptions {
        batching: Batching::UntilFlush,
        max_datagram: MIN_MAX_DATAGRAM + 13,
    };
    let (mut a, mut b) = loopback(opts);
    let f = CanFrame::new(0x7FF, &[0xEE; 8]).unwrap();
    a.send(&f).unwrap();
    a.send(&f).unwrap();
    assert_eq!(a.queued_frames(), 2);
    a.send(&f).unwrap(); // 3 × 13 + 5 > 31: the first two leave.
    assert_eq!((a.queued_frames(), a.stats().datagrams_sent), (1, 1));
    a.flush().unwrap();
    for _ in 0..3 {
        assert!(b.wait_rx(Duration::from_secs(2)).unwrap());
        assert_eq!(b.try_recv().unwrap(), Some(BusEvent::Frame(f)));
    }
    assert_eq!(b.stats().datagrams_received, 2);
}

#[test]
fn conformance_suite_passes_on_a_loopback_pair() {
    use crate::bus::conformance::{Backpressure, run_all};
    // UDP never pushes back: a receiver that does not read loses datagrams, like vcan.
    run_all(Backpressure::ReceiverMayDrop, || loopback(UdpOptions::default()));
}

#[test]
fn conformance_checks_hold_with_batching_when_the_sender_flushes() {
    use crate::bus::conformance as c;
    // The suite predates `flush`; with batching the same checks hold once the sender has flushed.
    let opts = UdpOptions {
        batching: Batching::UntilFlush,
        ..UdpOptions::default()
    };
    let (mut a, mut b) = loopback(opts);
    c::idle_bus_has_nothing_to_receive(&mut a, &mut b);
    let mut sent = Vec::new();
    for i in 0..=400u32 {
        let f = CanFrame::new((i % 0x800) as u16, &i.to_le_bytes()[..(i % 5) as usize]).unwrap();
        a.send(&f).unwrap();
        sent.push(f);
    }
    // 401 frames of 5..=9 bytes do not fit one 1472-byte datagram: some left while queueing.
    assert!(a.stats().datagrams_sent >= 1);
    a.flush().unwrap();
    for f in &sent {
        assert_eq!(c::recv_frame(&mut b), *f);
    }
    assert_eq!(b.try_recv().unwrap(), None);
    assert_eq!(a.try_recv().unwrap(), None, "own frames");
    let s = b.stats();
    assert_eq!((s.frames_sent, s.records_received), (0, 401));
    assert_eq!(s.datagrams_received, a.stats().datagrams_sent);
    assert_eq!(s.sequence.lost(), 0);
}
