//! The simulated drive's object dictionary: the communication objects (SYNC, heartbeat, the four
//! RPDOs and TPDOs), the CiA 402 objects rtd uses, with their types and access, the SDO server's
//! checks (types and lengths, read-only, mapping only while a PDO is off, mappable objects, modes),
//! and PDO packing from the mapping. The objects' names and types are `rtd_canopen::od`'s.

use rtd_canopen::NodeId;
use rtd_canopen::cob::Function;
use rtd_canopen::od::{self as obj, DataType, Mapping};
use rtd_canopen::pdo::{COB_ID_INVALID, MAX_ENTRIES, MapEntry, is_signed, read_le, write_le};
use rtd_canopen::sdo::server::ObjectDictionary;
use rtd_canopen::sdo::{AbortCode, Addr};

/// Device type: profile 402, "servo drive" type bits (0x0002).
pub const DEVICE_TYPE: u32 = 0x0002_0192;
/// 0x6502 supported drive modes: CSP (bit 7), CSV (bit 8), CST (bit 9).
pub const SUPPORTED_MODES: u32 = (1 << 7) | (1 << 8) | (1 << 9);
/// Transmission type of a PDO after reset: event-driven, device-profile-specific.
const DEFAULT_TRANSMISSION: u8 = 255;

/// One PDO's communication and mapping parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PdoParams {
    /// Sub 1: COB-ID (bit 31: not valid).
    pub cob: u32,
    /// Sub 2: transmission type.
    pub transmission: u8,
    /// The mapping's entries (sub 1..=8) and their count (sub 0).
    pub map: [u32; MAX_ENTRIES],
    /// Sub 0 of the mapping.
    pub count: u8,
}

impl PdoParams {
    fn new(cob: u16, valid: bool, map: &[u32]) -> PdoParams {
        let mut p = PdoParams {
            cob: u32::from(cob) | if valid { 0 } else { COB_ID_INVALID },
            transmission: DEFAULT_TRANSMISSION,
            ..PdoParams::default()
        };
        for (d, s) in p.map.iter_mut().zip(map) {
            *d = *s;
            p.count += 1;
        }
        p
    }

    /// Whether the PDO is on.
    #[must_use]
    pub const fn valid(&self) -> bool {
        self.cob & COB_ID_INVALID == 0
    }

    /// Whether it is sent/applied on SYNC.
    #[must_use]
    pub const fn synchronous(&self) -> bool {
        self.transmission <= 240
    }

    /// The mapped entries.
    pub fn entries(&self) -> impl Iterator<Item = MapEntry> + '_ {
        self.map
            .iter()
            .take(usize::from(self.count))
            .map(|&raw| MapEntry::from_raw(raw))
    }
}

/// The drive's dictionary: every value the drive has.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct DriveOd {
    pub error_register: u8,
    pub cob_sync: u32,
    pub cycle_period_us: u32,
    pub heartbeat_ms: u16,
    /// 0x1016:01, the consumer heartbeat time entry (master node << 16 | ms; 0: not used).
    pub consumer_heartbeat: u32,
    /// 0x6007, the abort connection option code (reset by a reset node, not by a reset communication).
    pub abort_connection: i16,
    pub rpdo: [PdoParams; 4],
    pub tpdo: [PdoParams; 4],
    pub controlword: u16,
    pub statusword: u16,
    pub mode: i8,
    pub mode_display: i8,
    pub position: i32,
    pub velocity: i32,
    pub target_torque: i16,
    pub rated_torque_mnm: u32,
    pub torque_actual: i16,
    pub target_position: i32,
    pub target_velocity: i32,
    pub encoder_increments: u32,
    pub encoder_motor_revs: u32,
    pub gear_motor_revs: u32,
    pub gear_shaft_revs: u32,
    /// The fault knob: writes to this object are aborted with this code.
    pub refuse: Option<(Addr, AbortCode)>,
    /// Whether SDO access is allowed (not in NMT "stopped").
    pub sdo_allowed: bool,
}

/// Access rights of an entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Access {
    Ro,
    Rw,
}

