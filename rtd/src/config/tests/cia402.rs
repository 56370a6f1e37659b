//! `joint.drive = { kind = "cia402", ... }`: its keys, node ids shared with the boards' on a bus, its EDS, and
//! the bus budget of its PDOs.

use super::*;
use crate::engine::cia402::settings::MasterHeartbeat;

/// Joint 0 becomes a CiA 402 drive at `node` (CST, 4096 counts, 0.5 N·m).
fn make_drive(t: &mut Table, node: i64) -> &mut Table {
    let j = joint0(t);
    j.remove("resolver_node");
    j.remove("motor_node");
    let mut d = Table::new();
    d.insert("kind".into(), "cia402".into());
    d.insert("node".into(), node.into());
    d.insert("counts_per_turn".into(), 4096.into());
    d.insert("rated_torque_nm".into(), 0.5.into());
    j.insert("drive".into(), Value::Table(d));
    j["drive"].as_table_mut().unwrap()
}

fn write_eds(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rtd-cia402-eds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// rtd-canopen's EDS of the simulated drive: every object rtd maps and writes, typed and mappable as rtd needs.
const FULL_EDS: &str = include_str!("../../../../drivers/canopen/eds/rtd-sim-drive.eds");

/// `text` without the section `[index]` (up to the next section).
fn drop_section(text: &str, index: &str) -> String {
    let header = format!("[{index}]");
    let mut skip = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            skip = line.eq_ignore_ascii_case(&header);
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// `text` with `key = value` in the section `[index]`.
fn set_key(text: &str, index: &str, key: &str, value: &str) -> String {
    let header = format!("[{index}]");
    let mut inside = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            inside = line.eq_ignore_ascii_case(&header);
        }
        match line.split_once('=') {
            Some((k, _)) if inside && k.trim().eq_ignore_ascii_case(key) => {
                out.push_str(&format!("{key}={value}"))
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

#[test]
fn a_cia402_joint_loads_with_its_defaults() {
    let mut t = base();
    make_drive(&mut t, 5);
    let c = validate_table(&t, Mode::Sim).unwrap();
    let s = &c.joints()[0].settings;
    let DriveSettings::Cia402(d) = s.drive else {
        panic!("{:?}", s.drive)
    };
    assert_eq!((d.node, d.mode, d.counts_per_turn), (5, Cia402Mode::Cst, 4096));
    assert_eq!((s.resolver_node, s.motor_node), (5, 5));
    assert_eq!(d.heartbeat_producer_ms, 10);
    assert_eq!(d.heartbeat_timeout, Duration::from_millis(50));
    assert_eq!(d.pdo_miss_cycles, 1);
    assert_eq!(
        d.master,
        Some(MasterHeartbeat::DEFAULT),
        "rtd's heartbeat, node 127, every 10 ms, 50 ms"
    );
    // The boards' kind is the default, and may be written out.
    let mut t = base();
    let mut d = Table::new();
    d.insert("kind".into(), "boards".into());
    joint0(&mut t).insert("drive".into(), Value::Table(d));
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert_eq!(c.joints()[0].settings.drive, DriveSettings::Boards);
}

#[test]
fn rule_cia402_keys_in_range_with_key_value_and_fix() {
    let v = one_violation("joint[0].drive.mode", |t| {
        make_drive(t, 5).insert("mode".into(), "cyclic".into());
    });
    assert!(v.value.contains("cyclic") && v.message.contains("\"csp\""), "{v}");
    let v = one_violation("joint[0].drive.counts_per_turn", |t| {
        make_drive(t, 5).insert("counts_per_turn".into(), 0.into());
    });
    assert_eq!(v.value, "0");
    one_violation("joint[0].drive.rated_torque_nm", |t| {
        make_drive(t, 5).insert("rated_torque_nm".into(), (-1.0).into());
    });
    one_violation("joint[0].drive.heartbeat_timeout_ms", |t| {
        make_drive(t, 5).insert("heartbeat_timeout_ms".into(), 5.0.into());
    });
    one_violation("joint[0].drive.pdo_miss_cycles", |t| {
        make_drive(t, 5).insert("pdo_miss_cycles".into(), 0.into());
    });
    one_violation("joint[0].drive.node", |t| {
        make_drive(t, 128);
    });
    let v = one_violation("joint[0].drive.enable_timeout_ms", |t| {
        make_drive(t, 5).insert("enable_timeout_ms".into(), 5.0.into());
    });
    assert!(v.message.contains("8 control periods (8 ms"), "{v}");
    let v = one_violation("joint[0].resolver_node", |t| {
        make_drive(t, 5);
        joint0(t).insert("resolver_node".into(), 1.into());
    });
    assert!(v.message.contains("drive.node"), "{v}");
    let v = one_violation("joint[0].motor_node", |t| {
        joint0(t).remove("motor_node");
    });
    assert!(v.message.contains("cia402"), "{v}");
}

#[test]
fn rule_node_ids_unique_per_bus_across_both_protocols() {
    let v = one_violation("joint[1].drive.node", |t| {
        second_joint(t);
        let j = t["joint"].as_array_mut().unwrap()[1].as_table_mut().unwrap();
        j.remove("resolver_node");
        j.remove("motor_node");
        let mut d = Table::new();
        d.insert("kind".into(), "cia402".into());
        d.insert("node".into(), 2.into());
        d.insert("counts_per_turn".into(), 4096.into());
        d.insert("rated_torque_nm".into(), 0.5.into());
        j.insert("drive".into(), Value::Table(d));
    });
    assert!(v.message.contains("joint[0].motor_node"), "{v}");
}

#[test]
fn rule_the_eds_lists_every_mapped_object_as_mappable() {
    let mut t = base();
    let ok = write_eds("full.eds", FULL_EDS);
    make_drive(&mut t, 5).insert("eds".into(), ok.display().to_string().into());
    let c = validate_table(&t, Mode::Sim).unwrap();
    assert_eq!(c.joints()[0].eds.as_deref(), Some(ok.as_path()));

    let no_torque = write_eds("no-torque.eds", &drop_section(FULL_EDS, "6071"));
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), no_torque.display().to_string().into());
    });
    assert!(v.message.contains("0x6071") && v.message.contains("cst"), "{v}");
    // CSP maps the target position instead: this EDS lacks it.
    let no_position = write_eds("no-position.eds", &drop_section(FULL_EDS, "607A"));
    let v = one_violation("joint[0].drive.eds", |t| {
        let d = make_drive(t, 5);
        d.insert("mode".into(), "csp".into());
        d.insert("eds".into(), no_position.display().to_string().into());
    });
    assert!(v.message.contains("0x607a"), "{v}");
    let unmappable = write_eds("unmappable.eds", &set_key(FULL_EDS, "6077", "PDOMapping", "0"));
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), unmappable.display().to_string().into());
    });
    assert!(
        v.message.contains("0x6077") && v.message.contains("PDOMapping=0"),
        "{v}"
    );
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), "/nonexistent/drive.eds".into());
    });
    assert!(v.message.contains("cannot be read"), "{v}");
}

