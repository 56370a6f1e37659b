//! Excitation signals for identifying a joint: a Schroeder-phased position multisine and constant-velocity
//! sweeps in both directions, as one [`ExcitationPlan`] that gives position, velocity and acceleration at any
//! time from its start.
//!
//! `jog excite` streams a plan through the daemon; `joint-design identify`'s tests drive the simulated joint
//! with the very same plan, so there is one source of the signal. The plan starts and ends at rest at its
//! start position: the multisine is faded in and out by a raised cosine, and each sweep is a trapezoid
//! (accelerate, cruise, brake) out and back.
//!
//! What it does not do: check a plan against a joint's limits (the caller does, with [`ExcitationPlan::peaks`]),
//! or know anything about the daemon. Building a plan allocates (the multisine's components); sampling does not.

use core::f64::consts::{PI, TAU};

/// The fade-in and fade-out of the multisine, s (each).
pub const FADE_S: f64 = 1.0;

/// Position, velocity and acceleration at one instant (rad, rad/s, rad/s²), relative to the start position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position relative to the start, rad.
    pub pos: f64,
    /// Velocity, rad/s.
    pub vel: f64,
    /// Acceleration, rad/s².
    pub acc: f64,
}

/// A multisine that cannot be built (the option's name, its value and the rule).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExcitationError {
    /// A value is out of its range.
    #[error("{name} = {value}: {rule}")]
    OutOfRange {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        rule: &'static str,
    },
}

fn check(name: &'static str, value: f64, ok: bool, rule: &'static str) -> Result<(), ExcitationError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ExcitationError::OutOfRange { name, value, rule })
    }
}

/// The options of a plan: a multisine of `duration_s` over `[band_low_hz, band_high_hz]` with peak position
/// `amplitude_rad`, then (when `sweep_velocity_rad_s > 0`) sweeps out by `sweep_distance_rad` and back at
/// each of `sweep_velocity_rad_s` and half of it, ramps at `sweep_acceleration_rad_s2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExcitationOptions {
    /// Peak position of the multisine about the start, rad (> 0).
    pub amplitude_rad: f64,
    /// Lowest frequency, Hz (> 0).
    pub band_low_hz: f64,
    /// Highest frequency, Hz (> band_low_hz).
    pub band_high_hz: f64,
    /// Length of the multisine including its fades, s (≥ 2 [`FADE_S`] + one period of the lowest frequency).
    pub duration_s: f64,
    /// Number of sine components, log-spaced over the band (1..=64).
    pub components: u32,
    /// Cruise velocity of the fast sweeps, rad/s (0: no sweeps).
    pub sweep_velocity_rad_s: f64,
    /// Distance of each sweep, rad (> 0 when sweeping).
    pub sweep_distance_rad: f64,
    /// Acceleration of the sweeps' ramps, rad/s² (> 0 when sweeping).
    pub sweep_acceleration_rad_s2: f64,
}

impl Default for ExcitationOptions {
    /// 0.3 rad, 0.2–8 Hz, 20 s, 24 components; sweeps of 1 rad at 2 and 1 rad/s, ramps at 20 rad/s².
    fn default() -> Self {
        Self {
            amplitude_rad: 0.3,
            band_low_hz: 0.2,
            band_high_hz: 8.0,
            duration_s: 20.0,
            components: 24,
            sweep_velocity_rad_s: 2.0,
            sweep_distance_rad: 1.0,
            sweep_acceleration_rad_s2: 20.0,
        }
    }
}

/// One constant-velocity sweep out and back: a trapezoid to `+distance` and one back to 0.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sweep {
    start_s: f64,
    velocity: f64,
    accel: f64,
    ramp_s: f64,
    cruise_s: f64,
}

impl Sweep {
    fn new(start_s: f64, velocity: f64, distance: f64, accel: f64) -> Self {
        // A trapezoid reaches the cruise only if the distance allows; else it is a triangle at lower speed.
        let v = velocity.min((distance * accel).sqrt());
        let ramp_s = v / accel;
        let cruise_s = (distance - v * ramp_s) / v;
        Self {
            start_s,
            velocity: v,
            accel,
            ramp_s,
            cruise_s,
        }
    }

