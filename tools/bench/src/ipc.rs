//! Measurement 2: IPC latency of rtd's state payload, publish → receive, on one clock.
//!
//! The publisher writes `CLOCK_MONOTONIC` into the payload's `t_ns` right before sending, once per period
//! (absolute sleeps, on a thread of its own set up by rtd's RT code); the receiver, another thread of the
//! same process (`SCHED_FIFO` one below the publisher), polls without blocking and subtracts `t_ns` from
//! its own `CLOCK_MONOTONIC` read. So every transport is measured the same way: transfer cost without a
//! scheduler wake-up on the receiving side. The receiver does not spin all the time: it knows the
//! publisher's deadlines and sleeps until half a period before the next one, so it polls about half of
//! each period (a real-time spinner at 100 % would leave the rest of its CPU only the kernel's RT
//! throttling margin).
//! Transports: iceoryx2 publish/subscribe with rtd's QoS (history, buffer, safe overflow; the subscriber
//! count raised to what is measured) with 1, 4 and 16 subscribers polled in turn by one thread; a Unix
//! datagram socket pair; UDP on 127.0.0.1. Socket payloads are the payload's size in bytes with the time
//! at `t_ns`'s offset. Runs alternate over the transports twice.
//!
//! It does not measure cross-host transport or the daemon's RT → IPC ring (see `rtd::ipc`).

use std::io::ErrorKind;
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Barrier};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use iceoryx2::prelude::*;
use rtd::rt::{monotonic_now, sleep_until};
use rtd_ipc_types::service::qos;
use rtd_ipc_types::{JointState, StateSample};
use serde::Serialize;

use crate::hist::{Samples, Summary};
use crate::rtenv::{Sched, SchedLabel};

type Svc = ipc::Service;

/// A payload with a sequence number and a send time (both rtd payloads have them at offsets 0 and 8).
pub trait Stamped: Copy + core::fmt::Debug + ZeroCopySend + Send + 'static {
    /// Short name for the report.
    const NAME: &'static str;
    /// The all-zero payload.
    fn zero() -> Self;
    /// Writes the sequence number and the send time.
    fn stamp(&mut self, seq: u64, t_ns: u64);
    /// The send time.
    fn t_ns(&self) -> u64;
    /// The sequence number.
    fn seq(&self) -> u64;
}

