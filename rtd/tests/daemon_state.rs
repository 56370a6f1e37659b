//! The homing state file of the real daemon (issue 14, defect 2): where it lives by default, whose it is,
//! how it is written, and that a restart says why it discarded a stored homing.

mod daemon_support;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use daemon_support::{Daemon, RTD, collect, command_ok, instance, rtd, temp_dir, write_config};
use nix::sys::signal::Signal;
use rtd_ipc_types::{HomingRestore, JointCommand};

const START: Duration = Duration::from_secs(20);

/// `rtd <args> --instance <instance>` in `dir` with `envs`, without `--state-file` (the default applies).
fn spawn_default(tag: &str, dir: &Path, args: &[&str], envs: &[(&str, &Path)]) -> Daemon {
    let instance = instance(tag);
    let log = dir.join("stderr.log");
    let mut cmd = Command::new(RTD);
    cmd.args(args)
        .args(["--rt-strictness", "warn", "--instance", &instance])
        .current_dir(dir)
        .env_remove("STATE_DIRECTORY")
        .env_remove("XDG_STATE_HOME")
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(log).unwrap()));
    for (k, v) in envs {
        cmd.env(k, v);
    }
    Daemon {
        child: cmd.spawn().unwrap(),
        instance,
        dir: dir.to_owned(),
    }
}

fn homed_at(d: &mut Daemon) -> Option<f64> {
    let j = joint0(d);
    j.homed().then_some(j.position_rad)
}

fn joint0(d: &mut Daemon) -> rtd_ipc_types::JointState {
    let client = d.client(START);
    let sub = client.subscribe_state().unwrap();
    collect(&sub, Duration::from_millis(300)).last().unwrap().joints()[0]
}

/// Sets zero once the joint has feedback (before it the engine answers `NoPosition`).
fn set_zero(client: &rtd_ipc::Client, at: f64) {
    let sub = client.subscribe_state().unwrap();
    collect(&sub, Duration::from_millis(200));
    command_ok(client, JointCommand::set_zero(at));
}

fn home_and_stop(d: &mut Daemon, at: f64) {
    let client = d.client(START);
    set_zero(&client, at);
    std::thread::sleep(Duration::from_millis(300));
    drop(client);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}

#[test]
fn two_instances_started_in_one_directory_keep_their_own_homing() {
    // Before: both used ./rtd-state.toml and B came up homed at A's offset (3 rad off for B).
    let dir = temp_dir("state-two");
    let xdg = dir.join("xdg");
    let envs: [(&str, &Path); 1] = [("XDG_STATE_HOME", &xdg)];
    let mut a = spawn_default("two_a", &dir, &["--sim"], &envs);
    home_and_stop(&mut a, 3.0);
    let file_a = xdg.join("rtd").join(format!("{}.state.toml", a.instance));
    let text = std::fs::read_to_string(&file_a)
        .unwrap_or_else(|e| panic!("{}: {e}\n{}", file_a.display(), a.stderr()));
    assert!(
        text.contains(&format!("instance = \"{}\"", a.instance)) && text.contains("bus = \"sim0\""),
        "{text}"
    );
    assert!(
        !dir.join("rtd-state.toml").exists(),
        "nothing in the working directory"
    );
    assert_eq!(std::fs::metadata(xdg.join("rtd")).unwrap().mode() & 0o777, 0o700);
    drop(a);

    let mut b = spawn_default("two_b", &dir, &["--sim"], &envs);
    assert_eq!(homed_at(&mut b), None, "B inherited A's homing:\n{}", b.stderr());
    b.signal(Signal::SIGTERM);
    b.wait(Duration::from_secs(5));
    drop(b);
    let mut a = spawn_default("two_a", &dir, &["--sim"], &envs);
    let at = homed_at(&mut a).unwrap_or_else(|| panic!("A lost its homing:\n{}", a.stderr()));
    assert!((at - 3.0).abs() < 1e-3, "{at}");
    a.signal(Signal::SIGTERM);
    a.wait(Duration::from_secs(5));
    let _ = std::fs::remove_dir_all(&dir);
}

/// True as root; otherwise `test` skips (and fails under CI, which runs as root: rtd-test-support).
fn root_or_skip(test: &str) -> bool {
    if nix::unistd::geteuid().is_root() {
        return true;
    }
    rtd_test_support::skip(test, "needs root to plant a file as another user");
    false
}

