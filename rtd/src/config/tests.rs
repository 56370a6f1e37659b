//! One test per validation rule, the all-violations report, and the shipped files.

use super::*;
use toml::{Table, Value};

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
    let text = include_str!("../../../config/arm-6dof.toml");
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
fn rule_at_least_one_bus_and_joint() {
    let v = violations(|t| {
        t.remove("bus");
        t.remove("joint");
    });
    let keys: Vec<&str> = v.iter().map(|v| v.key.as_str()).collect();
    assert_eq!(keys, ["bus", "joint"]);
}

#[test]
fn rule_bus_names_unique() {
    one_violation("bus[1].name", |t| {
        let b = bus0(t).clone();
        t["bus"].as_array_mut().unwrap().push(Value::Table(b));
    });
}

#[test]
fn rule_bus_names_sized() {
    one_violation("bus[0].name", |t| {
        bus0(t).insert("name".into(), "".into());
        joint0(t).insert("bus".into(), "".into());
    });
}

#[test]
fn rule_bitrate_in_range() {
    one_violation("bus[0].bitrate_bit_s", |t| {
        bus0(t).insert("bitrate_bit_s".into(), 2_000_000.into());
    });
}

#[test]
fn rule_socketcan_interface_name() {
    one_violation("bus[0].transport.interface", |t| {
        // A joint with a [joint.sim] table may not sit on a socketcan bus: drop it to isolate the rule.
        joint0(t).remove("sim");
        bus0(t).insert(
            "transport".into(),
            toml::from_str::<Table>(
                r#"kind = "socketcan"
interface = "a-very-long-interface-name""#,
            )
            .unwrap()
            .into(),
        );
    });
}

#[test]
fn rule_joint_names_unique_and_sized() {
    one_violation("joint[1].name", |t| {
        second_joint(t);
        let j = t["joint"].as_array_mut().unwrap()[1].as_table_mut().unwrap();
        j.insert("name".into(), "wrist".into());
    });
    one_violation("joint[0].name", |t| {
        joint0(t).insert("name".into(), "x".repeat(33).into());
    });
    one_violation("joint[0].name", |t| {
        joint0(t).insert("name".into(), "wr\u{0}ist".into());
    });
}

#[test]
fn rule_joint_bus_exists() {
    let v = one_violation("joint[0].bus", |t| {
        joint0(t).insert("bus".into(), "can9".into());
    });
    assert!(v.message.contains("sim0"), "{v}");
}

#[test]
fn rule_node_ids_in_range() {
    one_violation("joint[0].motor_node", |t| {
        joint0(t).insert("motor_node".into(), 128.into());
    });
    one_violation("joint[0].resolver_node", |t| {
        joint0(t).insert("resolver_node".into(), 0.into());
    });
}

#[test]
fn rule_node_ids_unique_per_bus() {
    // Within one joint.
    one_violation("joint[0].motor_node", |t| {
        joint0(t).insert("motor_node".into(), 1.into());
    });
    // Across joints on the same bus.
    let v = one_violation("joint[1].resolver_node", |t| {
        second_joint(t);
        let j = t["joint"].as_array_mut().unwrap()[1].as_table_mut().unwrap();
        j.insert("resolver_node".into(), 2.into());
    });
    assert!(v.message.contains("joint[0].motor_node"), "{v}");
}

#[test]
fn node_ids_may_repeat_on_different_buses() {
    let mut t = base();
    let mut b = bus0(&mut t).clone();
    b.insert("name".into(), "sim1".into());
    t["bus"].as_array_mut().unwrap().push(Value::Table(b));
    let mut j = joint0(&mut t).clone();
    j.insert("name".into(), "other".into());
    j.insert("bus".into(), "sim1".into());
    t["joint"].as_array_mut().unwrap().push(Value::Table(j));
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert_eq!(c.joints()[1].settings.bus, 1);
}

