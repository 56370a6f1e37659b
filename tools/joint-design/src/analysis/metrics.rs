//! Step-response figures from uniformly sampled responses.
//!
//! Definitions (the same as MATLAB's `stepinfo` and python-control's `step_info`, which the
//! cross-check uses): rise time from 10 % to 90 % of the final value (first crossings, linear
//! interpolation between samples); overshoot = (peak − final)/|final| in %, 0 when the response
//! never exceeds its final value; settling time = the last time the response is outside ±2 % of
//! the final value (`None` when it is still outside at the end of the horizon). The final value is
//! the system's DC gain, not the last sample, so a slow tail counts as not settled.

use serde::Serialize;

/// Figures of one step response.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StepMetrics {
    /// Final value (the DC gain).
    pub final_value: f64,
    /// 10–90 % rise time (s); `None` if 90 % is never reached.
    pub rise_time_s: Option<f64>,
    /// Overshoot (% of the final value).
    pub overshoot_pct: f64,
    /// 2 % settling time (s); `None` when not settled within the horizon.
    pub settling_time_s: Option<f64>,
    /// Largest |value| and when.
    pub peak_abs: f64,
    /// Time of the peak (s).
    pub peak_time_s: f64,
}

/// Linear interpolation of the first time `v` crosses `level` upwards (for a positive final value).
fn first_crossing(dt: f64, v: &[f64], level: f64, sign: f64) -> Option<f64> {
    for k in 1..v.len() {
        let (a, b) = (sign * v[k - 1], sign * v[k]);
        if a < level && b >= level {
            return Some(dt * ((k - 1) as f64 + (level - a) / (b - a)));
        }
        if k == 1 && a >= level {
            return Some(0.0);
        }
    }
    None
}

/// Figures of the response `v[k]` at `t = k dt` to a unit step, with final value `final_value`.
pub fn step_metrics(dt: f64, v: &[f64], final_value: f64) -> StepMetrics {
    let sign = if final_value < 0.0 { -1.0 } else { 1.0 };
    let f = final_value.abs();
    let (peak_k, peak_abs) = v
        .iter()
        .enumerate()
        .map(|(k, x)| (k, x.abs()))
        .fold((0, 0.0), |acc, (k, x)| if x > acc.1 { (k, x) } else { acc });
    let rise = if f > 0.0 {
        match (
            first_crossing(dt, v, 0.1 * f, sign),
            first_crossing(dt, v, 0.9 * f, sign),
        ) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        }
    } else {
        None
    };
    let max_signed = v.iter().map(|x| sign * x).fold(f64::NEG_INFINITY, f64::max);
    let overshoot = if f > 0.0 {
        (100.0 * (max_signed - f) / f).max(0.0)
    } else {
        0.0
    };
    let band = 0.02 * f;
    let settling = match v.iter().rposition(|x| (x - final_value).abs() > band) {
        None => Some(0.0),
        Some(k) if k + 1 == v.len() => None,
        Some(k) => Some(dt * (k + 1) as f64),
    };
    StepMetrics {
        final_value,
        rise_time_s: rise,
        overshoot_pct: overshoot,
        settling_time_s: settling,
        peak_abs,
        peak_time_s: dt * peak_k as f64,
    }
}

/// The value at time `t` by linear interpolation (`None` beyond the horizon).
pub fn value_at(dt: f64, v: &[f64], t: f64) -> Option<f64> {
    let x = t / dt;
    let k = x.floor() as usize;
    let a = *v.get(k)?;
    let b = v.get(k + 1).copied().unwrap_or(a);
    Some(a + (b - a) * (x - k as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_step_has_the_closed_form_figures() {
        // y = 1 − e^(−t): rise ln 9 = 2.1972 s, 2 % settling ln 50 = 3.912 s, no overshoot.
        let dt = 1e-3;
        let v: Vec<f64> = (0..20_000).map(|k| 1.0 - (-(k as f64) * dt).exp()).collect();
        let m = step_metrics(dt, &v, 1.0);
        assert!((m.rise_time_s.unwrap() - 9f64.ln()).abs() < 1e-5);
        assert!((m.settling_time_s.unwrap() - 50f64.ln()).abs() < 2e-3);
        assert_eq!(m.overshoot_pct, 0.0);
    }

    #[test]
    fn underdamped_second_order_overshoot_is_the_closed_form() {
        // ζ = 0.5, ω_n = 1: overshoot exp(−πζ/√(1−ζ²)) = 16.3 %.
        let (z, wn, dt) = (0.5f64, 1.0f64, 1e-3);
        let wd = wn * (1.0 - z * z).sqrt();
        let v: Vec<f64> = (0..30_000)
            .map(|k| {
                let t = k as f64 * dt;
                1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
            })
            .collect();
        let m = step_metrics(dt, &v, 1.0);
        let expect = 100.0 * (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
        assert!((m.overshoot_pct - expect).abs() < 1e-3, "{}", m.overshoot_pct);
    }

    #[test]
    fn a_slow_tail_is_not_settled() {
        let v: Vec<f64> = (0..1000)
            .map(|k| 0.9 * (1.0 - (-(k as f64) * 0.01).exp()))
            .collect();
        let m = step_metrics(0.01, &v, 1.0);
        assert!(m.settling_time_s.is_none());
        assert!(m.rise_time_s.is_none());
        assert_eq!(value_at(0.01, &v, 0.005), Some(0.5 * v[1]));
        assert_eq!(value_at(0.01, &v, 100.0), None);
    }
}
