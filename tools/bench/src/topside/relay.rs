//! The baseline a user would hand-roll instead of rtd-bridge: a plain UDP socket on the vehicle carrying
//! the same payload (the bridge's wire encoding, `rtd_bridge::wire`) both ways, plus one datagram of its
//! own (`claim`: claim the joint's stream, with take-over).
//!
//! One thread, built like the bridge's loop: poll the daemon's state subscription, encode each state
//! (`encode_state`, numbered by the relay as the bridge numbers its own) and send it to the topside; poll
//! the socket for setpoint datagrams (`decode_setpoint`) and publish each into the daemon's
//! setpoint service (a `claim` datagram claims the joint's stream first); sleep [`IDLE`] when nothing was
//! there, as the bridge does. The topside's address is the source of the last datagram it got (the
//! peer says hello first). For the network-namespace placement the thread enters the vehicle's
//! namespace (`setns(2)` on this thread only) before it opens its socket; iceoryx2 is shared memory and
//! needs no network.
//!
//! What it does not do: rate policies, staleness checks, authorization, reconnecting (all of which the
//! bridge does): it is the bare transport.

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use anyhow::{Context, anyhow};
use rtd_bridge::wire;
use rtd_ipc::{Client, IpcConfig};

/// Sleep of an idle pass: the bridge's loop sleeps as long (rtd-bridge's `serve.rs`, `IDLE`).
pub const IDLE: Duration = Duration::from_micros(200);

/// What the relay did.
#[derive(Clone, Copy, Debug, Default)]
pub struct RelayCounters {
    /// States sent to the topside.
    pub states_sent: u64,
    /// Setpoints passed to the daemon.
    pub setpoints: u64,
    /// Datagrams that were no setpoint (the hello, garbage).
    pub other: u64,
}

/// A running relay; stopped and joined by [`Relay::stop`] (or on drop).
pub struct Relay {
    stop: Arc<AtomicBool>,
    thread: Option<thread::JoinHandle<anyhow::Result<RelayCounters>>>,
    /// The address its socket is bound to.
    pub addr: SocketAddr,
}

impl core::fmt::Debug for Relay {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Relay")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

impl Relay {
    /// Starts the relay for `config`'s daemon and joint `joint`, bound to `bind`, inside the network
    /// namespace at `netns` (a `/run/netns/…` file) if given; returns once the socket is bound.
    ///
    /// # Errors
    /// The namespace, the socket or the daemon client could not be had.
    pub fn start(
        config: &IpcConfig,
        joint: u16,
        bind: SocketAddr,
        netns: Option<PathBuf>,
    ) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel();
        let (config, flag) = (config.clone(), Arc::clone(&stop));
        let thread = thread::Builder::new()
            .name("udp-relay".into())
            .spawn(move || run(&config, joint, bind, netns, &flag, &tx))?;
        match rx.recv() {
            Ok(Ok(addr)) => Ok(Self {
                stop,
                thread: Some(thread),
                addr,
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(thread
                .join()
                .map_err(|_| anyhow!("the relay panicked"))
                .and_then(|r| r.map(|_| ()))
                .err()
                .unwrap_or_else(|| anyhow!("the relay ended at start"))),
        }
    }

    /// Stops it; its counters.
    ///
    /// # Errors
    /// The relay failed while running.
    pub fn stop(mut self) -> anyhow::Result<RelayCounters> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| anyhow!("the relay panicked"))?,
            None => Ok(RelayCounters::default()),
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn enter(netns: Option<PathBuf>) -> anyhow::Result<()> {
    if let Some(path) = netns {
        let f = std::fs::File::open(&path).with_context(|| format!("opening {}", path.display()))?;
        nix::sched::setns(f, nix::sched::CloneFlags::CLONE_NEWNET)
            .with_context(|| format!("setns into {}", path.display()))?;
    }
    Ok(())
}

fn run(
    config: &IpcConfig,
    joint: u16,
    bind: SocketAddr,
    netns: Option<PathBuf>,
    stop: &AtomicBool,
    ready: &mpsc::Sender<anyhow::Result<SocketAddr>>,
) -> anyhow::Result<RelayCounters> {
    let setup = (|| {
        enter(netns)?;
        let socket = UdpSocket::bind(bind).with_context(|| format!("udp bind {bind}"))?;
        socket.set_nonblocking(true)?;
        let client = Client::connect(config).map_err(|e| anyhow!("relay's daemon client: {e}"))?;
        let states = client.subscribe_state().map_err(|e| anyhow!("{e}"))?;
        let publisher = client.setpoint_publisher().map_err(|e| anyhow!("{e}"))?;
        Ok::<_, anyhow::Error>((socket, client, states, publisher))
    })();
    let (socket, client, states, mut publisher) = match setup {
        Ok(s) => {
            let _ = ready.send(Ok(s.0.local_addr()?));
            s
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return Ok(RelayCounters::default());
        }
    };
    let (mut c, mut peer, mut claimed) = (RelayCounters::default(), None::<SocketAddr>, false);
    let (mut out, mut inbuf) = (Vec::with_capacity(8192), vec![0u8; 65536]);
    while !stop.load(Ordering::Acquire) {
        let mut busy = false;
        while let Some(s) = states.try_recv().map_err(|e| anyhow!("{e}"))? {
            busy = true;
            if let Some(p) = peer {
                c.states_sent += 1;
                wire::encode_state(c.states_sent, &s, &mut out);
                // A full socket buffer or an unreachable peer loses the datagram, as UDP does.
                let _ = socket.send_to(&out, p);
            }
        }
        loop {
            let (n, from) = match socket.recv_from(&mut inbuf) {
                Ok(x) => x,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) => return Err(anyhow!("udp recv: {e}")),
            };
            busy = true;
            peer = Some(from);
            if &inbuf[..n] == super::peer::CLAIM {
                let reply = client
                    .claim_stream(joint, true, Duration::from_secs(1))
                    .map_err(|e| anyhow!("relay's stream claim: {e}"))?;
                reply
                    .outcome()
                    .map_err(|why| anyhow!("relay's stream claim refused: {why:?}"))?;
                claimed = true;
                continue;
            }
            let Ok(sp) = wire::decode_setpoint(&inbuf[..n]) else {
                c.other += 1;
                continue;
            };
            publisher.publish(&sp.sample).map_err(|e| anyhow!("{e}"))?;
            c.setpoints += 1;
        }
        if !busy {
            thread::sleep(IDLE);
        }
    }
    if claimed {
        let _ = client.release_stream(joint, Duration::from_millis(500));
    }
    Ok(c)
}
