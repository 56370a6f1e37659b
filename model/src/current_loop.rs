//! The motor board's i_q loop as seen from the position loop.
//!
//! The paper's FOC board settles i_q in "5 ms or so" (Section 5) and models it as a time delay. Here it
//! is a configurable [`CurrentLoopModel`]: ideal, a first-order lag, or a pure delay. The command is
//! saturated at the board's limit before it enters the model, so the output never exceeds the limit.
//!
//! This type holds the loop's own state and advances it alone; integrating it *together* with the
//! plant (exactly, in one linear system) is [`crate::joint::JointModel`]'s job. No allocation: the delay
//! line is a fixed ring of pending command changes.

use serde::{Deserialize, Serialize};

/// The paper's i_q settling time, s ("5 ms or so", Section 5).
pub const PAPER_SETTLING_TIME_S: f64 = 5e-3;

/// Default board current limit, A.
///
/// The paper states no limit for the FMC05707 or its board. Its simulated unit-step response peaks at
/// i_q ≈ 1.75 A per rad of step (Section 4.3); the 3π/2 rad experiment, which the paper says stayed
/// "within the acceptable range", would peak near 8.3 A on the linear model (4.71 rad × 1.76 A/rad),
/// so the default is 10 A.
pub const DEFAULT_CURRENT_LIMIT_A: f64 = 10.0;

/// Capacity of the delay line: pending command changes within one delay.
///
/// At a 1 kHz command rate and the paper's 5 ms, 5 entries are in flight; see [`CurrentLoop::set_command`]
/// for what happens when commands change faster than `delay / DELAY_LINE_CAPACITY`.
pub const DELAY_LINE_CAPACITY: usize = 64;

/// How i_q follows its (saturated) command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum CurrentLoopModel {
    /// i_q equals the command at once.
    Ideal,
    /// `τ di/dt = c − i`. A 2 % settling time of 5 ms is τ ≈ 1.25 ms (4τ).
    FirstOrderLag {
        /// `τ`, s (> 0).
        time_constant_s: f64,
    },
    /// i_q equals the command of `delay_s` earlier (the paper's model).
    Delay {
        /// Delay, s (> 0).
        delay_s: f64,
    },
}

impl CurrentLoopModel {
    /// The lag whose 2 % settling time (4τ) is the paper's 5 ms.
    pub const PAPER_LAG: Self = Self::FirstOrderLag {
        time_constant_s: PAPER_SETTLING_TIME_S / 4.0,
    };
    /// The paper's own modelling choice: a 5 ms delay.
    pub const PAPER_DELAY: Self = Self::Delay {
        delay_s: PAPER_SETTLING_TIME_S,
    };
}

impl Default for CurrentLoopModel {
    fn default() -> Self {
        Self::PAPER_LAG
    }
}

/// Configuration of the current loop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentLoopConfig {
    /// Dynamics, default [`CurrentLoopModel::PAPER_LAG`].
    pub model: CurrentLoopModel,
    /// Symmetric saturation of the command, A (> 0), default [`DEFAULT_CURRENT_LIMIT_A`].
    pub limit_a: f64,
}

impl Default for CurrentLoopConfig {
    fn default() -> Self {
        Self {
            model: CurrentLoopModel::default(),
            limit_a: DEFAULT_CURRENT_LIMIT_A,
        }
    }
}

/// A current-loop configuration out of range.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CurrentLoopError {
    /// The limit is not a finite number > 0.
    #[error("current limit must be finite and > 0 A, got {0}")]
    Limit(f64),
    /// The lag's time constant is not a finite number > 0.
    #[error("current-loop time constant must be finite and > 0 s, got {0}")]
    TimeConstant(f64),
    /// The delay is not a finite number > 0.
    #[error("current-loop delay must be finite and > 0 s, got {0}")]
    Delay(f64),
}

/// One command change waiting in the delay line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Pending {
    /// Loop-local time at which the change reaches the output, s.
    at_s: f64,
    /// The new output, A.
    value_a: f64,
}

/// State of the motor board's current loop.
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentLoop {
    config: CurrentLoopConfig,
    /// Saturated command, A.
    command_a: f64,
    /// Actual i_q, A.
    output_a: f64,
    /// Loop-local time, s (only the delay line reads it).
    time_s: f64,
    ring: [Pending; DELAY_LINE_CAPACITY],
    head: usize,
    len: usize,
}

