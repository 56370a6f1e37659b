//! Measurement 3: control-loop reaction inside rtd, from the moment the boards' frames are available to
//! the moment the command frame is written.
//!
//! A board thread owns the far end of the bus and answers each SYNC (only the newest if its thread was
//! delayed past several; skips are reported in [`BoardSkips`]) with one resolver sample and one
//! motor status per joint (valid frames from `rtd-can`'s codecs, rolling counters advanced per SYNC), and
//! stamps `CLOCK_MONOTONIC` right before it writes the last answer: from then on, the frames are available
//! as fast as the transport delivers them (the last frame's transfer is inside the figure). The engine
//! runs rtd's periodic loop ([`rtd::rt::Periodic`]) and the daemon's cycle ([`rtd::run::wait::cycle`]) on
//! the near end on a thread set up by rtd's RT code; its bus is wrapped so the time right after the last
//! motor command is written is kept. Reaction = command written − frames available, per cycle. The
//! transport's delivery time and the loop's way of waiting (one `ppoll` on the buses' descriptors) are
//! inside it, on purpose.
//!
//! Buses: rtd-can's in-process [`loopback`] pair (its `wait_rx` polls with short sleeps) and
//! [`UdpBus`] (CAN over UDP in cannelloni's format) on 127.0.0.1, the board side sending one datagram
//! per SYNC (`Batching::UntilFlush`), the engine side as the daemon configures it by default. It does not measure a real CAN
//! controller's transmit time.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use rtd::engine::Engine;
use rtd::rt::{Periodic, monotonic_now};
use rtd_can::CanFrame;
use rtd_can::bus::loopback;
use rtd_can::bus::udp::{Batching, UdpBus, UdpConfig, UdpOptions};
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_can::protocol::{
    self, Message, MessageKind, MotorFaults, MotorState, MotorStatus, NodeId, ResolverFaults, ResolverSample,
};
use rtd_ipc_types::JointState;
use rtd_time::Nanos;
use serde::Serialize;

use crate::hist::{Samples, Summary};
use crate::rtenv::{Sched, SchedLabel, run_on};

/// Joint counts measured.
pub const JOINTS: [usize; 3] = [1, 6, 32];

/// One (bus, joints) figure.
#[derive(Clone, Debug, Serialize)]
pub struct ReactionRow {
    /// `loopback` or `udp`.
    pub bus: String,
    /// Joints.
    pub joints: usize,
    /// Frames available → last command written, ns.
    pub reaction: Summary,
    /// Cycles in which not every command could be matched to a board answer (skipped).
    pub unmatched: u64,
    /// What the simulated boards skipped (their thread delayed), not counted against rtd.
    pub board: BoardSkips,
    /// What the engine thread got.
    pub sched: SchedLabel,
}

/// Measurement 3's result.
#[derive(Clone, Debug, Serialize)]
pub struct ReactionReport {
    /// Period, ns.
    pub period_ns: u64,
    /// Rows, bus-major: loopback, UDP per-frame, UDP until-flush; [`JOINTS`] within each.
    pub rows: Vec<ReactionRow>,
}

/// Keeps the time right after the last motor command was written.
struct Stamp<B> {
    inner: B,
    last_command_ns: u64,
}

impl<B: CanBus> CanBus for Stamp<B> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let r = self.inner.send(frame);
        if matches!(
            MessageKind::from_id(frame.id()),
            Some((MessageKind::MotorCommand, _))
        ) {
            self.last_command_ns = monotonic_now();
        }
        r
    }
    fn flush(&mut self) -> Result<(), BusError> {
        let r = self.inner.flush();
        self.last_command_ns = monotonic_now().max(self.last_command_ns);
        r
    }
    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        self.inner.try_recv()
    }
    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        self.inner.wait_rx(timeout)
    }
    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        self.inner.poll_fd()
    }

    fn name(&self) -> &str {
        self.inner.name()
    }
}

/// What the board side had to skip (a delayed board thread, not rtd).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct BoardSkips {
    /// SYNCs that were already followed by a newer one when the board read them (answered only the
    /// newest, as a board that samples on SYNC would).
    pub stale_syncs: u64,
    /// Answers the transport refused (`TxFull`) and that were dropped.
    pub tx_full: u64,
}

