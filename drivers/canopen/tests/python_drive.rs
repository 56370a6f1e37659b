//! rtd-canopen's master against a drive it did not write: python-canopen's LocalNode (with
//! `tests/peers/python_drive.py`: the CiA 402 state machine and a first-order torque model) over
//! cannelloni's TCP mode (rtd-can's `TcpBus`, python-can's `can-cannelloni`). The master boots it
//! (NMT reset, boot-up, device type, every SDO write of the PDO map, 0x1006, 0x1017, 0x6060, NMT start,
//! the operational heartbeat), enables it, moves it with a CST torque, sees the fault it reports by
//! EMCY and clears it with a fault reset.
//!
//! Needs python3 with `canopen` and `can-cannelloni` (PyPI); skips without them, fails under CI.

use rtd_can::CanFrame;
use rtd_can::bus::tcp::TcpBus;
use rtd_can::bus::{BusEvent, CanBus};
use rtd_canopen::boot::{Boot, BootConfig, BootPoll, BootTimeouts};
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::cia402::{Mode, State};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::heartbeat::{HeartbeatConsumer, HeartbeatStatus};
use rtd_canopen::{NodeId, sync};
use rtd_time::{Clock, MonotonicClock, Nanos};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const NODE: u8 = 7;
const PERIOD_MS: u64 = 5;

struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Master {
    bus: TcpBus,
    clock: MonotonicClock,
}

impl Master {
    fn recv_until(&mut self, deadline: Nanos, mut each: impl FnMut(Nanos, &CanFrame)) {
        loop {
            while let Ok(Some(BusEvent::Frame(f))) = self.bus.try_recv() {
                each(self.clock.now(), &f);
            }
            let now = self.clock.now();
            if now >= deadline {
                return;
            }
            let _ = self.bus.wait_rx(deadline.saturating_sub(now).as_duration());
        }
    }

    /// One cycle: SYNC, the window, RPDO1; returns the frames received.
    fn cycle(&mut self, node: NodeId, cw: u16, target: Target) -> Vec<CanFrame> {
        self.bus.send(&sync::encode(None)).unwrap();
        let mut got = vec![];
        let deadline = self.clock.now() + Nanos::from_millis(PERIOD_MS);
        self.recv_until(deadline, |_, f| got.push(*f));
        self.bus
            .send(
                &Rpdo1 {
                    controlword: cw,
                    target,
                }
                .encode(node),
            )
            .unwrap();
        got
    }
}

fn state_of(frames: &[CanFrame]) -> Option<State> {
    frames
        .iter()
        .rev()
        .find_map(|f| Tpdo1::decode(f).ok())
        .and_then(|(_, t)| State::from_statusword(t.statusword))
}

