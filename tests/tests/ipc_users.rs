//! Two users on one machine: root's `rtd --sim` and an ordinary user's (`nobody`) on the same instance
//! name, each with its own iceoryx2 root (`ipc::IpcRoot`), and a client of each finding its own daemon.
//!
//! Before per-user roots, the first daemon created iceoryx2's `/tmp/iceoryx2` readable by its own user
//! only and every later user's `rtd --sim` failed at node creation; and two users' instances of one
//! name would have shared one iceoryx2 domain (names and node counter) in `/dev/shm`. These tests spawn the built `rtd` binary as root and,
//! through `setpriv`, as uid/gid 65534, so they need root (CI runs as root): otherwise they say why they
//! are skipped. The `rtd` binary is `RTD_BIN`, else the one next to this test's target directory
//! (`cargo test --workspace` builds it; `cargo build -p rtd --bin rtd` does too). Binaries that uid
//! 65534 cannot reach (a target directory under a 0700 home) are copied to a temporary directory.
//!
//! The client of the ordinary user is this test binary re-run as a child (`child_entry`).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, ClientError, Found, IpcConfig, IpcRoot, RootKind};
use rtd_ipc_types::service::IPC_ROOT_ENV;
use rtd_ipc_types::{CommandRequest, FaultBits, JointCommand, JointMode, RejectReason};

/// The ordinary user: nobody/nogroup on Debian, as numbers so the name does not matter.
const USER: u32 = 65534;
const T: Duration = Duration::from_secs(5);
const CHILD_ROLE: &str = "RTD_USERS_TEST_ROLE";
const CHILD_INSTANCE: &str = "RTD_USERS_TEST_INSTANCE";

/// Why these tests cannot run here, if they cannot.
fn skip_reason() -> Option<String> {
    let uid = std::fs::metadata("/proc/self").map(|m| std::os::unix::fs::MetadataExt::uid(&m));
    if uid.ok() != Some(0) {
        return Some("needs root to run a second user's daemon through setpriv (CI runs as root)".into());
    }
    if std::env::var_os(IPC_ROOT_ENV).is_some() {
        return Some(format!(
            "{IPC_ROOT_ENV} is set: these tests check the default roots"
        ));
    }
    if Command::new("setpriv").arg("--version").output().is_err() {
        return Some("setpriv (util-linux) is not installed".into());
    }
    None
}

/// Returns from the test in a child process (it is only the entry point there), and skips it where it
/// cannot run (`rtd-test-support`: a failure under CI).
macro_rules! skip_unless_root {
    ($test:literal) => {
        if std::env::var_os(CHILD_ROLE).is_some() {
            return;
        }
        if let Some(reason) = skip_reason() {
            rtd_test_support::skip($test, &reason);
            return;
        }
    };
}

