//! The paper's linear joint model (Eq. 38), integrated exactly.
//!
//! ```text
//! ẋ₁ = x₂
//! ẋ₂ = −a·x₂ + b·u − d,   a = (k_b I + K_d)/(J I),  b = k_t/(J I)
//! ```
//! with x = [θ_j, θ̇_j] (joint side, rad and rad/s), u = i_q (A) and d the disturbance of Eq. 39
//! ([`DisturbanceTorques::acceleration`], rad/s²). For an input held constant over a step the solution
//! is closed-form, so [`JointPlant::step`] is exact for any step length (to f64 rounding): there is no
//! integration error to tune away. The current loop that feeds `u` lives in [`crate::current_loop`]
//! and the combination of both in [`crate::joint`].

use crate::params::JointParams;

/// Below this `a·dt` the φ-functions are evaluated by their Taylor series (cancellation-free).
const SERIES_THRESHOLD: f64 = 1e-3;

/// The continuous coefficients of Eq. 38, for analysis, feedforward and the simulator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearCoefficients {
    /// `a = (k_b I + K_d)/(J I)`: velocity decay rate, 1/s (≥ 0).
    pub a_per_s: f64,
    /// `b = k_t/(J I)`: joint acceleration per ampere of i_q, rad/s² per A (> 0).
    pub b_rad_s2_per_a: f64,
}

impl LinearCoefficients {
    /// `a` and `b` from the parameters (no validation: see [`JointParams::validate`]).
    #[must_use]
    pub fn from_params(p: &JointParams) -> Self {
        let ji = p.inertia_kgm2 * p.gear_ratio;
        Self {
            a_per_s: (p.viscous_damping_nms_per_rad * p.gear_ratio + p.oil_damping_nms_per_rad) / ji,
            b_rad_s2_per_a: p.torque_constant_nm_per_a / ji,
        }
    }

    /// The state matrix `A = [[0, 1], [0, −a]]` of Eq. 38 (row-major).
    #[must_use]
    pub fn state_matrix(&self) -> [[f64; 2]; 2] {
        [[0.0, 1.0], [0.0, -self.a_per_s]]
    }

    /// The input matrix `B = [0, b]ᵀ` of Eq. 38.
    #[must_use]
    pub fn input_matrix(&self) -> [f64; 2] {
        [0.0, self.b_rad_s2_per_a]
    }

    /// The transfer function θ_j(s)/i_q(s) = b / (s² + a s) as (numerator, denominator) coefficients in
    /// descending powers of s.
    #[must_use]
    pub fn transfer_function(&self) -> ([f64; 1], [f64; 3]) {
        ([self.b_rad_s2_per_a], [1.0, self.a_per_s, 0.0])
    }
}

/// The torques lumped into the paper's disturbance `d` (Eq. 39).
///
/// `d = (T_l + T_s/I + T_d/I)/(J I)`. Following the paper's formula, `T_l` is the load torque of Eq. 27
/// acting on the motor shaft, while the seal loss `T_s` and the external torque `T_d` are divided by
/// `I` once more, i.e. they are counted on the joint's output side and reflected through the drive.
/// Positive values oppose positive motion (they are subtracted from the drive torque).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DisturbanceTorques {
    /// `T_l`: load torque, N·m (motor-shaft side, as in Eq. 27).
    pub load_nm: f64,
    /// `T_s`: dynamic seal loss torque, N·m (output side).
    pub seal_nm: f64,
    /// `T_d`: unknown external disturbance torque, N·m (output side).
    pub external_nm: f64,
}

impl DisturbanceTorques {
    /// No disturbance.
    pub const ZERO: Self = Self {
        load_nm: 0.0,
        seal_nm: 0.0,
        external_nm: 0.0,
    };

    /// The paper's `d` in rad/s² (joint-side acceleration subtracted in Eq. 38).
    #[must_use]
    pub fn acceleration(&self, p: &JointParams) -> f64 {
        let i = p.gear_ratio;
        (self.load_nm + self.seal_nm / i + self.external_nm / i) / (p.inertia_kgm2 * i)
    }
}

/// Joint-side state of the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantState {
    /// `θ_j`: joint position, rad (unbounded, not wrapped).
    pub position_rad: f64,
    /// `θ̇_j`: joint velocity, rad/s.
    pub velocity_rad_s: f64,
}

