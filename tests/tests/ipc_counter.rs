//! Another user against the iceoryx2 node counter of root's daemon (issue 14, defect 1).
//!
//! iceoryx2 0.10 made `/dev/shm/<prefix>…_node.0_10_0.global_mgmt` world-writable under a predictable
//! name; as uid 65534, `: > /dev/shm/rtd_X_*global_mgmt` made `jog --instance X stop` wait forever
//! (ignoring `--timeout`), and a file planted before the first start hung the daemon. These tests run the
//! built `rtd` and `jog` (next to this test binary, or `RTD_BIN` / `JOG_BIN`) as root, the attacker through
//! `setpriv --reuid=65534`, each under its own `RTD_IPC_ROOT` and instance. They need root and setpriv:
//! otherwise they skip, and fail under `CI`.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc::IpcRoot;
use rtd_ipc::RootKind;
use rtd_ipc_types::service::IPC_ROOT_ENV;

const USER: u32 = 65534;
/// How long a `jog` call may take here (its `--timeout` is 1 s): a hang is caught, not waited out.
const JOG_BOUND: Duration = Duration::from_secs(8);

fn can_run() -> bool {
    let root = std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0);
    let setpriv = Command::new("setpriv").arg("--version").output().is_ok();
    if root && setpriv {
        return true;
    }
    let why = if root {
        "setpriv is not installed"
    } else {
        "needs root to act as uid 65534 (CI runs as root)"
    };
    assert!(std::env::var_os("CI").is_none(), "{why}");
    eprintln!("skipping: {why}");
    false
}

fn sibling(name: &str, env: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(Path::parent).unwrap().join(name);
    assert!(
        bin.exists(),
        "{} not found: `cargo build -p rtd --bin rtd -p rtd-jog --bin jog` first, or set {env}",
        bin.display()
    );
    bin
}

/// A scratch directory with the instance's iceoryx2 root in it; removes both and the instance's
/// `/dev/shm` files on drop.
struct Scratch {
    dir: PathBuf,
    instance: String,
}

impl Scratch {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("rtd-counter-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("ipc")).unwrap();
        Self {
            dir,
            instance: format!("c{}-{tag}", std::process::id()),
        }
    }

    fn root(&self) -> PathBuf {
        self.dir.join("ipc")
    }

    /// The instance's iceoryx2 prefix, as the daemon computes it.
    fn prefix(&self) -> String {
        let root = IpcRoot::new(self.root(), RootKind::Env).resolve().unwrap();
        root.prefix(&self.instance)
    }

