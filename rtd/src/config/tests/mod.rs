//! One test per validation rule, the all-violations report, and the shipped files: the shared helpers,
//! the shipped files and the whole-file rules here; `[[bus]]`, `[[joint]]` and the control sections' rules
//! in [`buses`], [`joints`] and [`control`].

use super::*;
use toml::{Table, Value};

mod buses;
mod cia402;
mod control;
mod engine_rules;
mod joints;

fn base() -> Table {
    toml::from_str(SIM_DEFAULT_TOML).unwrap()
}

fn joint0(t: &mut Table) -> &mut Table {
    t["joint"].as_array_mut().unwrap()[0].as_table_mut().unwrap()
}

fn bus0(t: &mut Table) -> &mut Table {
    t["bus"].as_array_mut().unwrap()[0].as_table_mut().unwrap()
}

fn validate_table(t: &Table, mode: Mode) -> Result<Config, ConfigError> {
    Config::from_toml_str(&toml::to_string(t).unwrap(), mode)
}

/// The violations of a modified default config; panics if it was accepted or failed to parse.
fn violations(edit: impl FnOnce(&mut Table)) -> Vec<Violation> {
    let mut t = base();
    edit(&mut t);
    match validate_table(&t, Mode::Sim) {
        Err(ConfigError::Invalid(v)) => v,
        other => panic!("expected violations, got {other:?}"),
    }
}

/// Asserts exactly one violation, at `key`.
fn one_violation(key: &str, edit: impl FnOnce(&mut Table)) -> Violation {
    let v = violations(edit);
    assert_eq!(v.len(), 1, "{v:#?}");
    assert_eq!(v[0].key, key, "{v:#?}");
    v[0].clone()
}

/// Adds a second joint on the same bus, at 500 Hz so that two joints fit the bus.
fn second_joint(t: &mut Table) {
    t.insert("period_us".into(), 2000.into());
    t.insert("rx_window_us".into(), 1200.into());
    let mut j = joint0(t).clone();
    j.insert("name".into(), "wrist2".into());
    j.insert("resolver_node".into(), 3.into());
    j.insert("motor_node".into(), 4.into());
    t["joint"].as_array_mut().unwrap().push(Value::Table(j));
}

#[test]
fn the_shipped_sim_config_validates() {
    let c = Config::sim_default().unwrap();
    assert_eq!(c.period(), Duration::from_millis(1));
    assert_eq!(c.joints().len(), 1);
    assert_eq!(c.rt().strictness, Strictness::Warn);
    assert!(matches!(c.buses()[0].transport, Transport::Sim { .. }));
    let j = &c.joints()[0];
    assert_eq!(j.settings.controller, rtd_control::TransferFunction::paper_kr());
    assert_eq!(j.sim.unwrap().oil_loss, OilCase::Dry);
    assert_eq!(
        c.state_file(),
        None,
        "the per-instance default, not a file in the working directory"
    );
}

#[test]
fn the_shipped_sim_config_matches_the_engine_default() {
    // config/sim.toml and the engine's paper_sim() describe the same joint: one source would be better,
    // but the engine's default is code and the file is documentation; this pins them together.
    let c = Config::sim_default().unwrap();
    assert_eq!(
        c.engine_settings().settings(),
        &crate::engine::EngineSettings::paper_sim()
    );
}

#[test]
fn the_shipped_six_joint_arm_validates() {
    let text = include_str!("../../../../config/arm-6dof.toml");
    let c = Config::from_toml_str(text, Mode::Hardware).unwrap();
    assert_eq!(c.joints().len(), 6);
    assert_eq!(c.buses().len(), 2);
    assert_eq!(c.rt().strictness, Strictness::Fail);
    for (i, bus) in c.buses().iter().enumerate() {
        assert!(matches!(bus.transport, Transport::SocketCan { .. }));
        assert_eq!(c.joints().iter().filter(|j| j.settings.bus == i).count(), 3);
    }
    assert!(c.joints().iter().all(|j| j.sim.is_none()));
}

#[test]
fn strictness_defaults_to_warn_only_under_sim() {
    let mut t = base();
    t["rt"].as_table_mut().unwrap().remove("strictness");
    assert_eq!(
        validate_table(&t, Mode::Sim).unwrap().rt().strictness,
        Strictness::Warn
    );
    assert_eq!(
        validate_table(&t, Mode::Hardware).unwrap().rt().strictness,
        Strictness::Fail
    );
}

