//! What a move achieved, computed from a recorded trace: pure functions, no I/O, no clock.
//!
//! `jog move --wait` records one [`TracePoint`] per state sample from the command until the joint has
//! settled (or a cap), then calls [`MoveMetrics::from_trace`]. Definitions (step = target − start):
//! - **duration**: from the first sample after the command to the first sample whose motion is no longer
//!   a move (the profile's end as the daemon reports it), s.
//! - **settling time**: from the same start to the last sample outside the band
//!   `|position − target| > 0.5 % · |step|`, after which every recorded sample stays inside, s; `None` if
//!   the last recorded sample is outside the band (not settled within the recording).
//! - **overshoot**: the largest excursion past the target in the direction of the step, rad (≥ 0), and
//!   as a percentage of `|step|` (`None` for a zero step).
//! - **peak |i_q|**: the largest measured q-axis current magnitude, A.
//! - **final error**: target − position of the last recorded sample, rad.
//!
//! What this module does not do: decide when to stop recording (the caller's policy), or judge whether
//! the figures are good.

/// Settling band, as a fraction of the step size (±0.5 %).
pub const SETTLING_BAND_REL: f64 = 0.005;

/// One state sample of the moving joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracePoint {
    /// Time since the first sample after the command, s (non-decreasing along the trace).
    pub t_s: f64,
    /// Measured joint position, rad.
    pub position_rad: f64,
    /// Measured q-axis current, A.
    pub iq_a: f64,
    /// True while the daemon reports the move's profile as running.
    pub moving: bool,
}

/// The figures of one move. Times in s from the first sample after the command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveMetrics {
    /// Where the move started, rad (`jog` gives the setpoint when the command was sent).
    pub start_rad: f64,
    /// Target position, rad.
    pub target_rad: f64,
    /// Time until the profile ended, s; `None` if the trace ends while still moving.
    pub duration_s: Option<f64>,
    /// Time until the position stayed within ±0.5 % of the step, s; `None` if not settled.
    pub settling_time_s: Option<f64>,
    /// Largest excursion past the target in the step's direction, rad (≥ 0).
    pub overshoot_rad: f64,
    /// [`MoveMetrics::overshoot_rad`] as a percentage of `|step|`; `None` for a zero step.
    pub overshoot_pct: Option<f64>,
    /// Largest measured `|i_q|`, A.
    pub peak_iq_a: f64,
    /// Target − last recorded position, rad.
    pub final_error_rad: f64,
}

/// Why no metrics can be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetricsError {
    /// The trace has no samples.
    EmptyTrace,
}

impl core::fmt::Display for MetricsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::EmptyTrace => f.write_str("no state sample was recorded during the move"),
        }
    }
}

impl core::error::Error for MetricsError {}

impl MoveMetrics {
    /// Compute the figures of a move from `start_rad` to `target_rad` recorded as `trace`.
    ///
    /// # Errors
    /// [`MetricsError::EmptyTrace`] for an empty trace.
    pub fn from_trace(start_rad: f64, target_rad: f64, trace: &[TracePoint]) -> Result<Self, MetricsError> {
        let last = trace.last().ok_or(MetricsError::EmptyTrace)?;
        let step = target_rad - start_rad;
        let band = SETTLING_BAND_REL * step.abs();
        let direction = if step >= 0.0 { 1.0 } else { -1.0 };

        let duration_s = trace.iter().find(|p| !p.moving).map(|p| p.t_s);
        let outside = |p: &TracePoint| (p.position_rad - target_rad).abs() > band;
        let settling_time_s = match trace.iter().rposition(outside) {
            None => Some(0.0),
            Some(i) if i + 1 == trace.len() => None,
            Some(i) => trace.get(i + 1).map(|p| p.t_s),
        };
        let overshoot_rad = trace
            .iter()
            .map(|p| direction * (p.position_rad - target_rad))
            .fold(0.0_f64, f64::max);
        let overshoot_pct = (step != 0.0).then(|| 100.0 * overshoot_rad / step.abs());
        let peak_iq_a = trace.iter().map(|p| p.iq_a.abs()).fold(0.0_f64, f64::max);
        Ok(Self {
            start_rad,
            target_rad,
            duration_s,
            settling_time_s,
            overshoot_rad,
            overshoot_pct,
            peak_iq_a,
            final_error_rad: target_rad - last.position_rad,
        })
    }

    /// The figures as a JSON object with the keys `start_rad`, `target_rad`, `duration_s`,
    /// `settling_time_s`, `overshoot_rad`, `overshoot_pct`, `peak_iq_a`, `final_error_rad` (`null` for
    /// `None`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "start_rad": self.start_rad,
            "target_rad": self.target_rad,
            "duration_s": self.duration_s,
            "settling_time_s": self.settling_time_s,
            "overshoot_rad": self.overshoot_rad,
            "overshoot_pct": self.overshoot_pct,
            "peak_iq_a": self.peak_iq_a,
            "final_error_rad": self.final_error_rad,
        })
    }
}

