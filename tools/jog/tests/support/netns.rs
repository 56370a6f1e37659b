//! Two network namespaces joined by a veth pair, made by the test and removed on drop: the vehicle
//! (`10.77.0.1`) and the topside (`10.77.0.2`), a /30 of a private range that exists only inside them. The
//! vehicle runs `rtd --sim` and `rtd-bridge`; the topside runs `jog --remote`, `rtd-log record --remote` and
//! the Python peer. Shared memory is not a network resource: a process of the test (in the root namespace)
//! still sees the daemon's iceoryx2 services, which is how a test reads what the vehicle published.
//!
//! Needs root and `ip` (iproute2); [`Netns::create`] returns `None` after [`rtd_test_support::skip`] (which
//! fails under CI) when either is missing.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The vehicle's address on the tether.
pub const VEHICLE_IP: &str = "10.77.0.1";
/// The topside's address on the tether.
pub const TOPSIDE_IP: &str = "10.77.0.2";
/// The bridge's Zenoh endpoint, as the topside reaches it.
pub const ENDPOINT: &str = "tcp/10.77.0.1:7447";

/// A binary built in the same target directory as this test (`RTD_BIN`-like override: `<NAME>_BIN`).
pub fn sibling(name: &str, env: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let p = PathBuf::from(super::JOG).with_file_name(name);
    assert!(
        p.exists(),
        "{} not found: build it first (`cargo build -p {}`) or set {env}",
        p.display(),
        if name == "rtd" { "rtd --bin rtd" } else { name }
    );
    p
}

fn ip(args: &[&str]) -> Output {
    Command::new("ip").args(args).output().expect("ip runs")
}

