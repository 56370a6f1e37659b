//! Plant and current loop integrated together, exactly.
//!
//! [`JointModel`] owns a [`JointPlant`] and a [`CurrentLoop`] and advances both over any interval with
//! the command and the disturbance held constant (zero-order hold), without integration error:
//! - ideal loop: the plant's closed-form step;
//! - delay: closed-form plant steps split at the instants the delayed command changes;
//! - first-order lag: the 3-state linear system [θ, ω, i] with the held inputs [c, d] in closed form
//!   (a handful of `exp`s per step); only when the lag's rate is within 1 % of the plant's own decay
//!   rate, where that form cancels, the 5×5 augmented matrix exponential (cached per interval length).
//!
//! This is the physics the simulator steps each SYNC; it does no I/O and draws no random numbers.

use crate::current_loop::{CurrentLoop, CurrentLoopConfig, CurrentLoopError, CurrentLoopModel};
use crate::linalg::{Mat, expm, mul_vec};
use crate::params::{JointParams, ParamsError};
use crate::plant::{JointPlant, LinearCoefficients, Phi, PlantState};

/// Below this `|a − λ|·h` the closed-form lag step would lose digits to cancellation (relative error
/// ≈ 1e-16 / threshold), so the matrix exponential is used.
const DIVIDED_DIFFERENCE_MIN: f64 = 1e-2;

/// Why a [`JointModel`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The joint parameters are unphysical.
    #[error("joint parameters: {0}")]
    Params(#[from] ParamsError),
    /// The current-loop configuration is out of range.
    #[error("current loop: {0}")]
    CurrentLoop(#[from] CurrentLoopError),
}

/// Upper bound on delay-line segments per [`JointModel::advance`] (one per queued change, plus the rest).
const MAX_SEGMENTS: usize = crate::current_loop::DELAY_LINE_CAPACITY + 1;

/// Plant + current loop of one joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    params: JointParams,
    plant: JointPlant,
    current: CurrentLoop,
    /// Cached transition matrix of the lag model: (interval bits, Φ).
    lag_cache: Option<(u64, Mat<5>)>,
}

impl JointModel {
    /// A joint at `initial` with the current loop at rest.
    ///
    /// # Errors
    /// [`ModelError`] if `params` or `current` is out of range.
    pub fn new(
        params: JointParams,
        current: CurrentLoopConfig,
        initial: PlantState,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        Ok(Self {
            params,
            plant: JointPlant::new(&params, initial),
            current: CurrentLoop::new(current)?,
            lag_cache: None,
        })
    }

    /// The parameters.
    #[must_use]
    pub const fn params(&self) -> &JointParams {
        &self.params
    }

    /// The continuous coefficients `a`, `b` of Eq. 38.
    #[must_use]
    pub const fn coefficients(&self) -> LinearCoefficients {
        self.plant.coefficients()
    }

    /// Joint-side state.
    #[must_use]
    pub const fn state(&self) -> PlantState {
        self.plant.state()
    }

    /// Overwrites the joint-side state.
    pub fn set_state(&mut self, state: PlantState) {
        self.plant.set_state(state);
    }

    /// The current loop (command and actual i_q).
    #[must_use]
    pub const fn current_loop(&self) -> &CurrentLoop {
        &self.current
    }

    /// Motor-shaft angle `I θ_j`, rad (unwrapped).
    #[must_use]
    pub fn motor_angle_rad(&self) -> f64 {
        self.params.gear_ratio * self.plant.state().position_rad
    }

    /// Motor-shaft velocity `I θ̇_j`, rad/s.
    #[must_use]
    pub fn motor_velocity_rad_s(&self) -> f64 {
        self.params.gear_ratio * self.plant.state().velocity_rad_s
    }

    /// Sets the i_q command (saturated by the loop, see [`CurrentLoop::set_command`]).
    pub fn set_current_command(&mut self, iq_a: f64) {
        self.current.set_command(iq_a);
    }

    /// Drops the current to zero at once (a board that disables its bridge) and clears the delay line.
    pub fn cut_current(&mut self) {
        self.current.reset();
    }

