//! The CiA 402 drives' boot at startup, before the RT loop: for every drive, rtd-canopen's boot (NMT reset
//! communication and the boot-up, the device type, the SDO configuration of rtd's PDO map, communication
//! parameters, SYNC period, heartbeat producer time, the consumer time of rtd's own heartbeat (0x1016) and the
//! abort connection option (0x6007 = fault), mode of operation, NMT start and an operational
//! heartbeat), all drives at once, each step bounded by its timeout. A failure is a [`DriveBootError`] naming the
//! joint, the bus and, for an SDO abort, the object and the abort code's meaning.
//!
//! Not real time: it allocates its plan and waits on the buses. It sends no SYNC, so nothing moves, and a SYNC it
//! receives is another master's: the start stops as the listen before it would have ([`BootStop::ForeignMaster`]).

use core::time::Duration;

use rtd_can::bus::{BusEvent, CanBus};
use rtd_canopen::boot::{Boot, BootError, BootErrorKind, BootPoll, BootTimeouts};
use rtd_canopen::sdo::client::SdoErrorKind;
use rtd_time::{Clock, Nanos};

use super::bus::{FOREIGN_MASTER_LISTEN, OpenError};
use crate::config::Config;
use crate::engine::cia402::wire::master_sync;

/// Longest single wait on one bus between polls (the boots' own deadlines bound the whole).
const POLL_SLICE: Duration = Duration::from_millis(2);

/// A drive that did not boot.
#[derive(Debug, thiserror::Error)]
#[error("joint[{joint}] {name:?} on bus {bus:?}: {error}")]
pub struct DriveBootError {
    /// The joint's index in the configuration.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// Its bus's name.
    pub bus: String,
    /// rtd-canopen's error: node, step, object, abort code.
    pub error: BootError,
}

impl DriveBootError {
    /// Whether a restart will not fix it (exit 2): the drive refused an object (an SDO abort) or is not a
    /// CiA 402 drive. A drive that does not answer (no boot-up, a timeout, not operational) may be off: exit 1.
    #[must_use]
    pub fn is_config(&self) -> bool {
        match self.error.kind {
            BootErrorKind::NotADrive { .. } | BootErrorKind::BadDeviceType { .. } => true,
            BootErrorKind::Sdo(e) => matches!(e.kind, SdoErrorKind::Aborted(_) | SdoErrorKind::Protocol(_)),
            BootErrorKind::NoBootUp { .. }
            | BootErrorKind::NotOperational { .. }
            | BootErrorKind::Rebooted => false,
        }
    }
}

/// What the log says about rtd as the drives' master: its node id, its heartbeat, and the drives' consumer time
/// (written to each drive's 0x1016 with 0x6007 = fault); `None` without drives.
#[must_use]
pub fn master_summary(cfg: &Config) -> Option<String> {
    let m = cfg
        .joints()
        .iter()
        .find_map(|j| j.settings.drive.cia402()?.master)?;
    Some(format!(
        "CANopen master node {}: heartbeat every {} ms; each drive faults (0x6007 = 1) after {} ms without it (0x1016)",
        m.node, m.heartbeat_ms, m.drive_timeout_ms
    ))
}

/// Why the boot stopped the start.
#[derive(Debug, thiserror::Error)]
pub enum BootStop {
    /// A drive did not boot.
    #[error(transparent)]
    Drive(#[from] DriveBootError),
    /// Another master's SYNC arrived on a bus while the drives booted (rtd sends none before the RT loop).
    #[error(transparent)]
    ForeignMaster(super::bus::OpenError),
}

impl BootStop {
    /// Whether a restart will not fix it (exit 2): see [`DriveBootError::is_config`]; another master is one.
    #[must_use]
    pub fn is_config(&self) -> bool {
        match self {
            Self::Drive(e) => e.is_config(),
            Self::ForeignMaster(_) => true,
        }
    }
}

struct Booting {
    joint: usize,
    bus: usize,
    boot: Boot,
    done: bool,
}

/// Boot every CiA 402 drive of `cfg` on `buses` (indexed as the configuration's) with `timeouts`, the time from
/// `clock`. Returns the number of drives booted.
///
/// # Errors
/// The first drive that failed, with its joint and bus; or another master's SYNC on a drive's bus
/// ([`BootStop::ForeignMaster`], as the listen before it would have reported it).
pub fn boot_drives<B: CanBus>(
    cfg: &Config,
    buses: &mut [B],
    clock: &dyn Clock,
    timeouts: BootTimeouts,
) -> Result<usize, BootStop> {
    let started = clock.now();
    let mut boots: Vec<Booting> = cfg
        .joints()
        .iter()
        .enumerate()
        .filter_map(|(joint, j)| {
            let config = j.settings.drive.cia402()?.boot_config(cfg.period(), timeouts)?;
            Some(Booting {
                joint,
                bus: j.settings.bus,
                boot: Boot::new(config),
                done: false,
            })
        })
        .collect();
    let fail = |b: &Booting, error: BootError| {
        let j = cfg.joints().get(b.joint);
        DriveBootError {
            joint: b.joint,
            name: j.map(|j| j.settings.name.clone()).unwrap_or_default(),
            bus: cfg.buses().get(b.bus).map(|c| c.name.clone()).unwrap_or_default(),
            error,
        }
    };
    loop {
        let now: Nanos = clock.now();
        let mut waiting = false;
        for b in boots.iter_mut().filter(|b| !b.done) {
            loop {
                match b.boot.poll(now) {
                    BootPoll::Send(frame) => {
                        if let Some(bus) = buses.get_mut(b.bus) {
                            // A refused send shows as the step's timeout, which names it.
                            let _ = bus.send(&frame);
                            let _ = bus.flush();
                        }
                    }
                    BootPoll::Wait(_) => {
                        waiting = true;
                        break;
                    }
                    BootPoll::Done => {
                        b.done = true;
                        break;
                    }
                    BootPoll::Failed(e) => return Err(fail(b, e).into()),
                }
            }
        }
        if !waiting {
            return Ok(boots.len());
        }
        for (i, bus) in buses.iter_mut().enumerate() {
            if !boots.iter().any(|b| b.bus == i && !b.done) {
                continue;
            }
            let _ = bus.wait_rx(POLL_SLICE);
            while let Ok(Some(event)) = bus.try_recv() {
                let BusEvent::Frame(frame) = event else { continue };
                let at = clock.now();
                if let Some(what) = master_sync(&frame) {
                    let booting = at.saturating_sub(started).as_duration();
                    return Err(BootStop::ForeignMaster(OpenError::ForeignMaster {
                        bus: cfg
                            .buses()
                            .get(i)
                            .map_or_else(|| i.to_string(), |c| c.name.clone()),
                        id: frame.id(),
                        what: format!("{what} during the drives' boot"),
                        listen_ms: u64::try_from((FOREIGN_MASTER_LISTEN + booting).as_millis())
                            .unwrap_or(u64::MAX),
                    }));
                }
                for b in boots.iter_mut().filter(|b| b.bus == i && !b.done) {
                    b.boot.handle_frame(at, &frame);
                }
            }
        }
    }
}
