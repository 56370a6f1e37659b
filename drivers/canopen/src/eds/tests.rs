use super::*;
use crate::NodeId;
use crate::boot::BootTimeouts;
use crate::cia402::Mode;

const SIM: &str = include_str!("../../eds/rtd-sim-drive.eds");
const EXAMPLE: &str = include_str!("../../eds/example-servo.eds");

fn config(mode: Mode) -> BootConfig {
    BootConfig {
        node: NodeId::new(5).unwrap(),
        mode,
        sync_period_us: 1000,
        heartbeat_ms: 10,
        master: None,
        timeouts: BootTimeouts::default(),
    }
}

#[test]
fn both_shipped_files_have_what_rtd_maps_and_writes_in_every_mode() {
    for (name, text) in [("rtd-sim-drive.eds", SIM), ("example-servo.eds", EXAMPLE)] {
        let eds = Eds::parse(text).unwrap();
        for mode in [
            Mode::CyclicSyncTorque,
            Mode::CyclicSyncPosition,
            Mode::CyclicSyncVelocity,
        ] {
            let problems = eds.check(&config(mode));
            assert!(problems.is_empty(), "{name} {mode:?}: {problems:?}");
        }
    }
    let eds = Eds::parse(EXAMPLE).unwrap();
    assert_eq!(eds.product.as_deref(), Some("Example 50/5 CAN"));
    assert_eq!(
        eds.entries[&Addr::new(0x1018, 1)].default.as_deref(),
        Some("0x000000FB")
    );
    assert_eq!(parse_number("$NODEID+0x180"), Some(0x180));
    assert_eq!(parse_number("0x80000000+$NODEID+0x280"), Some(0x280));
}

#[test]
fn a_wrong_type_an_unmappable_a_read_only_and_a_missing_object_are_named() {
    let text = SIM
        .replace("[6071]\nParameterName=Target torque\nObjectType=0x7\nDataType=0x0003", "[6071]\nParameterName=Target torque\nObjectType=0x7\nDataType=0x0004")
        .replace("[6064]\nParameterName=Position actual value\nObjectType=0x7\nDataType=0x0004\nAccessType=ro\nDefaultValue=0\nPDOMapping=1", "[6064]\nParameterName=Position actual value\nObjectType=0x7\nDataType=0x0004\nAccessType=ro\nDefaultValue=0\nPDOMapping=0")
        .replace("[1017]\nParameterName=Producer heartbeat time\nObjectType=0x7\nDataType=0x0006\nAccessType=rw", "[1017]\nParameterName=Producer heartbeat time\nObjectType=0x7\nDataType=0x0006\nAccessType=ro")
        .replace("[606C]", "[2999]");
    let problems = Eds::parse(&text).unwrap().check(&config(Mode::CyclicSyncTorque));
    let lines: Vec<String> = problems.iter().map(ToString::to_string).collect();
    assert_eq!(
        lines,
        [
            "0x6064:00 (position actual value): PDOMapping=0 in the EDS, and rtd maps it into a PDO",
            "0x606c:00 (velocity actual value): not in the EDS, and rtd needs it",
            "0x6071:00 (target torque): DataType 0x0004 in the EDS, rtd uses INTEGER16 (0x0003)",
            "0x1017:00 (producer heartbeat time): AccessType=ro in the EDS, and rtd writes it at boot",
        ]
    );
}

#[test]
fn syntax_errors_name_the_line() {
    let e = Eds::parse("[FileInfo]\nFileName=x\ngarbage\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 3: not a [section], key=value or ; comment line"
    );
    let e = Eds::parse("[6040]\nDataType=word\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "[6040] DataType = \"word\" is not a number (decimal, or hex with 0x)"
    );
}
