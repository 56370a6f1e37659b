//! The `jog` binary without a daemon: usage errors (exit 2), a missing daemon (exit 1, fast, clear),
//! completions and the man page.

mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use support::{JOG, jog, stderr, stdout, unique_instance};

#[test]
fn usage_errors_exit_2_with_a_message() {
    for args in [
        &[][..],
        &["frobnicate"],
        &["move"],
        &["move", "abc"],
        &["move", "1", "--vel", "0"],
        &["jog", "nan"],
        &["status", "--instance", "no/slash"],
        &["status", "--timeout", "-1"],
        &["completions", "tcsh"],
    ] {
        let o = Command::new(JOG).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        let err = stderr(&o);
        assert!(
            err.contains("Usage:") || err.contains("error:"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn no_daemon_is_a_clear_error_quickly() {
    let instance = unique_instance("none");
    for args in [
        &["status"][..],
        &["enable"],
        &["move", "1", "--wait"],
        &["watch"],
        &["jog", "0.1"],
    ] {
        let t0 = Instant::now();
        let o = jog(&instance, args);
        let took = t0.elapsed();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {o:?}");
        assert!(took < Duration::from_secs(2), "{args:?} took {took:?}");
        let err = stderr(&o);
        assert!(
            err.contains(&format!("no rtd daemon is running on instance '{instance}'"))
                && err.contains("rtd --sim"),
            "{args:?}: {err}"
        );
    }
    let o = jog(&instance, &["status", "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("no rtd daemon is running"));
}

#[test]
fn completions_and_man_page_are_generated_from_the_parser() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef jog"),
        ("fish", "complete -c jog"),
    ] {
        let o = Command::new(JOG).args(["completions", shell]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{shell}");
        let out = stdout(&o);
        assert!(out.contains(marker), "{shell}: no {marker}");
        for sub in ["status", "watch", "move", "home"] {
            assert!(out.contains(sub), "{shell} completion lacks {sub}");
        }
    }
    let o = Command::new(JOG).arg("man").output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let man = stdout(&o);
    assert!(
        man.starts_with(".ie") || man.contains(".TH jog"),
        "not roff: {}",
        &man[..man.len().min(200)]
    );
    assert!(
        man.contains("\\-\\-instance") && man.contains("\\-\\-json"),
        "options missing"
    );
}
