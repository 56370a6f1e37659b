//! Cycle end → subscriber: the daemon's state path, bare iceoryx2, and the eventfd wake-up route, all
//! received by the same code ([`receive`]).
//!
//! Every side's latency is `receive time − (t_ns + busy_ns)` of the `StateSample`, on
//! `CLOCK_MONOTONIC`: the daemon stamps its cycle's start in `t_ns` and the cycle's length in
//! `busy_ns`; the bare publisher stamps its send time in `t_ns` and leaves `busy_ns` at 0; the eventfd
//! route's 1 kHz thread stamps the time it signals (its cycle end). One receiver thread
//! (`SCHED_OTHER`, unpinned, see [`receiver_sched`]) polls the N subscribers in turn and sleeps
//! until a tenth of a period before the next sample's cycle starts (see [`idle`]). The latency includes copying the
//! 5.6 KiB sample out of the shared memory (both the client API's `try_recv` and the bare side do).
//!
//! - daemon: `rtd --sim`'s `rtd/state` through `rtd_ipc::Client::subscribe_state` (today: the RT
//!   thread pushes into a ring, a `SCHED_OTHER` IPC thread polls it every 200 µs and publishes);
//! - bare: a publisher thread at the RT priority, 1 kHz absolute sleeps, rtd's state QoS;
//! - eventfd: the 1 kHz thread at the RT priority writes an eventfd; a `SCHED_FIFO` thread one below,
//!   blocked in `read(2)`, wakes and publishes (the route the lead did not take, measured).

use std::any::Any;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Barrier};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use iceoryx2::prelude::*;
use nix::sys::eventfd::{EfdFlags, EventFd};
use rtd::rt::{monotonic_now, sleep_until};
use rtd_ipc::{Client, IpcConfig, Subscription};
use rtd_ipc_types::StateSample;

use super::SideResult;
use crate::hist::Samples;
use crate::ipc::service_builder;
use crate::rtenv::{Sched, SchedLabel};

type Svc = ipc::Service;

/// Samples each subscriber receives first and does not count (the history sample, connection set-up).
const WARMUP: u64 = 20;
// Nor does a sample whose cycle ended before the receiver had opened all its subscribers: the daemon publishes
// all along, so while the receiver opens its N subscribers one after the other (16 took 30–60 ms here) the first
// ones queue what the daemon publishes meanwhile, and that backlog, read once the last one is open, is not
// publish → receive latency. Counting it gave the daemon's 16-subscriber row its 19–44 ms p99 (issue 12); the
// bare and eventfd publishers start only after the barrier, so they never had a backlog.

/// How long the receiver keeps polling after the publishing side stopped.
const DRAIN: Duration = Duration::from_millis(50);

/// One subscriber, whatever it subscribes through.
pub trait StateSource {
    /// The next sample, if one is there (never blocks).
    ///
    /// # Errors
    /// The transport failed.
    fn try_recv(&mut self) -> anyhow::Result<Option<StateSample>>;
}

impl StateSource for Subscription<StateSample> {
    fn try_recv(&mut self) -> anyhow::Result<Option<StateSample>> {
        Subscription::try_recv(self).map_err(|e| anyhow!("{e}"))
    }
}

impl StateSource for BareSubscriber {
    fn try_recv(&mut self) -> anyhow::Result<Option<StateSample>> {
        Ok(self
            .receive()
            .map_err(|e| anyhow!("iceoryx2 receive: {e:?}"))?
            .map(|s| *s.payload()))
    }
}

/// The receiver's scheduling: `SCHED_OTHER`, unpinned, like a logger or planner that polls. A
/// `SCHED_FIFO` receiver that spins keeps the daemon's `SCHED_OTHER` IPC thread off its CPU until it
/// stops spinning (measured: every daemon sample arrived 0.55 ms late, exactly when the spin window
/// ended), so it would measure itself; `SCHED_OTHER` spinning with `sched_yield` hands the CPU to
/// whatever wakes.
fn receiver_sched(_rt: &Sched) -> Sched {
    Sched {
        fifo_priority: None,
        cpu: None,
        lock_memory: false,
    }
}