#[test]
fn rule_the_eds_types_and_access_are_what_rtd_maps_and_writes() {
    // Target torque as INTEGER32 (rtd maps 16 bits), modes of operation read-only (rtd writes it at boot): the
    // drive would take the PDO's bytes wrongly or refuse the boot's SDO.
    let wrong_type = write_eds("wrong-type.eds", &set_key(FULL_EDS, "6071", "DataType", "0x0004"));
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), wrong_type.display().to_string().into());
    });
    assert!(v.value.contains("wrong-type.eds"), "{v}");
    assert!(
        v.message.contains("0x6071") && v.message.contains("INTEGER16"),
        "{v}"
    );
    let read_only = write_eds("read-only.eds", &set_key(FULL_EDS, "6060", "AccessType", "ro"));
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), read_only.display().to_string().into());
    });
    assert!(
        v.message.contains("0x6060") && v.message.contains("AccessType=ro"),
        "{v}"
    );
    let not_ini = write_eds("not-ini.eds", "[6040\nPDOMapping=1\n");
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), not_ini.display().to_string().into());
    });
    assert!(v.message.contains("not an EDS"), "{v}");
}

/// Drives `nodes` on the one bus, at `period_us`.
fn drives_on_one_bus(t: &mut Table, period_us: i64, nodes: &[i64]) {
    t.insert("period_us".into(), period_us.into());
    t.insert("rx_window_us".into(), (period_us * 7 / 10).into());
    make_drive(t, nodes[0]);
    for (i, n) in nodes.iter().enumerate().skip(1) {
        let mut j = joint0(t).clone();
        j.insert("name".into(), format!("drive{i}").into());
        j["drive"]
            .as_table_mut()
            .unwrap()
            .insert("node".into(), (*n).into());
        t["joint"].as_array_mut().unwrap().push(Value::Table(j));
    }
}