#[test]
fn the_master_boots_enables_moves_and_clears_a_fault_of_a_python_canopen_drive() {
    if let Err(reason) = rtd_test_support::python::modules(
        &["canopen", "can", "can_cannelloni"],
        "pip install canopen can-cannelloni",
    ) {
        rtd_test_support::skip("python_drive", &reason);
        return;
    }
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let dir = env!("CARGO_MANIFEST_DIR");
    let child = Command::new("python3")
        .arg(format!("{dir}/tests/peers/python_drive.py"))
        .arg(format!("127.0.0.1:{port}"))
        .arg(NODE.to_string())
        .arg(format!("{dir}/eds/rtd-sim-drive.eds"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut peer = Peer(child);
    let bus = TcpBus::accept(&listener, Duration::from_secs(20)).expect("the python drive connects");
    let mut lines = BufReader::new(peer.0.stdout.take().unwrap()).lines();
    let ready = lines.next().unwrap().unwrap();
    assert!(ready.contains("ready"), "{ready}");
    let mut m = Master {
        bus,
        clock: MonotonicClock,
    };
    let node = NodeId::new(NODE).unwrap();

    // The drive's power-up boot-up is on its way already: take it before the master starts.
    let settle = m.clock.now() + Nanos::from_millis(200);
    m.recv_until(settle, |_, _| {});

    // Boot.
    let config = BootConfig {
        node,
        mode: Mode::CyclicSyncTorque,
        sync_period_us: 5000,
        heartbeat_ms: 20,
        master: None,
        timeouts: BootTimeouts {
            boot_up: Nanos::from_secs(5),
            sdo: Nanos::from_secs(2),
            operational: Nanos::from_secs(3),
        },
    };
    let mut boot = Boot::new(config);
    let end = loop {
        match boot.poll(m.clock.now()) {
            BootPoll::Send(f) => m.bus.send(&f).unwrap(),
            BootPoll::Wait(t) => {
                let until = t.min(m.clock.now() + Nanos::from_millis(2));
                m.recv_until(until, |now, f| boot.handle_frame(now, f));
            }
            end => break end,
        }
    };
    assert_eq!(end, BootPoll::Done, "{end:?}");
    let mut operational = String::new();
    for line in lines.by_ref() {
        let line = line.unwrap();
        if line.contains("\"operational\"") {
            operational = line;
            break;
        }
    }
    assert!(
        operational.contains("\"mode\": 10"),
        "the drive saw CST: {operational}"
    );
    assert!(
        operational.contains("\"tpdo1\": [\"0x6041\", \"0x6064\", \"0x6077\"]"),
        "{operational}"
    );
    assert!(
        operational.contains("\"rpdo1\": [\"0x6040\", \"0x6071\"]"),
        "{operational}"
    );

    // Enable.
    let mut power = PowerMaster::new();
    let mut hb = HeartbeatConsumer::new(node, Nanos::from_secs(1));
    let mut state = State::SwitchOnDisabled;
    for _ in 0..60 {
        let frames = m.cycle(node, power.next(state, Want::Enabled), Target::Torque(0));
        frames.iter().for_each(|f| {
            hb.handle_frame(m.clock.now(), f);
        });
        state = state_of(&frames).unwrap_or(state);
        if state == State::OperationEnabled {
            break;
        }
    }
    assert_eq!(state, State::OperationEnabled);

    // Move: +100 ‰ for 60 cycles; position and velocity rise.
    let mut first = None;
    let mut last = None;
    for _ in 0..60 {
        let frames = m.cycle(node, power.next(state, Want::Enabled), Target::Torque(100));
        frames.iter().for_each(|f| {
            hb.handle_frame(m.clock.now(), f);
        });
        let t1 = frames.iter().find_map(|f| Tpdo1::decode(f).ok()).map(|(_, t)| t);
        let t2 = frames.iter().find_map(|f| Tpdo2::decode(f).ok()).map(|(_, t)| t);
        if let (Some(t1), Some(t2)) = (t1, t2) {
            first.get_or_insert((t1, t2));
            last = Some((t1, t2));
        }
    }
    let ((p0, _), (p1, v1)) = (first.unwrap(), last.unwrap());
    assert!(p1.position > p0.position + 1000, "moved: {p0:?} -> {p1:?}");
    assert!(v1.velocity > 0 && v1.mode_display == 10, "{v1:?}");
    assert_eq!(p1.torque, 100, "torque actual");
    let status = hb.check(m.clock.now());
    assert!(
        matches!(status, HeartbeatStatus::Alive(_)),
        "heartbeat alive: {status:?} at {:?}",
        m.clock.now()
    );

    // Fault: an EMCY with its code, the statusword in fault; then a fault reset clears it.
    writeln!(peer.0.stdin.as_mut().unwrap(), "fault 0x2310").unwrap();
    let mut emcy = None;
    for _ in 0..60 {
        let frames = m.cycle(node, power.next(state, Want::Enabled), Target::Torque(0));
        emcy = emcy.or_else(|| frames.iter().find_map(Emcy::decode));
        state = state_of(&frames).unwrap_or(state);
        if state == State::Fault && emcy.is_some() {
            break;
        }
    }
    let (from, e) = emcy.expect("an EMCY");
    assert_eq!(
        (from, e.error_code, e.error_register & 0x03),
        (node, 0x2310, 0x03)
    );
    assert_eq!(state, State::Fault);
    let mut reset_emcy = false;
    for _ in 0..60 {
        let frames = m.cycle(node, power.next(state, Want::FaultReset), Target::Torque(0));
        reset_emcy |= frames.iter().filter_map(Emcy::decode).any(|(_, e)| e.is_reset());
        state = state_of(&frames).unwrap_or(state);
        if state == State::SwitchOnDisabled {
            break;
        }
    }
    assert_eq!(state, State::SwitchOnDisabled, "the fault reset cleared it");
    // The reset's EMCY 0000 may arrive a cycle later.
    for _ in 0..5 {
        let frames = m.cycle(node, power.next(state, Want::Disabled), Target::Torque(0));
        reset_emcy |= frames.iter().filter_map(Emcy::decode).any(|(_, e)| e.is_reset());
    }
    assert!(reset_emcy, "EMCY error reset");
    let _ = writeln!(peer.0.stdin.as_mut().unwrap(), "quit");
}