    fn leg_s(&self) -> f64 {
        2.0 * self.ramp_s + self.cruise_s
    }

    fn duration_s(&self) -> f64 {
        2.0 * self.leg_s()
    }

    /// One leg of `+distance` starting at rest at 0, at `t` in `[0, leg]`.
    fn leg(&self, t: f64) -> Sample {
        let (v, a, r, c) = (self.velocity, self.accel, self.ramp_s, self.cruise_s);
        let d_ramp = 0.5 * a * r * r;
        if t < r {
            Sample {
                pos: 0.5 * a * t * t,
                vel: a * t,
                acc: a,
            }
        } else if t < r + c {
            Sample {
                pos: d_ramp + v * (t - r),
                vel: v,
                acc: 0.0,
            }
        } else {
            let u = (t - r - c).min(r);
            Sample {
                pos: d_ramp + v * c + v * u - 0.5 * a * u * u,
                vel: v - a * u,
                acc: if t - r - c < r { -a } else { 0.0 },
            }
        }
    }

    fn at(&self, t: f64) -> Sample {
        let t = t - self.start_s;
        let leg = self.leg_s();
        if t < leg {
            self.leg(t)
        } else {
            let distance = self.velocity * (self.ramp_s + self.cruise_s);
            let back = self.leg(t - leg);
            Sample {
                pos: distance - back.pos,
                vel: -back.vel,
                acc: -back.acc,
            }
        }
    }
}

/// A part of a plan, for its peaks (a limit it breaks names that part's options).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The whole plan.
    Whole,
    /// The multisine with its fades.
    Multisine,
    /// The sweeps after it.
    Sweeps,
}

/// A multisine followed by sweeps (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct ExcitationPlan {
    options: ExcitationOptions,
    /// (amplitude rad, ω rad/s, phase rad) of each component, scaled to the peak.
    components: Vec<(f64, f64, f64)>,
    sweeps: Vec<Sweep>,
    duration_s: f64,
}

impl ExcitationPlan {
    /// Builds the plan.
    ///
    /// # Errors
    /// [`ExcitationError::OutOfRange`] naming the first option out of range.
    pub fn new(o: ExcitationOptions) -> Result<Self, ExcitationError> {
        check(
            "amplitude",
            o.amplitude_rad,
            o.amplitude_rad > 0.0,
            "must be > 0 rad",
        )?;
        check("band low", o.band_low_hz, o.band_low_hz > 0.0, "must be > 0 Hz")?;
        check(
            "band high",
            o.band_high_hz,
            o.band_high_hz > o.band_low_hz,
            "must be above the band's low end",
        )?;
        let min_duration = 2.0 * FADE_S + 1.0 / o.band_low_hz;
        check(
            "duration",
            o.duration_s,
            o.duration_s >= min_duration,
            "must be at least 2 s of fades plus one period of the band's low end",
        )?;
        check(
            "components",
            f64::from(o.components),
            (1..=64).contains(&o.components),
            "must be 1..=64",
        )?;
        check(
            "sweep velocity",
            o.sweep_velocity_rad_s,
            o.sweep_velocity_rad_s >= 0.0,
            "must be >= 0 rad/s (0: no sweeps)",
        )?;
        let sweeping = o.sweep_velocity_rad_s > 0.0;
        if sweeping {
            check(
                "sweep distance",
                o.sweep_distance_rad,
                o.sweep_distance_rad > 0.0,
                "must be > 0 rad",
            )?;
            check(
                "sweep acceleration",
                o.sweep_acceleration_rad_s2,
                o.sweep_acceleration_rad_s2 > 0.0,
                "must be > 0 rad/s²",
            )?;
        }
        let n = o.components;
        let ratio = o.band_high_hz / o.band_low_hz;
        // Equal velocity amplitude per component (amplitude ∝ 1/ω) and Schroeder's phases keep the crest low.
        let mut components: Vec<(f64, f64, f64)> = (0..n)
            .map(|k| {
                let x = if n == 1 {
                    0.0
                } else {
                    f64::from(k) / f64::from(n - 1)
                };
                let w = TAU * o.band_low_hz * ratio.powf(x);
                let phase = -PI * f64::from(k) * f64::from(k + 1) / f64::from(n);
                (1.0 / w, w, phase)
            })
            .collect();
        let unit = Self {
            options: o,
            components: components.clone(),
            sweeps: Vec::new(),
            duration_s: o.duration_s,
        };
        let peak = unit.peak_of(|s| s.pos.abs(), 0.0, o.duration_s);
        for c in &mut components {
            c.0 *= o.amplitude_rad / peak;
        }
        let mut sweeps = Vec::new();
        let mut t = o.duration_s;
        if sweeping {
            for v in [o.sweep_velocity_rad_s, 0.5 * o.sweep_velocity_rad_s] {
                let s = Sweep::new(t, v, o.sweep_distance_rad, o.sweep_acceleration_rad_s2);
                t += s.duration_s();
                sweeps.push(s);
            }
        }
        Ok(Self {
            options: o,
            components,
            sweeps,
            duration_s: t,
        })
    }

