//! `[[bus]]`: names, bit rates and transports (SocketCAN, CAN over UDP, cannelloni TCP, sim), and each bus's bit budget for
//! its joints (the arithmetic is rtd-can's `protocol::budget`; this module only compares it with the period
//! and the receive window and names the fix).

use core::time::Duration;
use std::collections::HashMap;
use std::net::SocketAddr;

use rtd_can::bus::udp::{Batching, MIN_MAX_DATAGRAM, UdpConfig, UdpOptions, wire::MAX_UDP_PAYLOAD};
use rtd_can::protocol;
use rtd_ipc_types::{BUS_NAME_LEN, MAX_BUSES};

use super::super::raw::{RawBus, RawTransport};
use super::super::{BusConfig, JointConfig, TcpConfig, TcpRole, Transport};
use super::{BITRATE, Checker, DEFAULT_BITRATE, MAX_IFNAME_BYTES, NOISE_RAD};
use crate::engine::JointSettings;
use crate::engine::cia402::budget as cia402_budget;

pub(super) fn buses(c: &mut Checker, raw: &[RawBus]) -> Vec<BusConfig> {
    if raw.is_empty() {
        c.report("bus", "[]", "at least one [[bus]] table is needed");
    }
    if raw.len() > MAX_BUSES {
        c.report(
            "bus",
            raw.len(),
            format!("at most {MAX_BUSES} buses are supported (rtd-ipc-types MAX_BUSES)"),
        );
    }
    let mut out = Vec::with_capacity(raw.len());
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (i, b) in raw.iter().enumerate() {
        let key = |k: &str| format!("bus[{i}].{k}");
        if b.name.is_empty() || b.name.len() > BUS_NAME_LEN || b.name.chars().any(char::is_control) {
            c.report(
                key("name"),
                format!("{:?}", b.name),
                format!("must be 1..={BUS_NAME_LEN} bytes without control characters"),
            );
        } else if let Some(first) = seen.insert(b.name.as_str(), i) {
            c.report(
                key("name"),
                format!("{:?}", b.name),
                format!("is already used by bus[{first}]; names must be unique"),
            );
        }
        let bitrate = b.bitrate_bit_s.unwrap_or(DEFAULT_BITRATE);
        if !BITRATE.contains(&bitrate) {
            c.report(
                key("bitrate_bit_s"),
                bitrate,
                format!(
                    "must be within {}..={} bit/s (classic CAN)",
                    BITRATE.start(),
                    BITRATE.end()
                ),
            );
        }
        let transport = match &b.transport {
            RawTransport::Socketcan { interface } => {
                if interface.is_empty() || interface.len() > MAX_IFNAME_BYTES || interface.contains('/') {
                    c.report(
                        key("transport.interface"),
                        format!("{interface:?}"),
                        format!(
                            "must be a network interface name of 1..={MAX_IFNAME_BYTES} bytes, e.g. \"can0\""
                        ),
                    );
                }
                Transport::SocketCan {
                    interface: interface.clone(),
                }
            }
            RawTransport::Udp {
                bind,
                remote,
                batching,
                max_datagram,
            } => Transport::Udp(udp_transport(
                c,
                &key,
                bind,
                remote,
                batching.as_deref(),
                *max_datagram,
            )),
            RawTransport::Tcp {
                listen,
                connect,
                timeout_ms,
            } => Transport::Tcp(tcp_transport(
                c,
                &key,
                listen.as_deref(),
                connect.as_deref(),
                *timeout_ms,
            )),
            RawTransport::Sim {
                seed,
                resolver_noise_rad,
            } => {
                let noise = c.f64_in(
                    &key("transport.resolver_noise_rad"),
                    resolver_noise_rad.unwrap_or(0.0),
                    &NOISE_RAD,
                    "rad",
                    0.0,
                );
                Transport::Sim {
                    seed: seed.unwrap_or(1),
                    resolver_noise_rad: noise,
                }
            }
        };
        out.push(BusConfig {
            name: b.name.clone(),
            bitrate_bit_s: bitrate,
            transport,
        });
    }
    out
}

/// Longest `transport.timeout_ms` of a `tcp` bus: 10 minutes.
const TCP_TIMEOUT_MS: core::ops::RangeInclusive<i64> = 1..=600_000;