/// The communication objects after a reset (CiA 402's default mapping: RPDO1 the controlword, TPDO1
/// the statusword; the other PDOs off).
fn default_pdos(node: NodeId) -> ([PdoParams; 4], [PdoParams; 4]) {
    let rpdo = [1u8, 2, 3, 4].map(|i| {
        let map: &[u32] = if i == 1 { &[0x6040_0010] } else { &[] };
        PdoParams::new(Function::Rpdo(i).cob_id(node), i == 1, map)
    });
    let tpdo = [1u8, 2, 3, 4].map(|i| {
        let map: &[u32] = if i == 1 { &[0x6041_0010] } else { &[] };
        PdoParams::new(Function::Tpdo(i).cob_id(node), i == 1, map)
    });
    (rpdo, tpdo)
}

impl DriveOd {
    /// A dictionary after power-up.
    #[must_use]
    pub fn new(
        node: NodeId,
        increments_per_motor_rev: u32,
        gear_ratio: f64,
        rated_torque_mnm: u32,
    ) -> DriveOd {
        let (rpdo, tpdo) = default_pdos(node);
        // The gear ratio as motor revolutions per 1000 shaft revolutions (0x6091 is a ratio of integers).
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let gear_motor_revs = (gear_ratio * 1000.0).round().clamp(1.0, f64::from(u32::MAX)) as u32;
        DriveOd {
            error_register: 0,
            cob_sync: 0x80,
            cycle_period_us: 0,
            heartbeat_ms: 0,
            consumer_heartbeat: 0,
            abort_connection: rtd_canopen::cia402::ABORT_CONNECTION_FAULT,
            rpdo,
            tpdo,
            controlword: 0,
            statusword: 0,
            mode: 0,
            mode_display: 0,
            position: 0,
            velocity: 0,
            target_torque: 0,
            rated_torque_mnm,
            torque_actual: 0,
            target_position: 0,
            target_velocity: 0,
            encoder_increments: increments_per_motor_rev,
            encoder_motor_revs: 1,
            gear_motor_revs,
            gear_shaft_revs: 1000,
            refuse: None,
            sdo_allowed: true,
        }
    }

    /// NMT reset communication: the communication objects to their defaults.
    pub fn reset_communication(&mut self, node: NodeId) {
        (self.rpdo, self.tpdo) = default_pdos(node);
        self.cob_sync = 0x80;
        self.cycle_period_us = 0;
        self.heartbeat_ms = 0;
        self.consumer_heartbeat = 0;
    }

    fn pdo_slot(&mut self, index: u16) -> Option<(&mut PdoParams, bool, bool)> {
        // (params, is a mapping object, is an RPDO)
        let (i, map, rx) = match index {
            0x1400..=0x1403 => (index - 0x1400, false, true),
            0x1600..=0x1603 => (index - 0x1600, true, true),
            0x1800..=0x1803 => (index - 0x1800, false, false),
            0x1A00..=0x1A03 => (index - 0x1A00, true, false),
            _ => return None,
        };
        let set = if rx { &mut self.rpdo } else { &mut self.tpdo };
        set.get_mut(usize::from(i)).map(|p| (p, map, rx))
    }

