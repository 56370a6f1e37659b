//! `[[joint]]` rules: names, buses, node ids, gear ratio, limits, timeouts, bus voltage, profile, `[joint.sim]`.

use super::*;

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