/// Two times closer than this are the same instant for the delay line, s.
const TIME_EPS_S: f64 = 1e-12;

impl CurrentLoop {
    /// A loop at rest (command and output 0).
    ///
    /// # Errors
    /// [`CurrentLoopError`] for a limit, time constant or delay that is not finite and > 0.
    pub fn new(config: CurrentLoopConfig) -> Result<Self, CurrentLoopError> {
        if !(config.limit_a.is_finite() && config.limit_a > 0.0) {
            return Err(CurrentLoopError::Limit(config.limit_a));
        }
        match config.model {
            CurrentLoopModel::Ideal => {}
            CurrentLoopModel::FirstOrderLag { time_constant_s: t } => {
                if !(t.is_finite() && t > 0.0) {
                    return Err(CurrentLoopError::TimeConstant(t));
                }
            }
            CurrentLoopModel::Delay { delay_s: t } => {
                if !(t.is_finite() && t > 0.0) {
                    return Err(CurrentLoopError::Delay(t));
                }
            }
        }
        Ok(Self {
            config,
            command_a: 0.0,
            output_a: 0.0,
            time_s: 0.0,
            ring: [Pending::default(); DELAY_LINE_CAPACITY],
            head: 0,
            len: 0,
        })
    }

    /// The configuration.
    #[must_use]
    pub const fn config(&self) -> &CurrentLoopConfig {
        &self.config
    }

    /// The saturated command now in force, A.
    #[must_use]
    pub const fn command_a(&self) -> f64 {
        self.command_a
    }

    /// The actual i_q, A.
    #[must_use]
    pub const fn output_a(&self) -> f64 {
        self.output_a
    }

    /// Sets a new command, saturated at `±limit_a` (NaN counts as 0, the board's safe value).
    ///
    /// Ideal: the output follows at once. Delay: the change is queued to reach the output after the
    /// delay; if the delay line is full, the newest queued change is overwritten with this one (the
    /// output then skips an intermediate value but never runs late).
    pub fn set_command(&mut self, iq_a: f64) {
        let limit = self.config.limit_a;
        let c = if iq_a.is_nan() {
            0.0
        } else {
            iq_a.clamp(-limit, limit)
        };
        if c == self.command_a {
            return;
        }
        self.command_a = c;
        match self.config.model {
            CurrentLoopModel::Ideal => self.output_a = c,
            CurrentLoopModel::FirstOrderLag { .. } => {}
            CurrentLoopModel::Delay { delay_s } => {
                let change = Pending {
                    at_s: self.time_s + delay_s,
                    value_a: c,
                };
                if self.len < DELAY_LINE_CAPACITY {
                    let tail = (self.head + self.len) % DELAY_LINE_CAPACITY;
                    if let Some(slot) = self.ring.get_mut(tail) {
                        *slot = change;
                        self.len += 1;
                    }
                } else {
                    let newest = (self.head + self.len - 1) % DELAY_LINE_CAPACITY;
                    if let Some(slot) = self.ring.get_mut(newest) {
                        slot.value_a = c;
                    }
                }
            }
        }
    }

    /// Time until the output next changes by itself, s: the next delay-line event, `None` if the output
    /// is constant or changes continuously (lag).
    #[must_use]
    pub fn time_to_next_change_s(&self) -> Option<f64> {
        if self.len == 0 {
            return None;
        }
        self.ring.get(self.head).map(|p| (p.at_s - self.time_s).max(0.0))
    }

    /// Advances the loop alone by `dt_s` (exact: lag `i ← c + (i − c) e^{−dt/τ}`, delay events applied
    /// in order). Non-finite or non-positive `dt_s` is ignored.
    pub fn advance(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        self.time_s += dt_s;
        match self.config.model {
            CurrentLoopModel::Ideal => {}
            CurrentLoopModel::FirstOrderLag { time_constant_s } => {
                let decay = (-dt_s / time_constant_s).exp();
                self.output_a = self.command_a + (self.output_a - self.command_a) * decay;
            }
            CurrentLoopModel::Delay { .. } => self.apply_due(),
        }
    }

    /// Sets the lag's output after [`crate::joint::JointModel`] integrated it jointly with the plant.
    pub(crate) fn set_lag_output(&mut self, output_a: f64) {
        self.output_a = output_a;
    }

    /// Advances only the loop-local clock (for callers that integrate the output themselves).
    pub(crate) fn advance_clock(&mut self, dt_s: f64) {
        self.time_s += dt_s;
        self.apply_due();
    }