    /// The type, access and value of an entry.
    fn entry(&mut self, addr: Addr) -> Option<(DataType, Access, i64)> {
        use Access::{Ro, Rw};
        use DataType as T;
        if let Some((p, map, _)) = self.pdo_slot(addr.index) {
            return Some(match (map, addr.sub) {
                (false, 0) => (T::Unsigned8, Ro, 2),
                (false, 1) => (T::Unsigned32, Rw, i64::from(p.cob)),
                (false, 2) => (T::Unsigned8, Rw, i64::from(p.transmission)),
                (true, 0) => (T::Unsigned8, Rw, i64::from(p.count)),
                (true, s @ 1..=8) => (T::Unsigned32, Rw, i64::from(*p.map.get(usize::from(s) - 1)?)),
                _ => return None,
            });
        }
        let v = |t, a, x: i64| Some((t, a, x));
        match (addr.index, addr.sub) {
            (0x1000, 0) => v(T::Unsigned32, Ro, i64::from(DEVICE_TYPE)),
            (0x1001, 0) => v(T::Unsigned8, Ro, i64::from(self.error_register)),
            (0x1005, 0) => v(T::Unsigned32, Rw, i64::from(self.cob_sync)),
            (0x1006, 0) => v(T::Unsigned32, Rw, i64::from(self.cycle_period_us)),
            (0x1016, 0) => v(T::Unsigned8, Ro, 1),
            (0x1016, 1) => v(T::Unsigned32, Rw, i64::from(self.consumer_heartbeat)),
            (0x1017, 0) => v(T::Unsigned16, Rw, i64::from(self.heartbeat_ms)),
            (0x6007, 0) => v(T::Integer16, Rw, i64::from(self.abort_connection)),
            (0x6040, 0) => v(T::Unsigned16, Rw, i64::from(self.controlword)),
            (0x6041, 0) => v(T::Unsigned16, Ro, i64::from(self.statusword)),
            (0x6060, 0) => v(T::Integer8, Rw, i64::from(self.mode)),
            (0x6061, 0) => v(T::Integer8, Ro, i64::from(self.mode_display)),
            (0x6064, 0) => v(T::Integer32, Ro, i64::from(self.position)),
            (0x606C, 0) => v(T::Integer32, Ro, i64::from(self.velocity)),
            (0x6071, 0) => v(T::Integer16, Rw, i64::from(self.target_torque)),
            (0x6076, 0) => v(T::Unsigned32, Rw, i64::from(self.rated_torque_mnm)),
            (0x6077, 0) => v(T::Integer16, Ro, i64::from(self.torque_actual)),
            (0x607A, 0) => v(T::Integer32, Rw, i64::from(self.target_position)),
            (0x60FF, 0) => v(T::Integer32, Rw, i64::from(self.target_velocity)),
            (0x608F, 0) | (0x6091, 0) => v(T::Unsigned8, Ro, 2),
            (0x608F, 1) => v(T::Unsigned32, Rw, i64::from(self.encoder_increments)),
            (0x608F, 2) => v(T::Unsigned32, Rw, i64::from(self.encoder_motor_revs)),
            (0x6091, 1) => v(T::Unsigned32, Rw, i64::from(self.gear_motor_revs)),
            (0x6091, 2) => v(T::Unsigned32, Rw, i64::from(self.gear_shaft_revs)),
            (0x6502, 0) => v(T::Unsigned32, Ro, i64::from(SUPPORTED_MODES)),
            _ => None,
        }
    }

    /// The value of a mapped object (for a TPDO), `None` if it is not in the dictionary.
    pub fn value(&mut self, addr: Addr) -> Option<i64> {
        self.entry(addr).map(|(_, _, v)| v)
    }

    /// Stores a value (range already checked by the caller; values are truncated to the type).
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    fn store(&mut self, addr: Addr, x: i64) {
        if let Some((p, map, _)) = self.pdo_slot(addr.index) {
            match (map, addr.sub) {
                (false, 1) => p.cob = x as u32,
                (false, 2) => p.transmission = x as u8,
                (true, 0) => p.count = x as u8,
                (true, s @ 1..=8) => {
                    if let Some(e) = p.map.get_mut(usize::from(s) - 1) {
                        *e = x as u32;
                    }
                }
                _ => {}
            }
            return;
        }
        match (addr.index, addr.sub) {
            (0x1005, 0) => self.cob_sync = x as u32,
            (0x1006, 0) => self.cycle_period_us = x as u32,
            (0x1016, 1) => self.consumer_heartbeat = x as u32,
            (0x1017, 0) => self.heartbeat_ms = x as u16,
            (0x6007, 0) => self.abort_connection = x as i16,
            (0x6040, 0) => self.controlword = x as u16,
            (0x6060, 0) => self.mode = x as i8,
            (0x6071, 0) => self.target_torque = x as i16,
            (0x6076, 0) => self.rated_torque_mnm = x as u32,
            (0x607A, 0) => self.target_position = x as i32,
            (0x60FF, 0) => self.target_velocity = x as i32,
            (0x608F, 1) => self.encoder_increments = x as u32,
            (0x608F, 2) => self.encoder_motor_revs = x as u32,
            (0x6091, 1) => self.gear_motor_revs = x as u32,
            (0x6091, 2) => self.gear_shaft_revs = x as u32,
            _ => {}
        }
    }

    /// Whether `raw` is an entry this drive maps into an RPDO (`rx`) or a TPDO.
    fn mappable(raw: u32, rx: bool) -> Result<(), AbortCode> {
        let e = MapEntry::from_raw(raw);
        let v = obj::variable(e.addr).ok_or(AbortCode::NO_OBJECT)?;
        let want = if rx { Mapping::Rpdo } else { Mapping::Tpdo };
        if v.mapping != want || v.data_type.bits() != Some(e.bits) {
            return Err(AbortCode::NOT_MAPPABLE);
        }
        Ok(())
    }

