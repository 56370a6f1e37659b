//! Tests of the SocketCAN backend. The machines these run on have no SocketCAN, so the real
//! read/write path runs on a `socketpair(AF_UNIX, SOCK_SEQPACKET)` wrapped as a `CanSocket`: the
//! socketcan crate writes and reads whole 16-byte `struct can_frame` records (`CAN_MTU`), and a
//! SEQPACKET pair keeps record boundaries, so each end behaves like a raw CAN socket on a two-node bus
//! (without error frames from a controller: those are written into the pair by hand).
use super::*;
use crate::bus::conformance;
use std::os::fd::{FromRawFd, OwnedFd};

/// Two connected SEQPACKET sockets.
#[allow(unsafe_code)]
fn seqpacket_pair() -> (OwnedFd, OwnedFd) {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: `fds` is a valid, writable array of two c_ints, as socketpair(2) requires.
    let rc = unsafe { libc::socketpair(libc::AF_UNIX, libc::SOCK_SEQPACKET, 0, fds.as_mut_ptr()) };
    assert_eq!(rc, 0, "socketpair: {}", io::Error::last_os_error());
    // SAFETY: socketpair succeeded, so both descriptors are open and owned by nobody else.
    unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

fn bus_pair() -> (SocketCanBus, SocketCanBus) {
    let (a, b) = seqpacket_pair();
    let a = SocketCanBus::from_socket(CanSocket::from(a), IfaceName::new("pair-a").unwrap()).unwrap();
    let b = SocketCanBus::from_socket(CanSocket::from(b), IfaceName::new("pair-b").unwrap()).unwrap();
    (a, b)
}

/// Write a raw `can_frame` record into the pair, as the kernel would deliver it.
fn write_raw(bus: &SocketCanBus, can_id: u32, data: [u8; 8]) {
    let mut rec = [0u8; 16];
    rec[..4].copy_from_slice(&can_id.to_ne_bytes());
    rec[4] = 8;
    rec[8..].copy_from_slice(&data);
    let n = nix::unistd::write(bus.sock.as_fd(), &rec).unwrap();
    assert_eq!(n, 16);
}

#[test]
fn the_crate_writes_16_byte_can_frame_records() {
    let (mut a, b) = bus_pair();
    a.send(&CanFrame::new(0x181, &[1, 2, 3]).unwrap()).unwrap();
    let mut buf = [0u8; 64];
    let n = nix::unistd::read(b.sock.as_fd(), &mut buf).unwrap();
    assert_eq!(n, libc::CAN_MTU);
    assert_eq!(u32::from_ne_bytes(buf[..4].try_into().unwrap()), 0x181);
    assert_eq!(buf[4], 3);
    assert_eq!(&buf[8..11], &[1, 2, 3]);
}

#[test]
fn conformance_suite_passes_on_a_socketpair() {
    conformance::run_all(conformance::Backpressure::Lossless, bus_pair);
    let (mut a, mut b) = bus_pair();
    conformance::a_burst_arrives_complete_and_in_order(&mut a, &mut b);
}

#[test]
fn error_frames_become_bus_events() {
    let (a, mut b) = bus_pair();
    write_raw(&a, libc::CAN_ERR_FLAG | libc::CAN_ERR_BUSOFF, [0; 8]);
    write_raw(
        &a,
        libc::CAN_ERR_FLAG | libc::CAN_ERR_CRTL,
        [0, ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 0],
    );
    write_raw(&a, libc::CAN_ERR_FLAG | libc::CAN_ERR_RESTARTED, [0; 8]);
    write_raw(
        &a,
        libc::CAN_ERR_FLAG | libc::CAN_ERR_CRTL,
        [0, ERR_CRTL_RX_WARNING, 0, 0, 0, 0, 0, 97],
    );
    let expect = [
        BusErrorEvent::BusOff,
        BusErrorEvent::ErrorPassive,
        BusErrorEvent::Restarted,
        BusErrorEvent::ErrorWarning,
    ];
    for ev in expect {
        assert!(b.wait_rx(Duration::from_secs(2)).unwrap());
        assert_eq!(b.try_recv(), Ok(Some(BusEvent::Error(ev))));
    }
    assert_eq!(b.try_recv(), Ok(None));
}

#[test]
fn foreign_frames_are_counted_and_skipped() {
    let (a, mut b) = bus_pair();
    write_raw(&a, libc::CAN_EFF_FLAG | 0x18FF_50E5, [0; 8]);
    write_raw(&a, libc::CAN_RTR_FLAG | 0x123, [0; 8]);
    write_raw(&a, 0x7FF, [9; 8]);
    assert!(b.wait_rx(Duration::from_secs(2)).unwrap());
    assert_eq!(
        b.try_recv(),
        Ok(Some(BusEvent::Frame(CanFrame::new(0x7FF, &[9; 8]).unwrap())))
    );
    assert_eq!(b.foreign_frames(), 2);
}

#[test]
fn closed_peer_is_reported() {
    let (mut a, b) = bus_pair();
    drop(b);
    assert_eq!(a.send(&CanFrame::new(1, &[]).unwrap()), Err(BusError::Closed));
    assert_eq!(a.try_recv(), Err(BusError::Closed));
}

#[test]
fn error_frame_classes_map_by_severity() {
    let z = [0u8; 8];
    let f = libc::CAN_ERR_FLAG;
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_BUSOFF | libc::CAN_ERR_ACK, &z),
        BusErrorEvent::BusOff
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_ACK, &z),
        BusErrorEvent::NoAck
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_PROT, &z),
        BusErrorEvent::Protocol
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_BUSERROR, &z),
        BusErrorEvent::Protocol
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_TRX, &z),
        BusErrorEvent::Transceiver
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_TX_TIMEOUT, &z),
        BusErrorEvent::TxTimeout
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_LOSTARB, &z),
        BusErrorEvent::LostArbitration
    );
    assert_eq!(
        classify_error_frame(f | libc::CAN_ERR_CNT, &z),
        BusErrorEvent::Other
    );
    let ctrl = |b: u8| classify_error_frame(f | libc::CAN_ERR_CRTL, &[0, b, 0, 0, 0, 0, 0, 0]);
    assert_eq!(ctrl(ERR_CRTL_RX_PASSIVE), BusErrorEvent::ErrorPassive);
    assert_eq!(ctrl(ERR_CRTL_TX_WARNING), BusErrorEvent::ErrorWarning);
    assert_eq!(ctrl(ERR_CRTL_ACTIVE), BusErrorEvent::ErrorActive);
    assert_eq!(ctrl(ERR_CRTL_RX_OVERFLOW), BusErrorEvent::RxOverflow);
    assert_eq!(ctrl(0), BusErrorEvent::Other);
}

