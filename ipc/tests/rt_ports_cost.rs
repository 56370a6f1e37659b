//! What each RT port call costs with nothing to do (printed; not timed as a pass/fail figure).
use std::time::Instant;

use rtd_ipc::{DaemonSetup, IpcConfig, RtPorts, SidePorts};
use rtd_ipc_types::{CommandReply, DaemonInfo, StateSample};

#[test]
fn idle_port_calls_cost() {
    let dir = std::env::temp_dir().join(format!("rtd-ipc-cost-{}", std::process::id()));
    let config = IpcConfig::new("cost").unwrap().with_root(&dir);
    let setup = DaemonSetup::prepare(&config).unwrap();
    let _side = SidePorts::create(&setup, &DaemonInfo::EMPTY).unwrap();
    let mut rt = RtPorts::create(&setup).unwrap();
    let s = StateSample::ZERO;
    let n = 2000;
    measure(&mut rt, &s, n, "no client");
    let client = rtd_ipc::Client::connect(&config).unwrap();
    let _sub = client.subscribe_state().unwrap();
    let _pubr = client.setpoint_publisher().unwrap();
    let _viewers: Vec<_> = (0..8)
        .map(|_| {
            rtd_ipc::Viewer::connect(&config)
                .unwrap()
                .subscribe_state()
                .unwrap()
        })
        .collect();
    measure(&mut rt, &s, n, "a client, 9 subscribers");
    drop(rt);
    let _ = std::fs::remove_dir_all(&dir);
}

fn measure(rt: &mut RtPorts, s: &StateSample, n: u32, what: &str) {
    let t = Instant::now();
    for _ in 0..n {
        rt.drain_stops(|_| {});
    }
    let stops = t.elapsed() / n;
    let t = Instant::now();
    for _ in 0..n {
        rt.serve_commands(|r| CommandReply::accepted(r.joint));
    }
    let commands = t.elapsed() / n;
    let t = Instant::now();
    for _ in 0..n {
        rt.drain_setpoints(|_| {});
    }
    let setpoints = t.elapsed() / n;
    let t = Instant::now();
    for _ in 0..n {
        rt.publish_state(s);
    }
    let publish = t.elapsed() / n;
    println!(
        "{what}: per call: stops {stops:?}, commands {commands:?}, setpoints {setpoints:?}, publish {publish:?}"
    );
}
