//! The checks every commanded value passes on its way into the reference ([`super::motion::Motion`]'s entry
//! points call them): finite, within the position bounds, within the joint's rates. Pure functions returning the
//! typed [`RejectReason`]; no state, no allocation.

use rtd_ipc_types::{CommandField, RejectReason};

use super::reference::{MotionLimits, PositionBounds};

/// The refusal of a position outside `limits`' bounds, as the bounds' kind names it.
pub(super) fn outside(value: f64, limits: &MotionLimits) -> RejectReason {
    let (min, max) = (limits.position_min_rad, limits.position_max_rad);
    match limits.bounds {
        PositionBounds::SoftLimits => RejectReason::OutsideLimits { value, min, max },
        PositionBounds::UnhomedTravel => RejectReason::OutsideTravel { value, min, max },
    }
}

/// A commanded position: finite and within the bounds.
pub(super) fn admit_position(value: f64, limits: &MotionLimits) -> Result<f64, RejectReason> {
    if !value.is_finite() {
        return Err(RejectReason::InvalidArgument {
            field: CommandField::Position,
            value,
        });
    }
    if (limits.position_min_rad..=limits.position_max_rad).contains(&value) {
        Ok(value)
    } else {
        Err(outside(value, limits))
    }
}

/// A commanded rate (velocity, acceleration setpoint), either sign: finite and |value| ≤ `limit`.
pub(super) fn admit_rate(field: CommandField, value: f64, limit: f64) -> Result<f64, RejectReason> {
    if !value.is_finite() {
        Err(RejectReason::InvalidArgument { field, value })
    } else if value.abs() > limit {
        Err(RejectReason::LimitExceeded { field, value, limit })
    } else {
        Ok(value)
    }
}

/// A requested bound (profile velocity, acceleration): finite, > 0 and ≤ `limit`.
pub(super) fn admit_bound(field: CommandField, value: f64, limit: f64) -> Result<f64, RejectReason> {
    if !(value.is_finite() && value > 0.0) {
        Err(RejectReason::InvalidArgument { field, value })
    } else {
        admit_rate(field, value, limit)
    }
}
