//! Lumped-disturbance observer (an extended-state observer on the nominal joint model), for issue 8.
//!
//! The model is the paper's Eq. 38 with the disturbance as a third, constant state:
//!
//! ```text
//! θ̇ = ω,   ω̇ = −a ω + b i_q − d,   ḋ = 0        (θ, ω joint side; d in rad/s², same sign as rtd_model's plant)
//! ```
//!
//! `d` lumps everything the nominal model misses (parameter error, oil and seal loss, load torque). The model
//! is discretized exactly by zero-order hold at the loop period, and the observer runs as a *current*
//! estimator (predict with the previously applied current, correct with this cycle's measured position), with
//! the three error-dynamics poles placed together at `z = e^{−ω_o T}` (Ackermann's formula at construction)
//! for a bandwidth `ω_o`. Cancelling the estimate means adding `d̂/b` to the current command
//! ([`DisturbanceObserver::compensation_a`]).
//!
//! Anti-windup is structural: the observer is fed the current actually commanded after the limit, so a
//! saturated command does not make the estimate run away. Bumpless: [`DisturbanceObserver::reset`] starts
//! from the measured position at rest with `d̂ = 0`, so the compensation starts at 0.
//!
//! Per cycle ([`DisturbanceObserver::update`]): a 3×3 matrix-vector product on stack arrays (nalgebra's
//! static types), no allocation. Not here: whether to use it, its bandwidth (the caller's config, bounded by
//! the design rule [`max_bandwidth_rad_s`]), the limits.

use nalgebra::{Matrix3, Matrix4, Matrix4x2, RowVector2, RowVector3, RowVector4, Vector3};
use rtd_model::LinearCoefficients;

/// The bandwidth rtd runs the observer at unless configured otherwise, rad/s (at a 1 kHz loop; the daemon
/// caps it at `1/period`). Why 800: `docs/robustness.md`, "The default".
pub const DEFAULT_BANDWIDTH_RAD_S: f64 = 800.0;

/// The bandwidth design rule: `ω_o · T` at most this (the triple pole `e^{−ω_o T}` no closer to the origin than
/// `e^{−1}` ≈ 0.37). Past it the ZOH observer turns nearly deadbeat: the loop's delay margin at the plant input
/// falls below about 3 periods (3.1 ms at 1 kHz and 1000 rad/s, with the board's 1.25 ms current lag; 1.25 ms
/// at 3000 rad/s) and the current noise it makes of the resolver's LSBs grows as `ω_o²`
/// (`docs/robustness.md`, "Bandwidth rule"). [`DisturbanceObserver::new`] itself accepts up to `π/T`.
pub const MAX_BANDWIDTH_PERIODS: f64 = 1.0;

/// The highest bandwidth the design rule ([`MAX_BANDWIDTH_PERIODS`]) allows at `period_s`, rad/s: `1/T`.
#[must_use]
pub fn max_bandwidth_rad_s(period_s: f64) -> f64 {
    MAX_BANDWIDTH_PERIODS / period_s
}

/// [`DEFAULT_BANDWIDTH_RAD_S`], capped at [`max_bandwidth_rad_s`] for slower loops (500 rad/s at 2 ms).
#[must_use]
pub fn default_bandwidth_rad_s(period_s: f64) -> f64 {
    DEFAULT_BANDWIDTH_RAD_S.min(max_bandwidth_rad_s(period_s))
}