    /// Advances by `dt_s` with the command and `disturbance_rad_s2` (the paper's `d`) held constant.
    /// Non-finite or non-positive `dt_s` is ignored.
    pub fn advance(&mut self, dt_s: f64, disturbance_rad_s2: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        match self.current.config().model {
            CurrentLoopModel::Ideal => {
                self.plant.step(dt_s, self.current.output_a(), disturbance_rad_s2);
                self.current.advance(dt_s);
            }
            CurrentLoopModel::Delay { .. } => {
                let mut remaining = dt_s;
                for _ in 0..MAX_SEGMENTS {
                    let segment = self
                        .current
                        .time_to_next_change_s()
                        .map_or(remaining, |t| t.min(remaining));
                    self.plant
                        .step(segment, self.current.output_a(), disturbance_rad_s2);
                    self.current.advance(segment);
                    remaining -= segment;
                    if remaining <= 0.0 {
                        break;
                    }
                }
                // Unreachable with a bounded delay line, but never lose time.
                if remaining > 0.0 {
                    self.plant
                        .step(remaining, self.current.output_a(), disturbance_rad_s2);
                    self.current.advance(remaining);
                }
            }
            CurrentLoopModel::FirstOrderLag { time_constant_s } => {
                let s = self.plant.state();
                let [p, v, i] = self.lag_step(
                    dt_s,
                    time_constant_s,
                    [s.position_rad, s.velocity_rad_s, self.current.output_a()],
                    disturbance_rad_s2,
                );
                self.plant.set_state(PlantState {
                    position_rad: p,
                    velocity_rad_s: v,
                });
                self.current.set_lag_output(i);
                self.current.advance_clock(dt_s);
            }
        }
    }

    /// One exact step of the lag + plant system from `[θ, ω, i]`.
    ///
    /// Closed form (`δ = i − c`, `g = ∫₀ʰ e^{−a(h−s)} e^{−λs} ds`, `G = ∫₀ʰ g`):
    /// `i' = c + δ e^{−λh}`, `ω' = e^{−ah} ω + φ₁ (b c − d) + b δ g`,
    /// `θ' = θ + φ₁ ω + φ₂ (b c − d) + b δ G`, with `g = (e^{−λh} − e^{−ah})/(a − λ)` and
    /// `G = (φ₁(λ) − φ₁(a))/(a − λ)`. Those divided differences cancel when `a ≈ λ`; then (and only
    /// then) the step uses the matrix exponential of the augmented system instead.
    fn lag_step(&mut self, dt_s: f64, tau_s: f64, [p, v, i]: [f64; 3], d: f64) -> [f64; 3] {
        let c = self.current.command_a();
        let k = self.plant.coefficients();
        let (a, b) = (k.a_per_s, k.b_rad_s2_per_a);
        let lambda = 1.0 / tau_s;
        if ((a - lambda) * dt_s).abs() < DIVIDED_DIFFERENCE_MIN {
            let phi = self.lag_transition(dt_s, tau_s);
            let [p, v, i, _, _] = mul_vec(&phi, &[p, v, i, c, d]);
            return [p, v, i];
        }
        let pa = Phi::new(a, dt_s);
        let pl = Phi::new(lambda, dt_s);
        let delta = i - c;
        let g = (pl.decay - pa.decay) / (a - lambda);
        let big_g = (pl.phi1 - pa.phi1) / (a - lambda);
        let forcing = b * c - d;
        [
            p + pa.phi1 * v + pa.phi2 * forcing + b * delta * big_g,
            pa.decay * v + pa.phi1 * forcing + b * delta * g,
            c + delta * pl.decay,
        ]
    }