/// Human-readable, one figure per line.
impl core::fmt::Display for MoveMetrics {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let opt = |v: Option<f64>, unit: &str| match v {
            Some(v) => format!("{v:.4} {unit}"),
            None => "n/a".to_owned(),
        };
        writeln!(f, "move {:.4} -> {:.4} rad", self.start_rad, self.target_rad)?;
        writeln!(f, "  duration       {}", opt(self.duration_s, "s"))?;
        writeln!(f, "  settling ±0.5% {}", opt(self.settling_time_s, "s"))?;
        let pct = self
            .overshoot_pct
            .map_or_else(String::new, |p| format!(" ({p:.3} %)"));
        writeln!(f, "  overshoot      {:.6} rad{pct}", self.overshoot_rad)?;
        writeln!(f, "  peak |i_q|     {:.3} A", self.peak_iq_a)?;
        write!(f, "  final error    {:.3e} rad", self.final_error_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(t_s: f64, position_rad: f64, iq_a: f64, moving: bool) -> TracePoint {
        TracePoint {
            t_s,
            position_rad,
            iq_a,
            moving,
        }
    }

    /// A second-order-like step response from 0 to 1 rad: rises, overshoots to 1.02, rings once below
    /// the band, then settles.
    fn synthetic() -> Vec<TracePoint> {
        vec![
            point(0.0, 0.0, 0.0, true),
            point(0.1, 0.5, 3.0, true),
            point(0.2, 0.9, -4.5, true),
            point(0.3, 1.02, -1.0, false), // profile ended here
            point(0.4, 0.99, 0.5, false),  // 1 % below: outside the ±0.5 % band
            point(0.5, 1.004, 0.1, false), // inside from here on
            point(0.6, 0.998, 0.0, false),
            point(0.7, 1.001, 0.0, false),
        ]
    }

    #[test]
    fn figures_of_a_synthetic_step() {
        let m = MoveMetrics::from_trace(0.0, 1.0, &synthetic()).unwrap();
        assert_eq!(m.duration_s, Some(0.3));
        assert_eq!(m.settling_time_s, Some(0.5));
        assert!((m.overshoot_rad - 0.02).abs() < 1e-12);
        assert!((m.overshoot_pct.unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(m.peak_iq_a, 4.5);
        assert!((m.final_error_rad - -0.001).abs() < 1e-12);
    }

    #[test]
    fn negative_steps_measure_overshoot_below_the_target() {
        // Mirror of the synthetic trace: 0 -> -1 rad.
        let trace: Vec<_> = synthetic()
            .into_iter()
            .map(|p| TracePoint {
                position_rad: -p.position_rad,
                ..p
            })
            .collect();
        let m = MoveMetrics::from_trace(0.0, -1.0, &trace).unwrap();
        assert!((m.overshoot_rad - 0.02).abs() < 1e-12);
        assert_eq!(m.settling_time_s, Some(0.5));
        assert!((m.final_error_rad - 0.001).abs() < 1e-12);
    }

    #[test]
    fn undershoot_is_not_overshoot_and_unsettled_is_none() {
        let trace = [
            point(0.0, 0.0, 0.0, true),
            point(0.1, 0.5, 1.0, true),
            point(0.2, 0.9, 1.0, true),
        ];
        let m = MoveMetrics::from_trace(0.0, 1.0, &trace).unwrap();
        assert_eq!(m.overshoot_rad, 0.0);
        assert_eq!(m.settling_time_s, None, "last sample is outside the band");
        assert_eq!(m.duration_s, None, "still moving at the end of the trace");
        assert!((m.final_error_rad - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_trace_inside_the_band_settles_at_zero_and_zero_steps_have_no_percentage() {
        let trace = [point(0.0, 2.0, 0.0, false), point(0.1, 2.0, 0.0, false)];
        let m = MoveMetrics::from_trace(2.0, 2.0, &trace).unwrap();
        assert_eq!(m.settling_time_s, Some(0.0));
        assert_eq!(m.duration_s, Some(0.0));
        assert_eq!(m.overshoot_pct, None);
        assert_eq!(
            MoveMetrics::from_trace(0.0, 1.0, &[]),
            Err(MetricsError::EmptyTrace)
        );
    }

    #[test]
    fn json_has_the_documented_keys() {
        let m = MoveMetrics::from_trace(0.0, 1.0, &synthetic()).unwrap();
        let v = m.to_json();
        for key in [
            "start_rad",
            "target_rad",
            "duration_s",
            "settling_time_s",
            "overshoot_rad",
            "overshoot_pct",
            "peak_iq_a",
            "final_error_rad",
        ] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert_eq!(v["settling_time_s"], 0.5);
        let text = m.to_string();
        assert!(text.contains("settling ±0.5% 0.5000 s"), "{text}");
    }
}
