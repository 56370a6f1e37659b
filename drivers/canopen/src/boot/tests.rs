use super::*;
use crate::cia402::Mode;
use crate::cob::NodeId;
use crate::nmt::{NmtEffect, NmtSlave};
use crate::sdo::client::SdoErrorKind;
use crate::sdo::server::{ObjectDictionary, SdoServer};
use crate::sdo::{AbortCode, Addr};
use std::collections::BTreeMap;

/// A minimal drive: NMT, an SDO server over a map of values, heartbeat on demand; knobs to abort one
/// object, stay silent after a reset, or report another profile.
struct Drive {
    nmt: NmtSlave,
    sdo: SdoServer,
    od: Od,
    silent: bool,
}

struct Od {
    values: BTreeMap<Addr, Vec<u8>>,
    refuse: Option<(Addr, AbortCode)>,
}

impl ObjectDictionary for Od {
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode> {
        let v = self.values.get(&addr).ok_or(AbortCode::NO_OBJECT)?;
        out[..v.len()].copy_from_slice(v);
        Ok(v.len())
    }
    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode> {
        if let Some((a, code)) = self.refuse
            && a == addr
        {
            return Err(code);
        }
        self.values.insert(addr, data.to_vec());
        Ok(())
    }
}

fn n5() -> NodeId {
    NodeId::new(5).unwrap()
}

impl Drive {
    fn new(device_type: u32) -> Drive {
        let mut values = BTreeMap::new();
        values.insert(Addr::new(0x1000, 0), device_type.to_le_bytes().to_vec());
        Drive {
            nmt: NmtSlave::new(n5()),
            sdo: SdoServer::new(n5()),
            od: Od { values, refuse: None },
            silent: false,
        }
    }

    fn handle(&mut self, frame: &CanFrame) -> Vec<CanFrame> {
        if self.silent {
            return vec![];
        }
        match self.nmt.handle_command(frame) {
            NmtEffect::Reset(_) => return vec![self.nmt.boot_up()],
            NmtEffect::Changed(state) => return vec![heartbeat::encode(n5(), state)],
            NmtEffect::None => {}
        }
        self.sdo.handle_frame(&mut self.od, frame).into_iter().collect()
    }
}

fn config() -> BootConfig {
    BootConfig {
        node: n5(),
        mode: Mode::CyclicSyncTorque,
        sync_period_us: 1000,
        heartbeat_ms: 10,
        master: None,
        timeouts: BootTimeouts::default(),
    }
}

/// Runs the boot against the drive, 1 ms per frame exchanged; returns the end and the frames sent.
fn boot(drive: &mut Drive) -> (BootPoll, Vec<CanFrame>) {
    let mut b = Boot::new(config());
    let mut now = Nanos::ZERO;
    let mut sent = vec![];
    for _ in 0..1000 {
        match b.poll(now) {
            BootPoll::Send(f) => {
                sent.push(f);
                for reply in drive.handle(&f) {
                    now += Nanos::from_millis(1);
                    b.handle_frame(now, &reply);
                }
            }
            BootPoll::Wait(deadline) => now = deadline,
            end => return (end, sent),
        }
    }
    panic!("the boot did not end");
}

#[test]
fn a_drive_boots_with_rtds_map_mode_cycle_and_heartbeat() {
    let mut d = Drive::new(0x0002_0192);
    let (end, sent) = boot(&mut d);
    assert_eq!(end, BootPoll::Done);
    assert_eq!(sent.first().unwrap().to_string(), "000#8205");
    assert_eq!(sent.last().unwrap().to_string(), "000#0105");
    let v = |i, s| d.od.values[&Addr::new(i, s)].clone();
    assert_eq!(v(0x6060, 0), vec![10]);
    assert_eq!(v(0x1006, 0), 1000u32.to_le_bytes());
    assert_eq!(v(0x1017, 0), 10u16.to_le_bytes());
    assert_eq!(v(0x1A00, 0), vec![3]);
    assert_eq!(v(0x1A00, 1), 0x6041_0010u32.to_le_bytes());
    assert_eq!(v(0x1A00, 2), 0x6064_0020u32.to_le_bytes());
    assert_eq!(v(0x1A00, 3), 0x6077_0010u32.to_le_bytes());
    assert_eq!(v(0x1A01, 1), 0x606C_0020u32.to_le_bytes());
    assert_eq!(v(0x1600, 2), 0x6071_0010u32.to_le_bytes());
    assert_eq!(
        v(0x1800, 1),
        0x185u32.to_le_bytes(),
        "TPDO1 valid on its predefined id"
    );
    assert_eq!(v(0x1800, 2), vec![1], "synchronous, every SYNC");
    assert_eq!(v(0x1802, 1), 0x8000_0385u32.to_le_bytes(), "TPDO3 off");
    assert_eq!(v(0x1401, 1), 0x8000_0305u32.to_le_bytes(), "RPDO2 off");
    assert_eq!(sent.len(), 2 + 1 + Boot::new(config()).writes().len());
}

