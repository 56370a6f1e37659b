//! Smoke test of `rtd-bench e2e`: a short run against a real `rtd --sim`, checking the output's shape
//! (every path and subscriber count, the baseline and the measured sides, ratios) and that the figures
//! are finite, positive, consistent order statistics. No timing assertions: the machine is shared.
//!
//! Needs the daemon binary beside `rtd-bench` (`cargo build -p rtd --bin rtd`; `cargo test --workspace`
//! builds it) or `RTD_BIN`.

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn rtd_binary() -> PathBuf {
    rtd_test_support::daemon::rtd_binary(env!("CARGO_BIN_EXE_rtd-bench"))
}

fn positive(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite() && x > 0.0, "{what} = {x}");
    x
}

fn check_side(side: &Value, what: &str) -> bool {
    assert!(
        side["name"].as_str().is_some_and(|n| !n.is_empty()),
        "{what}: {side}"
    );
    match side["latency"].as_object() {
        Some(l) => {
            positive(&l["count"], &format!("{what} count"));
            let p: Vec<f64> = ["p50_ns", "p90_ns", "p99_ns", "max_ns"]
                .iter()
                .map(|k| positive(&l[*k], &format!("{what} {k}")))
                .collect();
            assert!(
                p.windows(2).all(|w| w[0] <= w[1]),
                "{what}: percentiles out of order {p:?}"
            );
            true
        }
        None => {
            assert!(
                side["error"].as_str().is_some_and(|e| !e.is_empty()),
                "{what}: neither figures nor error"
            );
            false
        }
    }
}

#[test]
fn e2e_reports_every_path_with_finite_positive_figures_and_ratios() {
    let report = std::env::temp_dir().join(format!("rtd-bench-e2e-smoke-{}.md", std::process::id()));
    let rtd = rtd_binary();
    let out = Command::new(env!("CARGO_BIN_EXE_rtd-bench"))
        .args(["e2e", "--duration", "0.3", "--json", "--rtd"])
        .arg(&rtd)
        .arg("--report")
        .arg(&report)
        .output()
        .expect("rtd-bench runs");
    assert!(
        out.status.success(),
        "rtd-bench e2e failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    let md = std::fs::read_to_string(&report).expect("the markdown report");
    let _ = std::fs::remove_file(&report);
    let e = &v["e2e"];
    let rows = e["rows"].as_array().expect("e2e.rows");
    let state: Vec<&Value> = rows
        .iter()
        .filter(|r| r["path"] == "cycle end → subscriber")
        .collect();
    let subs: Vec<u64> = state.iter().filter_map(|r| r["subscribers"].as_u64()).collect();
    assert_eq!(subs, [1, 4, 16]);
    assert_eq!(
        rows.iter()
            .filter(|r| r["path"] == "command request → reply")
            .count(),
        1
    );
    for row in rows {
        let what = format!("{} ×{}", row["path"], row["subscribers"]);
        assert!(
            check_side(&row["baseline"], &format!("{what} baseline")),
            "{what}: no baseline figures"
        );
        let measured = row["measured"].as_array().expect("measured");
        assert!(!measured.is_empty());
        for m in measured {
            let name = format!("{what} {}", m["name"]);
            if check_side(m, &name) {
                let ratios = m["ratios"].as_array().expect("ratios");
                assert_eq!(ratios.len(), 5, "{name}");
                for r in ratios {
                    positive(&r[1], &format!("{name} ratio {}", r[0]));
                }
            }
        }
        // The daemon side (first) has figures for one subscriber and for commands.
        if row["subscribers"].as_u64().is_none_or(|n| n == 1) {
            assert!(
                measured[0]["latency"].is_object(),
                "{what}: the daemon side failed: {}",
                measured[0]
            );
        }
    }
    assert!(
        state
            .iter()
            .all(|r| r["measured"].as_array().is_some_and(|m| m.len() == 2))
    );
    // The text table has the same rows.
    assert!(md.contains("| path | N | side | p50 µs | p90 µs | p99 µs | max µs | count | lost | ratio p50"));
    assert_eq!(md.matches("| cycle end → subscriber |").count(), 3, "{md}");
    assert!(md.contains("| command request → reply |") && md.contains("eventfd wake-up + publish"));
}