    /// CiA 301's checks of a PDO parameter write.
    fn check_pdo_write(&mut self, addr: Addr, x: i64) -> Result<(), AbortCode> {
        let Some((p, map, rx)) = self.pdo_slot(addr.index) else {
            return Ok(());
        };
        let p = *p;
        match (map, addr.sub) {
            (true, 0) => {
                if p.valid() {
                    return Err(AbortCode::DEVICE_STATE);
                }
                let n = usize::try_from(x).map_err(|_| AbortCode::INVALID_VALUE)?;
                let entries = p.map.get(..n).ok_or(AbortCode::PDO_TOO_LONG)?;
                let bits: u32 = entries
                    .iter()
                    .map(|&raw| u32::from(MapEntry::from_raw(raw).bits))
                    .sum();
                if bits > 64 {
                    return Err(AbortCode::PDO_TOO_LONG);
                }
                entries.iter().try_for_each(|&raw| Self::mappable(raw, rx))
            }
            (true, _) => {
                if p.valid() || p.count != 0 {
                    return Err(AbortCode::DEVICE_STATE);
                }
                u32::try_from(x).map_or(Err(AbortCode::INVALID_VALUE), |raw| Self::mappable(raw, rx))
            }
            _ => Ok(()),
        }
    }
}

impl ObjectDictionary for DriveOd {
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode> {
        if !self.sdo_allowed {
            return Err(AbortCode::DEVICE_STATE);
        }
        let Some((t, _, x)) = self.entry(addr) else {
            return Err(if self.entry(Addr::new(addr.index, 0)).is_some() {
                AbortCode::NO_SUBINDEX
            } else {
                AbortCode::NO_OBJECT
            });
        };
        let len = usize::from(t.bits().unwrap_or(32) / 8);
        if write_le(out, 0, len, x) {
            Ok(len)
        } else {
            Err(AbortCode::OUT_OF_MEMORY)
        }
    }

    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode> {
        if !self.sdo_allowed {
            return Err(AbortCode::DEVICE_STATE);
        }
        let Some((t, access, _)) = self.entry(addr) else {
            return Err(if self.entry(Addr::new(addr.index, 0)).is_some() {
                AbortCode::NO_SUBINDEX
            } else {
                AbortCode::NO_OBJECT
            });
        };
        if access == Access::Ro {
            return Err(AbortCode::READ_ONLY);
        }
        let len = usize::from(t.bits().unwrap_or(32) / 8);
        if data.len() != len {
            return Err(AbortCode::LENGTH_MISMATCH);
        }
        if let Some((a, code)) = self.refuse
            && a == addr
        {
            return Err(code);
        }
        let x = read_le(data, 0, len, is_signed(t)).ok_or(AbortCode::LENGTH_MISMATCH)?;
        if addr == obj::MODES_OF_OPERATION.addr && rtd_canopen::cia402::Mode::from_raw(x as i8).is_none() {
            return Err(AbortCode::INVALID_VALUE);
        }
        self.check_pdo_write(addr, x)?;
        self.store(addr, x);
        Ok(())
    }
}

/// Packs a TPDO's mapped objects into a frame's bytes; `None` if an entry is not in the dictionary.
pub fn pack(od: &mut DriveOd, p: &PdoParams) -> Option<([u8; 8], usize)> {
    let mut data = [0u8; 8];
    let mut offset = 0;
    for e in p.entries() {
        let len = usize::from(e.bits / 8);
        let x = od.value(e.addr)?;
        if !write_le(&mut data, offset, len, x) {
            return None;
        }
        offset += len;
    }
    Some((data, offset))
}

/// Unpacks an RPDO's bytes into the mapped objects; false (nothing stored) if the length differs from
/// the mapping's (CiA 301: such a PDO is not processed, EMCY 0x8210).
pub fn unpack(od: &mut DriveOd, p: &PdoParams, data: &[u8]) -> bool {
    let total: usize = p.entries().map(|e| usize::from(e.bits / 8)).sum();
    if total != data.len() {
        return false;
    }
    let mut offset = 0;
    let entries: [Option<MapEntry>; MAX_ENTRIES] = core::array::from_fn(|i| p.entries().nth(i));
    for e in entries.into_iter().flatten() {
        let len = usize::from(e.bits / 8);
        let signed = obj::variable(e.addr).is_some_and(|v| is_signed(v.data_type));
        if let Some(x) = read_le(data, offset, len, signed) {
            od.store(e.addr, x);
        }
        offset += len;
    }
    true
}
