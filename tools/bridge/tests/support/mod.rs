//! What the bridge's tests share: `rtd --sim` on a unique instance, `rtd-bridge` beside it listening on a
//! free loopback port, and a topside [`Remote`] connected to it. Everything is killed on drop.
#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rtd_bridge::{Remote, ZenohOpts};

/// The `rtd-bridge` binary under test.
pub const BRIDGE: &str = env!("CARGO_BIN_EXE_rtd-bridge");

/// A fresh instance name per call, unique across processes and tests running in parallel.
pub fn unique_instance(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "b{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A loopback TCP port nobody listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// `rtd --sim` on its own instance and state file; killed on drop.
pub struct Sim {
    child: Child,
    pub instance: String,
    pub dir: PathBuf,
}

impl Sim {
    pub fn start(tag: &str) -> Self {
        let instance = unique_instance(tag);
        let dir = std::env::temp_dir().join(format!("bridge-test-{instance}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut rtd = Command::new(rtd_test_support::daemon::rtd_binary(BRIDGE));
        rtd.args(["--sim", "--duration", "300"]);
        let child = rtd_test_support::daemon::as_test_daemon(&mut rtd, &instance, &dir)
            .spawn()
            .expect("rtd starts");
        let mut sim = Self { child, instance, dir };
        let config = rtd_ipc::IpcConfig::new(&sim.instance).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Ok(Some(status)) = sim.child.try_wait() {
                panic!("rtd exited early with {status}:\n{}", sim.log());
            }
            if rtd_ipc::Viewer::connect(&config).is_ok_and(|v| v.info(Duration::from_millis(500)).is_ok()) {
                break;
            }
            assert!(Instant::now() < deadline, "rtd did not come up:\n{}", sim.log());
            std::thread::sleep(Duration::from_millis(100));
        }
        sim
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        rtd_test_support::daemon::stop(&mut self.child, &self.dir);
    }
}

/// `rtd-bridge` for an instance, listening on `endpoint`; killed on drop.
pub struct BridgeProc {
    child: Child,
    pub endpoint: String,
    log: PathBuf,
}

impl BridgeProc {
    /// Listening on a free loopback port, with `extra` arguments.
    pub fn start(instance: &str, extra: &[&str]) -> Self {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let mut args = vec!["--listen", endpoint.as_str()];
        args.extend_from_slice(extra);
        let mut b = Self::start_with(instance, &args);
        b.endpoint = endpoint;
        b
    }

    /// With `args` only (e.g. a `--zenoh-config` that names the listeners).
    pub fn start_with(instance: &str, args: &[&str]) -> Self {
        let endpoint = String::new();
        let log = std::env::temp_dir().join(format!("bridge-test-{instance}-bridge.log"));
        let child = Command::new(BRIDGE)
            .args(["--instance", instance])
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
            .spawn()
            .expect("rtd-bridge starts");
        Self { child, endpoint, log }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for BridgeProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.log);
    }
}

/// A topside client connected to `endpoint`, with the daemon's info read (within 10 s).
pub fn remote(endpoint: &str, instance: &str) -> Remote {
    let r = Remote::open(
        &ZenohOpts {
            connect: vec![endpoint.to_owned()],
            ..ZenohOpts::default()
        },
        instance,
    )
    .expect("zenoh session");
    r.info(Duration::from_secs(10)).expect("the bridge answers info");
    r
}
