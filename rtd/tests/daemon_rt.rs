//! The RT strictness policy on the real binary: without the rights to SCHED_FIFO and to lock memory
//! (CAP_SYS_NICE and CAP_IPC_LOCK dropped, as for an unprivileged user), `rtd --sim` warns, names the fix
//! and runs degraded; with `--rt-strictness fail` it refuses to start with exit 2.
//!
//! The tests drop the capabilities with util-linux `setpriv`; where it is missing they say so and pass
//! vacuously, unless `CI` or `RTD_REQUIRE_SETPRIV` is set (`rtd-test-support`): then they fail.

mod daemon_support;

use std::time::Duration;

use daemon_support::{Daemon, collect, temp_dir};
use nix::sys::signal::Signal;

const NO_RT_RIGHTS: &[&str] = &[
    "setpriv",
    "--bounding-set",
    "-sys_nice,-ipc_lock",
    "--inh-caps",
    "-sys_nice,-ipc_lock",
];

fn have_setpriv(test: &str) -> bool {
    let ok = std::process::Command::new("setpriv")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        rtd_test_support::skip_unless_required(
            &["RTD_REQUIRE_SETPRIV"],
            test,
            "setpriv (util-linux) not found",
        );
    }
    ok
}

#[test]
fn without_rt_rights_sim_warns_names_the_fix_and_runs() {
    if !have_setpriv("without_rt_rights_sim_warns_names_the_fix_and_runs") {
        return;
    }
    let mut d = Daemon::spawn_wrapped("rt-warn", temp_dir("rt-warn"), NO_RT_RIGHTS, &["--sim"], &[]);
    let client = d.client(Duration::from_secs(20));
    let sub = client.subscribe_state().unwrap();
    assert!(collect(&sub, Duration::from_millis(300)).len() > 100);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0));
    let log = d.stderr();
    assert!(log.contains("SCHED_FIFO priority 80 refused"), "{log}");
    assert!(
        log.contains("LimitRTPRIO=80") && log.contains("CAP_SYS_NICE"),
        "{log}"
    );
    assert!(log.contains("DEGRADED"), "{log}");
}

#[test]
fn without_rt_rights_strict_mode_refuses_with_exit_2() {
    if !have_setpriv("without_rt_rights_strict_mode_refuses_with_exit_2") {
        return;
    }
    let mut d = Daemon::spawn_wrapped(
        "rt-fail",
        temp_dir("rt-fail"),
        NO_RT_RIGHTS,
        &["--sim", "--rt-strictness", "fail"],
        &[],
    );
    let status = d.wait(Duration::from_secs(20));
    let log = d.stderr();
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(log.contains("real-time setup refused"), "{log}");
    assert!(
        log.contains("LimitMEMLOCK") || log.contains("LimitRTPRIO"),
        "{log}"
    );
}