    /// The `/dev/shm` files of the instance whose name ends with `global_mgmt`.
    fn counters(&self) -> Vec<PathBuf> {
        let prefix = self.prefix();
        let mut v: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.file_name().unwrap().to_string_lossy();
                n.starts_with(&prefix) && n.ends_with("global_mgmt")
            })
            .collect();
        v.sort();
        v
    }

    fn rtd(&self) -> Daemon {
        let log = self.dir.join(format!(
            "rtd-{}.log",
            std::fs::read_dir(&self.dir).unwrap().count()
        ));
        let child = Command::new(sibling("rtd", "RTD_BIN"))
            .args([
                "--sim",
                "--rt-strictness",
                "warn",
                "--duration",
                "120",
                "--instance",
                &self.instance,
            ])
            .arg("--state-file")
            .arg(self.dir.join("state.toml"))
            .env(IPC_ROOT_ENV, self.root())
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
            .spawn()
            .unwrap();
        Daemon { child, log }
    }

    fn jog(&self, args: &[&str]) -> (Output, Duration) {
        let started = Instant::now();
        let mut child = Command::new(sibling("jog", "JOG_BIN"))
            .args(["--instance", &self.instance, "--timeout", "1"])
            .args(args)
            .env(IPC_ROOT_ENV, self.root())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        while child.try_wait().unwrap().is_none() {
            if started.elapsed() > JOG_BOUND {
                let _ = child.kill();
                let out = child.wait_with_output().unwrap();
                panic!(
                    "jog {args:?} with --timeout 1 did not return within {JOG_BOUND:?}: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        (child.wait_with_output().unwrap(), started.elapsed())
    }

    /// Runs `script` with bash as uid 65534; true if it succeeded.
    fn as_nobody(&self, script: &str) -> bool {
        Command::new("setpriv")
            .args([
                &format!("--reuid={USER}"),
                &format!("--regid={USER}"),
                "--clear-groups",
            ])
            .args(["bash", "-c", script])
            .stderr(Stdio::null())
            .status()
            .unwrap()
            .success()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let prefix = IpcRoot::new(self.root(), RootKind::Env)
            .resolve()
            .map(|r| r.prefix(&self.instance));
        if let (Ok(prefix), Ok(entries)) = (prefix, std::fs::read_dir("/dev/shm")) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

struct Daemon {
    child: Child,
    log: PathBuf,
}

impl Daemon {
    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until the daemon logged that its services are up.
    fn wait_up(&mut self, bound: Duration) {
        let started = Instant::now();
        while !self.log().contains("iceoryx2 services up") {
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!("rtd exited with {status}:\n{}", self.log());
            }
            assert!(
                started.elapsed() < bound,
                "rtd did not come up within {bound:?}:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn stop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let started = Instant::now();
        while self.child.try_wait().unwrap().is_none() {
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "rtd ignored SIGTERM:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// jog's verdict from a running daemon: `stop` of a disabled joint is refused by the engine.
fn assert_daemon_answered(out: &Output) {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("quick-stop rejected"),
        "jog did not reach the daemon: {text}"
    );
}

#[test]
fn another_user_cannot_truncate_or_overwrite_the_counter_of_a_running_daemon() {
    if !can_run() {
        return;
    }
    let s = Scratch::new("trunc");
    let mut d = s.rtd();
    d.wait_up(Duration::from_secs(20));
    let counters = s.counters();
    assert_eq!(counters.len(), 1, "{counters:?}");
    // The reproduction, and the garbage fills; then a client call must still get its answer.
    let glob = format!("/dev/shm/{}*global_mgmt", s.prefix());
    let truncated = s.as_nobody(&format!(": > {glob}"));
    let zeroed = s.as_nobody(&format!("head -c 16 /dev/zero > {glob}"));
    let filled = s.as_nobody(&format!("printf '\\377%.0s' $(seq 16) > {glob}"));
    let (out, took) = s.jog(&["stop"]);
    assert_daemon_answered(&out);
    assert!(took < Duration::from_secs(5), "{took:?}");
    assert_eq!(
        (truncated, zeroed, filled),
        (false, false, false),
        "uid 65534 wrote the counter"
    );
    let meta = std::fs::metadata(&counters[0]).unwrap();
    assert_eq!(
        (meta.uid(), meta.mode() & 0o777, meta.len()),
        (0, 0o600, 16),
        "{}",
        counters[0].display()
    );
    d.stop();
}

#[test]
fn a_counter_planted_before_the_first_start_or_after_it_is_not_used() {
    if !can_run() {
        return;
    }
    let s = Scratch::new("plant");
    // The name iceoryx2 0.10 would use by itself (predictable from the instance and the root), planted
    // empty and world-writable before the daemon ever ran: it used to hang the start.
    std::fs::set_permissions(s.root(), std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    let old_name = format!(
        "/dev/shm/{}9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt",
        s.prefix()
    );
    assert!(s.as_nobody(&format!(": > {old_name} && chmod 666 {old_name}")));
    let mut d = s.rtd();
    d.wait_up(Duration::from_secs(20));
    assert_daemon_answered(&s.jog(&["stop"]).0);
    d.stop();
    // Someone who read the new name in /dev/shm plants it while the daemon is down (after a reboot with a
    // persistent root): the next start draws a new key and says whose file it found.
    let ours: Vec<PathBuf> = s
        .counters()
        .into_iter()
        .filter(|p| p.to_str() != Some(old_name.as_str()))
        .collect();
    assert_eq!(ours.len(), 1, "{ours:?}");
    std::fs::remove_file(&ours[0]).unwrap();
    let planted = ours[0].display().to_string();
    assert!(s.as_nobody(&format!(": > {planted} && chmod 666 {planted}")));
    let mut d = s.rtd();
    d.wait_up(Duration::from_secs(20));
    let log = d.log();
    assert!(log.contains(&planted) && log.contains("owner uid 65534"), "{log}");
    assert_daemon_answered(&s.jog(&["stop"]).0);
    d.stop();
}

#[test]
fn a_client_returns_within_its_timeout_with_the_file_named_and_a_restart_repairs_it() {
    if !can_run() {
        return;
    }
    let s = Scratch::new("client");
    let mut d = s.rtd();
    d.wait_up(Duration::from_secs(20));
    // Only the daemon's user (root here) can still damage the counter.
    let counter = s.counters().pop().unwrap();
    std::fs::write(&counter, b"").unwrap();
    let (out, took) = s.jog(&["stop"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(took < Duration::from_secs(4), "{took:?}");
    assert!(
        err.contains(counter.to_str().unwrap()) && err.contains("owner uid 0"),
        "{err}"
    );
    d.stop();
    let mut d = s.rtd();
    d.wait_up(Duration::from_secs(20));
    assert!(
        d.log().contains("removing it and making a new one"),
        "{}",
        d.log()
    );
    assert_daemon_answered(&s.jog(&["stop"]).0);
    d.stop();
}
