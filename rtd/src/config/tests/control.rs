//! `[joint.controller]`, `[joint.feedforward]` and `[joint.observer]` rules.

use super::*;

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
    let arm =
        Config::from_toml_str(include_str!("../../../../config/arm-6dof.toml"), Mode::Hardware).unwrap();
    assert!(arm.joints().iter().all(|j| !j.settings.observer.enabled));
    // Switched off explicitly.
    let mut t = base();
    observer0(&mut t).insert("enabled".into(), false.into());
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert!(!c.joints()[0].settings.observer.enabled);
}
