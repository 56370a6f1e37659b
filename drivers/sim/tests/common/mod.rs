//! A tiny controller-side rig around `SimBus` for the integration tests.
#![allow(dead_code)]

use rtd_can::CanFrame;
use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::protocol::{self, Message, MotorCommand, NodeId};
use rtd_joint_sim::{SimBus, SimJoint, SimJointConfig};
use rtd_time::{ManualClock, Nanos};
use std::sync::Arc;

pub const PERIOD_NS: u64 = 1_000_000;

pub struct Rig {
    pub clock: Arc<ManualClock>,
    pub bus: SimBus,
    pub sync_counter: u8,
    pub cmd_counter: u8,
}

impl Rig {
    pub fn new(configs: &[SimJointConfig]) -> Self {
        let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
        let joints = configs
            .iter()
            .map(|c| SimJoint::new(c.clone()).unwrap())
            .collect();
        Self {
            bus: SimBus::new(clock.clone(), joints),
            clock,
            sync_counter: 0,
            cmd_counter: 0,
        }
    }

    pub fn one(config: SimJointConfig) -> Self {
        Self::new(&[config])
    }

    /// Sends a SYNC and returns every raw frame that is due right away.
    pub fn sync_raw(&mut self) -> Vec<CanFrame> {
        self.bus
            .send(
                &protocol::Sync {
                    counter: self.sync_counter,
                }
                .encode(),
            )
            .unwrap();
        self.sync_counter = self.sync_counter.wrapping_add(1);
        self.drain()
    }

    pub fn drain(&mut self) -> Vec<CanFrame> {
        let mut out = Vec::new();
        while let Some(ev) = self.bus.try_recv().unwrap() {
            match ev {
                BusEvent::Frame(f) => out.push(f),
                BusEvent::Error(e) => panic!("unexpected bus error {e:?}"),
            }
        }
        out
    }

    /// Sends a SYNC and decodes the replies (panics on undecodable frames).
    pub fn sync(&mut self) -> Vec<Message> {
        self.sync_raw()
            .iter()
            .map(|f| protocol::decode(f).unwrap())
            .collect()
    }

    pub fn command(&mut self, node: u8, iq_a: f32, enable: bool, watchdog_ms: u16) {
        let cmd = MotorCommand {
            iq_a,
            enable,
            clear_faults: false,
            watchdog_ms,
            counter: self.cmd_counter,
        };
        self.cmd_counter = self.cmd_counter.wrapping_add(1);
        self.bus
            .send(&cmd.encode(NodeId::new(node).unwrap()).unwrap())
            .unwrap();
    }

    pub fn send(&mut self, cmd: MotorCommand, node: u8) {
        self.bus
            .send(&cmd.encode(NodeId::new(node).unwrap()).unwrap())
            .unwrap();
    }

    pub fn tick(&self) {
        self.clock.advance(PERIOD_NS);
    }
}

pub fn statuses(msgs: &[Message]) -> Vec<protocol::MotorStatus> {
    msgs.iter()
        .filter_map(|m| {
            if let Message::MotorStatus(_, s) = m {
                Some(*s)
            } else {
                None
            }
        })
        .collect()
}

pub fn samples(msgs: &[Message]) -> Vec<protocol::ResolverSample> {
    msgs.iter()
        .filter_map(|m| {
            if let Message::ResolverSample(_, s) = m {
                Some(*s)
            } else {
                None
            }
        })
        .collect()
}
