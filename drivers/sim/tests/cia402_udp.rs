//! `joint-sim --protocol cia402` as a separate process over CAN-over-UDP: a simulated CiA 402 drive
//! (node 5) boots under rtd-canopen's master through rtd-can's `UdpBus`, enables and answers SYNCs
//! with rtd's PDO map.

use rtd_can::CanFrame;
use rtd_can::bus::udp::{UdpBus, UdpOptions};
use rtd_can::bus::{BusEvent, CanBus};
use rtd_canopen::boot::{Boot, BootConfig, BootPoll, BootTimeouts};
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1};
use rtd_canopen::cia402::{Mode, State};
use rtd_canopen::nmt::NmtState;
use rtd_canopen::{NodeId, heartbeat, sync};
use rtd_time::{Clock, MonotonicClock, Nanos};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};

const JOINT_SIM: &str = env!("CARGO_BIN_EXE_joint-sim");

struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn recv_until(bus: &mut UdpBus, deadline: Nanos, mut each: impl FnMut(Nanos, &CanFrame)) {
    let clock = MonotonicClock;
    loop {
        while let Ok(Some(BusEvent::Frame(f))) = bus.try_recv() {
            each(clock.now(), &f);
        }
        let now = clock.now();
        if now >= deadline {
            return;
        }
        let _ = bus.wait_rx(deadline.saturating_sub(now).as_duration());
    }
}

#[test]
fn joint_sim_serves_a_cia402_drive_over_udp() {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sim_addr = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let child = Command::new(JOINT_SIM)
        .args(["--protocol", "cia402", "--udp-bind", &sim_addr.to_string()])
        .args(["--udp-remote", &sock.local_addr().unwrap().to_string()])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let _sim = Sim(child);
    let mut bus = UdpBus::from_socket(sock, sim_addr, UdpOptions::default()).unwrap();
    let clock = MonotonicClock;
    let node = NodeId::new(5).unwrap();

    // The drive's power-up boot-up says it is there.
    let mut up = false;
    let deadline = clock.now() + Nanos::from_secs(20);
    while !up && clock.now() < deadline {
        recv_until(&mut bus, clock.now() + Nanos::from_millis(50), |_, f| {
            up |= heartbeat::decode(f) == Some((node, NmtState::BootUp));
        });
    }
    assert!(up, "no boot-up from joint-sim's drive");

    let mut boot = Boot::new(BootConfig {
        node,
        mode: Mode::CyclicSyncTorque,
        sync_period_us: 2000,
        heartbeat_ms: 20,
        master: None,
        timeouts: BootTimeouts::default(),
    });
    let end = loop {
        match boot.poll(clock.now()) {
            BootPoll::Send(f) => {
                bus.send(&f).unwrap();
                bus.flush().unwrap();
            }
            BootPoll::Wait(t) => {
                let until = t.min(clock.now() + Nanos::from_millis(2));
                recv_until(&mut bus, until, |now, f| boot.handle_frame(now, f));
            }
            end => break end,
        }
    };
    assert_eq!(end, BootPoll::Done);

    let mut power = PowerMaster::new();
    let mut state = State::SwitchOnDisabled;
    for _ in 0..100 {
        bus.send(&sync::encode(None)).unwrap();
        bus.flush().unwrap();
        let mut got = None;
        recv_until(&mut bus, clock.now() + Nanos::from_millis(2), |_, f| {
            got = got.or(Tpdo1::decode(f).ok());
        });
        if let Some((_, t1)) = got {
            state = State::from_statusword(t1.statusword).unwrap_or(state);
        }
        let cw = power.next(state, Want::Enabled);
        bus.send(
            &Rpdo1 {
                controlword: cw,
                target: Target::Torque(0),
            }
            .encode(node),
        )
        .unwrap();
        bus.flush().unwrap();
        if state == State::OperationEnabled {
            break;
        }
    }
    assert_eq!(state, State::OperationEnabled);
}
