//! Issue 14's two configuration budgets: `[joint.limits]` `unhomed_travel_rad` and `[rt]` `overrun_budget`,
//! `overrun_stall_ms`, `overrun_window_ms`: their defaults reach the engine, and each rule reports key, value and fix.

use core::time::Duration;

use rtd::config::{Config, ConfigError, Mode, SIM_DEFAULT_TOML, Violation};
use rtd::engine::OverrunBudget;
use toml::{Table, Value};

fn base() -> Table {
    toml::from_str(SIM_DEFAULT_TOML).unwrap()
}

fn limits(t: &mut Table) -> &mut Table {
    t["joint"].as_array_mut().unwrap()[0].as_table_mut().unwrap()["limits"]
        .as_table_mut()
        .unwrap()
}

fn rt(t: &mut Table) -> &mut Table {
    t["rt"].as_table_mut().unwrap()
}

fn validate(t: &Table) -> Result<Config, ConfigError> {
    Config::from_toml_str(&toml::to_string(t).unwrap(), Mode::Sim)
}

fn one_violation(edit: impl FnOnce(&mut Table)) -> Violation {
    let mut t = base();
    edit(&mut t);
    match validate(&t) {
        Err(ConfigError::Invalid(v)) if v.len() == 1 => v[0].clone(),
        other => panic!("expected one violation, got {other:?}"),
    }
}

#[test]
fn the_defaults_reach_the_engine() {
    let mut t = base();
    limits(&mut t).remove("unhomed_travel_rad");
    rt(&mut t).remove("overrun_budget");
    rt(&mut t).remove("overrun_window_ms");
    rt(&mut t).remove("overrun_stall_ms");
    let settings = validate(&t).unwrap().engine_settings().clone();
    assert_eq!(
        settings.joints[0].limits.unhomed_travel_rad,
        core::f64::consts::PI
    );
    assert_eq!(settings.overrun_budget, OverrunBudget::DEFAULT);
    assert_eq!(
        Config::sim_default().unwrap().engine_settings().overrun_budget,
        OverrunBudget::DEFAULT,
        "config/sim.toml spells out the defaults"
    );
    // Narrow soft limits cap the default travel at their width.
    limits(&mut t).insert("position_min_rad".into(), Value::Float(0.0));
    limits(&mut t).insert("position_max_rad".into(), Value::Float(1.0));
    let settings = validate(&t).unwrap().engine_settings().clone();
    assert_eq!(settings.joints[0].limits.unhomed_travel_rad, 1.0);
    // Given values are used.
    rt(&mut t).insert("overrun_budget".into(), Value::Integer(2));
    rt(&mut t).insert("overrun_window_ms".into(), Value::Float(250.0));
    limits(&mut t).insert("unhomed_travel_rad".into(), Value::Float(0.5));
    let settings = validate(&t).unwrap().engine_settings().clone();
    assert_eq!(settings.joints[0].limits.unhomed_travel_rad, 0.5);
    assert_eq!(
        settings.overrun_budget,
        OverrunBudget {
            max_overruns: 2,
            max_stalled: Duration::from_millis(125),
            window: Duration::from_millis(250)
        },
        "the stalled time defaults to half the window given"
    );
    rt(&mut t).insert("overrun_stall_ms".into(), Value::Float(40.0));
    let settings = validate(&t).unwrap().engine_settings().clone();
    assert_eq!(settings.overrun_budget.max_stalled, Duration::from_millis(40));
}

#[test]
fn an_unhomed_travel_beyond_the_soft_limits_or_not_positive_is_refused() {
    for bad in [0.0, -1.0, 20.5, f64::NAN, f64::INFINITY] {
        let v = one_violation(|t| {
            limits(t).insert("unhomed_travel_rad".into(), Value::Float(bad));
        });
        assert_eq!(v.key, "joint[0].limits.unhomed_travel_rad", "{v}");
        assert!(
            v.message.contains("at most the width of the soft limits") && v.message.contains("20 rad"),
            "{v}"
        );
    }
}

#[test]
fn an_overrun_budget_outside_its_range_is_refused() {
    for bad in [0, -3, 64, 1_000_000] {
        let v = one_violation(|t| {
            rt(t).insert("overrun_budget".into(), Value::Integer(bad));
        });
        assert_eq!(
            (v.key.as_str(), v.value.clone()),
            ("rt.overrun_budget", bad.to_string()),
            "{v}"
        );
        assert!(v.message.contains("1..=63"), "{v}");
    }
    for bad in [0.0, -5.0, 1e9, f64::NAN] {
        let v = one_violation(|t| {
            rt(t).insert("overrun_window_ms".into(), Value::Float(bad));
        });
        assert_eq!(v.key, "rt.overrun_window_ms", "{v}");
    }
    for bad in [0.0, -5.0, 1e9, f64::NAN, f64::INFINITY] {
        let v = one_violation(|t| {
            rt(t).insert("overrun_stall_ms".into(), Value::Float(bad));
        });
        assert_eq!(v.key, "rt.overrun_stall_ms", "{v}");
        assert!(v.message.contains("> 0"), "{v}");
    }
}

#[test]
fn a_window_too_short_to_ever_exceed_the_budget_is_refused_with_the_fix() {
    // Budget 5 at 1 kHz: 6 overruns take at least 12 ms.
    let v = one_violation(|t| {
        rt(t).insert("overrun_budget".into(), Value::Integer(5));
        rt(t).insert("overrun_window_ms".into(), Value::Float(11.0));
    });
    assert_eq!(
        (v.key.as_str(), v.value.as_str()),
        ("rt.overrun_window_ms", "11"),
        "{v}"
    );
    assert!(
        v.message.contains("at least 12 ms") && v.message.contains("lower the budget"),
        "{v}"
    );
    let mut t = base();
    rt(&mut t).insert("overrun_budget".into(), Value::Integer(5));
    rt(&mut t).insert("overrun_window_ms".into(), Value::Float(12.0));
    validate(&t).unwrap();
}

/// A slow loop without the keys: the default window lengthens to the shortest that can trip (the VM's
/// 20 ms configuration was refused with "must be at least 280 ms" for a key it never set).
#[test]
fn a_slow_loop_without_the_keys_gets_a_window_long_enough_to_trip() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/vm/vcan.toml");
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.contains("period_us = 20000") && !text.contains("overrun_window_ms"),
        "{path} changed"
    );
    let cfg = Config::from_toml_str(&text, Mode::Hardware).unwrap_or_else(|e| panic!("{path}: {e}"));
    let budget = cfg.engine_settings().overrun_budget;
    assert_eq!(budget.max_overruns, OverrunBudget::DEFAULT.max_overruns);
    assert_eq!(budget.window, Duration::from_millis(280));
    assert_eq!(budget.max_stalled, Duration::from_millis(140), "half the window");
}
