//! Command request → reply: the daemon's command service through the existing client API
//! (`rtd_ipc::Client::command`), beside bare iceoryx2 request-response.
//!
//! One request per period, from a thread at the receivers' scheduling (`SCHED_FIFO` two below the RT
//! priority). Daemon side: `clear-faults` on joint 0 (harmless; accepted or refused, either is a
//! reply), through `Client::command`, which polls for the reply every 100 µs, while the daemon's
//! `SCHED_OTHER` IPC thread polls for requests every 200 µs and the RT cycle answers. Bare side: a
//! server thread at the RT priority that sleeps until half a period before each request is due and
//! then polls, and a client that spins on the reply: what iceoryx2 itself costs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use iceoryx2::prelude::*;
use rtd::rt::{monotonic_now, sleep_until};
use rtd_ipc::{Client, IpcConfig};
use rtd_ipc_types::{CommandReply, CommandRequest, JointCommand};

use super::SideResult;
use crate::hist::Samples;
use crate::rtenv::Sched;

type Svc = ipc::Service;

/// Requests sent first and not counted.
const WARMUP: u64 = 10;
/// The longest a reply may take before the request counts as lost.
const REPLY_TIMEOUT: Duration = Duration::from_secs(1);

/// A client's scheduling (the command client here, the planner of [`super::setpoint`]): `SCHED_FIFO` two
/// below the RT thread.
pub(super) fn client_sched(rt: &Sched) -> Sched {
    Sched {
        fifo_priority: rt.fifo_priority.map(|p| p.saturating_sub(2).max(1)),
        cpu: None,
        lock_memory: false,
    }
}

fn request() -> CommandRequest {
    CommandRequest::new(0, JointCommand::clear_faults())
}

/// Sends one request per period for `duration` with `round_trip` and records each round trip.
fn paced(
    period: Duration,
    duration: Duration,
    first: &AtomicU64,
    mut round_trip: impl FnMut() -> anyhow::Result<bool>,
) -> anyhow::Result<SideResult> {
    let period_ns = u64::try_from(period.as_nanos())?;
    let n = duration.as_nanos() / period.as_nanos().max(1);
    let mut lat = Samples::with_capacity(usize::try_from(n)? + 1);
    let mut lost = 0;
    let mut next = monotonic_now() + 20 * period_ns;
    first.store(next, Ordering::Release);
    for k in 0..WARMUP + u64::try_from(n)? {
        sleep_until(next).map_err(|e| anyhow!("clock_nanosleep: {e}"))?;
        next += period_ns;
        let t0 = monotonic_now();
        let replied = round_trip()?;
        let dt = monotonic_now().saturating_sub(t0);
        if k >= WARMUP {
            if replied {
                lat.push(dt);
            } else {
                lost += 1;
            }
        }
        // A slow reply skips the periods it overran, like the daemon's loop.
        while next < monotonic_now() {
            next += period_ns;
        }
    }
    Ok(SideResult {
        lat,
        lost,
        sched: None,
    })
}

/// The daemon side's name in the report.
pub const DAEMON: &str = "daemon (Client::command)";
/// The bare side's name in the report.
pub const BARE: &str = "bare iceoryx2";

/// The daemon side, through `Client::command`.
///
/// # Errors
/// The client could not connect, or a command failed otherwise than by timing out.
pub fn daemon(
    config: &IpcConfig,
    rt: &Sched,
    period: Duration,
    duration: Duration,
) -> anyhow::Result<SideResult> {
    let (config, sched) = (config.clone(), client_sched(rt));
    thread::spawn(move || {
        let label = crate::rtenv::apply(&sched);
        let client = Client::connect(&config).map_err(|e| anyhow!("{e}"))?;
        let first = AtomicU64::new(0);
        let mut r = paced(period, duration, &first, || {
            match client.command(&request(), REPLY_TIMEOUT) {
                Ok(_) => Ok(true),
                Err(rtd_ipc::ClientError::Timeout { .. }) => Ok(false),
                Err(e) => Err(anyhow!("command: {e}")),
            }
        })?;
        r.sched = Some(label);
        Ok(r)
    })
    .join()
    .map_err(|_| anyhow!("the client thread panicked"))
    .and_then(|r| r)
}