/// The φ-functions of a first-order decay over `dt`: `e = e^{−a dt}`, `φ₁ = (1 − e)/a`,
/// `φ₂ = (dt − φ₁)/a`, with their limits `dt` and `dt²/2` at `a = 0`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Phi {
    pub(crate) decay: f64,
    pub(crate) phi1: f64,
    pub(crate) phi2: f64,
}

impl Phi {
    pub(crate) fn new(a: f64, dt: f64) -> Self {
        let x = a * dt;
        if x.abs() < SERIES_THRESHOLD {
            // Taylor series to x⁴: relative error < 1e-16 for |x| < 1e-3.
            let dt2 = dt * dt;
            let phi1 = dt * (1.0 - x / 2.0 + x * x / 6.0 - x * x * x / 24.0 + x * x * x * x / 120.0);
            let phi2 = dt2 * (0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0 + x * x * x * x / 720.0);
            Self {
                decay: (-x).exp(),
                phi1,
                phi2,
            }
        } else {
            let phi1 = -(-x).exp_m1() / a;
            Self {
                decay: (-x).exp(),
                phi1,
                phi2: (dt - phi1) / a,
            }
        }
    }
}

/// The joint plant of Eq. 38 with its state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointPlant {
    coefficients: LinearCoefficients,
    state: PlantState,
}

impl JointPlant {
    /// A plant with the coefficients of `params`, starting at `initial`.
    #[must_use]
    pub fn new(params: &JointParams, initial: PlantState) -> Self {
        Self {
            coefficients: LinearCoefficients::from_params(params),
            state: initial,
        }
    }

    /// The continuous coefficients `a`, `b`.
    #[must_use]
    pub const fn coefficients(&self) -> LinearCoefficients {
        self.coefficients
    }

    /// The current state.
    #[must_use]
    pub const fn state(&self) -> PlantState {
        self.state
    }

    /// Overwrites the state (e.g. to place the joint at a start position).
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
    }

    /// Advances by `dt_s` seconds with `iq_a` and `disturbance_rad_s2` held constant, exactly:
    /// `ω(t+h) = e^{−ah} ω + φ₁ (b u − d)`, `θ(t+h) = θ + φ₁ ω + φ₂ (b u − d)`.
    ///
    /// A `dt_s` that is not a finite number > 0 leaves the state unchanged.
    pub fn step(&mut self, dt_s: f64, iq_a: f64, disturbance_rad_s2: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let phi = Phi::new(self.coefficients.a_per_s, dt_s);
        let forcing = self.coefficients.b_rad_s2_per_a * iq_a - disturbance_rad_s2;
        let w = self.state.velocity_rad_s;
        self.state = PlantState {
            position_rad: self.state.position_rad + phi.phi1 * w + phi.phi2 * forcing,
            velocity_rad_s: phi.decay * w + phi.phi1 * forcing,
        };
    }
}

