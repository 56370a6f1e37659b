//! What joint-sim serves: the paper's two boards per joint, or a CiA 402 drive per joint
//! (`--protocol cia402`), behind one set of calls for the serving loop.

use rtd_can::CanFrame;
use rtd_joint_sim::{FaultKnobs, SimDrive, SimJoint};
use rtd_time::Nanos;

/// The protocol joint-sim speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Protocol {
    /// The paper's resolver and motor boards (rtd-can's protocol).
    Paper,
    /// CiA 402 drives over CANopen (rtd-canopen), one per joint.
    Cia402,
}

/// One simulated device.
#[derive(Debug)]
pub enum Device {
    /// A joint on the paper's boards.
    Joint(Box<SimJoint>),
    /// A CiA 402 drive.
    Drive(Box<SimDrive>),
}

impl Device {
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) {
        match self {
            Device::Joint(j) => j.handle_frame(now, frame),
            Device::Drive(d) => d.handle_frame(now, frame),
        }
    }

    pub fn advance_to(&mut self, now: Nanos) {
        match self {
            Device::Joint(j) => j.advance_to(now),
            Device::Drive(d) => d.advance_to(now),
        }
    }

    pub fn poll_deadline(&self) -> Option<Nanos> {
        match self {
            Device::Joint(j) => j.poll_deadline(),
            Device::Drive(d) => d.poll_deadline(),
        }
    }

    pub fn poll_transmit(&mut self) -> Option<CanFrame> {
        match self {
            Device::Joint(j) => j.poll_transmit(),
            Device::Drive(d) => d.poll_transmit(),
        }
    }

    /// The paper joints' fault knobs (the control commands act on those; a drive has its own knobs).
    pub fn joint_faults(&mut self) -> Option<&mut FaultKnobs> {
        match self {
            Device::Joint(j) => Some(j.faults_mut()),
            Device::Drive(_) => None,
        }
    }

    pub fn start_faults(&self) -> FaultKnobs {
        match self {
            Device::Joint(j) => j.config().faults,
            Device::Drive(_) => FaultKnobs::default(),
        }
    }
}
