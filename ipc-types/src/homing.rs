//! What became of the stored homing at start-up, per joint: the [`crate::JointState`] byte that tells a tool why
//! a joint that had a homing record came up unhomed (issue 14). The numbers behind a discard (the counts by which
//! the motor angle disagreed) are in the daemon's log; the state carries the reason only.

use crate::UnknownValue;

/// The start-up restore of a joint's stored homing record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum HomingRestore {
    /// Nothing decided: no record was offered, or the joint has not reported a position yet.
    None = 0,
    /// The record's motor angle agreed with the live one: the joint came up homed.
    Restored = 1,
    /// Discarded: the live motor angle differs from the record's (the joint moved while the daemon was off,
    /// or the record is another joint's). The joint starts unhomed.
    AngleMismatch = 2,
    /// Discarded: the record would put the joint outside its soft limits (changed limits, a stale or planted
    /// file, or its offset is not finite). The joint starts unhomed.
    OutsideLimits = 3,
}

impl HomingRestore {
    /// Short lower-case name, as tools print it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Restored => "restored",
            Self::AngleMismatch => "discarded-angle-mismatch",
            Self::OutsideLimits => "discarded-outside-limits",
        }
    }

    /// Why the record was discarded, in a sentence with the way out; `None` unless it was.
    pub const fn discard_reason(self) -> Option<&'static str> {
        match self {
            Self::None | Self::Restored => None,
            Self::AngleMismatch => Some(
                "the motor angle differs from the stored record (the joint moved while the daemon was off, or \
                 the record is another joint's); home it again",
            ),
            Self::OutsideLimits => Some(
                "the stored record would put the joint outside its soft limits (limits changed, or a stale \
                 record); home it again",
            ),
        }
    }
}

impl TryFrom<u8> for HomingRestore {
    type Error = UnknownValue;
    fn try_from(v: u8) -> Result<Self, UnknownValue> {
        match v {
            0 => Ok(Self::None),
            1 => Ok(Self::Restored),
            2 => Ok(Self::AngleMismatch),
            3 => Ok(Self::OutsideLimits),
            _ => Err(UnknownValue(v)),
        }
    }
}

impl core::fmt::Display for HomingRestore {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_only_discards_have_a_reason() {
        for h in [
            HomingRestore::None,
            HomingRestore::Restored,
            HomingRestore::AngleMismatch,
            HomingRestore::OutsideLimits,
        ] {
            assert_eq!(HomingRestore::try_from(h as u8), Ok(h));
            let discarded = matches!(h, HomingRestore::AngleMismatch | HomingRestore::OutsideLimits);
            assert_eq!(h.discard_reason().is_some(), discarded, "{h}");
        }
        assert_eq!(HomingRestore::try_from(4), Err(UnknownValue(4)));
    }
}
