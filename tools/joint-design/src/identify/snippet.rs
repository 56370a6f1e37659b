//! The identification's result as TOML: `[joint]`, `[current_loop]` and `[identified]` (the format is in the
//! module docs of [`crate::identify`]).

use rtd_model::JointParams;
use serde::{Deserialize, Serialize};

use crate::analysis::model::CurrentLoop;

/// The z value of a two-sided 95 % interval of a normal estimate.
pub const Z95: f64 = 1.959_964;

/// A value and its two-sided 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Lower end of the interval.
    pub low: f64,
    /// Upper end of the interval.
    pub high: f64,
}

impl Estimate {
    /// `value ± Z95·sigma`.
    #[must_use]
    pub fn normal(value: f64, sigma: f64) -> Self {
        Self {
            value,
            low: value - Z95 * sigma,
            high: value + Z95 * sigma,
        }
    }

    /// True when `x` lies in the interval.
    #[must_use]
    pub fn covers(&self, x: f64) -> bool {
        self.low <= x && x <= self.high
    }

    /// The interval's half width relative to the value.
    #[must_use]
    pub fn rel_half_width(&self) -> f64 {
        0.5 * (self.high - self.low) / self.value.abs()
    }
}

/// Every fitted parameter with its interval (the `[identified]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identified {
    /// How the intervals were computed.
    pub interval: String,
    /// `J`, kg·m² (for the given `k_t`).
    pub inertia_kgm2: Estimate,
    /// `k_b·I + K_d`, motor-shaft N·m per joint rad/s (for the given `k_t`).
    pub viscous_total_nms_per_rad: Estimate,
    /// `K_d` = total − the given `k_b·I`.
    pub oil_damping_nms_per_rad: Estimate,
    /// Coulomb friction, motor-shaft N·m.
    pub coulomb_nm: Estimate,
    /// Constant torque (load, gravity, a sensor offset), motor-shaft N·m.
    pub offset_nm: Estimate,
    /// `a = (k_b·I + K_d)/(J·I)`, 1/s (independent of `k_t`).
    pub a_per_s: Estimate,
    /// `b = k_t/(J·I)`, rad/s² per A (independent of `k_t`).
    pub b_rad_s2_per_a: Estimate,
    /// Dead time from the i_q command to the current, s (includes the bus and the board's latency).
    pub current_delay_s: Estimate,
    /// The current loop's first-order lag after the dead time, s.
    pub current_lag_s: Estimate,
    /// Samples in the mechanical fit.
    pub samples: u64,
    /// RMS of the mechanical fit's residual (joint acceleration), rad/s².
    pub residual_rms_rad_s2: f64,
}

/// The whole snippet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Snippet {
    /// The joint's parameters as rtd-model holds them.
    pub joint: JointParams,
    /// The current loop as `analyze` models it.
    pub current_loop: CurrentLoop,
    /// Every fitted parameter with its interval.
    pub identified: Identified,
}

impl Snippet {
    /// The `[current_loop]` an analysis should use for a dead time `delay_s` followed by a lag `lag_s`: the
    /// larger part's kind, with the smaller added (both have the phase `−ω(delay + lag)` at low frequency).
    #[must_use]
    pub fn dominant_current_loop(delay_s: f64, lag_s: f64) -> CurrentLoop {
        if lag_s >= delay_s {
            CurrentLoop::Lag {
                time_constant_s: lag_s + delay_s,
            }
        } else {
            CurrentLoop::Delay {
                delay_s: delay_s + lag_s,
                pade_order: 3,
            }
        }
    }

    /// The TOML text, with `header` as its first comment line(s).
    ///
    /// # Errors
    /// Serialization fails (not for finite values).
    pub fn to_toml(&self, header: &str) -> anyhow::Result<String> {
        let body = toml::to_string(self)?;
        let mut out = String::new();
        for line in header.lines() {
            out.push_str("# ");
            out.push_str(line);
            out.push('\n');
        }
        out.push_str(&body);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_snippet_reads_back_and_its_joint_table_is_rtd_models() {
        let e = Estimate::normal(1.0, 0.1);
        let s = Snippet {
            joint: JointParams::paper_nominal().with_oil_damping(0.011),
            current_loop: Snippet::dominant_current_loop(3e-4, 1.25e-3),
            identified: Identified {
                interval: "95 %".into(),
                inertia_kgm2: e,
                viscous_total_nms_per_rad: e,
                oil_damping_nms_per_rad: e,
                coulomb_nm: e,
                offset_nm: e,
                a_per_s: e,
                b_rad_s2_per_a: e,
                current_delay_s: e,
                current_lag_s: e,
                samples: 10,
                residual_rms_rad_s2: 0.5,
            },
        };
        let text = s.to_toml("joint-design identify x.mcap\nsecond line").unwrap();
        assert!(
            text.starts_with("# joint-design identify x.mcap\n# second line\n"),
            "{text}"
        );
        let back: Snippet = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert_eq!(
            back.current_loop,
            CurrentLoop::Lag {
                time_constant_s: 1.55e-3
            }
        );
        #[derive(Deserialize)]
        struct JointOnly {
            joint: JointParams,
        }
        let j: JointOnly = toml::from_str(&text).unwrap();
        assert_eq!(j.joint, s.joint);
        // The snippet is a parameter file of analyze and synthesize as it is: their [joint] and
        // [current_loop] are its, and its [identified] table is taken along, not refused.
        let a: crate::cmd::analyze::AnalyzeParams = toml::from_str(&text).unwrap();
        assert_eq!((a.joint, a.current_loop), (s.joint, s.current_loop));
        assert_eq!(a.identified.as_ref(), Some(&s.identified));
        let y: crate::synthesize::SynthesizeParams = toml::from_str(&text).unwrap();
        assert_eq!((y.joint, y.current_loop), (s.joint, s.current_loop));
        assert!(e.covers(1.1) && !e.covers(1.2) && (e.rel_half_width() - 0.196).abs() < 1e-3);
    }
}
