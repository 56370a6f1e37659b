//! The goals can fail: a clean observation meets them, and each defect the soak looks for (a lost
//! sample, a fault without a stall, RSS growth, a leaked shm file or fd, a failed client) misses
//! the goal it belongs to, and only that one.

use rtd_soak::driver::{FaultSeen, Sequence, StatsDelta};
use rtd_soak::probe::ProcSample;
use rtd_soak::report::{Summary, summarize};
use rtd_soak::soak::{ClientFailure, Observed};

const WATCHDOG_MS: f64 = 20.0;
const PERIOD_NS: u64 = 1_000_000;

fn clean() -> Observed {
    let mut o = Observed::default();
    o.plan.warmup_s = 60.0;
    o.plan.flush_interval_s = 1.0;
    o.daemon_exit = "exit 0".into();
    o.load_ns = (0, 120_000_000_000);
    o.driver.sequence = Sequence {
        first: Some(1000),
        last: Some(120_999),
        samples: 120_000,
        ..Sequence::default()
    };
    o.driver.stats = Some(StatsDelta {
        cycles: 120_000,
        ..StatsDelta::default()
    });
    o.samples = (0..120)
        .map(|t| ProcSample {
            t_s: f64::from(t),
            rss_kib: 25_000,
            fds: 25,
            threads: 8,
            load1: 2.0,
        })
        .collect();
    o.before.shm.insert("rtd_x_state".into(), 4096);
    o.after.shm = o.before.shm.clone();
    o.before.fds.insert("socket".into(), 3);
    o.after.fds = o.before.fds.clone();
    o
}

fn missed(s: &Summary) -> Vec<String> {
    s.missed().map(|g| g.name.clone()).collect()
}

/// Goals that need the recorder's files, which a synthetic observation has none of.
fn without_recorder(v: Vec<String>) -> Vec<String> {
    v.into_iter().filter(|n| !n.contains("recorder")).collect()
}

#[test]
fn a_clean_run_meets_every_goal_but_the_recorders_which_need_files() {
    let s = summarize(&clean(), "", WATCHDOG_MS, PERIOD_NS);
    assert_eq!(without_recorder(missed(&s)), Vec::<String>::new());
    // No recorder file at all is itself a miss.
    assert!(missed(&s).iter().any(|n| n.contains("recorder")));
}

#[test]
fn a_lost_sample_misses_the_subscriber_goal() {
    let mut o = clean();
    o.driver.sequence.missing = 1;
    o.driver.sequence.gaps = 1;
    let s = summarize(&o, "", WATCHDOG_MS, PERIOD_NS);
    assert_eq!(
        without_recorder(missed(&s)),
        ["sequence gaps seen by the subscriber"]
    );
}

fn fault_at(seq: u64) -> FaultSeen {
    FaultSeen {
        seq,
        t_ns: 10_000_000_000,
        joint: 2,
        bits: 0x10,
        names: "following-error".into(),
    }
}

#[test]
fn a_fault_without_a_long_enough_stall_misses_the_goal_and_one_after_such_a_stall_does_not() {
    // 17.6 ms of stall + one period is less than the 20 ms watchdog: the fault is not the stall's.
    let log = "WARN rtd::rt: cycle 5000: overrun, 17 period(s) skipped (late 17563720 ns, busy 17903 ns)\n\
               WARN rtd::rt: cycle 9000: overrun, 29 period(s) skipped (late 29561536 ns, busy 19186 ns)\n";
    let mut o = clean();
    o.driver.faults.push(fault_at(5046));
    let s = summarize(&o, log, WATCHDOG_MS, PERIOD_NS);
    assert_eq!(without_recorder(missed(&s)), ["faults"]);
    assert!(!s.faults[0].attributed);
    assert_eq!(s.faults[0].preceding.map(|p| p.cycle), Some(5000));

    let mut o = clean();
    o.driver.faults.push(fault_at(9006));
    let s = summarize(&o, log, WATCHDOG_MS, PERIOD_NS);
    assert_eq!(without_recorder(missed(&s)), Vec::<String>::new());
    assert!(s.faults[0].attributed);
    assert_eq!(s.overruns.beyond_watchdog, 1);
}

#[test]
fn rss_growth_shm_files_fds_and_client_failures_each_miss_their_goal() {
    let mut o = clean();
    if let Some(last) = o.samples.last_mut() {
        last.rss_kib += 1100;
    }
    let s = summarize(&o, "", WATCHDOG_MS, PERIOD_NS);
    assert_eq!(
        without_recorder(missed(&s)),
        ["daemon RSS growth after the warm-up"]
    );

    let mut o = clean();
    o.after.shm.insert("rtd_x_leaked".into(), 4096);
    o.after.fds.insert("/dev/shm/rtd_x_leaked".into(), 1);
    let s = summarize(&o, "", WATCHDOG_MS, PERIOD_NS);
    assert_eq!(
        without_recorder(missed(&s)),
        [
            "/dev/shm files of the instance, before and after the clients",
            "daemon fds, before and after the clients"
        ]
    );

    let mut o = clean();
    o.churn.failures.push(ClientFailure {
        who: "viewer 2".into(),
        t_s: 30.0,
        status: "exit 1".into(),
        stderr: "jog: cannot connect".into(),
    });
    let s = summarize(&o, "", WATCHDOG_MS, PERIOD_NS);
    assert_eq!(
        without_recorder(missed(&s)),
        ["clients: every attach, restart and detach worked (no leaked slots)"]
    );
}
