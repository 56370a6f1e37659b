//! Planner setpoint → the cycle that applies it: the daemon's setpoint service beside a bare iceoryx2 loop,
//! with the same planner code on both sides.
//!
//! The planner closes a loop around the controller, as a visual-servoing or teleoperation planner does: it
//! waits for each cycle's state and answers it at once with a setpoint tagged with that state's `seq`.
//! Latency = start (`t_ns`) of the first cycle that applied the setpoint − the planner's send time, on
//! `CLOCK_MONOTONIC`; a setpoint answering cycle k is due in cycle k + 1, so the figure is what is left of
//! the period after the state reached the planner, plus anything the path adds. "lost" counts setpoints no
//! cycle applied, and those whose applying cycle cannot be told exactly (the state log missed the cycle
//! before it).
//!
//! - daemon: `rtd --sim`'s joint 0, cleared, enabled and homed, its stream claimed through
//!   `rtd_ipc::Client`; each setpoint holds the joint where it is plus a step of [`STEP_RAD`] (so every
//!   position is its own bit pattern, velocity 0: the joint does not move measurably). Which cycle applied
//!   it is read from the states ([`super::applied`]), and the daemon's own counters say how many it applied
//!   late (more than one cycle after the state they answer).
//! - bare: a thread at the RT priority with 1 kHz absolute sleeps takes the newest sample of a bare setpoint
//!   service (the daemon's setpoint QoS) at each cycle's start, noting that start, and publishes a state;
//!   the planner is the same as the daemon's.
//!
//! What it does not do: move the joint (the setpoint path is the same whatever the positions are), or
//! measure the bridge (that is `rtd-bench topside`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use iceoryx2::prelude::*;
use rtd::rt::{monotonic_now, sleep_until};
use rtd_ipc::Client;
use rtd_ipc_types::{JointSetpoint, SetpointSample, StateSample};

use super::applied;
use super::command::client_sched;
use super::{Daemon, SideResult};
use crate::hist::Samples;
use crate::ipc::service_builder;
use crate::rtenv::Sched;

type Svc = ipc::Service;

/// The sides' names in the report.
pub const DAEMON: &str = "daemon (setpoint service)";
/// See [`DAEMON`].
pub const BARE: &str = "bare iceoryx2";

/// The joint streamed to.
const JOINT: u16 = 0;
/// Each setpoint's step from the last, rad (5 mrad over 5000 setpoints).
pub const STEP_RAD: f64 = 1e-6;
/// States answered first and not counted (stream start, connection set-up).
const WARMUP: usize = 20;
/// How often the planner polls for the next state.
const POLL: Duration = Duration::from_micros(20);
/// How long a command of the daemon side may take.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// What the planner sent: each setpoint's position bits and send time.
type Sent = Vec<(u64, u64)>;

/// The planner: answers every state that `next_state` gives (its `seq` and the position to hold) with a
/// setpoint published by `publish`, until `duration` has passed. Sleeps [`POLL`] between polls.
fn plan(
    duration: Duration,
    mut next_state: impl FnMut() -> anyhow::Result<Option<(u64, f64)>>,
    mut publish: impl FnMut(u64, f64) -> anyhow::Result<()>,
) -> anyhow::Result<Sent> {
    let end = monotonic_now() + u64::try_from(duration.as_nanos())?;
    let mut sent = Sent::with_capacity(usize::try_from(duration.as_millis())? + 64);
    let mut hold = None;
    while monotonic_now() < end {
        let Some((seq, at)) = next_state()? else {
            thread::sleep(POLL);
            continue;
        };
        let p0 = *hold.get_or_insert(at);
        #[allow(clippy::cast_precision_loss)] // at most a few 10⁴ setpoints
        let p = p0 + STEP_RAD * (sent.len() + 1) as f64;
        let t = monotonic_now();
        publish(seq, p)?;
        sent.push((p.to_bits(), t));
    }
    Ok(sent)
}

/// Latencies of the setpoints past the warm-up, given which cycle start applied each position.
fn judged(sent: &Sent, applied_at: impl Fn(u64) -> Option<Option<u64>>) -> (Samples, u64) {
    let mut lat = Samples::with_capacity(sent.len());
    let mut lost = 0;
    for (bits, t_send) in sent.iter().skip(WARMUP) {
        match applied_at(*bits) {
            Some(Some(t)) => {
                lat.push(t.saturating_sub(*t_send));
            }
            _ => lost += 1,
        }
    }
    (lat, lost)
}

