//! `diagnostic_msgs/msg/DiagnosticArray`, written: the ROS convention for status (`/diagnostics`,
//! rqt_robot_monitor, diagnostic_aggregator read it). One [`DiagnosticStatus`] per joint (mode, motion, homed,
//! faults, warnings) and one for the bridge's last trajectory verdict.

use super::time::Header;
use crate::cdr::CdrWriter;

/// `DiagnosticStatus.level`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Level {
    /// Fine.
    Ok = 0,
    /// Works, but look (warnings, quick-stop).
    Warn = 1,
    /// Does not work (a latched fault, a rejected trajectory).
    Error = 2,
    /// No recent data.
    Stale = 3,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value, as text.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DiagnosticStatus {
    /// Level.
    pub level: Level,
    /// What is reported on (`rtd/<instance>/<joint>`).
    pub name: String,
    /// One line for a person.
    pub message: String,
    /// The hardware (the joint's bus and CAN nodes).
    pub hardware_id: String,
    /// Details.
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// The statuses.
    pub status: Vec<DiagnosticStatus>,
}

impl DiagnosticArray {
    /// The CDR payload.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(256 * self.status.len().max(1));
        self.header.write(&mut w);
        w.count(self.status.len());
        for s in &self.status {
            w.u8(s.level as u8);
            w.string(&s.name);
            w.string(&s.message);
            w.string(&s.hardware_id);
            w.count(s.values.len());
            for kv in &s.values {
                w.string(&kv.key);
                w.string(&kv.value);
            }
        }
        w.finish()
    }
}