/// The board side: answers the newest SYNC for `n` joints and publishes when the answers were written.
fn boards<B: CanBus>(
    mut bus: B,
    n: usize,
    available: &AtomicU64,
    stop: &AtomicBool,
) -> anyhow::Result<BoardSkips> {
    let nodes: Vec<(NodeId, NodeId)> = (0..n)
        .map(|k| {
            let k = u8::try_from(k)?;
            let r = NodeId::new(2 * k + 1).ok_or_else(|| anyhow!("node id"))?;
            let m = NodeId::new(2 * k + 2).ok_or_else(|| anyhow!("node id"))?;
            Ok((r, m))
        })
        .collect::<anyhow::Result<_>>()?;
    let mut counter = 0u8;
    let mut skips = BoardSkips::default();
    while !stop.load(Ordering::Acquire) {
        match answer_syncs(&mut bus, &nodes, &mut counter, available, &mut skips) {
            Ok(()) => {}
            // The engine's end closes when the run is over (after `stop` was set): not an error.
            Err(_) if stop.load(Ordering::Acquire) => break,
            Err(e) => return Err(e),
        }
    }
    Ok(skips)
}

/// Waits up to 5 ms for frames and answers the newest SYNC among them (a board thread that was
/// delayed past several SYNCs answers only the last one: answering each would only queue stale
/// samples and can overflow the transport).
fn answer_syncs<B: CanBus>(
    bus: &mut B,
    nodes: &[(NodeId, NodeId)],
    counter: &mut u8,
    available: &AtomicU64,
    skips: &mut BoardSkips,
) -> anyhow::Result<()> {
    if !bus
        .wait_rx(Duration::from_millis(5))
        .map_err(|e| anyhow!("board bus: {e}"))?
    {
        return Ok(());
    }
    let mut syncs = 0u64;
    while let Some(ev) = bus.try_recv().map_err(|e| anyhow!("board bus: {e}"))? {
        if let BusEvent::Frame(f) = ev
            && matches!(protocol::decode(&f), Ok(Message::Sync(_)))
        {
            syncs += 1;
        }
    }
    if syncs == 0 {
        return Ok(());
    }
    skips.stale_syncs += syncs - 1;
    let send = |bus: &mut B, frame: &CanFrame, skips: &mut BoardSkips| -> anyhow::Result<()> {
        match bus.send(frame) {
            Ok(()) => Ok(()),
            Err(BusError::TxFull) => {
                skips.tx_full += 1;
                Ok(())
            }
            Err(e) => Err(anyhow!("board send: {e}")),
        }
    };
    for (k, &(r, m)) in nodes.iter().enumerate() {
        let rs = ResolverSample {
            angle_raw: 0,
            velocity_raw: 0,
            faults: ResolverFaults::empty(),
            counter: *counter,
        };
        let ms = MotorStatus {
            iq_a: 0.0,
            id_a: 0.0,
            state: MotorState::Disabled,
            faults: MotorFaults::empty(),
            counter: *counter,
        };
        let ms = ms.encode(m).map_err(|e| anyhow!("motor status: {e}"))?;
        send(bus, &rs.encode(r), skips)?;
        if k + 1 == nodes.len() {
            // Stamped before the last answer is written (a stamp after it could be published after
            // the engine has already reacted): its transfer is part of the reaction.
            available.store(monotonic_now(), Ordering::Release);
        }
        send(bus, &ms, skips)?;
    }
    match bus.flush() {
        Ok(()) => {}
        Err(BusError::TxFull) => skips.tx_full += 1,
        Err(e) => return Err(anyhow!("board flush: {e}")),
    }
    *counter = counter.wrapping_add(1);
    Ok(())
}