fn ip_ok(args: &[&str]) {
    let o = ip(args);
    assert!(
        o.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The namespace pair (removed on drop, with its veth pair).
pub struct Netns {
    /// The vehicle's namespace.
    pub vehicle: String,
    /// The topside's namespace.
    pub topside: String,
    /// The vehicle's end of the veth pair.
    pub vehicle_if: String,
}

impl Netns {
    /// Make the pair, or say why it cannot be made here (and return `None`; under CI, fail).
    pub fn create(test: &str) -> Option<Self> {
        if !nix::unistd::geteuid().is_root() {
            rtd_test_support::skip(test, "needs root (ip netns)");
            return None;
        }
        if Command::new("ip").arg("-V").output().is_err() {
            rtd_test_support::skip(test, "needs ip (iproute2)");
            return None;
        }
        static N: AtomicU64 = AtomicU64::new(0);
        let tag = format!(
            "{}{}",
            std::process::id() % 100_000,
            N.fetch_add(1, Ordering::Relaxed)
        );
        let ns = Self {
            vehicle: format!("rtdv{tag}"),
            topside: format!("rtdt{tag}"),
            vehicle_if: format!("rv{tag}"),
        };
        let topside_if = format!("rt{tag}");
        ip_ok(&["netns", "add", &ns.vehicle]);
        ip_ok(&["netns", "add", &ns.topside]);
        ip_ok(&[
            "link",
            "add",
            &ns.vehicle_if,
            "type",
            "veth",
            "peer",
            "name",
            &topside_if,
        ]);
        ip_ok(&["link", "set", &ns.vehicle_if, "netns", &ns.vehicle]);
        ip_ok(&["link", "set", &topside_if, "netns", &ns.topside]);
        for (space, dev, addr) in [
            (&ns.vehicle, &ns.vehicle_if, VEHICLE_IP),
            (&ns.topside, &topside_if, TOPSIDE_IP),
        ] {
            ip_ok(&["-n", space, "addr", "add", &format!("{addr}/30"), "dev", dev]);
            ip_ok(&["-n", space, "link", "set", dev, "up"]);
            ip_ok(&["-n", space, "link", "set", "lo", "up"]);
        }
        Some(ns)
    }

    /// `prog args` inside namespace `ns`, as a command to spawn or run.
    pub fn exec(ns: &str, prog: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(prog);
        c
    }

    /// Cut (`false`) or restore (`true`) the tether at the vehicle's end.
    pub fn link(&self, up: bool) {
        ip_ok(&[
            "-n",
            &self.vehicle,
            "link",
            "set",
            &self.vehicle_if,
            if up { "up" } else { "down" },
        ]);
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Removing a namespace removes the veth end in it, and so the pair.
        let _ = ip(&["netns", "del", &self.vehicle]);
        let _ = ip(&["netns", "del", &self.topside]);
    }
}

/// A child process killed on drop.
pub struct Proc(pub Child);

impl Proc {
    /// Wait for it to end and take what it printed (its stderr must fit a pipe: tools' reports do).
    pub fn output(&mut self) -> Output {
        use std::io::Read;
        let mut stdout = Vec::new();
        let mut stderr = Vec::new();
        if let Some(mut s) = self.0.stdout.take() {
            let _ = s.read_to_end(&mut stdout);
        }
        if let Some(mut s) = self.0.stderr.take() {
            let _ = s.read_to_end(&mut stderr);
        }
        let status = self.0.wait().expect("wait");
        Output {
            status,
            stdout,
            stderr,
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The vehicle: the namespaces, `rtd --sim` and `rtd-bridge` in the vehicle one.
pub struct Vehicle {
    // Field order is drop order: processes first, then the namespaces.
    pub bridge: Proc,
    pub rtd: Proc,
    pub ns: Netns,
    pub instance: String,
    pub dir: PathBuf,
}

impl Vehicle {
    /// Start the daemon and the bridge (with `bridge_args`) in fresh namespaces; `None` if they cannot be made.
    pub fn start(test: &str, bridge_args: &[&str]) -> Option<Self> {
        let ns = Netns::create(test)?;
        let instance = super::unique_instance("remote");
        let dir = std::env::temp_dir().join(format!("jog-netns-{instance}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut rtd = Netns::exec(&ns.vehicle, &rtd_test_support::daemon::rtd_binary(super::JOG));
        rtd.args(["--sim", "--duration", "300"]);
        let rtd = rtd_test_support::daemon::as_test_daemon(&mut rtd, &instance, &dir)
            .spawn()
            .expect("rtd starts");
        let rtd = Proc(rtd);
        let config = rtd_ipc::IpcConfig::new(&instance).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while !rtd_ipc::Viewer::connect(&config).is_ok_and(|v| v.info(Duration::from_millis(500)).is_ok()) {
            assert!(Instant::now() < deadline, "rtd did not come up");
            std::thread::sleep(Duration::from_millis(100));
        }
        let bridge = Netns::exec(&ns.vehicle, &sibling("rtd-bridge", "RTD_BRIDGE_BIN"))
            .args([
                "--instance",
                &instance,
                "--listen",
                &format!("tcp/{VEHICLE_IP}:7447"),
            ])
            .args(bridge_args)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::from(
                std::fs::File::create(dir.join("bridge.log")).unwrap(),
            ))
            .spawn()
            .expect("rtd-bridge starts");
        Some(Self {
            bridge: Proc(bridge),
            rtd,
            ns,
            instance,
            dir,
        })
    }

    /// A topside command: `prog args` in the topside namespace.
    pub fn topside(&self, prog: &Path) -> Command {
        Netns::exec(&self.ns.topside, prog)
    }

    /// `jog --remote ENDPOINT --instance <instance> <args>` on the topside, to completion.
    pub fn remote_jog(&self, args: &[&str]) -> Output {
        self.topside(Path::new(super::JOG))
            .args(args)
            .args(["--remote", ENDPOINT, "--instance", &self.instance])
            .env_remove("RTD_INSTANCE")
            .output()
            .expect("jog runs")
    }

    /// The bridge's log.
    pub fn bridge_log(&self) -> String {
        std::fs::read_to_string(self.dir.join("bridge.log")).unwrap_or_default()
    }
}

impl super::paper::Jogged for Vehicle {
    fn jog(&self, args: &[&str]) -> Output {
        self.remote_jog(args)
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