    fn apply_due(&mut self) {
        // Relative tolerance too: after hours of loop time one f64 ulp of `time_s` exceeds 1e-12 s.
        let eps = TIME_EPS_S.max(self.time_s.abs() * 4.0 * f64::EPSILON);
        while self.len > 0 {
            let Some(p) = self.ring.get(self.head).copied() else {
                break;
            };
            if p.at_s > self.time_s + eps {
                break;
            }
            self.output_a = p.value_a;
            self.head = (self.head + 1) % DELAY_LINE_CAPACITY;
            self.len -= 1;
        }
    }

    /// Back to rest: command and output 0, delay line empty.
    pub fn reset(&mut self) {
        self.command_a = 0.0;
        self.output_a = 0.0;
        self.head = 0;
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp(model: CurrentLoopModel) -> CurrentLoop {
        CurrentLoop::new(CurrentLoopConfig { model, limit_a: 5.0 }).unwrap()
    }

    #[test]
    fn ideal_follows_at_once_and_saturates() {
        let mut l = lp(CurrentLoopModel::Ideal);
        l.set_command(2.0);
        assert_eq!(l.output_a(), 2.0);
        l.set_command(-9.0);
        assert_eq!(l.output_a(), -5.0);
        l.set_command(f64::NAN);
        assert_eq!(l.output_a(), 0.0);
    }

    #[test]
    fn paper_lag_settles_within_2_percent_in_5_ms() {
        let mut l = lp(CurrentLoopModel::PAPER_LAG);
        l.set_command(1.0);
        l.advance(4.8e-3);
        assert!(l.output_a() < 0.98, "{}", l.output_a());
        l.advance(0.2e-3);
        assert!(l.output_a() > 0.98, "{}", l.output_a());
        // Exact: one step equals many.
        let mut m = lp(CurrentLoopModel::PAPER_LAG);
        m.set_command(1.0);
        for _ in 0..50 {
            m.advance(0.1e-3);
        }
        assert!((m.output_a() - l.output_a()).abs() < 1e-12);
    }

    #[test]
    fn delay_holds_then_switches_exactly_after_the_delay() {
        let mut l = lp(CurrentLoopModel::PAPER_DELAY);
        l.set_command(1.0);
        l.advance(1e-3);
        l.set_command(2.0);
        assert_eq!(l.time_to_next_change_s(), Some(4e-3));
        l.advance(3.999e-3);
        assert_eq!(l.output_a(), 0.0);
        l.advance(0.001e-3);
        assert_eq!(l.output_a(), 1.0);
        l.advance(1e-3);
        assert_eq!(l.output_a(), 2.0);
        assert_eq!(l.time_to_next_change_s(), None);
    }

    #[test]
    fn delay_fires_on_time_after_a_long_run() {
        let mut l = lp(CurrentLoopModel::PAPER_DELAY);
        l.advance(36_000.0); // ten hours of loop time
        l.set_command(1.0);
        let t = l.time_to_next_change_s().unwrap();
        assert!((t - 5e-3).abs() < 1e-9);
        l.advance(t);
        assert_eq!(l.output_a(), 1.0);
    }

    #[test]
    fn full_delay_line_overwrites_the_newest_change() {
        let mut l = lp(CurrentLoopModel::PAPER_DELAY);
        for k in 0..(DELAY_LINE_CAPACITY + 10) {
            l.set_command(0.01 * (k as f64 + 1.0));
            l.advance(1e-6);
        }
        l.advance(1.0);
        let last = 0.01 * (DELAY_LINE_CAPACITY + 10) as f64;
        assert!((l.output_a() - last).abs() < 1e-12);
    }

    #[test]
    fn bad_configs_are_rejected() {
        let bad = |model, limit_a| CurrentLoop::new(CurrentLoopConfig { model, limit_a }).unwrap_err();
        assert_eq!(bad(CurrentLoopModel::Ideal, 0.0), CurrentLoopError::Limit(0.0));
        assert!(matches!(
            bad(
                CurrentLoopModel::FirstOrderLag {
                    time_constant_s: f64::NAN
                },
                1.0
            ),
            CurrentLoopError::TimeConstant(_)
        ));
        assert_eq!(
            bad(CurrentLoopModel::Delay { delay_s: -1.0 }, 1.0),
            CurrentLoopError::Delay(-1.0)
        );
    }
}
