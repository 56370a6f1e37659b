//! The CiA 402 boot at startup (`rtd::run::boot`) against a node built from rtd-canopen's NMT slave and SDO
//! server: every drive of the configuration is reset, configured and started; an SDO abort is a startup error
//! naming the joint, the bus, the node and the object, and counts as a configuration error (exit 2); a drive that
//! never answers is a bounded error (exit 1).

use core::time::Duration;
use std::collections::VecDeque;
use std::sync::Arc;

use rtd::config::{Config, Mode};
use rtd::run::boot::boot_drives;
use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_canopen::boot::BootTimeouts;
use rtd_canopen::cob::NodeId;
use rtd_canopen::heartbeat;
use rtd_canopen::nmt::{NmtEffect, NmtSlave, NmtState};
use rtd_canopen::sdo::server::{ObjectDictionary, SdoServer};
use rtd_canopen::sdo::{AbortCode, Addr};
use rtd_time::{Clock, ManualClock, Nanos};

/// The drive's dictionary: the device type answers 402, every write is taken (and recorded) but `refuse`'s.
struct Dictionary {
    refuse: Option<u16>,
    written: Vec<(Addr, Vec<u8>)>,
}

impl ObjectDictionary for Dictionary {
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode> {
        match addr.index {
            0x1000 => {
                out[..4].copy_from_slice(&0x0002_0192u32.to_le_bytes());
                Ok(4)
            }
            _ => Err(AbortCode::NO_OBJECT),
        }
    }

    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode> {
        if Some(addr.index) == self.refuse {
            return Err(AbortCode::NOT_MAPPABLE);
        }
        self.written.push((addr, data.to_vec()));
        Ok(())
    }
}

/// One bus with one CANopen node (or none answering, `silent`); it moves the manual clock 1 ms per wait.
struct NodeBus {
    node: NodeId,
    nmt: NmtSlave,
    sdo: SdoServer,
    od: Dictionary,
    rx: VecDeque<CanFrame>,
    clock: Arc<ManualClock>,
    silent: bool,
    /// Another master's CANopen SYNC arrives after the boot-up.
    foreign_sync: bool,
}

impl CanBus for NodeBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if self.silent {
            return Ok(());
        }
        match self.nmt.handle_command(frame) {
            NmtEffect::Reset(_) => {
                self.rx.push_back(self.nmt.boot_up());
                if self.foreign_sync {
                    self.rx.push_back(rtd_canopen::sync::encode(None));
                }
            }
            NmtEffect::Changed(NmtState::Operational) => {
                self.rx
                    .push_back(heartbeat::encode(self.node, NmtState::Operational));
            }
            _ => {}
        }
        if let Some(reply) = self.sdo.handle_frame(&mut self.od, frame) {
            self.rx.push_back(reply);
        }
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        Ok(self.rx.pop_front().map(BusEvent::Frame))
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        if self.rx.is_empty() {
            self.clock.advance_by(timeout);
        }
        Ok(!self.rx.is_empty())
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        "node-bus"
    }
}

fn config() -> Config {
    let mut text = rtd::config::SIM_DEFAULT_TOML.replace("resolver_node = 1\nmotor_node = 2\n", "");
    text = text.replace(
        "gear_ratio = 80.0\n",
        "gear_ratio = 80.0\ndrive = { kind = \"cia402\", node = 5, counts_per_turn = 4096, rated_torque_nm = 0.5 }\n",
    );
    Config::from_toml_str(&text, Mode::Sim).unwrap()
}

fn bus(refuse: Option<u16>, silent: bool, clock: &Arc<ManualClock>) -> NodeBus {
    let node = NodeId::new(5).unwrap();
    NodeBus {
        node,
        nmt: NmtSlave::new(node),
        sdo: SdoServer::new(node),
        od: Dictionary {
            refuse,
            written: Vec::new(),
        },
        rx: VecDeque::new(),
        clock: Arc::clone(clock),
        silent,
        foreign_sync: false,
    }
}

#[test]
fn a_drive_is_reset_configured_and_started() {
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let mut buses = vec![bus(None, false, &clock)];
    let n = boot_drives(&config(), &mut buses, clock.as_ref(), BootTimeouts::default()).unwrap();
    assert_eq!(n, 1);
    assert_eq!(buses[0].nmt.state(), NmtState::Operational);
    let written = &buses[0].od.written;
    let value = |index: u16, sub: u8| {
        written
            .iter()
            .rev()
            .find(|(a, _)| a.index == index && a.sub == sub)
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("{index:#06x}:{sub} not written: {written:?}"))
    };
    // The mode (CST, 10), the SYNC period (1000 us), the heartbeat (10 ms), the TPDO1 map's torque actual.
    assert_eq!(value(0x6060, 0), [10]);
    assert_eq!(value(0x1006, 0), 1000u32.to_le_bytes());
    assert_eq!(value(0x1017, 0), 10u16.to_le_bytes());
    assert_eq!(value(0x1A00, 3), 0x6077_0010u32.to_le_bytes());
    // rtd's heartbeat watched by the drive: node 127, 50 ms; on its loss, fault (0x6007 = 1).
    assert_eq!(value(0x1016, 1), 0x007F_0032u32.to_le_bytes());
    assert_eq!(value(0x6007, 0), 1i16.to_le_bytes());
}

#[test]
fn a_sync_during_the_boot_is_another_masters_and_stops_the_start() {
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let mut b = bus(None, false, &clock);
    b.foreign_sync = true;
    let mut buses = vec![b];
    let e = boot_drives(&config(), &mut buses, clock.as_ref(), BootTimeouts::default()).unwrap_err();
    let text = e.to_string();
    println!("{text}");
    assert!(
        text.contains(
            "bus sim0: another master is driving it: a CANopen SYNC during the drives' boot (CAN id 0x080)"
        ),
        "{text}"
    );
    assert!(e.is_config(), "another master: exit 2");
    assert!(rtd::run::RunError::from(e).is_config());
}

#[test]
fn an_sdo_abort_is_a_startup_error_naming_joint_node_and_object() {
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let mut buses = vec![bus(Some(0x1A00), false, &clock)];
    let e = boot_drives(&config(), &mut buses, clock.as_ref(), BootTimeouts::default()).unwrap_err();
    let text = e.to_string();
    println!("{text}");
    assert!(text.contains("joint[0] \"wrist\" on bus \"sim0\""), "{text}");
    assert!(
        text.contains("node 5") && text.to_lowercase().contains("1a00"),
        "{text}"
    );
    assert!(
        text.contains("0x06040041") || text.to_lowercase().contains("mapp"),
        "{text}"
    );
    assert!(e.is_config(), "an abort is the configuration's: exit 2");
    let run_error = rtd::run::RunError::from(e);
    assert!(run_error.is_config());
}

#[test]
fn a_drive_that_never_answers_fails_within_its_timeout() {
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let start = clock.now();
    let mut buses = vec![bus(None, true, &clock)];
    let e = boot_drives(&config(), &mut buses, clock.as_ref(), BootTimeouts::default()).unwrap_err();
    let waited = clock.now().saturating_sub(start).as_duration();
    println!("{e} after {waited:?}");
    assert!(e.to_string().contains("no boot-up"), "{e}");
    assert!(
        waited >= Duration::from_secs(2) && waited < Duration::from_secs(3),
        "{waited:?}"
    );
    assert!(!e.is_config(), "a silent drive may be off: exit 1");
}