/// The daemon side: the planner streams to joint 0 of the running daemon for `duration`.
///
/// # Errors
/// The daemon refused the preparation or the stream claim, or a transport failed.
pub fn daemon(daemon: &Daemon, rt: &Sched, duration: Duration) -> anyhow::Result<SideResult> {
    daemon.prepare(JOINT, true)?;
    let (log_stop, log) = applied::start(&daemon.config, JOINT);
    let (config, sched) = (daemon.config.clone(), client_sched(rt));
    let planner = thread::spawn(move || -> anyhow::Result<(Sent, crate::rtenv::SchedLabel)> {
        let label = crate::rtenv::apply(&sched);
        let client = Client::connect(&config).map_err(|e| anyhow!("{e}"))?;
        let states = client.subscribe_state().map_err(|e| anyhow!("{e}"))?;
        client
            .claim_stream(JOINT, false, COMMAND_TIMEOUT)
            .map_err(|e| anyhow!("{e}"))?
            .outcome()
            .map_err(|why| anyhow!("the daemon refused the stream claim: {why:?}"))?;
        let mut publisher = client.setpoint_publisher().map_err(|e| anyhow!("{e}"))?;
        let id = client.id();
        let sent = plan(
            duration,
            || {
                let mut newest = None;
                while let Some(s) = states.try_recv().map_err(|e| anyhow!("{e}"))? {
                    newest = Some(s);
                }
                Ok(newest.and_then(|s| {
                    s.joint(usize::from(JOINT))
                        .map(|j| (s.seq, j.setpoint_position_rad))
                }))
            },
            |seq, p| {
                let mut sample = SetpointSample::new(id, seq);
                sample.set(usize::from(JOINT), JointSetpoint::new(p, 0.0));
                publisher.publish(&sample).map_err(|e| anyhow!("{e}"))
            },
        );
        // Let the last setpoint's cycle pass before the release overtakes it (commands go before setpoints).
        thread::sleep(Duration::from_millis(5));
        let _ = client.release_stream(JOINT, COMMAND_TIMEOUT);
        Ok((sent?, label))
    })
    .join()
    .map_err(|_| anyhow!("the planner thread panicked"));
    // The log keeps reading a little longer so that it sees the last setpoints applied.
    thread::sleep(Duration::from_millis(20));
    log_stop.store(true, Ordering::Release);
    let log = log
        .join()
        .map_err(|_| anyhow!("the applied-cycle log panicked"))
        .and_then(|r| r)?;
    let (sent, label) = planner.and_then(|r| r)?;
    let (lat, lost) = judged(&sent, |bits| {
        log.first.get(&bits).map(|&(t, exact)| exact.then_some(t))
    });
    let never = sent
        .iter()
        .skip(WARMUP)
        .filter(|(bits, _)| !log.first.contains_key(bits))
        .count();
    if lost > 0 {
        eprintln!(
            "rtd-bench e2e: {lost} setpoint(s) not judged: {never} never seen applied, {} applied in a cycle the \
             state log could not tell exactly ({} state(s) missed by the log); the daemon applied {}",
            lost - u64::try_from(never).unwrap_or(0),
            log.gaps,
            log.counters.applied
        );
    }
    if log.counters.late > 0 {
        eprintln!(
            "rtd-bench e2e: the daemon counted {} setpoint(s) applied late (more than one cycle after the state \
             they answer)",
            log.counters.late
        );
    }
    Ok(SideResult {
        lat,
        lost,
        sched: Some(label),
    })
}

type Factory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>;

/// A bare iceoryx2 node, its state service and its setpoint service (the daemon's setpoint QoS), under a
/// private prefix.
fn bare_services(tag: &str) -> anyhow::Result<(Node<Svc>, Factory<StateSample>, Factory<SetpointSample>)> {
    let iox = |what: &'static str| move |e: &dyn core::fmt::Debug| anyhow!("iceoryx2 {what}: {e:?}");
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new("rtd_bench_e2e_".as_bytes()).map_err(|e| iox("prefix")(&e))?;
    let node = NodeBuilder::new()
        .config(&c)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| iox("node")(&e))?;
    let name = |topic: &str| {
        ServiceName::new(&format!("rtd-bench/e2e/{}/{tag}/{topic}", std::process::id()))
            .map_err(|e| iox("service name")(&e))
    };
    let state = service_builder::<StateSample>(&node, &name("state")?, 1)
        .open_or_create()
        .map_err(|e| iox("state service")(&e))?;
    let setpoint = rtd_ipc::setpoint_builder(&node, &name("setpoint")?)
        .open_or_create()
        .map_err(|e| iox("setpoint service")(&e))?;
    Ok((node, state, setpoint))
}