#[test]
fn rule_the_bus_budget_counts_the_pdo_traffic() {
    // A drive in CST: SYNC 55 + rtd's heartbeat 65, and per drive TPDO1 135 + TPDO2 105 + heartbeat 65 + RPDO 95
    // bits; two fit 1 kHz at 1 Mbit/s (920 us), three do not (1320 us).
    let mut t = base();
    drives_on_one_bus(&mut t, 1000, &[5, 6]);
    validate_table(&t, Mode::Sim).unwrap();
    let v = violations(|t| drives_on_one_bus(t, 1000, &[5, 6, 7]));
    let budget = v.iter().find(|v| v.key == "bus[0]").expect("bus budget");
    assert!(budget.message.contains("1320 us"), "{budget}");
    // At 500 Hz, four fit (1720 us), five do not (2120 us).
    let mut t = base();
    drives_on_one_bus(&mut t, 2000, &[5, 6, 7, 8]);
    validate_table(&t, Mode::Sim).unwrap();
    let v = violations(|t| drives_on_one_bus(t, 2000, &[5, 6, 7, 8, 9]));
    assert!(
        v.iter()
            .any(|v| v.key == "bus[0]" && v.message.contains("2120 us")),
        "{v:#?}"
    );
}

/// The wrist on its boards (node 1, 2) and `drives` CST drives at nodes 5.. on the same bus, at `period_us`.
fn wrist_and_drives(t: &mut Table, period_us: i64, drives: i64) {
    t.insert("period_us".into(), period_us.into());
    t.insert("rx_window_us".into(), (period_us * 7 / 10).into());
    let mut j = joint0(t).clone();
    j.remove("resolver_node");
    j.remove("motor_node");
    let mut d = Table::new();
    d.insert("kind".into(), "cia402".into());
    d.insert("counts_per_turn".into(), 4096.into());
    d.insert("rated_torque_nm".into(), 0.5.into());
    for n in 0..drives {
        let mut j = j.clone();
        j.insert("name".into(), format!("drive{n}").into());
        let mut d = d.clone();
        d.insert("node".into(), (5 + n).into());
        j.insert("drive".into(), Value::Table(d));
        t["joint"].as_array_mut().unwrap().push(Value::Table(j));
    }
}

#[test]
fn a_drive_beside_the_boards_adds_its_pdos_to_their_cycle() {
    // The wrist's boards take 615 us with their SYNC, a CST drive 400 us and rtd's heartbeat 65 us more: 1080 us,
    // over a 1 ms period.
    let v = violations(|t| wrist_and_drives(t, 1000, 1));
    assert!(
        v.iter()
            .any(|v| v.key == "bus[0]" && v.message.contains("1080 us")),
        "{v:#?}"
    );
    // At 500 Hz the wrist and three drives fit (1880 us), four do not (2280 us).
    let mut t = base();
    wrist_and_drives(&mut t, 2000, 3);
    validate_table(&t, Mode::Sim).unwrap();
    let v = violations(|t| wrist_and_drives(t, 2000, 4));
    assert!(
        v.iter()
            .any(|v| v.key == "bus[0]" && v.message.contains("2280 us")),
        "{v:#?}"
    );
}