fn iox<T: core::fmt::Debug>(what: &'static str) -> impl FnOnce(T) -> anyhow::Error {
    move |e| anyhow!("iceoryx2 {what}: {e:?}")
}

fn rr_service(
    node: &Node<Svc>,
) -> anyhow::Result<
    iceoryx2::service::port_factory::request_response::PortFactory<Svc, CommandRequest, (), CommandReply, ()>,
> {
    let name = ServiceName::new(&format!("rtd-bench/e2e/{}/command", std::process::id()))
        .map_err(iox("service name"))?;
    node.service_builder(&name)
        .request_response::<CommandRequest, CommandReply>()
        .open_or_create()
        .map_err(iox("service"))
}

fn node() -> anyhow::Result<Node<Svc>> {
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new("rtd_bench_cmd_".as_bytes()).map_err(iox("prefix"))?;
    NodeBuilder::new()
        .config(&c)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(iox("node"))
}

/// The bare side: iceoryx2 request-response between a paced server at the RT priority and a spinning
/// client.
///
/// # Errors
/// The server or client could not be set up, or a request failed.
pub fn bare(rt: &Sched, period: Duration, duration: Duration) -> anyhow::Result<SideResult> {
    let first = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<anyhow::Result<()>>(1);
    let (f2, d2, rt2) = (first.clone(), done.clone(), rt.clone());
    let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
    let server = thread::spawn(move || -> anyhow::Result<()> {
        crate::rtenv::apply(&rt2);
        let setup = (|| {
            let node = node()?;
            let svc = rr_service(&node)?;
            let server = svc.server_builder().create().map_err(iox("server"))?;
            Ok::<_, anyhow::Error>((node, svc, server))
        })();
        let (_node, _svc, server) = match setup {
            Ok(s) => {
                let _ = ready_tx.send(Ok(()));
                s
            }
            Err(e) => {
                let _ = ready_tx.send(Err(anyhow!("{e:#}")));
                return Err(e);
            }
        };
        let mut served = 0u64;
        while !d2.load(Ordering::Acquire) {
            if let Some(active) = server.receive().map_err(iox("receive"))? {
                let reply = CommandReply::accepted(active.payload().joint);
                active
                    .loan_uninit()
                    .map_err(iox("loan"))?
                    .write_payload(reply)
                    .send()
                    .map_err(iox("send"))?;
                served += 1;
                continue;
            }
            // Sleep until half a period before the next request is due (its due time is known).
            let f = f2.load(Ordering::Acquire);
            let wake = (f + served * period_ns).saturating_sub(period_ns / 2);
            if f != 0 && monotonic_now() < wake {
                let _ = sleep_until(wake.min(monotonic_now() + period_ns));
            } else {
                core::hint::spin_loop();
            }
        }
        Ok(())
    });
    let ready = ready_rx
        .recv()
        .map_err(|_| anyhow!("the server thread ended"))
        .and_then(|r| r);
    let sched = client_sched(rt);
    let client = thread::spawn(move || -> anyhow::Result<SideResult> {
        ready?;
        let label = crate::rtenv::apply(&sched);
        let node = node()?;
        let svc = rr_service(&node)?;
        let client = svc.client_builder().create().map_err(iox("client"))?;
        let mut r = paced(period, duration, &first, || {
            let pending = client.send_copy(request()).map_err(iox("send"))?;
            let until = monotonic_now() + REPLY_TIMEOUT.as_nanos() as u64;
            loop {
                if pending.receive().map_err(iox("receive"))?.is_some() {
                    return Ok(true);
                }
                if monotonic_now() > until {
                    return Ok(false);
                }
                core::hint::spin_loop();
            }
        })?;
        r.sched = Some(label);
        Ok(r)
    });
    let r = client
        .join()
        .map_err(|_| anyhow!("the client thread panicked"))
        .and_then(|r| r);
    done.store(true, Ordering::Release);
    let s = server
        .join()
        .map_err(|_| anyhow!("the server thread panicked"))
        .and_then(|r| r);
    r.and_then(|r| s.map(|()| r))
}