#[test]
fn rule_gear_ratio_positive_and_finite() {
    one_violation("joint[0].gear_ratio", |t| {
        joint0(t).insert("gear_ratio".into(), (-80.0).into());
    });
    let v = one_violation("joint[0].gear_ratio", |t| {
        joint0(t).insert("gear_ratio".into(), f64::NAN.into());
    });
    assert_eq!(v.value, "NaN");
}

#[test]
fn rule_position_min_below_max() {
    one_violation("joint[0].limits.position_min_rad", |t| {
        let l = joint0(t)["limits"].as_table_mut().unwrap();
        l.insert("position_min_rad".into(), 3.0.into());
        l.insert("position_max_rad".into(), 3.0.into());
    });
}

#[test]
fn rule_positive_limits() {
    for key in ["max_velocity_rad_s", "max_acceleration_rad_s2", "max_current_a"] {
        one_violation(&format!("joint[0].limits.{key}"), |t| {
            joint0(t)["limits"]
                .as_table_mut()
                .unwrap()
                .insert(key.into(), 0.0.into());
        });
        one_violation(&format!("joint[0].limits.{key}"), |t| {
            joint0(t)["limits"]
                .as_table_mut()
                .unwrap()
                .insert(key.into(), f64::INFINITY.into());
        });
    }
}

#[test]
fn rule_following_error_threshold() {
    one_violation("joint[0].following_error.floor_rad", |t| {
        joint0(t)["following_error"]
            .as_table_mut()
            .unwrap()
            .insert("floor_rad".into(), 0.0.into());
    });
    one_violation("joint[0].following_error.per_speed_s", |t| {
        joint0(t)["following_error"]
            .as_table_mut()
            .unwrap()
            .insert("per_speed_s".into(), (-1.0).into());
    });
}

#[test]
fn rule_timeouts_cover_the_period() {
    let v = one_violation("joint[0].feedback_timeout_ms", |t| {
        joint0(t).insert("feedback_timeout_ms".into(), 1.5.into());
    });
    assert!(v.message.contains("2 control periods"), "{v}");
    one_violation("joint[0].command_timeout_ms", |t| {
        joint0(t).insert("command_timeout_ms".into(), f64::NAN.into());
    });
    one_violation("joint[0].watchdog_ms", |t| {
        joint0(t).insert("watchdog_ms".into(), 1.into());
    });
}

#[test]
fn rule_bus_voltage_range_is_ordered_and_on_the_wire() {
    let v = one_violation("joint[0].bus_voltage_max_v", |t| {
        joint0(t).insert("bus_voltage_min_v".into(), 50.0.into());
        joint0(t).insert("bus_voltage_max_v".into(), 45.0.into());
    });
    assert!(v.message.contains("above bus_voltage_min_v"), "{v}");
    one_violation("joint[0].bus_voltage_min_v", |t| {
        joint0(t).insert("bus_voltage_min_v".into(), (-1.0).into());
    });
    one_violation("joint[0].bus_voltage_max_v", |t| {
        joint0(t).insert("bus_voltage_max_v".into(), 1000.0.into());
    });
}

#[test]
fn rule_controller_proper_and_discretizable() {
    // Improper: numerator degree above denominator degree.
    let v = one_violation("joint[0].controller", |t| {
        let c = joint0(t)["controller"].as_table_mut().unwrap();
        c.insert(
            "numerator".into(),
            Value::Array(vec![1.0.into(), 0.0.into(), 0.0.into()]),
        );
        c.insert("denominator".into(), Value::Array(vec![1.0.into(), 1.0.into()]));
    });
    assert!(v.message.contains("K_r"), "{v}");
    // A pole at s = 2/T maps to z = infinity under Tustin: not discretizable at 1 kHz.
    one_violation("joint[0].controller", |t| {
        let c = joint0(t)["controller"].as_table_mut().unwrap();
        c.insert("numerator".into(), Value::Array(vec![1.0.into()]));
        c.insert(
            "denominator".into(),
            Value::Array(vec![1.0.into(), (-2000.0).into()]),
        );
    });
    // Non-finite coefficient.
    one_violation("joint[0].controller", |t| {
        let c = joint0(t)["controller"].as_table_mut().unwrap();
        c.insert("numerator".into(), Value::Array(vec![f64::NAN.into()]));
    });
}