/// The receiving side, the same for every route: opens its subscribers with `open` on its own thread
/// (iceoryx2 ports stay on the thread that made them), reports `ready`, then polls until `done` is set
/// and [`DRAIN`] has passed. Returns the latencies and the samples lost (sequence gaps).
fn receive<S: StateSource, F>(
    sched: Sched,
    period: Duration,
    expected: usize,
    open: F,
    ready: Arc<Barrier>,
    done: Arc<AtomicBool>,
) -> thread::JoinHandle<anyhow::Result<(Samples, u64)>>
where
    F: FnOnce() -> anyhow::Result<(Box<dyn Any>, Vec<S>)> + Send + 'static,
{
    thread::spawn(move || {
        crate::rtenv::apply(&sched);
        let opening = monotonic_now();
        let opened = open();
        let opened_at = monotonic_now();
        ready.wait();
        let (_keep, mut subs) = opened?;
        let period_ns = u64::try_from(period.as_nanos())?;
        let mut lat = Samples::with_capacity(expected * subs.len() + 64);
        let mut last: Vec<Option<u64>> = vec![None; subs.len()];
        let mut seen = vec![0u64; subs.len()];
        let (mut lost, mut last_t, mut drain_until) = (0u64, None::<u64>, None::<u64>);
        let mut backlogged = 0u64;
        loop {
            let mut got = false;
            for ((s, l), n) in subs.iter_mut().zip(&mut last).zip(&mut seen) {
                while let Some(sample) = s.try_recv()? {
                    let now = monotonic_now();
                    *n += 1;
                    let backlog = sample.t_ns.saturating_add(sample.busy_ns) < opened_at;
                    backlogged += u64::from(backlog && *n > WARMUP);
                    if *n > WARMUP && !backlog {
                        lat.push(now.saturating_sub(sample.t_ns.saturating_add(sample.busy_ns)));
                        if let Some(prev) = *l {
                            lost += sample.seq.saturating_sub(prev + 1);
                        }
                    }
                    *l = Some(sample.seq);
                    last_t = Some(last_t.map_or(sample.t_ns, |t: u64| t.max(sample.t_ns)));
                    got = true;
                }
            }
            if done.load(Ordering::Acquire) {
                let until = *drain_until.get_or_insert_with(|| monotonic_now() + DRAIN.as_nanos() as u64);
                if monotonic_now() >= until {
                    break;
                }
            }
            if !got {
                idle(last_t, period_ns);
            }
        }
        if backlogged > 0 {
            eprintln!(
                "rtd-bench e2e: {} subscriber(s) opened in {:.1} ms; {backlogged} sample(s) published meanwhile \
                 and read after it not counted",
                subs.len(),
                opened_at.saturating_sub(opening) as f64 / 1e6
            );
        }
        Ok((lat, lost))
    })
}

/// The receiver's idle policy after a pass that found nothing, from the newest sample's cycle start
/// `last_t`: sleep until a tenth of a period before the next cycle; poll from there until half a
/// period after it; past that (the sample is late: a publisher that fell behind), poll every 50 µs.
/// (Spinning from half a period before, as `rtd-bench ipc` does, or until a late sample came, took
/// most of a CPU and starved the daemon's IPC thread, which then fell further behind: 8 ms medians.)
fn idle(last_t: Option<u64>, period_ns: u64) {
    let now = monotonic_now();
    let Some(t) = last_t else {
        std::thread::yield_now();
        return;
    };
    let due = t + period_ns;
    let wake = if now < due - period_ns / 10 {
        due - period_ns / 10
    } else if now < due + period_ns / 2 {
        std::thread::yield_now();
        return;
    } else {
        now + LATE_POLL_NS
    };
    // An error here only means polling continues at once.
    let _ = sleep_until(wake);
}

/// How often the receiver polls for a sample that is later than half a period.
const LATE_POLL_NS: u64 = 50_000;

/// The sides' names in the report.
pub const BARE: &str = "bare iceoryx2";
/// See [`BARE`].
pub const DAEMON: &str = "daemon";
/// See [`BARE`].
pub const EVENTFD: &str = "eventfd wake-up + publish";

fn finish(
    rx: thread::JoinHandle<anyhow::Result<(Samples, u64)>>,
    publisher: Option<SchedLabel>,
) -> anyhow::Result<SideResult> {
    rx.join()
        .map_err(|_| anyhow!("the receiver thread panicked"))
        .and_then(|r| r)
        .map(|(lat, lost)| SideResult {
            lat,
            lost,
            sched: publisher,
        })
}

