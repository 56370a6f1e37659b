//! The master's boot of one drive, as a sans-I/O state machine the daemon drives at startup:
//!
//! 1. NMT reset communication, then wait for the boot-up message (0x700 + n, 0x00);
//! 2. SDO read of the device type (0x1000): the profile must be 402;
//! 3. the SDO writes of [`BootConfig::writes`] (PDO mapping and communication parameters, 0x1006 SYNC
//!    period, 0x1017 heartbeat producer time, 0x6060 mode), one at a time;
//! 4. NMT start, then wait for a heartbeat that reports "operational" (unless the heartbeat is off).
//!
//! Each step has its timeout ([`BootTimeouts`]); a failure is a [`BootError`] naming the node, the
//! object (index:subindex, name) and the abort code's meaning.
//!
//! The caller loops: `poll(now)` gives a frame to send ([`BootPoll::Send`], send it and poll again),
//! a deadline to wait for frames until ([`BootPoll::Wait`]: feed each frame to `handle_frame`), or the
//! end ([`BootPoll::Done`], [`BootPoll::Failed`]). The plan is built once (a `Vec` at startup); the
//! stepping itself allocates nothing.

mod error;
mod plan;

pub use error::{BootError, BootErrorKind};
pub use plan::{BootConfig, BootTimeouts, MasterWatch, SdoWrite};

use crate::heartbeat;
use crate::nmt::{NmtCommand, NmtState};
use crate::od;
use crate::sdo::client::{SdoClient, SdoProgress};
use rtd_can::CanFrame;
use rtd_time::Nanos;

/// The CiA 402 profile number in the device type's low 16 bits.
pub const PROFILE_402: u32 = 402;

/// What the caller does next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BootPoll {
    /// Send this frame, then poll again.
    Send(CanFrame),
    /// Feed frames to [`Boot::handle_frame`] until this time, then poll again.
    Wait(Nanos),
    /// The drive is configured and operational.
    Done,
    /// The boot failed (latched: polling again returns it again).
    Failed(BootError),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Start,
    WaitBootUp(Nanos),
    ReadDeviceType,
    /// Write `i` of the plan is next (or running, while the SDO client is busy).
    Write(usize),
    StartNode,
    WaitOperational(Nanos),
    Done,
    Failed(BootError),
}

/// One drive's boot.
#[derive(Clone, Debug)]
pub struct Boot {
    config: BootConfig,
    writes: Vec<SdoWrite>,
    phase: Phase,
    sdo: SdoClient,
    outbox: Option<CanFrame>,
}

impl Boot {
    /// The boot of `config.node` (its plan built here).
    #[must_use]
    pub fn new(config: BootConfig) -> Boot {
        Boot {
            writes: config.writes(),
            sdo: SdoClient::new(config.node, config.timeouts.sdo),
            phase: Phase::Start,
            outbox: None,
            config,
        }
    }

    /// The configuration.
    #[must_use]
    pub const fn config(&self) -> &BootConfig {
        &self.config
    }

    /// The SDO writes it makes, in order.
    #[must_use]
    pub fn writes(&self) -> &[SdoWrite] {
        &self.writes
    }

    /// How many steps are done, of how many (reset, device type, each write, start): for progress logs.
    #[must_use]
    pub fn progress(&self) -> (usize, usize) {
        let total = self.writes.len() + 3;
        let done = match self.phase {
            Phase::Start | Phase::WaitBootUp(_) => 0,
            Phase::ReadDeviceType => 1,
            Phase::Write(i) => 2 + i,
            Phase::StartNode | Phase::WaitOperational(_) => total - 1,
            Phase::Done => total,
            Phase::Failed(_) => 0,
        };
        (done, total)
    }

    fn fail(&mut self, kind: BootErrorKind, write: Option<SdoWrite>) {
        self.phase = Phase::Failed(BootError {
            node: self.config.node,
            write,
            kind,
        });
    }

    fn current_write(&self) -> Option<SdoWrite> {
        match self.phase {
            Phase::Write(i) => self.writes.get(i).copied(),
            _ => None,
        }
    }

