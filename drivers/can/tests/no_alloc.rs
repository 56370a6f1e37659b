//! Encode, decode, loopback send/receive and the SocketCAN backend's send/receive/wait (on a Unix
//! datagram pair, which keeps record boundaries like a CAN socket) allocate nothing. A counting
//! global allocator counts the allocations of the measuring thread only: the test harness' own
//! thread allocates at unpredictable moments (it did, 4 allocations in some runs, before counting
//! was made per-thread). The allocator is the workspace's one, `rtd-alloc-count`.
use rtd_alloc_count::CountingAllocator;

use rtd_can::CanFrame;
use rtd_can::bus::socketcan::{IfaceName, SocketCanBus};
use rtd_can::bus::{BusEvent, CanBus, loopback};
use rtd_can::protocol::{
    self, Message, MotorCommand, MotorFaults, MotorHealth, MotorState, MotorStatus, NodeId, ResolverFaults,
    ResolverSample, Sync,
};
use rtd_time::{Clock, ManualClock, MonotonicClock};
use std::os::fd::OwnedFd;
use std::os::unix::net::UnixDatagram;
use std::time::Duration;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn one_cycle<A: CanBus, B: CanBus>(i: u32, node: NodeId, a: &mut A, b: &mut B) -> usize {
    let c = i as u8;
    // Values on the wire grid (raw * LSB, as the codec decodes them), so round trips are exact.
    let raw = (i % 20_000) as i16 - 10_000;
    let x = (f64::from(raw) * protocol::scaling::CURRENT_A_PER_LSB) as f32;
    let t = (f64::from(raw / 10) * protocol::scaling::TEMPERATURE_C_PER_LSB) as f32;
    let msgs = [
        Message::Sync(Sync { counter: c }),
        Message::MotorCommand(
            node,
            MotorCommand {
                iq_a: x,
                enable: true,
                clear_faults: false,
                watchdog_ms: 20,
                counter: c,
            },
        ),
        Message::MotorStatus(
            node,
            MotorStatus {
                iq_a: x,
                id_a: -x,
                state: MotorState::Enabled,
                faults: MotorFaults::empty(),
                counter: c,
            },
        ),
        Message::MotorHealth(
            node,
            MotorHealth {
                vbus_v: 48.0,
                temperature_c: t,
                counter: c,
            },
        ),
        Message::ResolverSample(
            node,
            ResolverSample {
                angle_raw: i as u16,
                velocity_raw: -(i as i16),
                faults: ResolverFaults::LOT,
                counter: c,
            },
        ),
    ];
    let mut ok = 0;
    for m in msgs {
        let f = m.encode().unwrap();
        a.send(&f).unwrap();
        assert!(b.wait_rx(Duration::from_secs(1)).unwrap());
        let Some(BusEvent::Frame(got)) = b.try_recv().unwrap() else {
            panic!("frame lost")
        };
        if protocol::decode(&got) == Ok(m) {
            ok += 1;
        }
    }
    // Error paths allocate nothing either.
    let bad = CanFrame::new(0x181, &[0; 8]).unwrap();
    assert!(protocol::decode(&bad).is_err());
    assert!(b.try_recv().unwrap().is_none());
    ok
}

#[test]
fn codec_and_loopback_do_not_allocate() {
    let node = NodeId::new(7).unwrap();
    let (mut a, mut b) = loopback::pair(16);
    let (x, y) = UnixDatagram::pair().unwrap();
    let wrap = |s: UnixDatagram, n: &str| {
        SocketCanBus::from_socket(
            socketcan::CanSocket::from(OwnedFd::from(s)),
            IfaceName::new(n).unwrap(),
        )
        .unwrap()
    };
    let (mut sa, mut sb) = (wrap(x, "dgram-a"), wrap(y, "dgram-b"));
    let clock = ManualClock::default();
    // Warm-up (lazy statics, first-use paths) outside the measurement.
    one_cycle(0, node, &mut a, &mut b);
    one_cycle(0, node, &mut sa, &mut sb);
    let (ok, counted) = rtd_alloc_count::count(|| {
        let mut ok = 0;
        for i in 0..10_000 {
            ok += one_cycle(i, node, &mut a, &mut b);
            ok += one_cycle(i, node, &mut sb, &mut sa);
            clock.advance(1_000_000);
            let _ = MonotonicClock.now();
        }
        ok
    });
    assert_eq!(ok, 100_000, "every message must round-trip");
    assert_eq!(
        counted.allocations, 0,
        "{counted:?} in 10 000 cycles (loopback + socket)"
    );
    // The counter works (guards against a vacuous pass).
    assert!(rtd_alloc_count::is_installed());
}
