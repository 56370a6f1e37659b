//! Tests of `rtd_ipc::counter`: the name and layout agree with iceoryx2 0.10's, the daemon makes its own
//! counter and remakes a broken one, and a client refuses what would make iceoryx2 wait.

use std::os::unix::fs::PermissionsExt;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString};

use super::*;
use crate::services::{NodeWait, create_node_within};

/// A unique prefix and a scratch root for one test.
fn scratch(tag: &str) -> (PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("rtd-counter-test-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    (dir, format!("rtd_ct{}{tag}_0_", std::process::id()))
}

fn config_for(root: &Path, prefix: &str, counter: &NodeCounter) -> Config {
    let mut c = Config::default();
    c.global
        .set_root_path(&iceoryx2::prelude::Path::new(root.to_str().unwrap().as_bytes()).unwrap());
    c.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    crate::config::use_counter(&mut c, counter).unwrap();
    c
}

fn node(config: &Config) -> Result<iceoryx2::node::Node<crate::services::Svc>, NodeWait> {
    create_node_within("rtd-counter-test", config, Duration::from_secs(3))
}

use core::time::Duration;

fn counter_word(path: &Path) -> u32 {
    let bytes = std::fs::read(path).unwrap();
    u32::from_ne_bytes(bytes[8..12].try_into().unwrap())
}

fn cleanup(dir: &Path, counter: &NodeCounter) {
    let _ = std::fs::remove_file(&counter.path);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn iceoryx2_makes_its_counter_where_and_as_this_module_says() {
    // iceoryx2 itself creates the counter here (nothing made in advance): its name, size and first word
    // must be what `NodeCounter` and `create_counter` assume. It makes it 0666: the reason for this module.
    let (dir, prefix) = scratch("pin");
    let counter = NodeCounter::new(&prefix, "0123456789abcdef".into());
    let _ = std::fs::remove_file(&counter.path);
    let n = node(&config_for(&dir, &prefix, &counter)).unwrap();
    let meta = std::fs::metadata(&counter.path).expect("iceoryx2 made the counter at the computed path");
    assert_eq!(meta.len(), MGMT_LEN);
    assert_eq!(
        meta.mode() & 0o777,
        0o666,
        "iceoryx2 0.10 makes it world-writable"
    );
    let bytes = std::fs::read(&counter.path).unwrap();
    assert_eq!(u64::from_ne_bytes(bytes[..8].try_into().unwrap()), version_word());
    // iceoryx2 leaves the counter's start value uninitialized; each node creation adds one.
    let before = counter_word(&counter.path);
    let m = node(&config_for(&dir, &prefix, &counter)).unwrap();
    assert_eq!(counter_word(&counter.path), before.wrapping_add(1));
    drop((n, m));
    cleanup(&dir, &counter);
}

#[test]
fn the_daemon_makes_a_private_counter_under_a_secret_name_that_iceoryx2_uses() {
    let (dir, prefix) = scratch("own");
    let counter = prepare_daemon(&dir, "own", &prefix).unwrap();
    let key = std::fs::read_to_string(key_path(&dir, "own")).unwrap();
    assert_eq!(key.trim_end().len(), 16);
    assert!(counter.path.to_str().unwrap().contains(key.trim_end()));
    let meta = std::fs::metadata(&counter.path).unwrap();
    assert_eq!(meta.mode() & 0o777, 0o600);
    assert_eq!(meta.len(), MGMT_LEN);
    assert_eq!(
        std::fs::metadata(key_path(&dir, "own")).unwrap().mode() & 0o777,
        0o600
    );
    // iceoryx2 takes it as it is (no re-creation, no chmod back to 0666) and counts on it.
    let n = node(&config_for(&dir, &prefix, &counter)).unwrap();
    assert_eq!(counter_word(&counter.path), 1);
    assert_eq!(std::fs::metadata(&counter.path).unwrap().mode() & 0o777, 0o600);
    // Same key, same counter at the next start; a client accepts it.
    assert_eq!(prepare_daemon(&dir, "own", &prefix).unwrap(), counter);
    assert_eq!(check_client(&dir, "own", &prefix).unwrap(), counter);
    drop(n);
    cleanup(&dir, &counter);
}

#[test]
fn a_truncated_or_overwritten_counter_is_refused_by_a_client_and_remade_by_the_daemon() {
    for (tag, content) in [
        ("trunc", vec![]),
        ("zeros", vec![0u8; 16]),
        ("ones", vec![0xffu8; 16]),
    ] {
        let (dir, prefix) = scratch(tag);
        let counter = prepare_daemon(&dir, tag, &prefix).unwrap();
        std::fs::write(&counter.path, &content).unwrap();
        let err = check_client(&dir, tag, &prefix).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, CounterError::Counter { .. }), "{tag}: {err:?}");
        assert!(
            text.contains(counter.path.to_str().unwrap()) && text.contains("owner uid"),
            "{text}"
        );
        // Without the check iceoryx2 would wait (size 0: forever) or fail; the bound returns either way.
        let started = std::time::Instant::now();
        let waited = create_node_within(
            "rtd-counter-test",
            &config_for(&dir, &prefix, &counter),
            Duration::from_millis(300),
        );
        assert!(waited.is_err(), "{tag}: iceoryx2 accepted a broken counter");
        assert!(
            started.elapsed() < Duration::from_secs(3),
            "{tag}: {:?}",
            started.elapsed()
        );
        // The daemon removes its own broken file and makes a good one under the same key.
        let again = prepare_daemon(&dir, tag, &prefix).unwrap();
        assert_eq!(again, counter);
        assert_eq!(std::fs::metadata(&again.path).unwrap().len(), MGMT_LEN);
        check_client(&dir, tag, &prefix).unwrap();
        node(&config_for(&dir, &prefix, &again)).unwrap();
        cleanup(&dir, &again);
    }
}