    /// The options it was built from.
    #[must_use]
    pub const fn options(&self) -> &ExcitationOptions {
        &self.options
    }

    /// Total length, s.
    #[must_use]
    pub const fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The plan at `t` s from its start (before 0 and after the end: at rest at the start).
    #[must_use]
    pub fn at(&self, t: f64) -> Sample {
        if !(t > 0.0 && t < self.duration_s) {
            return Sample::default();
        }
        if t < self.options.duration_s {
            return self.multisine(t);
        }
        self.sweeps
            .iter()
            .rev()
            .find(|s| t >= s.start_s)
            .map_or_else(Sample::default, |s| s.at(t))
    }

    fn multisine(&self, t: f64) -> Sample {
        let (mut p, mut v, mut a) = (0.0, 0.0, 0.0);
        for &(amp, w, ph) in &self.components {
            let (s, c) = (w * t + ph).sin_cos();
            p += amp * s;
            v += amp * w * c;
            a -= amp * w * w * s;
        }
        // Raised-cosine fade over FADE_S at both ends: f, f', f''.
        let end = self.options.duration_s;
        let u = if t < FADE_S {
            Some((t, 1.0))
        } else if t > end - FADE_S {
            Some((end - t, -1.0))
        } else {
            None
        };
        let Some((u, sign)) = u else {
            return Sample {
                pos: p,
                vel: v,
                acc: a,
            };
        };
        let k = PI / FADE_S;
        let f = 0.5 * (1.0 - (k * u).cos());
        let f1 = sign * 0.5 * k * (k * u).sin();
        let f2 = 0.5 * k * k * (k * u).cos();
        Sample {
            pos: f * p,
            vel: f1 * p + f * v,
            acc: f2 * p + 2.0 * f1 * v + f * a,
        }
    }

    fn peak_of(&self, f: impl Fn(Sample) -> f64, from: f64, to: f64) -> f64 {
        let steps = ((to - from) * 1000.0).ceil().max(1.0) as u64;
        (0..=steps)
            .map(|k| f(self.at(from + (to - from) * k as f64 / steps as f64)))
            .fold(0.0, f64::max)
    }

    /// The plan's largest |position| (about its start), |velocity| and |acceleration|, sampled at 1 kHz.
    #[must_use]
    pub fn peaks(&self) -> Sample {
        self.peaks_of(Part::Whole)
    }

    /// The largest |position|, |velocity| and |acceleration| of one part, sampled at 1 kHz.
    #[must_use]
    pub fn peaks_of(&self, part: Part) -> Sample {
        let (from, to) = self.span(part);
        Sample {
            pos: self.peak_of(|s| s.pos.abs(), from, to),
            vel: self.peak_of(|s| s.vel.abs(), from, to),
            acc: self.peak_of(|s| s.acc.abs(), from, to),
        }
    }

