//! The scheduling hygiene that keeps `rtd-bench all` from hanging a machine: children and `SCHED_OTHER`
//! measurement threads never inherit `SCHED_FIFO` from the thread that starts them.
//!
//! The privileged half needs root or `CAP_SYS_NICE` (CI runs as root); without it the test checks the
//! unprivileged path only and says so, which under `CI` is a failure (`rtd-test-support`).

use std::process::Command;

use rtd_bench::rtenv::{Sched, apply, parse_stat_policy, process_policy, run_on, spawn_other};

const FIFO: Sched = Sched {
    fifo_priority: Some(10),
    cpu: None,
    lock_memory: false,
};

const OTHER: Sched = Sched {
    fifo_priority: None,
    cpu: None,
    lock_memory: false,
};

#[test]
fn a_child_started_from_a_fifo_thread_runs_sched_other() {
    let (label, r) = run_on(&FIFO, || -> anyhow::Result<(i32, i32)> {
        let mut cmd = Command::new("sleep");
        cmd.arg("5");
        let mut child = spawn_other(cmd)?;
        let policy = process_policy(child.id());
        child.kill()?;
        child.wait()?;
        policy
    })
    .unwrap();
    let (policy, prio) = r.unwrap();
    if label.policy != "SCHED_FIFO" {
        rtd_test_support::skip(
            "a_child_started_from_a_fifo_thread_runs_sched_other, the FIFO half",
            &format!("SCHED_FIFO refused here ({:?})", label.refused),
        );
    }
    assert_eq!((policy, prio), (libc::SCHED_OTHER, 0));
}

#[test]
fn a_sched_other_request_resets_an_inherited_fifo_policy() {
    let (outer, inner) = run_on(&FIFO, || {
        // This thread is FIFO (if allowed); the measurement thread it starts inherits that.
        std::thread::spawn(|| apply(&OTHER)).join().unwrap()
    })
    .unwrap();
    if outer.policy != "SCHED_FIFO" {
        rtd_test_support::skip(
            "a_sched_other_request_resets_an_inherited_fifo_policy, the FIFO half",
            &format!("SCHED_FIFO refused here ({:?})", outer.refused),
        );
    }
    assert_eq!(
        (inner.policy.as_str(), inner.priority),
        ("SCHED_OTHER", 0),
        "{inner:?}"
    );
}

#[test]
fn the_policy_is_read_from_proc_stat_past_a_name_with_spaces_and_parentheses() {
    // Fields 40 (rt_priority) and 41 (policy) of proc(5), after a comm of "a) b".
    let mut fields: Vec<String> = (3..=52).map(|k| k.to_string()).collect();
    fields[40 - 3] = "80".into();
    fields[41 - 3] = "1".into();
    let line = format!("1234 (a) b) {}", fields.join(" "));
    assert_eq!(parse_stat_policy(&line), Some((1, 80)));
    assert_eq!(parse_stat_policy("1234 (x) R 1 2"), None);
    // And this process, which never changes its main thread.
    assert_eq!(
        process_policy(std::process::id()).unwrap(),
        (libc::SCHED_OTHER, 0)
    );
}

#[test]
fn a_child_that_exits_at_once_is_returned_for_its_status() {
    let mut cmd = Command::new("sh");
    cmd.args(["-c", "exit 3"]);
    let mut child = spawn_other(cmd).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(3));
}
