//! The daemon's ports against real clients, in one process (the port of the removed
//! `rtd/tests/ipc_{state,commands,no_daemon,bounds}.rs` to `RtPorts`/`SidePorts`): a late joiner gets the
//! history-1 state sample, a slow subscriber never slows the publisher (safe overflow), a client of a daemon
//! that is not running gets `NotRunning` at once listing where it looked, node creation is bounded on both
//! sides, and a second daemon on the same instance is refused (`AlreadyRunning`).
//!
//! Each test owns a fresh instance under its own temporary root, so tests run in parallel and leave nothing.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, ClientError, DaemonSetup, IpcConfig, IpcError, RtPorts, SidePorts, Viewer};
use rtd_ipc_types::service::qos;
use rtd_ipc_types::{CommandReply, DaemonInfo, FixedStr, StateSample};

const T: Duration = Duration::from_secs(2);

/// A fresh instance under its own root; the root is removed on drop.
struct Scratch {
    config: IpcConfig,
    dir: PathBuf,
}

impl Scratch {
    fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let instance = format!("p{}-{tag}-{n}", std::process::id());
        let dir = std::env::temp_dir().join(format!("rtd-ipc-ports-{instance}"));
        let config = IpcConfig::new(&instance).unwrap().with_root(&dir);
        Self { config, dir }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn info(joints: u16) -> DaemonInfo {
    let mut info = DaemonInfo::EMPTY;
    info.pid = std::process::id();
    info.period_ns = 1_000_000;
    info.joint_count = joints;
    info.bus_count = 1;
    info.bus_names[0] = FixedStr::new("sim0").unwrap();
    for (i, j) in info.joints.iter_mut().take(usize::from(joints)).enumerate() {
        j.name = FixedStr::new(&format!("j{i}")).unwrap();
    }
    info
}

/// A daemon's ports on `config`'s instance, made as the daemon makes them (side ports first).
fn daemon(config: &IpcConfig, joints: u16) -> (SidePorts, RtPorts) {
    let setup = DaemonSetup::prepare(config).unwrap();
    let side = SidePorts::create(&setup, &info(joints)).unwrap();
    let rt = RtPorts::create(&setup).unwrap();
    (side, rt)
}

fn sample(seq: u64, joints: u16) -> StateSample {
    let mut s = StateSample::ZERO;
    s.joint_count = joints;
    s.seq = seq;
    for j in s.joints_mut() {
        j.seq = seq;
    }
    s
}

#[test]
fn a_late_joiner_gets_the_newest_state_and_the_info() {
    let scratch = Scratch::new("late");
    let (side, mut rt) = daemon(&scratch.config, 2);
    for seq in 0..50 {
        assert!(rt.publish_state(&sample(seq, 2)));
    }
    let client = Viewer::connect(&scratch.config).unwrap();
    let sub = client.subscribe_state().unwrap();
    // History is delivered on the publisher's next connection update, which every send makes.
    assert!(rt.publish_state(&sample(50, 2)));
    let first = sub.recv_timeout(T).unwrap();
    assert_eq!(
        first.seq, 49,
        "history 1 delivers the newest sample before the join"
    );
    assert_eq!(first.joints().len(), 2);
    assert_eq!(sub.recv_timeout(T).unwrap().seq, 50);
    assert!(sub.try_recv().unwrap().is_none(), "history is 1 sample, not more");

    // The info is delivered to a subscriber that joined after it was published by the side ports' refresh
    // (the daemon's statistics thread calls it a few times a second); here the test thread is that thread.
    let config = scratch.config.clone();
    let asker = std::thread::spawn(move || Viewer::connect(&config).unwrap().info(T).unwrap());
    while !asker.is_finished() {
        side.refresh();
        std::thread::sleep(Duration::from_millis(1));
    }
    let got = asker.join().unwrap();
    assert_eq!(got.joint_count, 2);
    assert_eq!(got.joint_index("j1"), Some(1));
    assert_eq!(got.pid, std::process::id());
    assert_eq!(rt.counters().publish_errors, 0);
}

#[test]
fn a_slow_subscriber_never_holds_up_the_publisher() {
    let scratch = Scratch::new("slow");
    let n = 20 * qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE as u64;
    // The daemon side in a thread of its own (its ports are born there), so that a publisher that waited for
    // the full subscriber fails this test within a bound instead of hanging it.
    let (subscribed_tx, subscribed_rx) = std::sync::mpsc::channel::<()>();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<()>();
    let (done_tx, done) = std::sync::mpsc::channel();
    let config = scratch.config.clone();
    let publisher = std::thread::spawn(move || {
        let (_side, mut rt) = daemon(&config, 1);
        ready_tx.send(()).unwrap();
        subscribed_rx.recv().unwrap();
        let t0 = Instant::now();
        for seq in 0..n {
            if !rt.publish_state(&sample(seq, 1)) {
                break;
            }
        }
        done_tx.send((rt.counters(), t0.elapsed())).unwrap();
        // Keep the ports (and the samples) until the subscriber has read them.
        subscribed_rx.recv().ok();
    });
    ready_rx.recv().unwrap();
    let client = Viewer::connect(&scratch.config).unwrap();
    let sub = client.subscribe_state().unwrap(); // not read until the end
    subscribed_tx.send(()).unwrap();
    let (counters, spent) = done
        .recv_timeout(Duration::from_secs(20))
        .expect("the publisher was held up by the full subscriber");
    assert_eq!((counters.state_published, counters.publish_errors), (n, 0));
    println!("{n} publishes into a full subscriber: {spent:?}");

    // The subscriber kept only the newest `buffer` samples, oldest overwritten, in order.
    let mut got = Vec::new();
    while let Some(s) = sub.try_recv().unwrap() {
        got.push(s.seq);
    }
    assert!(
        !got.is_empty() && got.len() <= qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE,
        "{} samples",
        got.len()
    );
    assert_eq!(*got.last().unwrap(), n - 1);
    assert!(
        got.windows(2).all(|w| w[1] == w[0] + 1),
        "not the contiguous tail: {got:?}"
    );
    drop(subscribed_tx);
    publisher.join().unwrap();
}

#[test]
fn connecting_without_a_daemon_is_not_running_at_once_naming_where_it_looked() {
    let scratch = Scratch::new("none");
    let t0 = Instant::now();
    let err = Client::connect(&scratch.config).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(1), "took {:?}", t0.elapsed());
    match &err {
        ClientError::NotRunning { instance, looked } => {
            assert_eq!(instance, scratch.config.instance());
            assert!(
                looked.to_string().contains(&*scratch.dir.to_string_lossy()),
                "{looked}"
            );
        }
        other => panic!("expected NotRunning, got {other:?}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("no rtd daemon is running")
            && text.contains(scratch.config.instance())
            && text.contains(&*scratch.dir.to_string_lossy()),
        "{text}"
    );
}

#[test]
fn a_daemon_that_went_away_is_not_running_not_a_hang() {
    let scratch = Scratch::new("gone");
    let (side, mut rt) = daemon(&scratch.config, 1);
    let client = Client::connect(&scratch.config).unwrap();
    let pending = client
        .submit(&rtd_ipc_types::CommandRequest::new(
            0,
            rtd_ipc_types::JointCommand::enable(),
        ))
        .unwrap();
    assert_eq!(rt.serve_commands(|r| CommandReply::accepted(r.joint)), 1);
    assert!(pending.wait(T).unwrap().is_accepted());
    drop((rt, side));
    let t0 = Instant::now();
    let err = client
        .command(
            &rtd_ipc_types::CommandRequest::new(0, rtd_ipc_types::JointCommand::enable()),
            T,
        )
        .unwrap_err();
    assert!(matches!(err, ClientError::NotRunning { .. }), "{err:?}");
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
}

#[test]
fn a_daemon_whose_node_is_not_made_in_time_gives_up_naming_the_counter() {
    let scratch = Scratch::new("bound-d");
    let mut config = scratch.config.clone();
    // 1 ns stands in for a stuck iceoryx2: no node is made that fast.
    config.node_timeout = Duration::from_nanos(1);
    let setup = DaemonSetup::prepare(&config).unwrap();
    let t0 = Instant::now();
    let err = SidePorts::create(&setup, &info(1)).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    assert!(matches!(err, IpcError::NodeTimeout { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("/dev/shm/") && text.contains("global_mgmt") && text.contains("owner uid"),
        "{text}"
    );
    let err = RtPorts::create(&setup).unwrap_err();
    assert!(matches!(err, IpcError::NodeTimeout { .. }), "{err:?}");
}

#[test]
fn a_client_whose_node_is_not_made_in_time_returns_within_its_bound() {
    let scratch = Scratch::new("bound-c");
    let (_side, _rt) = daemon(&scratch.config, 1);
    let mut impatient = scratch.config.clone();
    impatient.node_timeout = Duration::from_nanos(1);
    let t0 = Instant::now();
    let err = Viewer::connect(&impatient).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    assert!(matches!(err, ClientError::NodeTimeout { .. }), "{err:?}");
    assert!(err.to_string().contains("global_mgmt"), "{err}");
    // With its bound, the same client connects.
    Client::connect(&scratch.config).unwrap();
}

#[test]
fn a_second_daemon_on_the_same_instance_is_refused() {
    let scratch = Scratch::new("dup");
    let (_side, _rt) = daemon(&scratch.config, 1);
    let setup = DaemonSetup::prepare(&scratch.config).unwrap();
    match SidePorts::create(&setup, &info(1)) {
        Err(IpcError::AlreadyRunning { instance, .. }) => {
            assert_eq!(instance, scratch.config.instance());
        }
        other => panic!("expected AlreadyRunning from the side ports, got {other:?}"),
    }
    match RtPorts::create(&setup) {
        Err(IpcError::AlreadyRunning { instance, .. }) => {
            assert_eq!(instance, scratch.config.instance());
        }
        other => panic!("expected AlreadyRunning from the RT ports, got {other:?}"),
    }
    // Another instance is independent.
    let other = Scratch::new("dup");
    let _ = daemon(&other.config, 1);
}