/// The bare side: a 1 kHz loop at the RT priority and the planner, over bare iceoryx2, for `duration`.
///
/// # Errors
/// iceoryx2 failed to set up, publish or receive, or a thread did.
pub fn bare(rt: &Sched, period: Duration, duration: Duration) -> anyhow::Result<SideResult> {
    let tag = format!("setpoint{}", monotonic_now());
    let ready = Arc::new(Barrier::new(2));
    let done = Arc::new(AtomicBool::new(false));
    let (loop_tag, loop_ready, loop_done, loop_rt) = (tag.clone(), ready.clone(), done.clone(), rt.clone());
    // The loop: applied positions (bits → first cycle start that took them).
    let control = thread::spawn(move || -> anyhow::Result<std::collections::HashMap<u64, u64>> {
        let setup = (|| {
            let (node, state, setpoint) = bare_services(&loop_tag)?;
            let publisher = state
                .publisher_builder()
                .create()
                .map_err(|e| anyhow!("iceoryx2 publisher: {e:?}"))?;
            let subscriber = setpoint
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow!("iceoryx2 subscriber: {e:?}"))?;
            Ok::<_, anyhow::Error>((node, state, setpoint, publisher, subscriber))
        })();
        loop_ready.wait();
        let (_node, _state, _setpoint, publisher, subscriber) = setup?;
        crate::rtenv::apply(&loop_rt);
        let period_ns = u64::try_from(period.as_nanos())?;
        let mut applied =
            std::collections::HashMap::with_capacity(usize::try_from(duration.as_millis())? + 64);
        let (mut next, mut seq) = (monotonic_now() + period_ns, 0u64);
        let mut s = StateSample::ZERO;
        while !loop_done.load(Ordering::Acquire) {
            sleep_until(next).map_err(|e| anyhow!("clock_nanosleep: {e}"))?;
            next += period_ns;
            let t = monotonic_now();
            let mut newest = None;
            while let Some(sample) = subscriber
                .receive()
                .map_err(|e| anyhow!("iceoryx2 receive: {e:?}"))?
            {
                newest = Some(*sample.payload());
            }
            if let Some(sp) = newest.as_ref().and_then(|sp| sp.get(0)) {
                applied.entry(sp.position_rad.to_bits()).or_insert(t);
            }
            s.seq = seq;
            s.t_ns = t;
            publisher
                .loan_uninit()
                .map_err(|e| anyhow!("iceoryx2 loan: {e:?}"))?
                .write_payload(s)
                .send()
                .map_err(|e| anyhow!("iceoryx2 send: {e:?}"))?;
            seq += 1;
        }
        Ok(applied)
    });
    let sched = client_sched(rt);
    let planner = thread::spawn(move || -> anyhow::Result<(Sent, crate::rtenv::SchedLabel)> {
        let _done = super::SetOnDrop(done);
        let setup = (|| {
            let (node, state, setpoint) = bare_services(&tag)?;
            let subscriber = state
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow!("iceoryx2 subscriber: {e:?}"))?;
            let publisher = setpoint
                .publisher_builder()
                .create()
                .map_err(|e| anyhow!("iceoryx2 publisher: {e:?}"))?;
            Ok::<_, anyhow::Error>((node, state, setpoint, subscriber, publisher))
        })();
        ready.wait();
        let (_node, _state, _setpoint, subscriber, publisher) = setup?;
        let label = crate::rtenv::apply(&sched);
        let sent = plan(
            duration,
            || {
                let mut newest = None;
                while let Some(s) = subscriber
                    .receive()
                    .map_err(|e| anyhow!("iceoryx2 receive: {e:?}"))?
                {
                    newest = Some(s.payload().seq);
                }
                Ok(newest.map(|seq| (seq, 0.0)))
            },
            |seq, p| {
                let mut sample = SetpointSample::new(1, seq);
                sample.set(0, JointSetpoint::new(p, 0.0));
                publisher
                    .loan_uninit()
                    .map_err(|e| anyhow!("iceoryx2 loan: {e:?}"))?
                    .write_payload(sample)
                    .send()
                    .map_err(|e| anyhow!("iceoryx2 send: {e:?}"))?;
                Ok(())
            },
        )?;
        // Let the loop run the cycle that takes the last one.
        thread::sleep(Duration::from_millis(5));
        Ok((sent, label))
    });
    let planned = planner
        .join()
        .map_err(|_| anyhow!("the planner thread panicked"))
        .and_then(|r| r);
    let applied = control
        .join()
        .map_err(|_| anyhow!("the loop thread panicked"))
        .and_then(|r| r)?;
    let (sent, label) = planned?;
    let (lat, lost) = judged(&sent, |bits| Some(applied.get(&bits).copied()));
    Ok(SideResult {
        lat,
        lost,
        sched: Some(label),
    })
}
