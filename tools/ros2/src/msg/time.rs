//! `builtin_interfaces/msg/Time`, `builtin_interfaces/msg/Duration` and `std_msgs/msg/Header`.

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds (since the UNIX epoch for stamps).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds (seconds saturate at `i32::MAX`, in 2038).
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: u32::try_from(ns % 1_000_000_000).unwrap_or(0),
        }
    }

    /// The wall clock now (CLOCK_REALTIME), as ROS stamps are.
    pub fn now() -> Self {
        let ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        Self::from_nanos(ns)
    }

    /// Zero (`sec == 0 && nanosec == 0`): in a trajectory's header, "start now".
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }

    pub(crate) fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }

    pub(crate) fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            sec: r.i32(field)?,
            nanosec: r.u32(field)?,
        })
    }
}

/// `builtin_interfaces/msg/Duration`: a signed span, seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Duration {
    /// Seconds (negative spans have negative seconds).
    pub sec: i32,
    /// Nanoseconds added to `sec`, `0..1e9`.
    pub nanosec: u32,
}

impl Duration {
    /// The span in seconds.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    pub(crate) fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            sec: r.i32(field)?,
            nanosec: r.u32(field)?,
        })
    }
}

/// `std_msgs/msg/Header`: a stamp and a frame id.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// The stamp.
    pub stamp: Time,
    /// The frame id (empty for joint states).
    pub frame_id: String,
}

impl Header {
    pub(crate) fn write(&self, w: &mut CdrWriter) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }

    pub(crate) fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time::read(r, "header.stamp")?,
            frame_id: r.string("header.frame_id")?,
        })
    }
}