/// Why an observer could not be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ObserverError {
    /// The period is not finite and positive.
    #[error("sample period {period_s} s is not finite and positive")]
    InvalidPeriod {
        /// The rejected period, s.
        period_s: f64,
    },
    /// The bandwidth is not in `(0, π/T)` rad/s.
    #[error("observer bandwidth {bandwidth_rad_s} rad/s is not in (0, π/T)")]
    InvalidBandwidth {
        /// The rejected bandwidth, rad/s.
        bandwidth_rad_s: f64,
    },
    /// The model coefficients are out of range (`a` finite ≥ 0, `b` finite > 0).
    #[error("model coefficients a = {a_per_s} 1/s, b = {b_rad_s2_per_a} rad/s² per A are out of range")]
    Coefficients {
        /// Velocity decay rate, 1/s.
        a_per_s: f64,
        /// Acceleration per ampere, rad/s² per A.
        b_rad_s2_per_a: f64,
    },
    /// The observability matrix is singular (cannot happen for a valid model; reported rather than assumed).
    #[error("the model is not observable at this period")]
    NotObservable,
}

/// The observer's current estimate (joint side).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// Position, rad.
    pub position_rad: f64,
    /// Velocity, rad/s.
    pub velocity_rad_s: f64,
    /// Lumped disturbance `d`, rad/s² (positive opposes positive motion, as in Eq. 38).
    pub disturbance_rad_s2: f64,
}

/// The observer and its compensation output as one discrete linear system, for loop analysis (the design
/// tool's margins and responses): state `s_k = [x̂_{k−1}; u_{k−1}]`, inputs `[y_k, u_k]` (this cycle's measured
/// position, rad, and the current commanded this cycle, A), output `c_k = d̂_k/b` (A), i.e.
/// `s_{k+1} = A s_k + B [y_k; u_k]`, `c_k = C s_k + D [y_k; u_k]`. `c_k` is what
/// [`DisturbanceObserver::compensation_a`] returns after [`DisturbanceObserver::update`]`(y_k, u_{k−1})`.
/// The `u_k` input is the applied current the next cycle's prediction uses; `D` has no `u_k` term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompensatorRealization {
    /// State matrix, 4×4.
    pub a: Matrix4<f64>,
    /// Input matrix, 4×2 (columns: y, u).
    pub b: Matrix4x2<f64>,
    /// Output row, 1×4.
    pub c: RowVector4<f64>,
    /// Feedthrough row, 1×2 (y, u).
    pub d: RowVector2<f64>,
}

/// Extended-state observer of `[θ, ω, d]` from the measured position and the applied current.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisturbanceObserver {
    ad: Matrix3<f64>,
    bd: Vector3<f64>,
    gain: Vector3<f64>,
    x: Vector3<f64>,
    b: f64,
    /// Innovations larger than this (rad) re-seed the position instead of correcting (None: never).
    gate_rad: Option<f64>,
}