/// Runs `cycles` cycles of an engine with `n` joints on `near`, the boards on `far`.
fn run_bus<B: CanBus + 'static>(
    name: &str,
    near: B,
    far: impl CanBus + 'static,
    n: usize,
    sched: &Sched,
    period: Duration,
    cycles: usize,
) -> anyhow::Result<ReactionRow> {
    let (settings, _) = crate::cost::build(n, period)?;
    let available = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let (a2, s2) = (available.clone(), stop.clone());
    // Real boards answer in hardware: the simulated ones get SCHED_FIFO one below the engine, so the
    // machine's other load does not delay the answers past the receive window.
    let board_sched = Sched {
        fifo_priority: sched.fifo_priority.map(|p| p.saturating_sub(1).max(1)),
        cpu: None,
        lock_memory: false,
    };
    let board = thread::spawn(move || {
        crate::rtenv::apply(&board_sched);
        boards(far, n, &a2, &s2)
    });
    let period_ns = u64::try_from(period.as_nanos())?;
    let (a3, s3) = (available.clone(), stop.clone());
    let result = run_on(sched, move || -> anyhow::Result<(Samples, u64)> {
        let mut engine = Engine::new(&settings.validate()?);
        let mut buses = [Stamp {
            inner: near,
            last_command_ns: 0,
        }];
        let mut states = vec![JointState::ZERO; n];
        let mut samples = Samples::with_capacity(cycles);
        let mut unmatched = 0;
        let mut timer = Periodic::new(monotonic_now(), period_ns);
        for c in 0..cycles + 10 {
            let w = timer.wait().map_err(|e| anyhow!("clock_nanosleep: {e}"))?;
            let before = a3.load(Ordering::Acquire);
            rtd::run::wait::cycle(&mut engine, Nanos(w.now_ns), &mut buses, &mut states);
            let avail = a3.load(Ordering::Acquire);
            let cmd = buses[0].last_command_ns;
            // The first cycles connect; afterwards a cycle whose answers were not all in time has no
            // fresh stamp and is not a reaction.
            if c >= 10 {
                if avail > before && cmd >= avail {
                    samples.push(cmd - avail);
                } else {
                    unmatched += 1;
                }
            }
            timer.finish(monotonic_now());
        }
        s3.store(true, Ordering::Release);
        Ok((samples, unmatched))
    });
    stop.store(true, Ordering::Release);
    let board = board.join().map_err(|_| anyhow!("the board thread panicked"));
    let (label, r) = result?;
    let (samples, unmatched) = r?;
    let board = board??;
    Ok(ReactionRow {
        bus: name.to_owned(),
        joints: n,
        reaction: Summary::from_samples(samples.as_slice()),
        unmatched,
        board,
        sched: label,
    })
}

fn udp_pair(engine_batching: Batching) -> anyhow::Result<(UdpBus, UdpBus)> {
    let a = std::net::UdpSocket::bind("127.0.0.1:0")?;
    let b = std::net::UdpSocket::bind("127.0.0.1:0")?;
    let (aa, ba) = (a.local_addr()?, b.local_addr()?);
    drop((a, b));
    let mut near_cfg = UdpConfig::new(aa, ba);
    near_cfg.options.batching = engine_batching;
    let near = UdpBus::open(&near_cfg).map_err(|e| anyhow!("udp bus: {e}"))?;
    // The board side batches its answers into one datagram per SYNC, as a cannelloni gateway does.
    let mut far_cfg = UdpConfig::new(ba, aa);
    far_cfg.options = UdpOptions {
        batching: Batching::UntilFlush,
        ..UdpOptions::default()
    };
    let far = UdpBus::open(&far_cfg).map_err(|e| anyhow!("udp bus: {e}"))?;
    Ok((near, far))
}

/// Measurement 3: loopback, UDP with the engine's frames sent one datagram each (`per-frame`) and
/// batched until the engine's flush (`until-flush`), × [`JOINTS`], about `duration` in total.
///
/// # Errors
/// A bus could not be opened or the engine refused its settings.
pub fn measure(sched: &Sched, period: Duration, duration: Duration) -> anyhow::Result<ReactionReport> {
    let cycles = crate::wakeup::cycles_for(duration / (3 * JOINTS.len()) as u32, period);
    let mut rows = Vec::new();
    for &n in &JOINTS {
        let (near, far) = loopback::pair(4 * n + 16);
        rows.push(run_bus(
            "loopback (in-process)",
            near,
            far,
            n,
            sched,
            period,
            cycles,
        )?);
    }
    for batching in [Batching::PerFrame, Batching::UntilFlush] {
        for &n in &JOINTS {
            let (near, far) = udp_pair(batching)?;
            let name = format!("CAN over UDP (127.0.0.1), engine {}", batching.name());
            rows.push(run_bus(&name, near, far, n, sched, period, cycles)?);
        }
    }
    Ok(ReactionReport {
        period_ns: u64::try_from(period.as_nanos())?,
        rows,
    })
}