    /// The lowest and highest position about the start the plan reaches, rad.
    #[must_use]
    pub fn range(&self) -> (f64, f64) {
        self.range_of(Part::Whole)
    }

    /// The lowest and highest position about the start of one part, rad.
    #[must_use]
    pub fn range_of(&self, part: Part) -> (f64, f64) {
        let (from, to) = self.span(part);
        (
            -self.peak_of(|s| -s.pos, from, to),
            self.peak_of(|s| s.pos, from, to),
        )
    }

    fn span(&self, part: Part) -> (f64, f64) {
        match part {
            Part::Whole => (0.0, self.duration_s),
            Part::Multisine => (0.0, self.options.duration_s),
            Part::Sweeps => (self.options.duration_s, self.duration_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> ExcitationPlan {
        ExcitationPlan::new(ExcitationOptions::default()).unwrap()
    }

    #[test]
    fn starts_and_ends_at_rest_at_the_start() {
        let p = plan();
        for t in [0.0, 1e-9, p.duration_s() - 1e-9, p.duration_s()] {
            let s = p.at(t);
            assert!(s.pos.abs() < 1e-6 && s.vel.abs() < 1e-4, "t {t}: {s:?}");
        }
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives_of_position() {
        let p = plan();
        let h = 1e-6;
        let mut t = 0.013;
        while t < p.duration_s() {
            let (a, b, c) = (p.at(t - h), p.at(t), p.at(t + h));
            let v = (c.pos - a.pos) / (2.0 * h);
            assert!(
                (v - b.vel).abs() < 1e-5 * (1.0 + b.vel.abs()),
                "t {t}: {v} vs {}",
                b.vel
            );
            // Sweeps switch acceleration at the ramp ends: skip those instants.
            if (c.acc - a.acc).abs() < 1.0 {
                let acc = (c.vel - a.vel) / (2.0 * h);
                assert!(
                    (acc - b.acc).abs() < 1e-3 * (1.0 + b.acc.abs()),
                    "t {t}: {acc} vs {}",
                    b.acc
                );
            }
            t += 0.0371;
        }
    }

    #[test]
    fn the_multisine_peaks_at_its_amplitude_and_the_sweeps_reach_their_speeds() {
        let p = plan();
        let o = *p.options();
        let ms = p.peak_of(|s| s.pos.abs(), 0.0, o.duration_s);
        assert!((ms - o.amplitude_rad).abs() < 1e-3 * o.amplitude_rad, "{ms}");
        let peaks = p.peaks();
        assert!((peaks.vel - o.sweep_velocity_rad_s).abs() < 1e-9 || peaks.vel > o.sweep_velocity_rad_s);
        let (lo, hi) = p.range();
        assert!(
            hi >= o.sweep_distance_rad - 1e-9 && lo <= -0.9 * o.amplitude_rad,
            "{lo} {hi}"
        );
        // Both directions at both speeds.
        let mut seen = [false; 4];
        let mut t = o.duration_s;
        while t < p.duration_s() {
            let v = p.at(t).vel;
            for (k, target) in [2.0, -2.0, 1.0, -1.0].into_iter().enumerate() {
                if (v - target).abs() < 1e-12 {
                    seen[k] = true;
                }
            }
            t += 1e-3;
        }
        assert_eq!(seen, [true; 4]);
    }

    #[test]
    fn a_bad_option_is_named_with_its_value() {
        let o = ExcitationOptions {
            band_high_hz: 0.1,
            ..ExcitationOptions::default()
        };
        let e = ExcitationPlan::new(o).unwrap_err();
        assert_eq!(e.to_string(), "band high = 0.1: must be above the band's low end");
        let o = ExcitationOptions {
            duration_s: 3.0,
            ..ExcitationOptions::default()
        };
        assert!(
            ExcitationPlan::new(o)
                .unwrap_err()
                .to_string()
                .starts_with("duration = 3:")
        );
    }
}