#[test]
fn a_state_file_another_user_planted_or_could_write_is_refused_with_path_owner_and_fix() {
    if !root_or_skip("a_state_file_another_user_planted_or_could_write_is_refused_with_path_owner_and_fix") {
        return;
    }
    // Before: in a world-writable directory root's daemon came up homed at a record planted by nobody.
    let dir = temp_dir("state-planted");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777)).unwrap();
    let inst = instance("planted");
    let state = dir.join("s.toml");
    let planted = format!(
        "schema = 2\ninstance = \"{inst}\"\n[joint.wrist]\nbus = \"sim0\"\nresolver_node = 1\nmotor_node = 2\n\
         offset_rad = 3.0\nturns = 0\nmotor_angle_raw = 0\n"
    );
    std::fs::write(&state, &planted).unwrap();
    std::os::unix::fs::chown(&state, Some(65534), Some(65534)).unwrap();
    let run = |state: &Path| {
        Command::new(RTD)
            .args([
                "--sim",
                "--rt-strictness",
                "warn",
                "--duration",
                "1",
                "--instance",
                &inst,
            ])
            .arg("--state-file")
            .arg(state)
            .env("RUST_LOG", "warn")
            .output()
            .unwrap()
    };
    let out = run(&state);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(dir.to_str().unwrap())
            && err.contains("writable by others")
            && err.contains("mode 1777"),
        "{err}"
    );
    // In a directory of our own, a file of someone else's is refused too.
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = run(&state);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("owned by another user") && err.contains("owner uid 65534"),
        "{err}"
    );
    // Another instance's file is refused (two instances sharing one state_file).
    std::os::unix::fs::chown(&state, Some(0), Some(0)).unwrap();
    std::fs::write(&state, planted.replace(&inst, "someone-else")).unwrap();
    let out = run(&state);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("'someone-else'") && err.contains("own state_file"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_link_planted_at_the_temporary_name_is_not_followed() {
    // Before: a symlink at rtd-state.toml.tmp.<pid> was followed and overwrote the file it pointed to.
    let dir = temp_dir("state-link");
    let victim = dir.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    std::fs::set_permissions(&victim, std::fs::Permissions::from_mode(0o600)).unwrap();
    let mut d = Daemon::spawn_in("link", dir.clone(), &["--sim"], &[]);
    let client = d.client(START);
    let pid = d.child.id();
    let names: Vec<PathBuf> = std::iter::once(format!("state.toml.tmp.{pid}"))
        .chain((0..16).map(|n| format!("state.toml.tmp.{pid}.{n}")))
        .map(|n| dir.join(n))
        .collect();
    for n in &names {
        std::os::unix::fs::symlink(&victim, n).unwrap();
    }
    set_zero(&client, 0.5);
    std::thread::sleep(Duration::from_millis(300));
    drop(client);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let meta = std::fs::symlink_metadata(d.state_file()).unwrap();
    assert!(meta.file_type().is_file());
    assert_eq!(meta.mode() & 0o777, 0o600);
    let text = std::fs::read_to_string(d.state_file()).unwrap();
    assert!(
        text.contains("[joint.wrist]") && text.contains("offset_rad"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_restart_says_why_it_discarded_a_stored_homing() {
    // Before: the joint came up unhomed and the log said nothing about the stored record.
    let dir = temp_dir("state-discard");
    let sim = include_str!("../../config/sim.toml");
    let config = write_config(&dir, sim);
    let args = ["--config", config.to_str().unwrap(), "--rt-strictness", "warn"];
    // Homes at 1 rad under `sim`, restarts under `changed`: joint 0's state and the daemon's log.
    let restart = |changed: &str| {
        write_config(&dir, sim);
        let mut d = Daemon::spawn_in("discard", dir.clone(), &args, &[]);
        home_and_stop(&mut d, 1.0);
        drop(d);
        write_config(&dir, changed);
        let mut d = Daemon::spawn_in("discard", dir.clone(), &args, &[]);
        let j = joint0(&mut d);
        d.signal(Signal::SIGTERM);
        d.wait(Duration::from_secs(5));
        (j, d.stderr())
    };

    // The motor was turned while the daemon was down: the live angle disagrees with the stored one.
    let (j, log) = restart(&sim.replace("initial_position_rad = 0.0", "initial_position_rad = 0.2"));
    assert!(!j.homed());
    // The reason reaches the clients' state too (`jog status`), not only the log.
    assert_eq!(j.homing_restore(), Ok(HomingRestore::AngleMismatch));
    assert!(
        log.contains("joint 0: stored homing discarded: the live motor angle is")
            && log.contains("tolerance of 64"),
        "{log}"
    );
    assert!(
        log.contains("joint wrist: stored homing offered (motor angle"),
        "{log}"
    );

    // The joint was moved to other boards: the record is not offered to it.
    let (j, log) = restart(&sim.replace("resolver_node = 1", "resolver_node = 3"));
    assert!(!j.homed());
    assert!(
        log.contains(
            "joint wrist: stored homing discarded: it was taken on bus sim0 resolver node 1 motor node 2, \
                      the joint is now on bus sim0 resolver node 3"
        ),
        "{log}"
    );

    // The soft limits were narrowed below where the record puts the joint: discarded, and the log said nothing
    // of it before (only the angle mismatch was logged).
    let (j, log) = restart(&sim.replace("position_max_rad = 10.0", "position_max_rad = 0.5"));
    assert!(!j.homed());
    assert_eq!(j.homing_restore(), Ok(HomingRestore::OutsideLimits));
    assert!(
        log.contains("joint 0: stored homing discarded: it puts the joint at 1")
            && log.contains("outside its soft limits"),
        "{log}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_config_refuses_a_state_file_that_cannot_be_one() {
    let dir = temp_dir("state-check");
    for (value, says) in [("/", "names a directory"), ("/var/lib/rtd/a\\u0000b", "NUL")] {
        let text = include_str!("../../config/sim.toml").replace(
            "# state_file = \"/var/lib/rtd/arm.state.toml\"",
            &format!("state_file = \"{value}\""),
        );
        let path = write_config(&dir, &text);
        let out = rtd(&["--check-config", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{value}: {err}");
        assert!(
            err.contains("state_file") && err.contains(says) && err.contains("leave the key out"),
            "{err}"
        );
    }
    let out = rtd(&["--sim", "--state-file", "/", "--duration", "1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("names a directory"));
    let _ = std::fs::remove_dir_all(&dir);
}