#[test]
fn rule_feedforward_model_positive() {
    one_violation("joint[0].feedforward.inertia_kgm2", |t| {
        joint0(t)["feedforward"]
            .as_table_mut()
            .unwrap()
            .insert("inertia_kgm2".into(), 0.0.into());
    });
    one_violation("joint[0].feedforward.oil_damping_nms_per_rad", |t| {
        joint0(t)["feedforward"]
            .as_table_mut()
            .unwrap()
            .insert("oil_damping_nms_per_rad".into(), (-1e-3).into());
    });
}

#[test]
fn rule_jerk_positive() {
    one_violation("joint[0].profile.jerk_rad_s3", |t| {
        joint0(t).insert(
            "profile".into(),
            toml::from_str::<Table>("shape = \"jerk-limited\"\njerk_rad_s3 = -5.0")
                .unwrap()
                .into(),
        );
    });
}

#[test]
fn rule_sim_plant_only_on_sim_buses() {
    let v = violations(|t| {
        bus0(t).insert(
            "transport".into(),
            toml::from_str::<Table>("kind = \"socketcan\"\ninterface = \"can0\"")
                .unwrap()
                .into(),
        );
    });
    assert_eq!(v.len(), 1, "{v:#?}");
    assert_eq!(v[0].key, "joint[0].sim");
}

#[test]
fn rule_sim_uncertainty_needs_a_seed() {
    one_violation("joint[0].sim.uncertainty_seed", |t| {
        joint0(t)["sim"]
            .as_table_mut()
            .unwrap()
            .insert("uncertainty_rel".into(), 0.1.into());
    });
    one_violation("joint[0].sim.uncertainty_rel", |t| {
        let s = joint0(t)["sim"].as_table_mut().unwrap();
        s.insert("uncertainty_seed".into(), 3.into());
        s.insert("uncertainty_rel".into(), 1.5.into());
    });
}

#[test]
fn rule_period_fits_the_bus_bit_budget() {
    // 12 joints at 125 kbit/s cannot fit in 1 ms.
    let v = violations(|t| {
        bus0(t).insert("bitrate_bit_s".into(), 125_000.into());
        for k in 1..12 {
            let mut j = joint0(t).clone();
            j.insert("name".into(), format!("j{k}").into());
            j.insert("resolver_node".into(), (2 * k + 1).into());
            j.insert("motor_node".into(), (2 * k + 2).into());
            t["joint"].as_array_mut().unwrap().push(Value::Table(j));
        }
    });
    let keys: Vec<&str> = v.iter().map(|v| v.key.as_str()).collect();
    assert_eq!(keys, ["bus[0]", "rx_window_us"], "{v:#?}");
    assert!(v[0].message.contains("lengthen period_us"), "{}", v[0]);
}