/// `transport = { kind = "tcp", ... }`: exactly one of `listen` and `connect`, an address that parses, a timeout
/// in range (default 10 s).
fn tcp_transport(
    c: &mut Checker,
    key: &dyn Fn(&str) -> String,
    listen: Option<&str>,
    connect: Option<&str>,
    timeout_ms: Option<i64>,
) -> TcpConfig {
    let parse = |c: &mut Checker, field: &str, text: &str| match text.parse::<SocketAddr>() {
        Ok(a) => a,
        Err(_) => {
            c.report(
                key(field),
                format!("{text:?}"),
                "must be an IP:PORT socket address, e.g. \"127.0.0.1:20000\" or \"[::1]:20000\"".to_owned(),
            );
            SocketAddr::from(([127, 0, 0, 1], 0))
        }
    };
    let role = match (listen, connect) {
        (Some(l), None) => TcpRole::Listen(parse(c, "transport.listen", l)),
        (None, Some(r)) => TcpRole::Connect(parse(c, "transport.connect", r)),
        (Some(l), Some(_)) => {
            c.report(
                key("transport.connect"),
                format!("{connect:?}", connect = connect.unwrap_or_default()),
                "give either listen (rtd accepts the peer) or connect (rtd connects to it), not both"
                    .to_owned(),
            );
            TcpRole::Listen(parse(c, "transport.listen", l))
        }
        (None, None) => {
            c.report(
                key("transport"),
                "{ kind = \"tcp\" }",
                "needs listen = \"IP:PORT\" (rtd accepts one peer, e.g. python-can's can-cannelloni) or connect = \
                 \"IP:PORT\" (rtd connects to a cannelloni TCP server)"
                    .to_owned(),
            );
            TcpRole::Listen(SocketAddr::from(([127, 0, 0, 1], 0)))
        }
    };
    let ms = timeout_ms.unwrap_or(10_000);
    if !TCP_TIMEOUT_MS.contains(&ms) {
        c.report(
            key("transport.timeout_ms"),
            ms,
            format!(
                "must be within {}..={} ms: how long startup waits for the peer's connection and banner",
                TCP_TIMEOUT_MS.start(),
                TCP_TIMEOUT_MS.end()
            ),
        );
    }
    TcpConfig {
        role,
        timeout: Duration::from_millis(u64::try_from(ms.clamp(1, 600_000)).unwrap_or(10_000)),
    }
}

/// `transport = { kind = "udp", ... }`: addresses parse, differ and share a family; batching and datagram size
/// are ones rtd-can's `UdpBus` accepts.
fn udp_transport(
    c: &mut Checker,
    key: &dyn Fn(&str) -> String,
    bind: &str,
    remote: &str,
    batching: Option<&str>,
    max_datagram: Option<i64>,
) -> UdpConfig {
    let unspecified = SocketAddr::from(([0, 0, 0, 0], 0));
    let addr = |c: &mut Checker, field: &str, text: &str| match text.parse::<SocketAddr>() {
        Ok(a) => a,
        Err(_) => {
            c.report(
                key(field),
                format!("{text:?}"),
                "must be an IP:PORT socket address, e.g. \"127.0.0.1:20000\" or \"[::1]:20000\"".to_owned(),
            );
            unspecified
        }
    };
    let bind_addr = addr(c, "transport.bind", bind);
    let remote_addr = addr(c, "transport.remote", remote);
    if bind_addr != unspecified && remote_addr != unspecified {
        if bind_addr.is_ipv4() != remote_addr.is_ipv4() {
            c.report(
                key("transport.remote"),
                format!("{remote:?}"),
                format!("must be of the same address family as transport.bind ({bind:?})"),
            );
        } else if bind_addr == remote_addr {
            c.report(
                key("transport.remote"),
                format!("{remote:?}"),
                "must differ from transport.bind: the bus would receive its own frames".to_owned(),
            );
        }
    }
    let mut options = UdpOptions::default();
    if let Some(name) = batching {
        match Batching::from_name(name) {
            Some(b) => options.batching = b,
            None => c.report(
                key("transport.batching"),
                format!("{name:?}"),
                format!(
                    "must be \"{}\" or \"{}\"",
                    Batching::PerFrame.name(),
                    Batching::UntilFlush.name()
                ),
            ),
        }
    }
    if let Some(size) = max_datagram {
        match usize::try_from(size) {
            Ok(s) if (MIN_MAX_DATAGRAM..=MAX_UDP_PAYLOAD).contains(&s) => options.max_datagram = s,
            _ => c.report(
                key("transport.max_datagram"),
                size,
                format!("must be within {MIN_MAX_DATAGRAM}..={MAX_UDP_PAYLOAD} bytes"),
            ),
        }
    }
    UdpConfig {
        bind: bind_addr,
        remote: remote_addr,
        options,
    }
}

