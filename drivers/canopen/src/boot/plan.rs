//! What the boot sequence writes: the configuration of one drive as a list of SDO writes, built once
//! at startup from rtd's process-data map ([`crate::cia402::process`]).

use crate::cia402::{ABORT_CONNECTION_FAULT, Mode, process};
use crate::cob::{Function, NodeId};
use crate::heartbeat;
use crate::od::{self, Variable};
use crate::pdo::{COB_ID_INVALID, MapEntry, TRANSMISSION_SYNC_EVERY};
use crate::sdo::Addr;
use rtd_time::Nanos;

/// How long each step may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BootTimeouts {
    /// From NMT reset communication to the boot-up message.
    pub boot_up: Nanos,
    /// For each SDO answer.
    pub sdo: Nanos,
    /// From NMT start to a heartbeat that reports "operational".
    pub operational: Nanos,
}

impl Default for BootTimeouts {
    /// 2 s for the boot-up (drives take a few hundred ms after a reset), 500 ms per SDO answer, and for
    /// the operational heartbeat 1 s (at least a few producer periods).
    fn default() -> Self {
        BootTimeouts {
            boot_up: Nanos::from_secs(2),
            sdo: Nanos::from_millis(500),
            operational: Nanos::from_secs(1),
        }
    }
}

/// The master whose heartbeat a drive watches (its consumer heartbeat time, 0x1016:01), and how long it may be
/// silent before the drive's abort connection option (0x6007, [`ABORT_CONNECTION_FAULT`]) quenches the torque.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MasterWatch {
    /// The master's node id (its heartbeat's COB-ID is 0x700 + node).
    pub node: NodeId,
    /// The drive's consumer heartbeat time, ms (> the master's producer time).
    pub timeout_ms: u16,
}

/// One drive's boot: its node, mode, the cycle and heartbeat it is told, and the timeouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BootConfig {
    /// The drive's node id.
    pub node: NodeId,
    /// Its mode of operation (0x6060).
    pub mode: Mode,
    /// The SYNC period told to the drive (0x1006), µs.
    pub sync_period_us: u32,
    /// The drive's heartbeat producer time (0x1017), ms; 0 switches its heartbeat off (then the boot
    /// does not wait for an operational heartbeat).
    pub heartbeat_ms: u16,
    /// The master heartbeat the drive watches, and its reaction to losing it; `None` writes neither object.
    pub master: Option<MasterWatch>,
    /// The steps' timeouts.
    pub timeouts: BootTimeouts,
}

/// One SDO write of the boot: the object and its value (every object rtd writes has at most 4 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SdoWrite {
    /// The object.
    pub addr: Addr,
    /// The value, little-endian in its first `len` bytes.
    pub value: u32,
    /// The value's length in bytes, 1..=4.
    pub len: u8,
}

impl SdoWrite {
    const fn u8(addr: Addr, value: u8) -> SdoWrite {
        SdoWrite {
            addr,
            value: value as u32,
            len: 1,
        }
    }
    const fn u16(addr: Addr, value: u16) -> SdoWrite {
        SdoWrite {
            addr,
            value: value as u32,
            len: 2,
        }
    }
    const fn u32(addr: Addr, value: u32) -> SdoWrite {
        SdoWrite { addr, value, len: 4 }
    }
    fn var(v: &Variable, value: u32) -> SdoWrite {
        let len = v.data_type.bits().map_or(4, |b| (b / 8).clamp(1, 4));
        SdoWrite {
            addr: v.addr,
            value,
            len,
        }
    }

    /// The bytes written.
    #[must_use]
    pub fn bytes(&self) -> ([u8; 4], usize) {
        (self.value.to_le_bytes(), usize::from(self.len.clamp(1, 4)))
    }
}

/// The writes that configure one PDO: off, transmission type, mapping, on.
fn pdo_writes(out: &mut Vec<SdoWrite>, comm: u16, map: u16, cob: u32, vars: &[Variable]) {
    out.push(SdoWrite::u32(Addr::new(comm, 1), COB_ID_INVALID | cob));
    out.push(SdoWrite::u8(Addr::new(comm, 2), TRANSMISSION_SYNC_EVERY));
    out.push(SdoWrite::u8(Addr::new(map, 0), 0));
    let mut count = 0u8;
    for v in vars {
        count += 1;
        out.push(SdoWrite::u32(Addr::new(map, count), MapEntry::of(v).raw()));
    }
    out.push(SdoWrite::u8(Addr::new(map, 0), count));
    out.push(SdoWrite::u32(Addr::new(comm, 1), cob));
}

impl BootConfig {
    /// The SDO writes, in order: every PDO rtd does not use switched off, TPDO1, TPDO2 and RPDO1 mapped
    /// and synchronous, then 0x1006, 0x1017, with a [`MasterWatch`] 0x1016:01 and 0x6007, and 0x6060.
    #[must_use]
    pub fn writes(&self) -> Vec<SdoWrite> {
        let n = self.node;
        let cob = |f: Function| u32::from(f.cob_id(n));
        let mut out = Vec::with_capacity(40);
        for (i, comm) in [
            (2u8, od::RPDO_COMM + 1),
            (3, od::RPDO_COMM + 2),
            (4, od::RPDO_COMM + 3),
        ] {
            out.push(SdoWrite::u32(
                Addr::new(comm, 1),
                COB_ID_INVALID | cob(Function::Rpdo(i)),
            ));
        }
        for (i, comm) in [(3u8, od::TPDO_COMM + 2), (4, od::TPDO_COMM + 3)] {
            out.push(SdoWrite::u32(
                Addr::new(comm, 1),
                COB_ID_INVALID | cob(Function::Tpdo(i)),
            ));
        }
        pdo_writes(
            &mut out,
            od::TPDO_COMM,
            od::TPDO_MAP,
            cob(Function::Tpdo(1)),
            &process::TPDO1,
        );
        pdo_writes(
            &mut out,
            od::TPDO_COMM + 1,
            od::TPDO_MAP + 1,
            cob(Function::Tpdo(2)),
            &process::TPDO2,
        );
        pdo_writes(
            &mut out,
            od::RPDO_COMM,
            od::RPDO_MAP,
            cob(Function::Rpdo(1)),
            &process::rpdo1(self.mode),
        );
        out.push(SdoWrite::var(&od::CYCLE_PERIOD, self.sync_period_us));
        out.push(SdoWrite::u16(od::HEARTBEAT_TIME.addr, self.heartbeat_ms));
        if let Some(m) = self.master {
            out.push(SdoWrite::var(
                &od::CONSUMER_HEARTBEAT_TIME,
                heartbeat::consumer_entry(m.node, m.timeout_ms),
            ));
            // The i16's two bytes.
            #[allow(clippy::cast_sign_loss)]
            out.push(SdoWrite::u16(
                od::ABORT_CONNECTION.addr,
                ABORT_CONNECTION_FAULT as u16,
            ));
        }
        // The mode's i8 value as its byte.
        #[allow(clippy::cast_sign_loss)]
        out.push(SdoWrite::u8(od::MODES_OF_OPERATION.addr, self.mode.raw() as u8));
        out
    }
}
