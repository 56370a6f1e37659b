//! The rules the engine owns (`engine::valid`: node ids, the soft limits' order, the receive window, the
//! overrun budget) are checked once: a bad value gives the same words from `--check-config` (a
//! `Violation` at the TOML key) as from `EngineSettings::validate` on the settings (a `SettingsViolation` at
//! the field path), and the file's check shows the value as the file wrote it.

use super::*;
use crate::engine::{EngineSettings, FieldPath, JointField};

/// The default settings with `edit` applied, validated by the engine: its only violation.
fn engine_violation(edit: impl FnOnce(&mut EngineSettings)) -> crate::engine::SettingsViolation {
    let mut s = Config::sim_default()
        .unwrap()
        .engine_settings()
        .settings()
        .clone();
    edit(&mut s);
    let mut v = s.validate().expect_err("the engine refuses it").0;
    assert_eq!(v.len(), 1, "{v:#?}");
    v.remove(0)
}

/// The file's violation at `key` and the engine's at `path` say the same, and the file's shows `value`.
fn same_words(
    key: &str,
    value: &str,
    edit_file: impl FnOnce(&mut Table),
    path: FieldPath,
    edit_settings: impl FnOnce(&mut EngineSettings),
) {
    let file = one_violation(key, edit_file);
    let engine = engine_violation(edit_settings);
    assert_eq!(engine.path, path, "{engine}");
    assert_eq!(
        file.message,
        engine.problem.to_string(),
        "file: {file}\nengine: {engine}"
    );
    assert_eq!(file.value, value, "{file}");
}

fn at(field: JointField) -> FieldPath {
    FieldPath::Joint { index: 0, field }
}

#[test]
fn a_node_id_outside_1_to_127_reads_the_same_from_the_file_and_the_engine() {
    for (bad, settings) in [(0i64, 0u8), (128, 128), (300, 0), (-1, 0)] {
        same_words(
            "joint[0].resolver_node",
            &bad.to_string(),
            |t| {
                joint0(t).insert("resolver_node".into(), bad.into());
            },
            at(JointField::ResolverNode),
            |s| s.joints[0].resolver_node = settings,
        );
    }
}

#[test]
fn a_node_id_used_twice_on_a_bus_reads_the_same_from_the_file_and_the_engine() {
    // config/sim.toml's joint: resolver 1, motor 2.
    same_words(
        "joint[0].motor_node",
        "1",
        |t| {
            joint0(t).insert("motor_node".into(), 1.into());
        },
        at(JointField::MotorNode),
        |s| s.joints[0].motor_node = 1,
    );
}

#[test]
fn soft_limits_out_of_order_read_the_same_from_the_file_and_the_engine() {
    same_words(
        "joint[0].limits.position_min_rad",
        "2",
        |t| {
            let limits = joint0(t)["limits"].as_table_mut().unwrap();
            limits.insert("position_min_rad".into(), 2.0.into());
            limits.insert("position_max_rad".into(), 1.0.into());
            // The unhomed travel must fit the limits' width; left out, it is the default.
            limits.remove("unhomed_travel_rad");
        },
        at(JointField::PositionLimits),
        |s| {
            s.joints[0].limits.position_min_rad = 2.0;
            s.joints[0].limits.position_max_rad = 1.0;
        },
    );
}

#[test]
fn a_receive_window_outside_the_period_reads_the_same_from_the_file_and_the_engine() {
    for us in [0u64, 1000, 5000] {
        same_words(
            "rx_window_us",
            &us.to_string(),
            |t| {
                t.insert("period_us".into(), 1000.into());
                t.insert("rx_window_us".into(), i64::try_from(us).unwrap().into());
            },
            FieldPath::RxWindow,
            |s| s.rx_window = Duration::from_micros(us),
        );
    }
}

#[test]
fn an_overrun_budget_outside_its_range_reads_the_same_from_the_file_and_the_engine() {
    for (bad, settings) in [(0i64, 0u32), (64, 64), (-3, 0)] {
        same_words(
            "rt.overrun_budget",
            &bad.to_string(),
            |t| {
                let rt = t.entry("rt").or_insert(Value::Table(Table::new()));
                rt.as_table_mut()
                    .unwrap()
                    .insert("overrun_budget".into(), bad.into());
            },
            FieldPath::OverrunBudget,
            |s| s.overrun_budget.max_overruns = settings,
        );
    }
    same_words(
        "rt.overrun_window_ms",
        "0",
        |t| {
            let rt = t.entry("rt").or_insert(Value::Table(Table::new()));
            rt.as_table_mut()
                .unwrap()
                .insert("overrun_window_ms".into(), 0.0.into());
        },
        FieldPath::OverrunWindow,
        |s| s.overrun_budget.window = Duration::ZERO,
    );
}