/// Every bus must carry one cycle of its joints' frames within the period (worst case: bit stuffing, and
/// as many health frames in one cycle as motor boards share a health slot; a CiA 402 drive's TPDOs, RPDO and a
/// heartbeat, `engine::cia402::budget`).
///
/// The replies (everything but the motor commands) must also arrive within the receive window.
pub(super) fn bus_budget(
    c: &mut Checker,
    buses: &[BusConfig],
    joints: &[JointConfig],
    period: Duration,
    rx_window: Duration,
) {
    for (i, b) in buses.iter().enumerate() {
        let on_bus: Vec<&JointSettings> = joints
            .iter()
            .map(|j| &j.settings)
            .filter(|s| s.bus == i)
            .collect();
        if on_bus.is_empty() || !BITRATE.contains(&b.bitrate_bit_s) {
            continue;
        }
        let (drives, boards): (Vec<&&JointSettings>, Vec<&&JointSettings>) =
            on_bus.iter().partition(|s| s.drive.cia402().is_some());
        let motor_nodes = boards.iter().filter_map(|s| protocol::NodeId::new(s.motor_node));
        let board_bits = protocol::cycle_bits_for_nodes(boards.len(), motor_nodes);
        // The boards' cycle includes their SYNC; a bus of drives only has CANopen's instead.
        let sync_bits = if boards.is_empty() {
            cia402_budget::sync_bits()
        } else {
            board_bits
        };
        let drive_modes = drives.iter().filter_map(|s| s.drive.cia402()).map(|d| d.mode);
        let drive_bits: u32 = drive_modes.clone().map(cia402_budget::drive_bits).sum();
        // rtd's own heartbeat on a bus with drives, sent after the cycle's commands: in the period, not the window.
        let master_bits = if drives.is_empty() {
            0
        } else {
            cia402_budget::master_bits()
        };
        let bits = sync_bits.saturating_add(drive_bits).saturating_add(master_bits);
        let drive_rpdo_bits: u32 = drive_modes.map(cia402_budget::rpdo_bits).sum();
        let needed_ns = protocol::bits_to_ns(bits, u32::try_from(b.bitrate_bit_s).unwrap_or(u32::MAX));
        let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
        if needed_ns > period_ns {
            c.report(
                format!("bus[{i}]"),
                format!("{} joints at {} bit/s", on_bus.len(), b.bitrate_bit_s),
                format!(
                    "one cycle needs {bits} bits worst case = {} us on this bus, more than period_us ({}): \
                     lengthen period_us to at least {}, raise bitrate_bit_s, or move joints to another bus",
                    needed_ns.div_ceil(1000),
                    period.as_micros(),
                    needed_ns.div_ceil(1000)
                ),
            );
        }
        let reply_ns = protocol::bits_to_ns(
            protocol::reply_bits(bits.saturating_sub(master_bits), boards.len())
                .saturating_sub(drive_rpdo_bits),
            u32::try_from(b.bitrate_bit_s).unwrap_or(u32::MAX),
        );
        let window_ns = u64::try_from(rx_window.as_nanos()).unwrap_or(u64::MAX);
        if reply_ns > window_ns {
            c.report(
                "rx_window_us",
                rx_window.as_micros(),
                format!(
                    "bus[{i}] needs {} us worst case for SYNC and the replies of its {} joint(s): raise rx_window_us to \
                     at least that (and period_us with it), or move joints to another bus",
                    reply_ns.div_ceil(1000),
                    on_bus.len()
                ),
            );
        }
    }
}