#[test]
fn the_sim_default_on_cia402_drives_keeps_the_joint_and_takes_the_sim_drives_scaling() {
    let boards = Config::sim_default_with(SimProtocol::Boards).unwrap();
    assert_eq!(boards.joints()[0].settings.drive, DriveSettings::Boards);
    let c = Config::sim_default_with(SimProtocol::Cia402).unwrap();
    let (b, j) = (&boards.joints()[0].settings, &c.joints()[0].settings);
    let DriveSettings::Cia402(d) = j.drive else {
        panic!("{:?}", j.drive)
    };
    let sim = rtd_joint_sim::SimDriveConfig::default();
    assert_eq!((d.node, d.mode), (b.resolver_node, Cia402Mode::Cst));
    assert_eq!(d.counts_per_turn, sim.increments_per_motor_rev);
    assert_eq!(d.rated_torque_nm, f64::from(sim.rated_torque_mnm) / 1000.0);
    // Everything but the drive is the file's.
    assert_eq!(
        (&j.name, j.limits, &j.controller),
        (&b.name, b.limits, &b.controller)
    );
    assert_eq!(c.period(), boards.period());
    assert_eq!(SimProtocol::from_name("cia402"), Some(SimProtocol::Cia402));
    assert_eq!(SimProtocol::from_name("canopen"), None);
}

#[test]
fn rule_canopen_master_keys_with_key_value_and_fix() {
    let canopen = |t: &mut Table, k: &str, v: i64| {
        let c = t.entry("canopen").or_insert_with(|| Value::Table(Table::new()));
        c.as_table_mut().unwrap().insert(k.into(), v.into());
    };
    let mut t = base();
    make_drive(&mut t, 5);
    canopen(&mut t, "master_node", 3);
    canopen(&mut t, "heartbeat_ms", 20);
    let c = validate_table(&t, Mode::Sim).unwrap();
    let DriveSettings::Cia402(d) = c.joints()[0].settings.drive else {
        panic!()
    };
    let m = d.master.unwrap();
    assert_eq!(
        (m.node, m.heartbeat_ms, m.drive_timeout_ms),
        (3, 20, 100),
        "timeout 5 x heartbeat_ms"
    );
    let v = one_violation("canopen.master_node", |t| {
        make_drive(t, 5);
        canopen(t, "master_node", 0);
    });
    assert!(v.value == "0" && v.message.contains("1..=127"), "{v}");
    let v = one_violation("canopen.master_node", |t| {
        make_drive(t, 5);
        canopen(t, "master_node", 5);
    });
    assert!(
        v.message.contains("joint[0]") && v.message.contains("node id"),
        "{v}"
    );
    let v = one_violation("canopen.heartbeat_ms", |t| {
        t.insert("period_us".into(), 2000.into());
        t.insert("rx_window_us".into(), 1000.into());
        make_drive(t, 5);
        canopen(t, "heartbeat_ms", 1);
        canopen(t, "drive_timeout_ms", 50);
    });
    assert!(v.message.contains("one control period (2 ms)"), "{v}");
    let v = one_violation("canopen.drive_timeout_ms", |t| {
        make_drive(t, 5);
        canopen(t, "drive_timeout_ms", 10);
    });
    assert!(
        v.value == "10" && v.message.contains("longer than canopen.heartbeat_ms (10 ms)"),
        "{v}"
    );
    // A board with rtd's node id on a bus without drives is no conflict.
    let mut t = base();
    canopen(&mut t, "master_node", 1);
    validate_table(&t, Mode::Sim).unwrap();
    // The drive's EDS must list both objects the boot writes for it.
    let no_consumer = write_eds(
        "no-1016.eds",
        &drop_section(&drop_section(FULL_EDS, "1016sub1"), "1016"),
    );
    let v = one_violation("joint[0].drive.eds", |t| {
        make_drive(t, 5).insert("eds".into(), no_consumer.display().to_string().into());
    });
    assert!(v.message.contains("0x1016"), "{v}");
}

/// The quarter-turn rule is the resolver's (its 16-bit angle is unwrapped the short way round): at 1 kHz and I = 80
/// the boards' joint is refused above 19.63 rad/s at its key, a drive's joint is not (its 32-bit position actual
/// gives each move whole).
#[test]
fn rule_the_quarter_turn_velocity_limit_is_the_boards_not_a_drives() {
    let fast = |t: &mut Table| {
        joint0(t)["limits"]
            .as_table_mut()
            .unwrap()
            .insert("max_velocity_rad_s".into(), 40.0.into());
    };
    let v = one_violation("joint[0].limits.max_velocity_rad_s", fast);
    assert!(
        v.message.contains("<= 19.635 rad/s") && v.message.contains("quarter turn"),
        "{v}"
    );
    let mut t = base();
    make_drive(&mut t, 5);
    fast(&mut t);
    validate_table(&t, Mode::Sim).unwrap();
}