impl JointParams {
    /// The continuous linear-model coefficients `a`, `b` of Eq. 38 for these parameters.
    #[must_use]
    pub fn coefficients(&self) -> LinearCoefficients {
        LinearCoefficients::from_params(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook solution of ẍ = −a ẋ + f for constant f, written independently of [`Phi`].
    fn analytic(a: f64, f: f64, x0: f64, v0: f64, t: f64) -> (f64, f64) {
        let v_ss = f / a;
        let v = v_ss + (v0 - v_ss) * (-a * t).exp();
        let x = x0 + v_ss * t + (v0 - v_ss) * (1.0 - (-a * t).exp()) / a;
        (x, v)
    }

    fn rel_err(x: f64, reference: f64) -> f64 {
        (x - reference).abs() / reference.abs().max(1e-300)
    }

    #[test]
    fn nominal_coefficients_match_the_paper() {
        let c = JointParams::paper_nominal().coefficients();
        assert!(rel_err(c.a_per_s, 2e-5 * 80.0 / (9.6e-6 * 80.0)) < 1e-15);
        assert!(rel_err(c.b_rad_s2_per_a, 0.132 / (9.6e-6 * 80.0)) < 1e-15);
        assert!(rel_err(c.b_rad_s2_per_a, 171.875) < 1e-12);
    }

    #[test]
    fn constant_current_matches_the_analytic_solution() {
        for k_d in [0.0, 0.011] {
            let p = JointParams::paper_nominal().with_oil_damping(k_d);
            let c = p.coefficients();
            let (iq, d) = (0.8, 3.0);
            let (x0, v0) = (0.3, -1.5);
            let mut plant = JointPlant::new(
                &p,
                PlantState {
                    position_rad: x0,
                    velocity_rad_s: v0,
                },
            );
            let dt = 1e-3;
            for n in 1..=5000u32 {
                plant.step(dt, iq, d);
                if n % 250 == 0 {
                    let t = f64::from(n) * dt;
                    let (x, v) = analytic(c.a_per_s, c.b_rad_s2_per_a * iq - d, x0, v0, t);
                    let s = plant.state();
                    assert!(
                        rel_err(s.position_rad, x) < 1e-6,
                        "K_d {k_d} t {t}: {} vs {x}",
                        s.position_rad
                    );
                    assert!(
                        rel_err(s.velocity_rad_s, v) < 1e-6,
                        "K_d {k_d} t {t}: {} vs {v}",
                        s.velocity_rad_s
                    );
                }
            }
        }
    }

    #[test]
    fn one_long_step_equals_many_short_steps() {
        let p = JointParams::paper_nominal();
        let start = PlantState {
            position_rad: 1.0,
            velocity_rad_s: 2.0,
        };
        let mut long = JointPlant::new(&p, start);
        long.step(0.5, -0.3, 0.0);
        let mut short = JointPlant::new(&p, start);
        for _ in 0..50_000 {
            short.step(1e-5, -0.3, 0.0);
        }
        assert!(rel_err(short.state().position_rad, long.state().position_rad) < 1e-9);
        assert!(rel_err(short.state().velocity_rad_s, long.state().velocity_rad_s) < 1e-9);
    }

    #[test]
    fn without_damping_the_plant_is_a_double_integrator() {
        let p = JointParams {
            viscous_damping_nms_per_rad: 0.0,
            ..JointParams::paper_nominal()
        };
        let mut plant = JointPlant::new(&p, PlantState::default());
        plant.step(2.0, 1.0, 0.0);
        let b = p.coefficients().b_rad_s2_per_a;
        assert!(rel_err(plant.state().velocity_rad_s, 2.0 * b) < 1e-15);
        assert!(rel_err(plant.state().position_rad, 0.5 * b * 4.0) < 1e-15);
    }

    #[test]
    fn series_and_closed_form_agree_at_the_threshold() {
        let a = 2.0;
        let below = Phi::new(a, SERIES_THRESHOLD / a * 0.999_999);
        let above = Phi::new(a, SERIES_THRESHOLD / a * 1.000_001);
        assert!(rel_err(below.phi1, above.phi1) < 1e-5);
        assert!(rel_err(below.phi2, above.phi2) < 1e-5);
    }

    #[test]
    fn disturbance_follows_eq_39() {
        let p = JointParams::paper_nominal();
        let d = DisturbanceTorques {
            load_nm: 0.01,
            seal_nm: 0.8,
            external_nm: 1.6,
        };
        let expected = (0.01 + 0.8 / 80.0 + 1.6 / 80.0) / (9.6e-6 * 80.0);
        assert!(rel_err(d.acceleration(&p), expected) < 1e-15);
        // A load that balances the drive torque holds the joint still.
        let iq = 0.5;
        let hold = DisturbanceTorques {
            load_nm: p.torque_constant_nm_per_a * iq,
            ..DisturbanceTorques::ZERO
        };
        let mut plant = JointPlant::new(&p, PlantState::default());
        plant.step(1.0, iq, hold.acceleration(&p));
        assert!(plant.state().velocity_rad_s.abs() < 1e-12);
    }

    #[test]
    fn invalid_step_lengths_are_ignored() {
        let p = JointParams::paper_nominal();
        let start = PlantState {
            position_rad: 1.0,
            velocity_rad_s: 1.0,
        };
        let mut plant = JointPlant::new(&p, start);
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            plant.step(dt, 1.0, 0.0);
        }
        assert_eq!(plant.state(), start);
    }
}