#[test]
fn send_errno_mapping() {
    let e = |n| map_io(&io::Error::from_raw_os_error(n));
    assert_eq!(e(libc::ENOBUFS), BusError::TxFull);
    assert_eq!(e(libc::EAGAIN), BusError::TxFull);
    assert_eq!(e(libc::ENETDOWN), BusError::InterfaceDown);
    assert_eq!(e(libc::EPIPE), BusError::Closed);
    assert_eq!(e(libc::EIO), BusError::Os(libc::EIO));
}

#[test]
fn open_error_classification() {
    let n = IfaceName::new("can0").unwrap();
    assert_eq!(
        classify_open_error(n, libc::ENODEV, false),
        OpenBusError::NoSocketCan {
            iface: n,
            errno: libc::ENODEV
        }
    );
    assert_eq!(
        classify_open_error(n, libc::ENODEV, true),
        OpenBusError::NoSuchInterface { iface: n }
    );
    assert_eq!(
        classify_open_error(n, libc::EAFNOSUPPORT, true),
        OpenBusError::NoSocketCan {
            iface: n,
            errno: libc::EAFNOSUPPORT
        }
    );
    assert_eq!(
        classify_open_error(n, libc::EPERM, true),
        OpenBusError::PermissionDenied {
            iface: n,
            errno: libc::EPERM
        }
    );
    assert_eq!(
        classify_open_error(n, libc::EMFILE, true),
        OpenBusError::Os {
            iface: n,
            step: OpenStep::Open,
            errno: libc::EMFILE
        }
    );
}

fn assert_names_ways_out(msg: &str) {
    for needle in ["no SocketCAN", "rtd --sim", "VM", "vcan0", "CAN-over-UDP gateway"] {
        assert!(msg.contains(needle), "message lacks {needle:?}: {msg}");
    }
}

#[test]
fn open_on_this_kernel_explains_missing_socketcan() {
    if kernel_has_af_can() {
        // A CAN-enabled kernel (e.g. a VM): "lo" is not a CAN interface.
        assert!(matches!(
            SocketCanBus::open("lo"),
            Err(OpenBusError::NoSuchInterface { .. } | OpenBusError::Os { .. })
        ));
        return;
    }
    // These machines: no CONFIG_CAN. A missing interface fails in if_nametoindex with ENODEV ...
    let err = SocketCanBus::open("vcan0").unwrap_err();
    assert_eq!(
        err,
        OpenBusError::NoSocketCan {
            iface: IfaceName::new("vcan0").unwrap(),
            errno: libc::ENODEV
        }
    );
    let msg = err.to_string();
    println!("{msg}");
    assert_names_ways_out(&msg);
    assert!(msg.contains("\"vcan0\"") && msg.contains("ENODEV"), "{msg}");
    // ... and an existing non-CAN interface in socket(AF_CAN) with EAFNOSUPPORT.
    let err = SocketCanBus::open("lo").unwrap_err();
    assert_eq!(
        err,
        OpenBusError::NoSocketCan {
            iface: IfaceName::new("lo").unwrap(),
            errno: libc::EAFNOSUPPORT
        }
    );
    assert_names_ways_out(&err.to_string());
}

#[test]
fn invalid_names_are_rejected_before_any_syscall() {
    assert_eq!(
        SocketCanBus::open("").unwrap_err(),
        OpenBusError::InvalidName { len: 0 }
    );
    assert_eq!(
        SocketCanBus::open("a-very-long-name0").unwrap_err(),
        OpenBusError::InvalidName { len: 17 }
    );
    assert_eq!(
        SocketCanBus::open("can 0").unwrap_err(),
        OpenBusError::InvalidName { len: 5 }
    );
    assert_eq!(IfaceName::new("can0").unwrap().to_string(), "can0");
    assert_eq!(format!("{:?}", IfaceName::new("can0").unwrap()), "\"can0\"");
}
