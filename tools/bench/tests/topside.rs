//! End to end test of `rtd-bench topside --duration 1`: the real `rtd --sim`, `rtd-bridge` and the UDP relay,
//! over loopback and between two network namespaces. Every path (state and setpoint, bridge and UDP) of
//! both placements must yield samples with ordered, positive percentiles and ratios; the tether placement
//! must either have figures or say that the kernel lacks `sch_netem`. No timing assertions: the machine is
//! shared.
//!
//! Needs the `rtd` and `rtd-bridge` binaries beside `rtd-bench` (`cargo build -p rtd -p rtd-bridge`;
//! `cargo test --workspace` builds them) or `RTD_BIN` / `RTD_BRIDGE_BIN`, and root with `ip` for the
//! namespaces (without them the test says why and passes, except under CI, where it fails).

use std::process::{Command, Stdio};

use serde_json::Value;

fn positive(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite() && x > 0.0, "{what} = {x}");
    x
}

/// A side must have samples: a path that yields none fails the test.
fn check_side(side: &Value, what: &str) {
    let l = side["latency"]
        .as_object()
        .unwrap_or_else(|| panic!("{what}: no samples: {}", side["error"]));
    positive(&l["count"], &format!("{what} count"));
    let p: Vec<f64> = ["p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"]
        .iter()
        .map(|k| positive(&l[*k], &format!("{what} {k}")))
        .collect();
    assert!(
        p.windows(2).all(|w| w[0] <= w[1]),
        "{what}: percentiles out of order {p:?}"
    );
}

fn check_placement(p: &Value) {
    let name = p["label"].as_str().unwrap_or("?");
    assert!(p["error"].is_null(), "{name}: {}", p["error"]);
    let rows = p["rows"].as_array().expect("rows");
    let paths: Vec<&str> = rows.iter().filter_map(|r| r["path"].as_str()).collect();
    assert_eq!(
        paths,
        [
            "state: cycle end → topside",
            "setpoint: topside send → applying cycle"
        ],
        "{name}"
    );
    for row in rows {
        let what = format!("{name}, {}", row["path"]);
        check_side(&row["udp"], &format!("{what}, UDP"));
        check_side(&row["bridge"], &format!("{what}, bridge"));
        let ratios = row["bridge"]["ratios"].as_array().expect("ratios");
        assert_eq!(ratios.len(), 5, "{what}");
        for r in ratios {
            positive(&r[1], &format!("{what} ratio {}", r[0]));
        }
    }
    let rates = rows[0]["rate_hz"].as_array().expect("state rates");
    for r in rates {
        positive(r, &format!("{name} state rate"));
    }
}

#[test]
fn topside_measures_every_path_of_both_placements() {
    let test = "topside_measures_every_path_of_both_placements";
    let root = nix::unistd::geteuid().is_root();
    let ip = Command::new("ip").arg("-V").output().is_ok();
    let bench = env!("CARGO_BIN_EXE_rtd-bench");
    let rtd = rtd_test_support::daemon::rtd_binary(bench);
    let bridge = std::env::var_os("RTD_BRIDGE_BIN")
        .map_or_else(|| rtd.with_file_name("rtd-bridge"), std::path::PathBuf::from);
    assert!(
        bridge.exists(),
        "{} not found: build it (`cargo build -p rtd-bridge`) or set RTD_BRIDGE_BIN",
        bridge.display()
    );
    let child = Command::new(bench)
        .args(["topside", "--duration", "1", "--json", "--rtd"])
        .arg(&rtd)
        .env("RTD_BRIDGE_BIN", &bridge)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rtd-bench runs");
    let pid = child.id();
    let out = child.wait_with_output().expect("rtd-bench ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rtd-bench topside failed: {stderr}");
    let v: Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("stdout is no JSON ({e}): {stderr}"));
    let placements = v["topside"]["placements"].as_array().expect("topside.placements");
    let by = |kind: &str| {
        placements
            .iter()
            .find(|p| p["placement"] == kind)
            .unwrap_or_else(|| panic!("no {kind} placement"))
    };
    check_placement(by("Loopback"));
    if root && ip {
        check_placement(by("Netns"));
    } else {
        rtd_test_support::skip(test, "the netns placement needs root and ip (iproute2)");
    }
    let tether = by("Tether");
    match tether["error"].as_str() {
        // Not measured: it must say why (the kernel's missing qdisc, or no root for the namespaces).
        Some(e) => assert!(e.contains("sch_netem") || !(root && ip), "tether: {e}"),
        None => check_placement(tether),
    }
    // Nothing left behind: no namespace of this run.
    let ns = Command::new("ip")
        .args(["netns", "list"])
        .output()
        .map(|o| o.stdout)
        .unwrap_or_default();
    let ns = String::from_utf8_lossy(&ns);
    assert!(
        !ns.contains(&format!("rtdbenchv{pid}")) && !ns.contains(&format!("rtdbencht{pid}")),
        "namespaces left: {ns}"
    );
}