    fn lag_transition(&mut self, dt_s: f64, tau_s: f64) -> Mat<5> {
        let key = dt_s.to_bits();
        if let Some((k, phi)) = self.lag_cache
            && k == key
        {
            return phi;
        }
        let c = self.plant.coefficients();
        let lambda = 1.0 / tau_s;
        // z = [θ, ω, i, c, d]; ż = M z.
        let mut m = [[0.0; 5]; 5];
        m[0][1] = 1.0;
        m[1][1] = -c.a_per_s;
        m[1][2] = c.b_rad_s2_per_a;
        m[1][4] = -1.0;
        m[2][2] = -lambda;
        m[2][3] = lambda;
        for row in &mut m {
            for x in row.iter_mut() {
                *x *= dt_s;
            }
        }
        let phi = expm(&m);
        self.lag_cache = Some((key, phi));
        phi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel_err(x: f64, reference: f64) -> f64 {
        (x - reference).abs() / reference.abs().max(1e-300)
    }

    /// Closed form for ω̇ = −aω + b i − d, i(t) = c + (i0 − c) e^{−λt}, written out by hand.
    fn lag_analytic(
        k: LinearCoefficients,
        lambda: f64,
        (c, d): (f64, f64),
        i0: f64,
        (x0, w0): (f64, f64),
        t: f64,
    ) -> (f64, f64) {
        let (a, b) = (k.a_per_s, k.b_rad_s2_per_a);
        let ea = (-a * t).exp();
        let el = (-lambda * t).exp();
        let f = b * c - d;
        let g = b * (i0 - c) / (a - lambda);
        let w = w0 * ea + f * (1.0 - ea) / a + g * (el - ea);
        let x = x0
            + w0 * (1.0 - ea) / a
            + f * (t / a - (1.0 - ea) / (a * a))
            + g * ((1.0 - el) / lambda - (1.0 - ea) / a);
        (x, w)
    }

    #[test]
    fn lag_model_matches_the_analytic_three_state_solution() {
        let params = JointParams::paper_nominal().with_oil_damping(0.011);
        let tau = 1.25e-3;
        let cfg = CurrentLoopConfig {
            model: CurrentLoopModel::FirstOrderLag { time_constant_s: tau },
            limit_a: 10.0,
        };
        let mut m = JointModel::new(
            params,
            cfg,
            PlantState {
                position_rad: 0.2,
                velocity_rad_s: 0.5,
            },
        )
        .unwrap();
        m.set_current_command(1.5);
        let d = 2.0;
        let c = m.coefficients();
        for n in 1..=2000u32 {
            m.advance(1e-3, d);
            if n % 100 == 0 {
                let t = f64::from(n) * 1e-3;
                let (x, w) = lag_analytic(c, 1.0 / tau, (1.5, d), 0.0, (0.2, 0.5), t);
                assert!(
                    rel_err(m.state().position_rad, x) < 1e-9,
                    "t {t}: {} vs {x}",
                    m.state().position_rad
                );
                assert!(
                    rel_err(m.state().velocity_rad_s, w) < 1e-9,
                    "t {t}: {} vs {w}",
                    m.state().velocity_rad_s
                );
            }
        }
        let i_expected = 1.5 * (1.0 - (-2.0f64 / tau).exp());
        assert!((m.current_loop().output_a() - i_expected).abs() < 1e-12);
    }

    #[test]
    fn closed_form_lag_step_agrees_with_the_matrix_exponential() {
        for (k_d, tau, dt) in [
            (0.0, 1.25e-3, 1e-3),
            (0.011, 1e-4, 3.3e-3),
            (0.0, 0.5, 0.2),
            (0.05, 2e-3, 1e-6),
        ] {
            let params = JointParams::paper_nominal().with_oil_damping(k_d);
            let cfg = CurrentLoopConfig {
                model: CurrentLoopModel::FirstOrderLag { time_constant_s: tau },
                limit_a: 10.0,
            };
            let mut m = JointModel::new(params, cfg, PlantState::default()).unwrap();
            m.set_current_command(0.7);
            let start = [0.3, -2.0, -0.4];
            let closed = m.lag_step(dt, tau, start, 5.0);
            let [p, v, i, _, _] = mul_vec(
                &m.lag_transition(dt, tau),
                &[start[0], start[1], start[2], 0.7, 5.0],
            );
            for (x, y) in closed.iter().zip([p, v, i]) {
                assert!(
                    (x - y).abs() <= 1e-12 * y.abs().max(1e-3),
                    "K_d {k_d} tau {tau} dt {dt}: {x} vs {y}"
                );
            }
        }
    }

    #[test]
    fn a_lag_as_fast_as_the_plant_decay_uses_the_exponential_and_stays_exact() {
        // τ = 1/a: the closed form's divided differences would be 0/0.
        let params = JointParams::paper_nominal();
        let a = params.coefficients().a_per_s;
        let cfg = CurrentLoopConfig {
            model: CurrentLoopModel::FirstOrderLag {
                time_constant_s: 1.0 / a,
            },
            limit_a: 10.0,
        };
        let mut m = JointModel::new(params, cfg, PlantState::default()).unwrap();
        m.set_current_command(1.0);
        m.advance(1e-3, 0.0);
        // ω(t) = b (1/a)·(1 − e^{−at}) − b t e^{−at} for i0 = 0, c = 1, λ = a.
        let b = params.coefficients().b_rad_s2_per_a;
        let t = 1e-3;
        let w = b * ((1.0 - (-a * t).exp()) / a - t * (-a * t).exp());
        assert!(
            rel_err(m.state().velocity_rad_s, w) < 1e-9,
            "{} vs {w}",
            m.state().velocity_rad_s
        );
    }

    #[test]
    fn lag_result_does_not_depend_on_how_time_is_cut() {
        let cfg = CurrentLoopConfig {
            model: CurrentLoopModel::PAPER_LAG,
            limit_a: 10.0,
        };
        let mut a = JointModel::new(JointParams::paper_nominal(), cfg, PlantState::default()).unwrap();
        let mut b = a.clone();
        a.set_current_command(2.0);
        b.set_current_command(2.0);
        a.advance(0.1, 0.0);
        for _ in 0..1000 {
            b.advance(1e-4, 0.0);
        }
        assert!(rel_err(a.state().position_rad, b.state().position_rad) < 1e-9);
        assert!(rel_err(a.state().velocity_rad_s, b.state().velocity_rad_s) < 1e-9);
    }

    #[test]
    fn delay_model_equals_an_ideal_plant_started_later() {
        let params = JointParams::paper_nominal();
        let delay = CurrentLoopConfig {
            model: CurrentLoopModel::PAPER_DELAY,
            limit_a: 10.0,
        };
        let ideal = CurrentLoopConfig {
            model: CurrentLoopModel::Ideal,
            limit_a: 10.0,
        };
        let mut delayed = JointModel::new(params, delay, PlantState::default()).unwrap();
        delayed.set_current_command(1.0);
        // Non-aligned intervals: the switch at 5 ms falls inside the 8th interval and must be split there.
        for _ in 0..7 {
            delayed.advance(0.7e-3, 0.0);
        }
        assert_eq!(
            delayed.state(),
            PlantState::default(),
            "nothing moves before the delay"
        );
        for _ in 0..2 {
            delayed.advance(0.7e-3, 0.0);
        }
        let mut exact = JointModel::new(params, ideal, PlantState::default()).unwrap();
        exact.set_current_command(1.0);
        exact.advance(9.0 * 0.7e-3 - 5e-3, 0.0);
        assert!(rel_err(delayed.state().velocity_rad_s, exact.state().velocity_rad_s) < 1e-9);
        assert!(rel_err(delayed.state().position_rad, exact.state().position_rad) < 1e-9);
    }

    #[test]
    fn saturation_limits_the_current_the_plant_sees() {
        let cfg = CurrentLoopConfig {
            model: CurrentLoopModel::Ideal,
            limit_a: 2.0,
        };
        let mut m = JointModel::new(JointParams::paper_nominal(), cfg, PlantState::default()).unwrap();
        m.set_current_command(50.0);
        m.advance(0.01, 0.0);
        let mut r = JointModel::new(JointParams::paper_nominal(), cfg, PlantState::default()).unwrap();
        r.set_current_command(2.0);
        r.advance(0.01, 0.0);
        assert_eq!(m.state(), r.state());
        assert_eq!(m.current_loop().output_a(), 2.0);
    }

    #[test]
    fn invalid_parameters_are_rejected() {
        let p = JointParams {
            gear_ratio: -1.0,
            ..JointParams::paper_nominal()
        };
        assert!(matches!(
            JointModel::new(p, CurrentLoopConfig::default(), PlantState::default()),
            Err(ModelError::Params(_))
        ));
    }
}