#[test]
fn defaults_fill_optional_keys() {
    let text = r#"
        [[bus]]
        name = "b"
        transport = { kind = "sim" }
        [[joint]]
        name = "j"
        bus = "b"
        resolver_node = 1
        motor_node = 2
        gear_ratio = 80
        limits = { position_min_rad = -1, position_max_rad = 1, max_velocity_rad_s = 1,
                   max_acceleration_rad_s2 = 1, max_current_a = 1 }
    "#;
    let c = Config::from_toml_str(text, Mode::Hardware).unwrap();
    assert_eq!(c.period(), Duration::from_millis(1));
    assert_eq!(c.rx_window(), Duration::from_micros(500));
    assert_eq!(c.rt().thread.priority, 80);
    assert_eq!(c.state_file(), None);
    let s = &c.joints()[0].settings;
    assert_eq!(s.watchdog_ms, 20);
    assert_eq!(s.feedback_timeout, Duration::from_millis(10));
    assert_eq!(s.controller, rtd_control::TransferFunction::paper_kr());
    assert!(s.feedforward);
}

#[test]
fn unknown_keys_are_rejected_with_their_name() {
    let mut t = base();
    joint0(&mut t)["limits"]
        .as_table_mut()
        .unwrap()
        .insert("max_speed".into(), 1.0.into());
    match validate_table(&t, Mode::Sim) {
        Err(ConfigError::Parse(m)) => assert!(m.contains("max_speed"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_transport_kinds_are_rejected() {
    let mut t = base();
    bus0(&mut t)["transport"]
        .as_table_mut()
        .unwrap()
        .insert("kind".into(), "carrier-pigeon".into());
    assert!(matches!(
        validate_table(&t, Mode::Sim),
        Err(ConfigError::Parse(_))
    ));
}

#[test]
fn rule_period_in_range() {
    let v = one_violation("period_us", |t| {
        t.insert("period_us".into(), 50.into());
        t.insert("rx_window_us".into(), 20.into());
    });
    assert_eq!(v.value, "50");
}

#[test]
fn rule_rx_window_inside_the_period() {
    one_violation("rx_window_us", |t| {
        t.insert("rx_window_us".into(), 1000.into());
    });
}

#[test]
fn rule_priority_in_range() {
    one_violation("rt.priority", |t| {
        t["rt"]
            .as_table_mut()
            .unwrap()
            .insert("priority".into(), 0.into());
    });
    one_violation("rt.priority", |t| {
        t["rt"]
            .as_table_mut()
            .unwrap()
            .insert("priority".into(), 100.into());
    });
}

#[test]
fn rule_cpu_affinity_valid_and_unique() {
    one_violation("rt.cpu_affinity[0]", |t| {
        t["rt"]
            .as_table_mut()
            .unwrap()
            .insert("cpu_affinity".into(), Value::Array(vec![(-1).into()]));
    });
    one_violation("rt.cpu_affinity[1]", |t| {
        t["rt"]
            .as_table_mut()
            .unwrap()
            .insert("cpu_affinity".into(), Value::Array(vec![1.into(), 1.into()]));
    });
}

#[test]
fn the_report_lists_every_violation_with_key_and_value() {
    let v = violations(|t| {
        t.insert("period_us".into(), 5.into());
        t["rt"]
            .as_table_mut()
            .unwrap()
            .insert("priority".into(), 200.into());
        let j = joint0(t);
        j.insert("gear_ratio".into(), 0.0.into());
        j.insert("motor_node".into(), 1.into());
        j["limits"]
            .as_table_mut()
            .unwrap()
            .insert("max_current_a".into(), f64::NAN.into());
    });
    let keys: Vec<&str> = v.iter().map(|v| v.key.as_str()).collect();
    for k in [
        "period_us",
        "rt.priority",
        "joint[0].gear_ratio",
        "joint[0].motor_node",
        "joint[0].limits.max_current_a",
    ] {
        assert!(keys.contains(&k), "{k} missing from {keys:?}");
    }
    let text = ConfigError::Invalid(v.clone()).to_string();
    assert!(
        text.starts_with(&format!("{} configuration error(s)", v.len())),
        "{text}"
    );
    assert!(
        text.contains("rt.priority = 200: must be within 1..=99"),
        "{text}"
    );
    assert!(text.contains("joint[0].limits.max_current_a = NaN"), "{text}");
}

#[test]
fn the_summary_names_buses_and_joints() {
    let s = Config::sim_default().unwrap().to_string();
    assert!(s.contains("period 1000 us (1000.0 Hz)"), "{s}");
    assert!(s.contains("bus sim0: sim"), "{s}");
    assert!(
        s.contains("joint wrist: bus sim0, resolver node 1, motor node 2"),
        "{s}"
    );
}