impl DisturbanceObserver {
    /// Builds the observer for the nominal model `coefficients` at `period_s` with all three error poles at
    /// `e^{−bandwidth·T}`. Startup-time (uses a matrix exponential and an inverse).
    ///
    /// # Errors
    /// [`ObserverError`] for an invalid period, bandwidth or model.
    pub fn new(
        coefficients: LinearCoefficients,
        period_s: f64,
        bandwidth_rad_s: f64,
    ) -> Result<Self, ObserverError> {
        let LinearCoefficients {
            a_per_s: a,
            b_rad_s2_per_a: b,
        } = coefficients;
        if !(a.is_finite() && a >= 0.0 && b.is_finite() && b > 0.0) {
            return Err(ObserverError::Coefficients {
                a_per_s: a,
                b_rad_s2_per_a: b,
            });
        }
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(ObserverError::InvalidPeriod { period_s });
        }
        if !(bandwidth_rad_s > 0.0 && bandwidth_rad_s * period_s < core::f64::consts::PI) {
            return Err(ObserverError::InvalidBandwidth { bandwidth_rad_s });
        }
        // ZOH of [[A, B], [0, 0]]: A = [[0, 1, 0], [0, −a, −1], [0, 0, 0]], B = [0, b, 0]ᵀ.
        #[rustfmt::skip]
        let aug = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            0.0, -a, -1.0, b,
            0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0,
        ) * period_s;
        let e = aug.exp();
        let ad: Matrix3<f64> = e.fixed_view::<3, 3>(0, 0).into_owned();
        let bd: Vector3<f64> = e.fixed_view::<3, 1>(0, 3).into_owned();
        // Current estimator: error e⁺ = (Ad − L C Ad) e. Ackermann with H = C Ad:
        // L = φ(Ad) O⁻¹ [0 0 1]ᵀ, O = [H; H Ad; H Ad²], φ(z) = (z − p)³.
        let c = RowVector3::new(1.0, 0.0, 0.0);
        let h = c * ad;
        let obs = Matrix3::from_rows(&[h, h * ad, h * ad * ad]);
        let obs_inv = obs.try_inverse().ok_or(ObserverError::NotObservable)?;
        let p = (-bandwidth_rad_s * period_s).exp();
        let shifted = ad - Matrix3::identity() * p;
        let phi = shifted * shifted * shifted;
        let gain = phi * obs_inv * Vector3::new(0.0, 0.0, 1.0);
        Ok(Self {
            ad,
            bd,
            gain,
            x: Vector3::zeros(),
            b,
            gate_rad: None,
        })
    }

    /// An innovation gate: a measured position more than `gate_rad` away from the prediction is not a
    /// disturbance the model can explain in one cycle (a stall of the control loop, whose plant ran on for
    /// several periods; a lost or stale sample) — the estimate takes the measured position and keeps its
    /// velocity and disturbance, instead of turning the jump into a disturbance kick. `None` (the default)
    /// corrects every innovation. Not finite or ≤ 0 is `None`.
    #[must_use]
    pub fn with_innovation_gate(mut self, gate_rad: Option<f64>) -> Self {
        self.gate_rad = gate_rad.filter(|g| g.is_finite() && *g > 0.0);
        self
    }

    /// Bumpless start: position estimate = `position_rad`, at rest, no disturbance.
    pub fn reset(&mut self, position_rad: f64) {
        self.x = Vector3::new(position_rad, 0.0, 0.0);
    }

    /// Loads a full estimate (e.g. when taking over a moving joint).
    pub fn reset_to(&mut self, estimate: Estimate) {
        self.x = Vector3::new(
            estimate.position_rad,
            estimate.velocity_rad_s,
            estimate.disturbance_rad_s2,
        );
    }

    /// One cycle: predict with `applied_current_a` (the command sent in the *previous* cycle, after the
    /// limit), then correct with this cycle's `measured_position_rad`. Returns the new estimate. A non-finite
    /// input leaves the estimate unchanged (the caller's NaN fault handles it). No allocation.
    #[inline]
    pub fn update(&mut self, measured_position_rad: f64, applied_current_a: f64) -> Estimate {
        if !(measured_position_rad.is_finite() && applied_current_a.is_finite()) {
            return self.estimate();
        }
        let predicted = self.ad * self.x + self.bd * applied_current_a;
        let innovation = measured_position_rad - predicted.x;
        if self.gate_rad.is_some_and(|g| innovation.abs() > g) {
            self.x = Vector3::new(measured_position_rad, predicted.y, predicted.z);
        } else {
            self.x = predicted + self.gain * innovation;
        }
        self.estimate()
    }

    /// The current estimate.
    #[must_use]
    pub fn estimate(&self) -> Estimate {
        Estimate {
            position_rad: self.x.x,
            velocity_rad_s: self.x.y,
            disturbance_rad_s2: self.x.z,
        }
    }

    /// Current to add to the command to cancel the estimated disturbance, `d̂/b` (A).
    #[must_use]
    pub fn compensation_a(&self) -> f64 {
        self.x.z / self.b
    }

    /// The observer with its compensation output as a linear system ([`CompensatorRealization`]): the same
    /// matrices [`DisturbanceObserver::update`] uses, rearranged (startup/analysis time).
    #[must_use]
    pub fn compensator_realization(&self) -> CompensatorRealization {
        // x_k = M x_{k−1} + N u_{k−1} + L y_k with M = (I − L C) Ad, N = (I − L C) Bd.
        let c = RowVector3::new(1.0, 0.0, 0.0);
        let correct = Matrix3::identity() - self.gain * c;
        let m = correct * self.ad;
        let n = correct * self.bd;
        let mut a = Matrix4::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
        a.fixed_view_mut::<3, 1>(0, 3).copy_from(&n);
        let mut b = Matrix4x2::zeros();
        b.fixed_view_mut::<3, 1>(0, 0).copy_from(&self.gain);
        b.m42 = 1.0;
        let out = RowVector3::new(0.0, 0.0, 1.0 / self.b);
        let mut cm = RowVector4::zeros();
        cm.fixed_view_mut::<1, 3>(0, 0).copy_from(&(out * m));
        cm.w = (out * n).x;
        let d = RowVector2::new((out * self.gain).x, 0.0);
        CompensatorRealization { a, b, c: cm, d }
    }

    /// The error-dynamics matrix `(I − L C) Ad` (for analysis: its eigenvalues are the observer poles).
    #[must_use]
    pub fn error_dynamics(&self) -> Matrix3<f64> {
        let c = RowVector3::new(1.0, 0.0, 0.0);
        (Matrix3::identity() - self.gain * c) * self.ad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_model::{JointParams, JointPlant, PlantState};

    const T: f64 = 1e-3;

    fn nominal() -> LinearCoefficients {
        JointParams::paper_nominal().coefficients()
    }

    #[test]
    fn error_poles_are_placed_at_the_bandwidth() {
        for bw in [50.0, 300.0, 1000.0] {
            let o = DisturbanceObserver::new(nominal(), T, bw).unwrap();
            let m = o.error_dynamics();
            // Characteristic polynomial z³ − c2 z² + c1 z − c0 of (z − p)³: c2 = 3p, c1 = 3p², c0 = p³.
            let p = (-bw * T).exp();
            let c2 = m.trace();
            let c1 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] + m[(0, 0)] * m[(2, 2)]
                - m[(0, 2)] * m[(2, 0)]
                + m[(1, 1)] * m[(2, 2)]
                - m[(1, 2)] * m[(2, 1)];
            let c0 = m.determinant();
            assert!((c2 - 3.0 * p).abs() < 1e-9, "{bw}: {c2} vs {}", 3.0 * p);
            assert!((c1 - 3.0 * p * p).abs() < 1e-9);
            assert!((c0 - p * p * p).abs() < 1e-9);
        }
    }

    /// Runs the exact plant with a constant disturbance and a persistent current; returns the observer.
    fn run(params: &JointParams, d: f64, bw: f64, seconds: f64) -> (DisturbanceObserver, JointPlant) {
        let mut o = DisturbanceObserver::new(nominal(), T, bw).unwrap();
        let mut plant = JointPlant::new(params, PlantState::default());
        o.reset(0.0);
        let mut u_prev = 0.0;
        for k in 0..(seconds / T) as u32 {
            o.update(plant.state().position_rad, u_prev);
            let u = 0.5 * (f64::from(k) * T * 7.0).sin();
            plant.step(T, u, d);
            u_prev = u;
        }
        o.update(plant.state().position_rad, u_prev);
        (o, plant)
    }

    #[test]
    fn estimates_a_constant_disturbance_exactly_on_the_nominal_plant() {
        // The ZOH model is the plant's exact solution, so the estimation error decays as p^k to rounding.
        let d = 40.0;
        let (o, plant) = run(&JointParams::paper_nominal(), d, 300.0, 0.5);
        let e = o.estimate();
        assert!((e.disturbance_rad_s2 - d).abs() < 1e-9 * d, "{e:?}");
        assert!((e.position_rad - plant.state().position_rad).abs() < 1e-12);
        assert!((e.velocity_rad_s - plant.state().velocity_rad_s).abs() < 1e-9);
        assert!((o.compensation_a() - d / nominal().b_rad_s2_per_a).abs() < 1e-9);
    }

    #[test]
    fn settles_within_a_few_time_constants() {
        let d = 40.0;
        // Triple pole at 300 rad/s: after 50 ms (15 time constants) the error is far below 1e-3.
        let (o, _) = run(&JointParams::paper_nominal(), d, 300.0, 0.05);
        assert!((o.estimate().disturbance_rad_s2 - d).abs() < 1e-3 * d);
        // A lower bandwidth is slower: after the same time it is still visibly off.
        let (slow, _) = run(&JointParams::paper_nominal(), d, 30.0, 0.05);
        assert!((slow.estimate().disturbance_rad_s2 - d).abs() > 1e-2 * d);
    }

    #[test]
    fn lumps_parameter_error_into_the_disturbance() {
        // Plant with a 20 % weaker motor than the model (at steady velocity an inertia error would not show),
        // no external disturbance, constant current: the model error is
        // seen as a disturbance d = b_nom u − a_nom ω − (b_true u − a_true ω). Run 10 s (17 velocity time
        // constants) so that d has stopped drifting: a drifting d is tracked with a lag of ~3 ḋ/ω_o.
        let mut weak = JointParams::paper_nominal();
        weak.torque_constant_nm_per_a *= 0.8;
        let mut o = DisturbanceObserver::new(nominal(), T, 300.0).unwrap();
        let mut plant = JointPlant::new(&weak, PlantState::default());
        o.reset(0.0);
        let u = 0.01;
        for _ in 0..10_000 {
            plant.step(T, u, 0.0);
            o.update(plant.state().position_rad, u);
        }
        let (nom, tru) = (nominal(), weak.coefficients());
        let w = plant.state().velocity_rad_s;
        let want = nom.b_rad_s2_per_a * u - nom.a_per_s * w - (tru.b_rad_s2_per_a * u - tru.a_per_s * w);
        let got = o.estimate().disturbance_rad_s2;
        assert!((got - want).abs() < 1e-6 * want.abs(), "{got} vs {want}");
        // = 20 % of the nominal acceleration per ampere times the current, once the velocity is steady.
        assert!((got / (0.2 * nom.b_rad_s2_per_a * u) - 1.0).abs() < 1e-6);
    }

    /// Holding at 0 with K_r, a step load `d` at 0.1 s; returns (peak |error|, |error| at 1.1 s).
    fn hold_against_load(with_observer: bool) -> (f64, f64) {
        use crate::{DiscreteController, TransferFunction};
        let mut k = DiscreteController::tustin(&TransferFunction::paper_kr(), T).unwrap();
        let mut o = DisturbanceObserver::new(nominal(), T, 300.0).unwrap();
        let mut plant = JointPlant::new(&JointParams::paper_nominal(), PlantState::default());
        let (mut peak, mut at_1s, mut u_prev) = (0.0_f64, 0.0, 0.0);
        for i in 0..3000 {
            let y = plant.state().position_rad;
            o.update(y, u_prev);
            let comp = if with_observer { o.compensation_a() } else { 0.0 };
            // The compensation rides on top of K_r; both share the ±10 A limit.
            let u = k.step_clamped(-y, -10.0 - comp, 10.0 - comp) + comp;
            peak = peak.max(y.abs());
            if i == 1100 {
                at_1s = y.abs();
            }
            plant.step(T, u, if i >= 100 { 20.0 } else { 0.0 });
            u_prev = u;
        }
        (peak, at_1s)
    }

    /// Measured: K_r alone sags 0.64 rad under a 20 rad/s² load (≈ 0.12 A; |K_r(jω)| is 0.15 A/rad at
    /// 1 rad/s and reaches its DC gain 39.7 A/rad only below ~1e-3 rad/s) and is still 0.63 rad off after 1
    /// s; with the observer at 300 rad/s cancelling it: 0.013 rad peak, 0.0013 rad after 1 s.
    #[test]
    fn cancelling_the_estimate_stiffens_the_hold() {
        let (peak_kr, late_kr) = hold_against_load(false);
        let (peak_dob, late_dob) = hold_against_load(true);
        assert!(peak_dob < 0.2 * peak_kr, "peak {peak_dob} vs {peak_kr} rad");
        assert!(late_dob < 0.01 * late_kr, "after 1 s {late_dob} vs {late_kr} rad");
    }

    #[test]
    fn bumpless_reset_and_non_finite_inputs() {
        let mut o = DisturbanceObserver::new(nominal(), T, 300.0).unwrap();
        o.reset(1.25);
        for _ in 0..100 {
            let e = o.update(1.25, 0.0);
            assert_eq!(
                e,
                Estimate {
                    position_rad: 1.25,
                    velocity_rad_s: 0.0,
                    disturbance_rad_s2: 0.0
                }
            );
        }
        assert_eq!(o.compensation_a(), 0.0);
        let before = o.estimate();
        assert_eq!(o.update(f64::NAN, 0.0), before);
        assert_eq!(o.update(1.0, f64::INFINITY), before);
    }

    #[test]
    fn the_realization_reproduces_the_running_observer() {
        let mut o = DisturbanceObserver::new(nominal(), T, 800.0).unwrap();
        o.reset(0.0);
        let r = o.compensator_realization();
        let mut s = nalgebra::Vector4::zeros();
        let mut u_prev = 0.0;
        for k in 0..500 {
            let t = f64::from(k) * T;
            let (y, u) = (
                0.3 * (9.0 * t).sin() + 0.01 * (91.0 * t).cos(),
                0.7 * (13.0 * t).cos(),
            );
            o.update(y, u_prev);
            let input = nalgebra::Vector2::new(y, u);
            let c = (r.c * s + r.d * input)[0];
            assert!(
                (c - o.compensation_a()).abs() < 1e-9 * (1.0 + c.abs()),
                "cycle {k}: {c} vs {}",
                o.compensation_a()
            );
            s = r.a * s + r.b * input;
            u_prev = u;
        }
    }

    #[test]
    fn the_innovation_gate_reseeds_a_jump_instead_of_a_disturbance_kick() {
        let run = |gate: Option<f64>| {
            let mut o = DisturbanceObserver::new(nominal(), T, 800.0)
                .unwrap()
                .with_innovation_gate(gate);
            o.reset(0.0);
            for _ in 0..10 {
                o.update(0.0, 0.0);
            }
            // The position jumps by 10 mrad in one cycle (the loop stalled while the joint moved).
            o.update(0.01, 0.0)
        };
        let gated = run(Some(1e-3));
        assert_eq!(gated.position_rad, 0.01);
        assert_eq!((gated.velocity_rad_s, gated.disturbance_rad_s2), (0.0, 0.0));
        // Without the gate the jump becomes a large disturbance estimate (and a current kick).
        let plain = run(None);
        assert!(plain.disturbance_rad_s2.abs() > 100.0, "{plain:?}");
        // Small innovations are corrected as before; invalid gates mean no gate.
        assert_eq!(run(Some(f64::NAN)), plain);
        assert_eq!(run(Some(0.1)), plain);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(matches!(
            DisturbanceObserver::new(nominal(), 0.0, 300.0),
            Err(ObserverError::InvalidPeriod { .. })
        ));
        assert!(matches!(
            DisturbanceObserver::new(nominal(), T, 4000.0),
            Err(ObserverError::InvalidBandwidth { .. })
        ));
        assert!(matches!(
            DisturbanceObserver::new(nominal(), T, -1.0),
            Err(ObserverError::InvalidBandwidth { .. })
        ));
        let bad = LinearCoefficients {
            a_per_s: 1.0,
            b_rad_s2_per_a: 0.0,
        };
        assert!(matches!(
            DisturbanceObserver::new(bad, T, 300.0),
            Err(ObserverError::Coefficients { .. })
        ));
    }
}
