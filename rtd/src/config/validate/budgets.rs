//! Two budgets that keep motion and timing honest: a joint's unhomed travel (`[joint.limits]`
//! `unhomed_travel_rad`) and the loop's overrun budget (`[rt]` `overrun_budget`, `overrun_window_ms`).
//! Defaults come from the engine (`JointLimits::default_unhomed_travel_rad`, `OverrunBudget::DEFAULT`).

use core::time::Duration;

use super::Checker;
use crate::config::raw::RawRt;
use crate::engine::OverrunBudget;
use crate::engine::settings::JointLimits;
use crate::engine::timing::TimingMonitor;

/// The longest overrun window, ms.
const MAX_WINDOW_MS: f64 = 60_000.0;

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

/// `rt.overrun_budget` (1..CAPACITY overruns) and `rt.overrun_window_ms` (long enough to hold one more
/// overrun than the budget at `period`, at most a minute).
pub(super) fn overrun_budget(c: &mut Checker, raw: &RawRt, period: Duration) -> OverrunBudget {
    let default = OverrunBudget::DEFAULT;
    let max_budget = TimingMonitor::CAPACITY - 1;
    let budget = raw.overrun_budget.map_or(Some(default.max_overruns), |n| {
        let ok = usize::try_from(n).is_ok_and(|n| (1..=max_budget).contains(&n));
        if !ok {
            c.report(
                "rt.overrun_budget",
                n,
                format!(
                    "must be within 1..={max_budget} overruns (the engine keeps the last {})",
                    TimingMonitor::CAPACITY
                ),
            );
        }
        u32::try_from(n).ok().filter(|_| ok)
    });
    let default_ms = default.window.as_secs_f64() * 1e3;
    // Each overrun takes at least two periods (the late cycle and one skipped), so a window shorter than
    // this can never hold budget + 1 of them and the fault could never trip.
    let period_ms = period.as_secs_f64() * 1e3;
    let shortest_ms = |budget: u32| f64::from(budget + 1) * 2.0 * period_ms;
    // Left out, the window is the default, lengthened for slow loops to the shortest that can trip (280 ms
    // at a 20 ms period with the default budget).
    let window_ms = raw
        .overrun_window_ms
        .unwrap_or_else(|| default_ms.max(shortest_ms(budget.unwrap_or(default.max_overruns))));
    let window_ms = if window_ms > 0.0 && window_ms <= MAX_WINDOW_MS {
        Some(window_ms)
    } else {
        c.report(
            "rt.overrun_window_ms",
            window_ms,
            format!("must be a finite number within 0..={MAX_WINDOW_MS} ms, > 0 (default {default_ms})"),
        );
        None
    };
    let (Some(max_overruns), Some(window_ms)) = (budget, window_ms) else {
        return default;
    };
    let shortest_ms = shortest_ms(max_overruns);
    if window_ms < shortest_ms {
        c.report(
            "rt.overrun_window_ms",
            window_ms,
            format!(
                "must be at least {shortest_ms} ms: {} overruns take at least 2 periods each ({period_ms} ms), so a \
                 shorter window never exceeds rt.overrun_budget = {max_overruns}; lengthen it or lower the budget",
                max_overruns + 1
            ),
        );
        return default;
    }
    OverrunBudget {
        max_overruns,
        window: Duration::from_secs_f64(window_ms / 1e3),
    }
}