impl Stamped for JointState {
    const NAME: &'static str = "JointState";
    fn zero() -> Self {
        JointState::ZERO
    }
    fn stamp(&mut self, seq: u64, t_ns: u64) {
        self.seq = seq;
        self.t_ns = t_ns;
    }
    fn t_ns(&self) -> u64 {
        self.t_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Stamped for StateSample {
    const NAME: &'static str = "StateSample";
    fn zero() -> Self {
        StateSample::ZERO
    }
    fn stamp(&mut self, seq: u64, t_ns: u64) {
        self.seq = seq;
        self.t_ns = t_ns;
    }
    fn t_ns(&self) -> u64 {
        self.t_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// One transport's figures.
#[derive(Clone, Debug, Serialize)]
pub struct IpcRow {
    /// Transport and subscriber count.
    pub transport: String,
    /// Send → receive, ns (one sample per message per subscriber).
    pub latency: Summary,
    /// Time the publisher spent in loan + write + send (or `send(2)`), ns.
    pub send_cost: Summary,
    /// Messages sent minus received (per subscriber, summed).
    pub lost: u64,
}

/// Measurement 2's result for one payload type.
#[derive(Clone, Debug, Serialize)]
pub struct IpcReport {
    /// Payload type.
    pub payload: String,
    /// Its size, bytes.
    pub payload_bytes: usize,
    /// Publishing period, ns.
    pub period_ns: u64,
    /// What the publisher thread got from rtd's setup.
    pub publisher_sched: SchedLabel,
    /// Rows: iceoryx2 ×1, ×4, ×16 subscribers, Unix datagram, UDP loopback.
    pub rows: Vec<IpcRow>,
}

/// Subscriber counts measured on iceoryx2.
pub const SUBSCRIBERS: [usize; 3] = [1, 4, 16];

fn iox<T: core::fmt::Display>(what: &str) -> impl FnOnce(T) -> anyhow::Error + '_ {
    move |e| anyhow!("iceoryx2 {what}: {e}")
}

pub(crate) fn service_builder<T: Stamped>(
    node: &Node<Svc>,
    name: &ServiceName,
    subscribers: usize,
) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), Svc> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(subscribers.max(qos::MAX_SUBSCRIBERS))
        .history_size(qos::STATE_HISTORY_SIZE)
        .subscriber_max_buffer_size(qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE)
        .subscriber_max_borrowed_samples(qos::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .enable_safe_overflow(true)
}

/// Messages sent first and not measured (connection set-up, first-touch page faults, caches).
const WARMUP: u64 = 20;

/// The publisher side shared by every transport: [`WARMUP`] + `count` messages, one per `period`; the
/// send cost is recorded for the measured ones. Message `seq` is due at `first + seq · period`, `first`
/// being stored in `first_deadline` before the first send. Call it on the publisher's own thread: it
/// applies `sched` to the calling thread.
fn publish(
    sched: &Sched,
    period: Duration,
    count: usize,
    first_deadline: &AtomicU64,
    mut send: impl FnMut(u64, u64) -> anyhow::Result<()>,
) -> anyhow::Result<(SchedLabel, Samples)> {
    let label = crate::rtenv::apply(sched);
    let period_ns = u64::try_from(period.as_nanos())?;
    let mut cost = Samples::with_capacity(count);
    let mut next = monotonic_now() + period_ns;
    first_deadline.store(next, Ordering::Release);
    for seq in 0..WARMUP + count as u64 {
        sleep_until(next).map_err(|e| anyhow!("clock_nanosleep: {e}"))?;
        next += period_ns;
        let t = monotonic_now();
        send(seq, t)?;
        if seq >= WARMUP {
            cost.push(monotonic_now().saturating_sub(t));
        }
    }
    Ok((label, cost))
}

/// The polling receiver runs `SCHED_FIFO` one priority below the publisher (so it cannot hold the
/// publisher off a shared CPU) and unpinned; the kernel's RT throttling leaves other tasks 5 % of each
/// CPU while it spins. Without `SCHED_FIFO` a busy machine preempts a `SCHED_OTHER` poller for whole
/// scheduler slices, which would be measured as IPC latency.
fn receiver_sched(publisher: &Sched) -> Sched {
    Sched {
        fifo_priority: publisher.fifo_priority.map(|p| p.saturating_sub(1).max(1)),
        cpu: None,
        lock_memory: false,
    }
}

/// How long the receiver keeps polling after the publisher's last message.
const DRAIN: Duration = Duration::from_millis(50);

/// Sets the flag when dropped: "this side is done", on every path out of a thread (errors, panics).
struct SetOnDrop(Arc<AtomicBool>);

impl Drop for SetOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// The receiver's idle policy: after a pass that found nothing, sleep until half a period before the
/// next message is due (known from the publisher's first deadline and the highest sequence number seen),
/// else spin once.
struct Pacer {
    period_ns: u64,
    first_deadline: Arc<AtomicU64>,
    max_seq: Option<u64>,
}

impl Pacer {
    fn new(period: Duration, first_deadline: Arc<AtomicU64>) -> Self {
        Self {
            period_ns: u64::try_from(period.as_nanos()).unwrap_or(u64::MAX),
            first_deadline,
            max_seq: None,
        }
    }

    /// Message `seq` was received.
    fn saw(&mut self, seq: u64) {
        self.max_seq = Some(self.max_seq.map_or(seq, |m| m.max(seq)));
    }

    /// Called after a pass over every receiving end found nothing.
    fn idle(&self) {
        let first = self.first_deadline.load(Ordering::Acquire);
        if let (Some(seq), true) = (self.max_seq, first != 0) {
            let due = first.saturating_add(seq.saturating_add(1).saturating_mul(self.period_ns));
            let wake = due.saturating_sub(self.period_ns / 2);
            if monotonic_now() < wake {
                // An error here only means polling continues at once.
                let _ = sleep_until(wake);
                return;
            }
        }
        core::hint::spin_loop();
    }
}

/// Waits (sleeping 1 ms at a time, at most `limit`) until `flag` is set.
fn wait_for(flag: &AtomicBool, limit: Duration) {
    let until = std::time::Instant::now() + limit;
    while !flag.load(Ordering::Acquire) && std::time::Instant::now() < until {
        thread::sleep(Duration::from_millis(1));
    }
}

/// iceoryx2 with `subscribers` subscribers.
fn iceoryx2_run<T: Stamped>(
    sched: &Sched,
    period: Duration,
    count: usize,
    subscribers: usize,
) -> anyhow::Result<(SchedLabel, Raw)> {
    let name = format!("rtd-bench/{}/{}/{subscribers}", std::process::id(), T::NAME);
    let ready = Arc::new(Barrier::new(2));
    let done = Arc::new(AtomicBool::new(false));
    let rx_finished = Arc::new(AtomicBool::new(false));
    let first = Arc::new(AtomicU64::new(0));
    let (r2, d2, n2, f2, p2) = (
        ready.clone(),
        done.clone(),
        name.clone(),
        rx_finished.clone(),
        first.clone(),
    );
    let rx_sched = receiver_sched(sched);
    let receiver = thread::spawn(move || -> anyhow::Result<Samples> {
        let _finished = SetOnDrop(f2);
        crate::rtenv::apply(&rx_sched);
        let result = (|| -> anyhow::Result<_> {
            let node = NodeBuilder::new().create::<Svc>().map_err(iox("node"))?;
            let sname: ServiceName = n2.as_str().try_into().map_err(iox("service name"))?;
            let svc = service_builder::<T>(&node, &sname, subscribers)
                .open_or_create()
                .map_err(iox("service"))?;
            let subs = (0..subscribers)
                .map(|_| svc.subscriber_builder().create().map_err(iox("subscriber")))
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok((node, svc, subs))
        })();
        r2.wait();
        let (_node, _svc, subs) = result?;
        let mut lat = Samples::with_capacity(count * subscribers);
        let mut pacer = Pacer::new(period, p2);
        let mut drain_until = None;
        loop {
            let mut got = false;
            for s in &subs {
                while let Some(sample) = s.receive().map_err(iox("receive"))? {
                    let now = monotonic_now();
                    let seq = sample.payload().seq();
                    if seq >= WARMUP {
                        lat.push(now.saturating_sub(sample.payload().t_ns()));
                    }
                    pacer.saw(seq);
                    got = true;
                }
            }
            if d2.load(Ordering::Acquire) {
                let until = *drain_until.get_or_insert_with(|| monotonic_now() + DRAIN.as_nanos() as u64);
                if monotonic_now() >= until || lat.len() >= count * subscribers {
                    break;
                }
            }
            if !got {
                pacer.idle();
            }
        }
        Ok(lat)
    });
    let (sched2, rx_done) = (sched.clone(), rx_finished.clone());
    let publisher = thread::spawn(move || -> anyhow::Result<(SchedLabel, Samples)> {
        let done = SetOnDrop(done);
        let setup = (|| -> anyhow::Result<_> {
            let node = NodeBuilder::new().create::<Svc>().map_err(iox("node"))?;
            let sname: ServiceName = name.as_str().try_into().map_err(iox("service name"))?;
            Ok((node, sname))
        })();
        // The receiver creates the service; open it once it exists.
        ready.wait();
        let (node, sname) = setup?;
        let svc = service_builder::<T>(&node, &sname, subscribers)
            .open_or_create()
            .map_err(iox("service"))?;
        let publisher = svc.publisher_builder().create().map_err(iox("publisher"))?;
        thread::sleep(Duration::from_millis(20));
        let mut value = T::zero();
        let r = publish(&sched2, period, count, &first, |seq, t| {
            value.stamp(seq, t);
            let sample = publisher.loan_uninit().map_err(iox("loan"))?;
            sample.write_payload(value).send().map_err(iox("send"))?;
            Ok(())
        });
        drop(done);
        // Keep the service and the publisher until the receiver has drained (bounded).
        wait_for(&rx_done, 4 * DRAIN + period);
        r
    });
    let published = publisher
        .join()
        .map_err(|_| anyhow!("the publisher thread panicked"));
    let lat = receiver
        .join()
        .map_err(|_| anyhow!("the receiver thread panicked"))??;
    let (label, cost) = published??;
    Ok((
        label,
        Raw {
            transport: format!(
                "iceoryx2, {subscribers} subscriber{}",
                if subscribers == 1 { "" } else { "s" }
            ),
            expected: (count * subscribers) as u64,
            latency: lat.as_slice().to_vec(),
            send_cost: cost.as_slice().to_vec(),
        },
    ))
}

/// A connected datagram socket.
trait Datagram: Send + 'static {
    fn send_dgram(&self, buf: &[u8]) -> std::io::Result<usize>;
    fn recv_dgram(&self, buf: &mut [u8]) -> std::io::Result<usize>;
}
impl Datagram for UnixDatagram {
    fn send_dgram(&self, buf: &[u8]) -> std::io::Result<usize> {
        self.send(buf)
    }
    fn recv_dgram(&self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.recv(buf)
    }
}
impl Datagram for UdpSocket {
    fn send_dgram(&self, buf: &[u8]) -> std::io::Result<usize> {
        self.send(buf)
    }
    fn recv_dgram(&self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.recv(buf)
    }
}

/// Offset of `t_ns` in both payloads (after `seq: u64`).
const T_OFFSET: usize = 8;

fn socket_run<S: Datagram>(
    transport: &str,
    tx: S,
    rx: S,
    bytes: usize,
    sched: &Sched,
    period: Duration,
    count: usize,
) -> anyhow::Result<(SchedLabel, Raw)> {
    let done = Arc::new(AtomicBool::new(false));
    let first = Arc::new(AtomicU64::new(0));
    let (d2, p2) = (done.clone(), first.clone());
    let rx_sched = receiver_sched(sched);
    let receiver = thread::spawn(move || -> anyhow::Result<Samples> {
        crate::rtenv::apply(&rx_sched);
        let mut buf = vec![0u8; bytes.max(16)];
        let mut lat = Samples::with_capacity(count);
        let mut pacer = Pacer::new(period, p2);
        let mut drain_until = None;
        loop {
            match rx.recv_dgram(&mut buf) {
                Ok(n) if n >= T_OFFSET + 8 => {
                    let now = monotonic_now();
                    let mut t = [0u8; 8];
                    t.copy_from_slice(buf.get(T_OFFSET..T_OFFSET + 8).unwrap_or(&[0; 8]));
                    let mut q = [0u8; 8];
                    q.copy_from_slice(buf.get(0..8).unwrap_or(&[0; 8]));
                    let seq = u64::from_ne_bytes(q);
                    if seq >= WARMUP {
                        lat.push(now.saturating_sub(u64::from_ne_bytes(t)));
                    }
                    pacer.saw(seq);
                    continue;
                }
                Ok(_) => continue,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {}
                Err(e) => return Err(e.into()),
            }
            if d2.load(Ordering::Acquire) {
                let until = *drain_until.get_or_insert_with(|| monotonic_now() + DRAIN.as_nanos() as u64);
                if monotonic_now() >= until || lat.len() >= count {
                    break;
                }
            }
            pacer.idle();
        }
        Ok(lat)
    });
    let sched2 = sched.clone();
    let publisher = thread::spawn(move || -> anyhow::Result<(SchedLabel, Samples)> {
        let _done = SetOnDrop(done);
        let mut buf = vec![0u8; bytes.max(16)];
        publish(&sched2, period, count, &first, |seq, t| {
            if let Some(b) = buf.get_mut(0..8) {
                b.copy_from_slice(&seq.to_ne_bytes());
            }
            if let Some(b) = buf.get_mut(T_OFFSET..T_OFFSET + 8) {
                b.copy_from_slice(&t.to_ne_bytes());
            }
            tx.send_dgram(&buf)?;
            Ok(())
        })
    });
    let published = publisher
        .join()
        .map_err(|_| anyhow!("the publisher thread panicked"));
    let lat = receiver
        .join()
        .map_err(|_| anyhow!("the receiver thread panicked"))??;
    let (label, cost) = published??;
    Ok((
        label,
        Raw {
            transport: transport.to_owned(),
            expected: count as u64,
            latency: lat.as_slice().to_vec(),
            send_cost: cost.as_slice().to_vec(),
        },
    ))
}

fn unix_pair() -> anyhow::Result<(UnixDatagram, UnixDatagram)> {
    let (a, b) = UnixDatagram::pair()?;
    b.set_nonblocking(true)?;
    Ok((a, b))
}

fn udp_pair() -> anyhow::Result<(UdpSocket, UdpSocket)> {
    let a = UdpSocket::bind("127.0.0.1:0")?;
    let b = UdpSocket::bind("127.0.0.1:0")?;
    a.connect(b.local_addr()?)?;
    b.connect(a.local_addr()?)?;
    b.set_nonblocking(true)?;
    Ok((a, b))
}

/// Measurement 2 for payload `T`: about `duration` in total, two alternations over all transports.
///
/// # Errors
/// A transport could not be set up.
pub fn measure<T: Stamped>(sched: &Sched, period: Duration, duration: Duration) -> anyhow::Result<IpcReport> {
    const ROUNDS: usize = 2;
    let transports = SUBSCRIBERS.len() + 2;
    let count = crate::wakeup::cycles_for(duration / (ROUNDS * transports) as u32, period);
    let bytes = core::mem::size_of::<T>();
    let mut acc: Vec<Option<Raw>> = vec![None; transports];
    let mut label = None;
    for _ in 0..ROUNDS {
        let mut rows = Vec::with_capacity(transports);
        for &n in &SUBSCRIBERS {
            rows.push(iceoryx2_run::<T>(sched, period, count, n)?);
        }
        let (a, b) = unix_pair()?;
        rows.push(socket_run(
            "Unix datagram socket",
            a,
            b,
            bytes,
            sched,
            period,
            count,
        )?);
        let (a, b) = udp_pair()?;
        rows.push(socket_run("UDP, 127.0.0.1", a, b, bytes, sched, period, count)?);
        for (slot, (l, raw)) in acc.iter_mut().zip(rows) {
            label.get_or_insert(l);
            match slot {
                Some(a) => {
                    a.expected += raw.expected;
                    a.latency.extend_from_slice(&raw.latency);
                    a.send_cost.extend_from_slice(&raw.send_cost);
                }
                None => *slot = Some(raw),
            }
        }
    }
    let rows = acc
        .into_iter()
        .flatten()
        .map(|r| IpcRow {
            lost: r.expected.saturating_sub(r.latency.len() as u64),
            latency: Summary::from_samples(&r.latency),
            send_cost: Summary::from_samples(&r.send_cost),
            transport: r.transport,
        })
        .collect();
    Ok(IpcReport {
        payload: T::NAME.to_owned(),
        payload_bytes: bytes,
        period_ns: u64::try_from(period.as_nanos())?,
        publisher_sched: label.unwrap_or_else(|| crate::rtenv::label_of(sched)),
        rows,
    })
}

/// One run's raw samples.
#[derive(Clone, Debug)]
struct Raw {
    transport: String,
    expected: u64,
    latency: Vec<u64>,
    send_cost: Vec<u64>,
}