#[test]
fn a_client_without_a_key_or_with_a_foreign_writable_key_refuses() {
    let (dir, prefix) = scratch("key");
    assert!(matches!(
        check_client(&dir, "key", &prefix),
        Err(CounterError::KeyMissing { .. })
    ));
    let counter = prepare_daemon(&dir, "key", &prefix).unwrap();
    let key = key_path(&dir, "key");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o666)).unwrap();
    assert!(matches!(
        check_client(&dir, "key", &prefix),
        Err(CounterError::Key { .. })
    ));
    // The daemon replaces a key that others may write (a new name, a new counter).
    let fresh = prepare_daemon(&dir, "key", &prefix).unwrap();
    assert_ne!(fresh, counter);
    assert_eq!(std::fs::metadata(&key).unwrap().mode() & 0o777, 0o600);
    check_client(&dir, "key", &prefix).unwrap();
    let _ = std::fs::remove_file(&counter.path);
    cleanup(&dir, &fresh);
}

/// Root, to hand a file to uid 65534; without it the test cannot run, which fails it under CI.
fn root_or_skip() -> bool {
    if euid() == 0 {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "needs root to chown a file to another user (CI runs as root)"
    );
    eprintln!("skipping: needs root");
    false
}

#[test]
fn a_counter_planted_by_another_user_makes_the_daemon_draw_a_new_key() {
    if !root_or_skip() {
        return;
    }
    let (dir, prefix) = scratch("planted");
    let counter = prepare_daemon(&dir, "planted", &prefix).unwrap();
    // Someone who saw the name in /dev/shm plants it after a reboot (the root, and the key, survived).
    std::fs::remove_file(&counter.path).unwrap();
    std::fs::write(&counter.path, b"").unwrap();
    std::os::unix::fs::chown(&counter.path, Some(65534), Some(65534)).unwrap();
    std::fs::set_permissions(&counter.path, std::fs::Permissions::from_mode(0o666)).unwrap();
    let err = check_client(&dir, "planted", &prefix).unwrap_err();
    assert!(err.to_string().contains("owner uid 65534"), "{err}");
    let fresh = prepare_daemon(&dir, "planted", &prefix).unwrap();
    assert_ne!(fresh.path, counter.path);
    assert_eq!(
        std::fs::metadata(&counter.path).unwrap().uid(),
        65534,
        "the planted file is left alone"
    );
    check_client(&dir, "planted", &prefix).unwrap();
    node(&config_for(&dir, &prefix, &fresh)).unwrap();
    let _ = std::fs::remove_file(&counter.path);
    cleanup(&dir, &fresh);
}