    /// What to do at `now`.
    pub fn poll(&mut self, now: Nanos) -> BootPoll {
        if let Some(frame) = self.outbox.take() {
            return BootPoll::Send(frame);
        }
        if let Some((e, abort)) = self.sdo.check_timeout(now) {
            let write = self.current_write();
            self.fail(BootErrorKind::Sdo(e), write);
            return BootPoll::Send(abort);
        }
        let node = self.config.node;
        match self.phase {
            Phase::Start => {
                self.phase = Phase::WaitBootUp(now + self.config.timeouts.boot_up);
                BootPoll::Send(NmtCommand::ResetCommunication.encode(Some(node)))
            }
            Phase::WaitBootUp(deadline) | Phase::WaitOperational(deadline) if now < deadline => {
                BootPoll::Wait(deadline)
            }
            Phase::WaitBootUp(_) => {
                self.fail(
                    BootErrorKind::NoBootUp {
                        waited: self.config.timeouts.boot_up,
                    },
                    None,
                );
                self.poll(now)
            }
            Phase::WaitOperational(_) => {
                let waited = self.config.timeouts.operational;
                self.fail(BootErrorKind::NotOperational { waited }, None);
                self.poll(now)
            }
            Phase::ReadDeviceType | Phase::Write(_) if self.sdo.busy() => {
                BootPoll::Wait(self.sdo.deadline().unwrap_or(now))
            }
            Phase::ReadDeviceType => match self.sdo.upload(now, od::DEVICE_TYPE.addr) {
                Ok(frame) => BootPoll::Send(frame),
                Err(e) => {
                    self.fail(BootErrorKind::Sdo(e), None);
                    self.poll(now)
                }
            },
            Phase::Write(i) => {
                let Some(w) = self.writes.get(i).copied() else {
                    self.phase = Phase::StartNode;
                    return self.poll(now);
                };
                let (bytes, len) = w.bytes();
                match self.sdo.download(now, w.addr, bytes.get(..len).unwrap_or(&bytes)) {
                    Ok(frame) => BootPoll::Send(frame),
                    Err(e) => {
                        self.fail(BootErrorKind::Sdo(e), Some(w));
                        self.poll(now)
                    }
                }
            }
            Phase::StartNode => {
                self.phase = if self.config.heartbeat_ms == 0 {
                    Phase::Done
                } else {
                    Phase::WaitOperational(now + self.config.timeouts.operational)
                };
                BootPoll::Send(NmtCommand::Start.encode(Some(node)))
            }
            Phase::Done => BootPoll::Done,
            Phase::Failed(e) => BootPoll::Failed(e),
        }
    }

    /// Feeds a frame received at `now` (frames of other nodes and services are ignored).
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) {
        let node = self.config.node;
        if let Some((from, state)) = heartbeat::decode(frame)
            && from == node
        {
            match (self.phase, state) {
                (Phase::WaitBootUp(_), NmtState::BootUp) => self.phase = Phase::ReadDeviceType,
                (Phase::WaitOperational(_), NmtState::Operational) => self.phase = Phase::Done,
                (
                    Phase::ReadDeviceType | Phase::Write(_) | Phase::StartNode | Phase::WaitOperational(_),
                    NmtState::BootUp,
                ) => {
                    let write = self.current_write();
                    self.fail(BootErrorKind::Rebooted, write);
                }
                _ => {}
            }
            return;
        }
        if !matches!(self.phase, Phase::ReadDeviceType | Phase::Write(_)) {
            return;
        }
        match self.sdo.handle_frame(now, frame) {
            SdoProgress::Ignored => {}
            SdoProgress::Send(f) => self.outbox = Some(f),
            SdoProgress::Uploaded => {
                let value = self.sdo.uploaded();
                let Ok(raw) = <[u8; 4]>::try_from(value) else {
                    let len = value.len();
                    self.fail(BootErrorKind::BadDeviceType { len }, None);
                    return;
                };
                let device_type = u32::from_le_bytes(raw);
                if device_type & 0xFFFF == PROFILE_402 {
                    self.phase = Phase::Write(0);
                } else {
                    self.fail(BootErrorKind::NotADrive { device_type }, None);
                }
            }
            SdoProgress::Downloaded => {
                if let Phase::Write(i) = self.phase {
                    self.phase = Phase::Write(i + 1);
                }
            }
            SdoProgress::Failed(e, abort) => {
                let write = self.current_write();
                self.outbox = abort;
                self.fail(BootErrorKind::Sdo(e), write);
            }
        }
    }
}

#[cfg(test)]
mod tests;