/// The daemon side: `n` subscribers of the running daemon's `rtd/state` for `duration`.
///
/// # Errors
/// The subscribers could not be opened, or a receive failed.
pub fn daemon(
    config: &IpcConfig,
    rt: &Sched,
    period: Duration,
    duration: Duration,
    n: usize,
) -> anyhow::Result<SideResult> {
    let (ready, done) = (Arc::new(Barrier::new(2)), Arc::new(AtomicBool::new(false)));
    let config = config.clone();
    let expected = samples_in(duration, period);
    let rx = receive(
        receiver_sched(rt),
        period,
        expected,
        move || {
            let client = Client::connect(&config).map_err(|e| anyhow!("{e}"))?;
            let subs = (0..n)
                .map(|_| client.subscribe_state().map_err(|e| anyhow!("subscriber: {e}")))
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok((Box::new(client) as Box<dyn Any>, subs))
        },
        ready.clone(),
        done.clone(),
    );
    ready.wait();
    thread::sleep(duration);
    done.store(true, Ordering::Release);
    finish(rx, None)
}

fn samples_in(duration: Duration, period: Duration) -> usize {
    (duration.as_nanos() / period.as_nanos().max(1)) as usize + 1
}

fn iox<T: core::fmt::Debug>(what: &'static str) -> impl FnOnce(T) -> anyhow::Error {
    move |e| anyhow!("iceoryx2 {what}: {e:?}")
}

/// A bare iceoryx2 node with a private prefix (nothing of the daemon's).
fn bare_node(tag: &str) -> anyhow::Result<(Node<Svc>, ServiceName)> {
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new("rtd_bench_e2e_".as_bytes()).map_err(iox("prefix"))?;
    let node = NodeBuilder::new()
        .config(&c)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(iox("node"))?;
    let name = ServiceName::new(&format!("rtd-bench/e2e/{}/{tag}", std::process::id()))
        .map_err(iox("service name"))?;
    Ok((node, name))
}

/// The bare subscribers of service `tag`, for [`receive`].
type BareSubscriber = iceoryx2::port::subscriber::Subscriber<Svc, StateSample, ()>;

fn bare_open(tag: String, n: usize) -> impl FnOnce() -> anyhow::Result<(Box<dyn Any>, Vec<BareSubscriber>)> {
    move || {
        let (node, name) = bare_node(&tag)?;
        let svc = service_builder::<StateSample>(&node, &name, n)
            .open_or_create()
            .map_err(iox("service"))?;
        let subs = (0..n)
            .map(|_| svc.subscriber_builder().create().map_err(iox("subscriber")))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok((Box::new((node, svc)) as Box<dyn Any>, subs))
    }
}

/// Runs `cycle(seq, t)` every `period` for `duration` on a thread set up with `sched` (absolute
/// sleeps, like the daemon's loop); returns what the kernel gave the thread.
fn periodic(
    sched: &Sched,
    period: Duration,
    duration: Duration,
    mut cycle: impl FnMut(u64, u64) -> anyhow::Result<()>,
) -> anyhow::Result<SchedLabel> {
    let label = crate::rtenv::apply(sched);
    let period_ns = u64::try_from(period.as_nanos())?;
    let end = monotonic_now() + u64::try_from(duration.as_nanos())?;
    let mut next = monotonic_now() + period_ns;
    let mut seq = 0;
    while next < end {
        sleep_until(next).map_err(|e| anyhow!("clock_nanosleep: {e}"))?;
        next += period_ns;
        cycle(seq, monotonic_now())?;
        seq += 1;
    }
    Ok(label)
}

