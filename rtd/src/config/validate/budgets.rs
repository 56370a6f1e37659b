//! Two budgets that keep motion and timing honest: a joint's unhomed travel (`[joint.limits]`
//! `unhomed_travel_rad`) and the loop's overrun budget (`[rt]` `overrun_budget`, `overrun_stall_ms`,
//! `overrun_window_ms`).
//! Defaults come from the engine (`JointLimits::default_unhomed_travel_rad`, `OverrunBudget::DEFAULT`).

use core::time::Duration;

use super::Checker;
use crate::config::raw::RawRt;
use crate::engine::settings::JointLimits;
use crate::engine::{OverrunBudget, valid};

/// `limits.unhomed_travel_rad`: finite, > 0 and at most the width of the soft limits (`min`, `max`, already
/// checked); left out, the default.
pub(super) fn unhomed_travel(c: &mut Checker, key: &str, raw: Option<f64>, min: f64, max: f64) -> f64 {
    let width = max - min;
    let default = JointLimits::default_unhomed_travel_rad(min, max);
    let Some(travel) = raw else {
        return default;
    };
    if width.is_nan() || width <= 0.0 {
        // position_min_rad >= position_max_rad is reported on its own key.
        return default;
    }
    if travel > 0.0 && travel <= width {
        travel
    } else {
        c.report(
            key,
            travel,
            format!(
                "must be > 0 and at most the width of the soft limits, position_max_rad - position_min_rad = \
                 {width} rad: an unhomed joint may not travel further than a homed one can (default {default:.4})"
            ),
        );
        default
    }
}

/// The longest overrun window, ms.
const MAX_WINDOW_MS: f64 = 60_000.0;

/// `rt.overrun_budget`, `rt.overrun_stall_ms` and `rt.overrun_window_ms` as the engine's [`OverrunBudget`]. The
/// count's range, a stalled time > 0 and a window > 0 are the engine's rules (`valid::check_overrun_budget`,
/// reported with the engine's other violations; a count the settings' type cannot hold becomes 0, which the
/// engine refuses, and the report shows the file's value). The file's own: a window of at most a minute, long
/// enough to hold one more overrun than the budget at `period` (`valid::shortest_overrun_window`), and a stalled
/// time of at most a minute. Left out, the window is the default, lengthened for slow loops to that shortest
/// one (280 ms at a 20 ms period with the default budget), and the stalled time half the window.
pub(super) fn overrun_budget(c: &mut Checker, raw: &RawRt, period: Duration) -> OverrunBudget {
    let default = OverrunBudget::DEFAULT;
    let max_overruns = raw
        .overrun_budget
        .map_or(default.max_overruns, |n| u32::try_from(n).unwrap_or(0));
    let shortest = valid::shortest_overrun_window(max_overruns, period);
    let window = overrun_window(c, raw, max_overruns, period, default.window.max(shortest));
    let max_stalled = raw.overrun_stall_ms.map_or_else(
        || OverrunBudget::default_max_stalled(window),
        |stall_ms| {
            if stall_ms.is_finite() && stall_ms <= MAX_WINDOW_MS {
                Duration::try_from_secs_f64(stall_ms.max(0.0) / 1e3).unwrap_or(Duration::ZERO)
            } else {
                c.report(
                    "rt.overrun_stall_ms",
                    stall_ms,
                    format!(
                        "must be a finite number within 0..={MAX_WINDOW_MS} ms, > 0 (default half of \
                         rt.overrun_window_ms: {} ms)",
                        ms(OverrunBudget::default_max_stalled(window))
                    ),
                );
                OverrunBudget::default_max_stalled(window)
            }
        },
    );
    OverrunBudget {
        max_overruns,
        max_stalled,
        window,
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// `rt.overrun_window_ms` (`default` when left out or unusable).
fn overrun_window(
    c: &mut Checker,
    raw: &RawRt,
    max_overruns: u32,
    period: Duration,
    default: Duration,
) -> Duration {
    let Some(window_ms) = raw.overrun_window_ms else {
        return default;
    };
    let shortest = valid::shortest_overrun_window(max_overruns, period);
    let window = if window_ms.is_finite() && window_ms <= MAX_WINDOW_MS {
        Duration::try_from_secs_f64(window_ms.max(0.0) / 1e3).unwrap_or(Duration::ZERO)
    } else {
        c.report(
            "rt.overrun_window_ms",
            window_ms,
            format!(
                "must be a finite number within 0..={MAX_WINDOW_MS} ms, > 0 (default {})",
                ms(OverrunBudget::DEFAULT.window)
            ),
        );
        default
    };
    let counts = valid::check_overrun_budget(OverrunBudget {
        max_overruns,
        max_stalled: OverrunBudget::default_max_stalled(window),
        window,
    })
    .is_none();
    if counts && window < shortest {
        c.report(
            "rt.overrun_window_ms",
            window_ms,
            format!(
                "must be at least {} ms: {} overruns take at least 2 periods each ({} ms), so a shorter window \
                 never exceeds rt.overrun_budget = {max_overruns}; lengthen it or lower the budget",
                ms(shortest),
                max_overruns + 1,
                ms(period)
            ),
        );
    }
    window
}
