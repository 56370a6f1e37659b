//! `[[bus]]` rules: names, bit rates, transports (SocketCAN, UDP, TCP) and the bit budget.

use super::*;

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
fn a_tcp_bus_validates_as_listener_or_client() {
    let mut t = base();
    udp_bus(&mut t, "kind = \"tcp\"\nlisten = \"127.0.0.1:20010\"");
    let c = validate_table(&t, Mode::Hardware).unwrap();
    let Transport::Tcp(tcp) = &c.buses()[0].transport else {
        panic!("not tcp: {:?}", c.buses()[0].transport)
    };
    assert_eq!(tcp.role, TcpRole::Listen("127.0.0.1:20010".parse().unwrap()));
    assert_eq!(tcp.timeout, Duration::from_secs(10));
    assert!(
        c.to_string().contains("tcp (cannelloni) listen 127.0.0.1:20010"),
        "{c}"
    );
    let mut t = base();
    udp_bus(
        &mut t,
        "kind = \"tcp\"\nconnect = \"[::1]:20010\"\ntimeout_ms = 500",
    );
    let c = validate_table(&t, Mode::Hardware).unwrap();
    let Transport::Tcp(tcp) = &c.buses()[0].transport else {
        panic!("not tcp")
    };
    assert_eq!(tcp.role, TcpRole::Connect("[::1]:20010".parse().unwrap()));
    assert_eq!(tcp.timeout, Duration::from_millis(500));
}

#[test]
fn rule_tcp_needs_one_address_that_parses_and_a_timeout_in_range() {
    let v = one_violation("bus[0].transport.listen", |t| {
        udp_bus(t, "kind = \"tcp\"\nlisten = \"localhost:20010\"")
    });
    assert_eq!(v.value, "\"localhost:20010\"");
    assert!(v.message.contains("IP:PORT"), "{v}");
    let v = one_violation("bus[0].transport", |t| udp_bus(t, "kind = \"tcp\""));
    assert!(
        v.message.contains("listen") && v.message.contains("connect"),
        "{v}"
    );
    let v = one_violation("bus[0].transport.connect", |t| {
        udp_bus(
            t,
            "kind = \"tcp\"\nlisten = \"127.0.0.1:1\"\nconnect = \"127.0.0.1:2\"",
        )
    });
    assert!(v.message.contains("not both"), "{v}");
    let v = one_violation("bus[0].transport.timeout_ms", |t| {
        udp_bus(t, "kind = \"tcp\"\nlisten = \"127.0.0.1:1\"\ntimeout_ms = 0")
    });
    assert_eq!(v.value, "0");
    assert!(v.message.contains("1..=600000 ms"), "{v}");
}