#[test]
fn rule_bit_budget_counts_motor_boards_sharing_a_health_slot() {
    // Two joints need SYNC + 6 frames + 1 health frame = 1020 us when their motor boards' health slots
    // differ (nodes 2 and 4), but 1155 us when they share one (nodes 2 and 10): 1100 us fits only the first.
    let two = |motor2: i64| {
        let mut t = base();
        second_joint(&mut t);
        t.insert("period_us".into(), 1100.into());
        t.insert("rx_window_us".into(), 900.into());
        let j = t["joint"].as_array_mut().unwrap()[1].as_table_mut().unwrap();
        j.insert("motor_node".into(), motor2.into());
        validate_table(&t, Mode::Sim)
    };
    two(4).unwrap();
    match two(10) {
        Err(ConfigError::Invalid(v)) => {
            assert_eq!(v.len(), 1, "{v:#?}");
            assert_eq!(v[0].key, "bus[0]");
            assert!(v[0].message.contains("1155 us"), "{}", v[0]);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn rule_rx_window_covers_the_replies() {
    // One joint: SYNC (75 bits) + status + resolver sample + its health frame (3 x 135) = 480 us.
    let v = one_violation("rx_window_us", |t| {
        t.insert("rx_window_us".into(), 400.into());
    });
    assert!(v.message.contains("480 us"), "{v}");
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

/// The default config with its bus turned into CAN over UDP (and the joint's sim plant removed).
fn udp_bus(t: &mut Table, transport: &str) {
    joint0(t).remove("sim");
    bus0(t).insert(
        "transport".into(),
        toml::from_str::<Table>(transport).unwrap().into(),
    );
}

#[test]
fn a_udp_bus_validates_with_its_addresses_and_options() {
    let mut t = base();
    udp_bus(
        &mut t,
        r#"kind = "udp"
           bind = "127.0.0.1:20000"
           remote = "127.0.0.1:20001"
           batching = "until-flush"
           max_datagram = 512"#,
    );
    let c = validate_table(&t, Mode::Hardware).unwrap();
    let Transport::Udp(u) = &c.buses()[0].transport else {
        panic!("not udp: {:?}", c.buses()[0].transport)
    };
    assert_eq!(u.bind, "127.0.0.1:20000".parse().unwrap());
    assert_eq!(u.remote, "127.0.0.1:20001".parse().unwrap());
    assert_eq!(u.options.batching, rtd_can::bus::udp::Batching::UntilFlush);
    assert_eq!(u.options.max_datagram, 512);
    assert!(
        c.to_string()
            .contains("udp 127.0.0.1:20000 -> 127.0.0.1:20001 (until-flush)"),
        "{c}"
    );
}

#[test]
fn udp_addresses_must_parse_and_differ() {
    let v = one_violation("bus[0].transport.bind", |t| {
        udp_bus(
            t,
            r#"kind = "udp"
                      bind = "localhost"
                      remote = "127.0.0.1:20001""#,
        )
    });
    assert_eq!(v.value, "\"localhost\"");
    assert!(v.message.contains("IP:PORT"), "{v:?}");
    let v = one_violation("bus[0].transport.remote", |t| {
        udp_bus(
            t,
            r#"kind = "udp"
                      bind = "127.0.0.1:20000"
                      remote = "127.0.0.1:20000""#,
        )
    });
    assert!(v.message.contains("own frames"), "{v:?}");
    let v = one_violation("bus[0].transport.remote", |t| {
        udp_bus(
            t,
            r#"kind = "udp"
                      bind = "127.0.0.1:20000"
                      remote = "[::1]:20001""#,
        )
    });
    assert!(v.message.contains("address family"), "{v:?}");
}

#[test]
fn udp_batching_and_datagram_size_are_checked() {
    let v = violations(|t| {
        udp_bus(
            t,
            r#"kind = "udp"
                      bind = "127.0.0.1:20000"
                      remote = "127.0.0.1:20001"
                      batching = "sometimes"
                      max_datagram = 17"#,
        )
    });
    let keys: Vec<&str> = v.iter().map(|v| v.key.as_str()).collect();
    assert_eq!(
        keys,
        ["bus[0].transport.batching", "bus[0].transport.max_datagram"],
        "{v:#?}"
    );
    assert!(v[0].message.contains("per-frame"), "{v:?}");
    assert!(v[1].message.contains("18..=65507"), "{v:?}");
}

#[test]
fn a_velocity_limit_the_turn_counting_cannot_follow_is_a_violation_with_the_fix() {
    // 1 kHz, I = 80: the unwrapping follows half a motor turn per cycle; rtd keeps a factor 2 of margin,
    // so 0.5 * (pi / 1 ms) / 80 = 19.635 rad/s at the joint.
    let v = one_violation("joint[0].limits.max_velocity_rad_s", |t| {
        joint0(t)["limits"]
            .as_table_mut()
            .unwrap()
            .insert("max_velocity_rad_s".into(), 25.0.into());
    });
    assert_eq!(v.value, "25");
    assert!(v.message.contains("19.635 rad/s"), "{v:?}");
    assert!(v.message.contains("shorten the period"), "{v:?}");
}

fn observer0(t: &mut Table) -> &mut Table {
    joint0(t)
        .entry("observer")
        .or_insert_with(|| Value::Table(Table::new()))
        .as_table_mut()
        .unwrap()
}

#[test]
fn rule_observer_bandwidth_at_most_one_over_the_period() {
    // 1 kHz: 1/period = 1000 rad/s. Refused above it, with the key, the value and the fix.
    let v = one_violation("joint[0].observer.bandwidth_rad_s", |t| {
        observer0(t).insert("bandwidth_rad_s".into(), 1200.0.into());
    });
    assert_eq!(v.value, "1200", "{v}");
    for part in [
        "1/period",
        "1000 rad/s",
        "period_us = 1000",
        "lower bandwidth_rad_s",
        "delay margin",
    ] {
        assert!(v.message.contains(part), "{part}: {v}");
    }
    // Checked while disabled too, and for values that are no bandwidth at all.
    one_violation("joint[0].observer.bandwidth_rad_s", |t| {
        observer0(t).insert("enabled".into(), false.into());
        observer0(t).insert("bandwidth_rad_s".into(), 1200.0.into());
    });
    for bad in [0.0, -5.0, f64::NAN, f64::INFINITY] {
        one_violation("joint[0].observer.bandwidth_rad_s", |t| {
            observer0(t).insert("bandwidth_rad_s".into(), bad.into());
        });
    }
    // The bound itself is allowed.
    let mut t = base();
    observer0(&mut t).insert("bandwidth_rad_s".into(), 1000.0.into());
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert_eq!(c.joints()[0].settings.observer.bandwidth_rad_s, 1000.0);
    // The same value at 500 Hz (1/period = 500 rad/s) is refused, naming the new bound.
    let v = one_violation("joint[0].observer.bandwidth_rad_s", |t| {
        second_joint(t);
        observer0(t).insert("bandwidth_rad_s".into(), 1000.0.into());
    });
    assert!(v.message.contains("500 rad/s at period_us = 2000"), "{v}");
}

#[test]
fn observer_defaults_section_on_left_out_off_and_capped_at_one_over_the_period() {
    use crate::engine::settings::ObserverSettings;
    // config/sim.toml has the section (enabled, bandwidth left out): on at 800 rad/s at 1 kHz, as the engine's
    // simulated wrist.
    let c = Config::sim_default().unwrap();
    assert_eq!(c.joints()[0].settings.observer, ObserverSettings::paper_default());
    // A section with only a bandwidth is on.
    let mut t = base();
    observer0(&mut t).remove("enabled");
    observer0(&mut t).insert("bandwidth_rad_s".into(), 600.0.into());
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert!(c.joints()[0].settings.observer.enabled);
    // The section left out (a hardware joint that has not opted in): off, bandwidth ready.
    let mut t = base();
    joint0(&mut t).remove("observer");
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert_eq!(c.joints()[0].settings.observer, ObserverSettings::off());
    // At 500 Hz the default bandwidth is capped at 1/period = 500 rad/s rather than refused.
    let mut t = base();
    second_joint(&mut t);
    let c = validate_table(&t, Mode::Sim).unwrap();
    for j in c.joints() {
        assert!(j.settings.observer.enabled);
        assert_eq!(j.settings.observer.bandwidth_rad_s, 500.0);
    }
    // The six-joint hardware example has no observer sections: off everywhere.
    let arm = Config::from_toml_str(include_str!("../../../config/arm-6dof.toml"), Mode::Hardware).unwrap();
    assert!(arm.joints().iter().all(|j| !j.settings.observer.enabled));
    // Switched off explicitly.
    let mut t = base();
    observer0(&mut t).insert("enabled".into(), false.into());
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert!(!c.joints()[0].settings.observer.enabled);
}
