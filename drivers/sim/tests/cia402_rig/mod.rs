//! The in-process rig of the CiA 402 tests: rtd-canopen's master against one `SimDrive`, on a clock
//! the tests move (`now`), with the frames the drive sent collected in `rx`.
#![allow(dead_code)]

use rtd_can::CanFrame;
use rtd_canopen::boot::{Boot, BootConfig, BootPoll, BootTimeouts};
use rtd_canopen::cia402::Mode;
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::{NodeId, sync};
use rtd_joint_sim::{SimDrive, SimDriveConfig};
use rtd_time::Nanos;

pub struct Rig {
    pub drive: SimDrive,
    pub now: Nanos,
    pub rx: Vec<CanFrame>,
}

impl Rig {
    pub fn new(config: SimDriveConfig) -> Rig {
        // Powered up before the master starts: its power-on boot-up is past.
        let mut drive = SimDrive::new(config).unwrap();
        drive.advance_to(Nanos::ZERO);
        while drive.poll_transmit().is_some() {}
        Rig {
            drive,
            now: Nanos::from_millis(1),
            rx: vec![],
        }
    }

    pub fn send(&mut self, f: &CanFrame) {
        self.drive.handle_frame(self.now, f);
        self.drain();
    }

    pub fn drain(&mut self) {
        while let Some(f) = self.drive.poll_transmit() {
            self.rx.push(f);
        }
    }

    pub fn advance(&mut self, to: Nanos) {
        while let Some(d) = self.drive.poll_deadline().filter(|d| *d <= to) {
            self.now = d.max(self.now);
            self.drive.advance_to(self.now);
            self.drain();
        }
        self.now = to;
        self.drive.advance_to(to);
        self.drain();
    }

    pub fn boot(&mut self, config: BootConfig) -> BootPoll {
        let mut boot = Boot::new(config);
        for _ in 0..10_000 {
            match boot.poll(self.now) {
                BootPoll::Send(f) => {
                    self.send(&f);
                    self.now += Nanos::from_micros(200);
                    self.drive.advance_to(self.now);
                    self.drain();
                    for f in std::mem::take(&mut self.rx) {
                        boot.handle_frame(self.now, &f);
                    }
                }
                BootPoll::Wait(t) => {
                    let step = (self.now + Nanos::from_millis(1)).min(t);
                    self.advance(step);
                    for f in std::mem::take(&mut self.rx) {
                        boot.handle_frame(self.now, &f);
                    }
                }
                end => return end,
            }
        }
        panic!("boot did not end");
    }

    /// One cycle: SYNC, the drive's replies, RPDO1. Returns the frames the drive sent.
    pub fn cycle(&mut self, cw: u16, target: Target) -> Vec<CanFrame> {
        self.send(&sync::encode(None));
        let node = self.drive.node();
        self.now += Nanos::from_micros(300);
        self.drive.advance_to(self.now);
        self.drain();
        self.send(
            &Rpdo1 {
                controlword: cw,
                target,
            }
            .encode(node),
        );
        let t = self.now + Nanos::from_micros(700);
        self.advance(t);
        std::mem::take(&mut self.rx)
    }
}

pub fn boot_config(node: u8) -> BootConfig {
    BootConfig {
        node: NodeId::new(node).unwrap(),
        mode: Mode::CyclicSyncTorque,
        sync_period_us: 1000,
        heartbeat_ms: 10,
        master: None,
        timeouts: BootTimeouts::default(),
    }
}

pub fn feedback(frames: &[CanFrame]) -> (Option<Tpdo1>, Option<Tpdo2>) {
    let t1 = frames.iter().find_map(|f| Tpdo1::decode(f).ok()).map(|(_, t)| t);
    let t2 = frames.iter().find_map(|f| Tpdo2::decode(f).ok()).map(|(_, t)| t);
    (t1, t2)
}