/// The bare side: a publisher at the RT priority, `n` subscribers.
///
/// # Errors
/// iceoryx2 failed to set up, publish or receive.
pub fn bare(rt: &Sched, period: Duration, duration: Duration, n: usize) -> anyhow::Result<SideResult> {
    let tag = format!("bare{n}");
    let (ready, done) = (Arc::new(Barrier::new(2)), Arc::new(AtomicBool::new(false)));
    let rx = receive(
        receiver_sched(rt),
        period,
        samples_in(duration, period),
        bare_open(tag.clone(), n),
        ready.clone(),
        done.clone(),
    );
    let rt = rt.clone();
    let publisher = thread::spawn(move || -> anyhow::Result<SchedLabel> {
        let _done = super::SetOnDrop(done);
        let setup = (|| {
            let (node, name) = bare_node(&tag)?;
            let svc = service_builder::<StateSample>(&node, &name, n)
                .open_or_create()
                .map_err(iox("service"))?;
            let publisher = svc.publisher_builder().create().map_err(iox("publisher"))?;
            Ok::<_, anyhow::Error>((node, svc, publisher))
        })();
        ready.wait();
        let (_node, _svc, publisher) = setup?;
        let mut s = StateSample::ZERO;
        periodic(&rt, period, duration, |seq, t| {
            s.seq = seq;
            s.t_ns = t;
            publisher
                .loan_uninit()
                .map_err(iox("loan"))?
                .write_payload(s)
                .send()
                .map_err(iox("send"))?;
            Ok(())
        })
    });
    let label = publisher
        .join()
        .map_err(|_| anyhow!("the publisher thread panicked"))
        .and_then(|r| r);
    match label {
        Ok(l) => finish(rx, Some(l)),
        Err(e) => {
            let _ = rx.join();
            Err(e)
        }
    }
}

/// The eventfd route: the 1 kHz thread at the RT priority signals an eventfd; a `SCHED_FIFO` thread
/// one below, blocked in `read(2)`, wakes and publishes what the 1 kHz thread stamped.
///
/// # Errors
/// The eventfd or iceoryx2 failed, or a thread did.
pub fn eventfd(rt: &Sched, period: Duration, duration: Duration, n: usize) -> anyhow::Result<SideResult> {
    let efd = Arc::new(EventFd::from_flags(EfdFlags::EFD_CLOEXEC).map_err(|e| anyhow!("eventfd: {e}"))?);
    let tag = format!("eventfd{n}");
    let (ready, done) = (Arc::new(Barrier::new(3)), Arc::new(AtomicBool::new(false)));
    let rx = receive(
        receiver_sched(rt),
        period,
        samples_in(duration, period),
        bare_open(tag.clone(), n),
        ready.clone(),
        done.clone(),
    );
    let slot = Arc::new((AtomicU64::new(0), AtomicU64::new(0)));
    let stop = Arc::new(AtomicBool::new(false));
    let ipc_sched = Sched {
        fifo_priority: rt.fifo_priority.map(|p| p.saturating_sub(1).max(1)),
        cpu: None,
        lock_memory: false,
    };
    let (e2, s2, st2, r2) = (efd.clone(), slot.clone(), stop.clone(), ready.clone());
    let waker = thread::spawn(move || -> anyhow::Result<()> {
        let _done = super::SetOnDrop(done);
        let setup = (|| {
            let (node, sname) = bare_node(&tag)?;
            let svc = service_builder::<StateSample>(&node, &sname, n)
                .open_or_create()
                .map_err(iox("service"))?;
            let publisher = svc.publisher_builder().create().map_err(iox("publisher"))?;
            Ok::<_, anyhow::Error>((node, svc, publisher))
        })();
        crate::rtenv::apply(&ipc_sched);
        r2.wait();
        let (_node, _svc, publisher) = setup?;
        let mut s = StateSample::ZERO;
        loop {
            e2.read().map_err(|e| anyhow!("eventfd read: {e}"))?;
            if st2.load(Ordering::Acquire) {
                return Ok(());
            }
            s.seq = s2.0.load(Ordering::Acquire);
            s.t_ns = s2.1.load(Ordering::Acquire);
            publisher
                .loan_uninit()
                .map_err(iox("loan"))?
                .write_payload(s)
                .send()
                .map_err(iox("send"))?;
        }
    });
    ready.wait();
    let rt = rt.clone();
    let e3 = efd.clone();
    let cycle = thread::spawn(move || {
        periodic(&rt, period, duration, |seq, t| {
            slot.1.store(t, Ordering::Release);
            slot.0.store(seq, Ordering::Release);
            e3.write(1).map_err(|e| anyhow!("eventfd write: {e}"))?;
            Ok(())
        })
    });
    let label = cycle
        .join()
        .map_err(|_| anyhow!("the 1 kHz thread panicked"))
        .and_then(|r| r);
    stop.store(true, Ordering::Release);
    let _ = efd.write(1);
    let woke = waker
        .join()
        .map_err(|_| anyhow!("the woken thread panicked"))
        .and_then(|r| r);
    match label.and_then(|l| woke.map(|()| l)) {
        Ok(l) => finish(rx, Some(l)),
        Err(e) => {
            let _ = rx.join();
            Err(e)
        }
    }
}
