//! Node creation is bounded (issue 14, defect 1): a daemon or a client whose iceoryx2 node is not made
//! within `IpcConfig::node_timeout` gives up with an error naming the node counter and its owner, instead
//! of waiting forever as iceoryx2 0.10 does on a counter of size 0. A bound of 1 ns stands in for a stuck
//! iceoryx2 (no node is made that fast), so both paths run without damaging anything.

mod ipc_support;

use std::time::{Duration, Instant};

use ipc_support::{daemon, info, unique_config};
use rtd::ipc::{self, Client, ClientError, IpcError, RingCapacities};
use rtd::run::RunError;

#[test]
fn a_daemon_whose_node_is_not_made_in_time_exits_naming_the_counter_and_its_owner() {
    let mut config = unique_config("bound-daemon");
    config.node_timeout = Duration::from_nanos(1);
    let (_rt, rings) = ipc::rings(&RingCapacities::default()).unwrap();
    let t0 = Instant::now();
    let err = ipc::start(&config, &info(1), rings).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    let text = err.to_string();
    assert!(matches!(err, IpcError::NodeTimeout { .. }), "{err:?}");
    assert!(
        text.contains("/dev/shm/") && text.contains("global_mgmt") && text.contains("owner uid"),
        "{text}"
    );
    // A runtime error (exit 1), not a configuration one: the next start checks the counter again.
    assert!(!RunError::Ipc(err).is_config());
}

#[test]
fn a_client_whose_node_is_not_made_in_time_returns_within_its_bound() {
    let config = unique_config("bound-client");
    let (handle, _rt) = daemon(&config, 1);
    let mut impatient = config.clone();
    impatient.node_timeout = Duration::from_nanos(1);
    let t0 = Instant::now();
    let err = Client::connect(&impatient).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    assert!(matches!(err, ClientError::NodeTimeout { .. }), "{err:?}");
    assert!(err.to_string().contains("global_mgmt"), "{err}");
    // With its bound, the same client connects.
    Client::connect(&config).unwrap();
    handle.shutdown().unwrap();
}