/// The scratch directory of one test (mode 0755 so that uid 65534 can reach the binaries in it), with
/// a subdirectory `user/` that uid 65534 owns for its daemon's state file and log.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Self {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("rtd-users-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("user")).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::os::unix::fs::chown(dir.join("user"), Some(USER), Some(USER)).unwrap();
        Self(dir)
    }

    /// `path` itself if uid 65534 can execute it, else a copy in this directory.
    fn reachable(&self, path: &Path) -> PathBuf {
        if as_user(Command::new("test").arg("-x").arg(path))
            .status()
            .is_ok_and(|s| s.success())
        {
            return path.to_path_buf();
        }
        // In a directory of its own: the tests use the scratch root's own names (a planted `rtd` root).
        let bin = self.0.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::set_permissions(&bin, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        let copy = bin.join(path.file_name().unwrap());
        std::fs::copy(path, &copy).unwrap();
        copy
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn rtd_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("RTD_BIN") {
        return PathBuf::from(p);
    }
    // target/<profile>/deps/<this test> -> target/<profile>/rtd
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(Path::parent).unwrap().join("rtd");
    assert!(
        bin.exists(),
        "{} not found: build the daemon first (`cargo build -p rtd --bin rtd`) or set RTD_BIN",
        bin.display()
    );
    bin
}

/// `command` run as uid/gid 65534 without supplementary groups and without root's runtime directory.
fn as_user(command: &mut Command) -> Command {
    let mut c = Command::new("setpriv");
    c.arg(format!("--reuid={USER}"))
        .arg(format!("--regid={USER}"))
        .arg("--clear-groups")
        .arg(command.get_program())
        .args(command.get_args())
        .env_remove("XDG_RUNTIME_DIR")
        .env("HOME", "/");
    for (k, v) in command.get_envs() {
        match v {
            Some(v) => c.env(k, v),
            None => c.env_remove(k),
        };
    }
    c
}

/// A fresh instance name, the same for both users.
fn unique_instance(tag: &str) -> String {
    format!("u{}-{tag}", std::process::id())
}

/// One `rtd --sim` (`--duration 120`), stopped with SIGTERM on drop.
struct Daemon {
    child: Child,
    log: PathBuf,
}

impl Daemon {
    fn start(mut command: Command, log: PathBuf) -> Self {
        let child = command
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
            .spawn()
            .expect("rtd starts");
        Self { child, log }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Panics with the log if the daemon has exited.
    fn assert_alive(&mut self) {
        if let Ok(Some(status)) = self.child.try_wait() {
            panic!("rtd exited early with {status}:\n{}", self.log());
        }
    }

    /// SIGTERM, then wait: a clean stop exits 0.
    fn stop(mut self) -> std::process::ExitStatus {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Ok(Some(status)) = self.child.try_wait() {
                return status;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("rtd did not stop within 10 s of SIGTERM:\n{}", self.log());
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

fn rtd_sim(rtd: &Path, instance: &str, state_file: &Path) -> Command {
    let mut c = Command::new(rtd);
    c.args([
        "--sim",
        "--rt-strictness",
        "warn",
        "--duration",
        "120",
        "--instance",
        instance,
    ])
    .arg("--state-file")
    .arg(state_file)
    .env("RUST_LOG", "info");
    c
}

/// What the child client printed: `Ok((daemon pid, root path))` or `Err(the NotRunning message)`.
fn parse_child(out: &Output) -> Result<(u32, PathBuf), String> {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "child client failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    // The harness prints `test child_entry ... ` on the same line before the child's own output.
    for line in stdout.lines() {
        if let Some((_, rest)) = line.split_once("CHILD-CONNECTED ") {
            let (pid, root) = rest.split_once(' ').unwrap();
            return Ok((pid.parse().unwrap(), PathBuf::from(root)));
        }
        if let Some((_, rest)) = line.split_once("CHILD-NOT-RUNNING ") {
            return Err(rest.to_owned());
        }
    }
    panic!("child client printed no verdict:\n{stdout}");
}

/// Run this test binary as uid 65534, playing `role` on `instance` (extra env as given).
fn user_client(test_exe: &Path, role: &str, instance: &str, env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(test_exe);
    c.args(["child_entry", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ROLE, role)
        .env(CHILD_INSTANCE, instance);
    for (k, v) in env {
        c.env(k, v);
    }
    as_user(&mut c).output().unwrap()
}

/// Connect as this (root) process, waiting up to 20 s for the daemon to come up.
fn connect_waiting(config: &IpcConfig, daemon: &mut Daemon) -> Client {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        daemon.assert_alive();
        match Client::connect(config) {
            Ok(c) => return c,
            Err(ClientError::NotRunning { .. }) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("cannot connect: {e}\n{}", daemon.log()),
        }
    }
}

/// The `/dev/shm` entries starting with `prefix`, with their owners.
fn shm_owners(prefix: &str) -> Vec<u32> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        // Entries of other processes may vanish between the listing and the stat.
        .filter_map(|e| e.metadata().ok())
        .map(|m| std::os::unix::fs::MetadataExt::uid(&m))
        .collect()
}

/// Not a test of its own: the entry point of the child client (returns at once in a normal run).
#[test]
fn child_entry() {
    let (Ok(role), Ok(instance)) = (std::env::var(CHILD_ROLE), std::env::var(CHILD_INSTANCE)) else {
        return;
    };
    let config = IpcConfig::new(&instance).unwrap();
    let client = match Client::connect(&config) {
        Ok(client) => client,
        Err(e @ ClientError::NotRunning { .. }) => {
            println!("CHILD-NOT-RUNNING {e}");
            return;
        }
        Err(e) => panic!("unexpected client error: {e}"),
    };
    let info = client.info(T).unwrap();
    if role == "enable" {
        // The client's own connection costs the daemon's RT cycle a connection setup (a debug build under a
        // loaded test run can overrun on it); an enable refused for `timing` alone is that, seen in the same
        // window: clear and try again, at most three times, and say so.
        let enable = || {
            client
                .command(&CommandRequest::new(0, JointCommand::enable()), T)
                .unwrap()
                .outcome()
        };
        let mut outcome = enable();
        for _ in 0..3 {
            match outcome {
                Err(RejectReason::Faulted { faults }) if faults == FaultBits::TIMING => {
                    println!("CHILD-RETRY enable refused for the loop's timing alone; clear and retry");
                    std::thread::sleep(Duration::from_millis(400));
                    let _ = client.command(&CommandRequest::new(0, JointCommand::clear_faults()), T);
                    outcome = enable();
                }
                _ => break,
            }
        }
        assert_eq!(outcome, Ok(()), "enable was rejected");
    }
    println!("CHILD-CONNECTED {} {}", info.pid, client.root().path.display());
}

#[test]
fn a_second_users_daemon_runs_beside_roots_and_each_client_finds_its_own() {
    skip_unless_root!("a_second_users_daemon_runs_beside_roots_and_each_client_finds_its_own");
    let scratch = Scratch::new("two");
    let rtd = scratch.reachable(&rtd_binary());
    let test_exe = scratch.reachable(&std::env::current_exe().unwrap());
    let instance = unique_instance("two");
    let config = IpcConfig::new(&instance).unwrap();

    // Root's daemon first: it creates its own root (not a machine-wide one).
    let mut root_daemon = Daemon::start(
        rtd_sim(&rtd, &instance, &scratch.0.join("root-state.toml")),
        scratch.0.join("root.log"),
    );
    let root_client = connect_waiting(&config, &mut root_daemon);
    assert_eq!(root_client.info(T).unwrap().pid, root_daemon.pid());
    let root_root = IpcRoot::user().resolve().unwrap();
    assert_eq!(root_client.root().path, root_root.path);

    // The other user, same instance name, before its own daemon runs: root's daemon is not its.
    let user_root = IpcRoot::user_from(None, USER);
    assert_eq!(user_root.path, Path::new(&format!("/tmp/rtd-{USER}")));
    let err = parse_child(&user_client(&test_exe, "connect", &instance, &[])).unwrap_err();
    assert!(
        err.contains(&format!("/tmp/rtd-{USER}")) && err.contains("/run/rtd"),
        "the error should say where it looked: {err}"
    );

    // Its `rtd --sim` starts although root's runs (this failed with a machine-wide iceoryx2 root).
    let mut user_daemon = Daemon::start(
        as_user(&mut rtd_sim(&rtd, &instance, &scratch.0.join("user/state.toml"))),
        scratch.0.join("user/rtd.log"),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    let (pid, found_root) = loop {
        user_daemon.assert_alive();
        match parse_child(&user_client(&test_exe, "enable", &instance, &[])) {
            Ok(found) => break found,
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(200)),
            Err(e) => panic!(
                "the user's client never found its daemon: {e}\n{}",
                user_daemon.log()
            ),
        }
    };
    // setpriv execs rtd, so the child's pid is the daemon's.
    assert_eq!(pid, user_daemon.pid(), "the user's client reached another daemon");
    assert_eq!(found_root, user_root.path);

    // Root's client still reaches root's daemon, whose joint the user's `enable` did not touch.
    let again = Client::connect(&config).unwrap();
    assert_eq!(again.info(T).unwrap().pid, root_daemon.pid());
    let state = again.subscribe_state().unwrap().recv_timeout(T).unwrap();
    assert_eq!(state.joints()[0].mode(), Ok(JointMode::Disabled));

    // Separate names in the one /dev/shm, each owned by its user.
    let root_shm = shm_owners(&root_root.prefix(&instance));
    let user_shm = shm_owners(&user_root.resolve().unwrap().prefix(&instance));
    assert!(
        !root_shm.is_empty() && root_shm.iter().all(|&u| u == 0),
        "{root_shm:?}"
    );
    assert!(
        !user_shm.is_empty() && user_shm.iter().all(|&u| u == USER),
        "{user_shm:?}"
    );

    // The daemons said where they live.
    assert!(
        root_daemon
            .log()
            .contains(&format!("root {}", root_root.path.display()))
    );
    assert!(user_daemon.log().contains(&format!("root /tmp/rtd-{USER}")));

    drop((root_client, again));
    let (root_log, user_log) = (root_daemon.log(), user_daemon.log());
    assert!(user_daemon.stop().success(), "{user_log}");
    assert!(root_daemon.stop().success(), "{root_log}");
}

#[test]
fn a_service_style_root_is_reachable_by_its_user_and_root_only() {
    skip_unless_root!("a_service_style_root_is_reachable_by_its_user_and_root_only");
    use std::os::unix::fs::PermissionsExt;
    let scratch = Scratch::new("svc");
    let rtd = scratch.reachable(&rtd_binary());
    let test_exe = scratch.reachable(&std::env::current_exe().unwrap());
    let instance = unique_instance("svc");
    // Like systemd's RuntimeDirectory=rtd with RuntimeDirectoryMode=0750, group = the user's group.
    let root_dir = scratch.0.join("run-rtd");
    std::fs::create_dir(&root_dir).unwrap();
    std::fs::set_permissions(&root_dir, std::fs::Permissions::from_mode(0o750)).unwrap();
    std::os::unix::fs::chown(&root_dir, None, Some(USER)).unwrap();
    let root_env = root_dir.to_str().unwrap();

    let mut command = rtd_sim(&rtd, &instance, &scratch.0.join("state.toml"));
    command.env(IPC_ROOT_ENV, root_env);
    let mut daemon = Daemon::start(command, scratch.0.join("rtd.log"));
    let config = IpcConfig::new(&instance).unwrap().with_root(&root_dir);
    let client = connect_waiting(&config, &mut daemon);
    assert_eq!(client.info(T).unwrap().pid, daemon.pid());
    assert_eq!(client.root().kind, RootKind::Explicit);

    // A member of the directory's group, even told where to look, cannot open the daemon's files:
    // iceoryx2 0.10 creates them for their owner only. The error says so instead of "not running".
    let out = user_client(&test_exe, "connect", &instance, &[(IPC_ROOT_ENV, root_env)]);
    let err = parse_child(&out).unwrap_err();
    assert!(
        err.contains(root_env) && err.contains(&Found::PermissionDenied.to_string()),
        "{err}"
    );

    drop(client);
    let log = daemon.log();
    assert!(daemon.stop().success(), "{log}");
}

#[test]
fn a_user_root_planted_by_someone_else_is_not_looked_into() {
    skip_unless_root!("a_user_root_planted_by_someone_else_is_not_looked_into");
    use std::os::unix::fs::PermissionsExt;
    let scratch = Scratch::new("plant");
    let rtd = scratch.reachable(&rtd_binary());
    let test_exe = scratch.reachable(&std::env::current_exe().unwrap());
    let instance = unique_instance("plant");
    // Root serves a daemon in what the user's client will take for its own runtime root.
    let planted = scratch.0.join("rtd");
    std::fs::create_dir(&planted).unwrap();
    std::fs::set_permissions(&planted, std::fs::Permissions::from_mode(0o755)).unwrap();
    let planted_env = planted.to_str().unwrap();
    let mut command = rtd_sim(&rtd, &instance, &scratch.0.join("state.toml"));
    command.env(IPC_ROOT_ENV, planted_env);
    let mut daemon = Daemon::start(command, scratch.0.join("rtd.log"));
    let client = connect_waiting(
        &IpcConfig::new(&instance).unwrap().with_root(&planted),
        &mut daemon,
    );
    drop(client);

    let xdg = scratch.0.to_str().unwrap();
    let out = user_client(&test_exe, "connect", &instance, &[("XDG_RUNTIME_DIR", xdg)]);
    let err = parse_child(&out).unwrap_err();
    let expected = format!(
        "{planted_env} (your runtime dir): {}",
        Found::Foreign { owner: 0 }
    );
    assert!(err.contains(&expected), "expected '{expected}' in: {err}");

    let log = daemon.log();
    assert!(daemon.stop().success(), "{log}");
}