#[test]
fn an_abort_names_node_object_and_code() {
    let mut d = Drive::new(0x0002_0192);
    d.od.refuse = Some((Addr::new(0x6060, 0), AbortCode::INVALID_VALUE));
    let (end, _) = boot(&mut d);
    let BootPoll::Failed(e) = end else {
        panic!("{end:?}")
    };
    assert!(
        matches!(e.kind, BootErrorKind::Sdo(s) if s.kind == SdoErrorKind::Aborted(AbortCode::INVALID_VALUE))
    );
    assert_eq!(
        e.to_string(),
        "CANopen node 5: SDO write of 0x6060:00 (modes of operation) aborted by the drive: \
         0x06090030 (invalid value for parameter (download only)) (writing 0xa, 1 bytes)"
    );
}

#[test]
fn timeouts_and_wrong_profiles_fail_with_their_step() {
    let mut d = Drive::new(0x0002_0192);
    d.silent = true;
    let (end, sent) = boot(&mut d);
    assert_eq!(sent.len(), 1);
    let BootPoll::Failed(e) = end else { panic!() };
    assert_eq!(
        e.kind,
        BootErrorKind::NoBootUp {
            waited: Nanos::from_secs(2)
        }
    );
    assert!(
        e.to_string()
            .starts_with("CANopen node 5: no boot-up message within 2000 ms"),
        "{e}"
    );

    let mut d = Drive::new(0x0000_0191);
    let (end, _) = boot(&mut d);
    let BootPoll::Failed(e) = end else { panic!() };
    assert_eq!(e.kind, BootErrorKind::NotADrive { device_type: 0x191 });
    assert!(e.to_string().contains("names profile 401, not CiA 402"), "{e}");
}

#[test]
fn an_sdo_answer_that_never_comes_times_out_and_is_aborted() {
    let mut b = Boot::new(config());
    assert!(matches!(b.poll(Nanos::ZERO), BootPoll::Send(_)));
    b.handle_frame(Nanos::from_millis(5), &heartbeat::encode(n5(), NmtState::BootUp));
    let BootPoll::Send(read) = b.poll(Nanos::from_millis(5)) else {
        panic!()
    };
    assert_eq!(read.to_string(), "605#4000100000000000");
    assert_eq!(
        b.poll(Nanos::from_millis(6)),
        BootPoll::Wait(Nanos::from_millis(505))
    );
    let BootPoll::Send(abort) = b.poll(Nanos::from_millis(505)) else {
        panic!()
    };
    assert_eq!(abort.to_string(), "605#8000100000000405");
    let BootPoll::Failed(e) = b.poll(Nanos::from_millis(505)) else {
        panic!()
    };
    assert!(matches!(e.kind, BootErrorKind::Sdo(s) if s.kind == SdoErrorKind::Timeout));
    assert_eq!(
        e.to_string(),
        "CANopen node 5: SDO read of 0x1000:00 (device type) got no answer in time"
    );
}

#[test]
fn a_master_watch_writes_the_consumer_heartbeat_time_and_the_abort_connection_option() {
    let master = NodeId::new(127).unwrap();
    let plain = config().writes();
    let watched = BootConfig {
        master: Some(crate::boot::MasterWatch {
            node: master,
            timeout_ms: 50,
        }),
        ..config()
    }
    .writes();
    assert_eq!(watched.len(), plain.len() + 2);
    let at = |a: crate::sdo::Addr| watched.iter().find(|w| w.addr == a).copied();
    let consumer = at(crate::od::CONSUMER_HEARTBEAT_TIME.addr).expect("0x1016:01");
    assert_eq!((consumer.value, consumer.len), (0x007F_0032, 4));
    let abort = at(crate::od::ABORT_CONNECTION.addr).expect("0x6007");
    assert_eq!((abort.value, abort.len), (1, 2), "fault signal, an i16");
    assert!(
        plain
            .iter()
            .all(|w| w.addr.index != 0x1016 && w.addr.index != 0x6007),
        "without a master watch neither is written"
    );
    // Before the mode, as the last of the communication settings.
    let pos = |i: u16| watched.iter().position(|w| w.addr.index == i).unwrap();
    assert!(pos(0x1017) < pos(0x1016) && pos(0x6007) < pos(0x6060));
}
