//! The rolling-diaphragm pressure compensator during a dive (paper Section 3, Eqs. 5–9, Table 2).
//!
//! Model, as printed in the paper, with the system closed (no net flow, `Q = 0` in Eq. 5):
//!
//! ```text
//! Eq. 5:  0 = α V₀ dT/dt − (V₀/K) dp_j/dt − S_r dx/dt
//! Eq. 6:  m_c ẍ = m_c g + p_j S_r − p_w S_r − k (x₀ + x) − c ẋ
//! Eq. 7:  p_w(t) = ρg · v t,   T(t) = T₀ − (T₀ − T_target)/depth_target · v t
//! ```
//!
//! The state is `[x, ẋ, Δp]` with `Δp = p_j − p_w`: the same equations, but the integrated
//! quantity is the small difference the seal sees (≈ 2e4 Pa) rather than p_j (≈ 1e7 Pa), so the
//! error control works on the number that matters. The linear system has the eigenvalues
//! `0` and `−c/(2m) ± j·√(k/m + K S_r²/(V₀ m) − (c/2m)²)` = −1300 ± 9098j for Table 2 — the
//! paper's Eq. 8 — and the zero eigenvalue is the conserved oil volume `Δp + β x − ∫u dt`.
//!
//! Besides the numerical solution (TR-BDF2, [`crate::ode`]) the module gives the closed-form
//! quasi-static solution of the ramp (used as an independent check) and the form of Eq. 8.
//!
//! What it deliberately does not do: leakage through the seal (`Q ≠ 0`), the diaphragm's own
//! stiffness, or the `V_c ≈ V₀` refinement the paper also drops.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::ode::{self, IntegrateError, StiffSystem, Tolerance};

/// Parameters of the compensator and the dive (defaults: paper Table 2 and Eq. 7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompensatorParams {
    /// Spring stiffness k (N/m). Paper: 2310.
    pub spring_stiffness_n_per_m: f64,
    /// Viscous friction coefficient c of the piston (N·s/m). Paper: 13000.
    pub friction_ns_per_m: f64,
    /// Piston mass m_c (kg). Paper: 5.
    pub piston_mass_kg: f64,
    /// Bulk modulus K of the oil (Pa). Paper: 1034.25e6.
    pub bulk_modulus_pa: f64,
    /// Oil volume V₀ of the non-rod chamber plus the joint (m³). Paper: 3e-3.
    pub oil_volume_m3: f64,
    /// Spring precompression x₀ at the neutral position (m). Paper: 0.32.
    pub precompression_m: f64,
    /// Effective diaphragm area S_r (m²). Paper: 0.035.
    pub diaphragm_area_m2: f64,
    /// Thermal expansion coefficient α of the oil (1/°C). Paper: 9.5e-4.
    pub thermal_expansion_per_c: f64,
    /// Heave speed v (m/s). Paper: 0.8.
    pub heave_speed_m_s: f64,
    /// Ambient pressure gradient ρg (Pa/m). Paper: 1e4 (p_w = 10⁴ v t).
    pub pressure_gradient_pa_per_m: f64,
    /// Water temperature at the surface T₀ (°C). Paper: 25.
    pub surface_temperature_c: f64,
    /// Water temperature at the target depth (°C). Paper: 2.
    pub target_temperature_c: f64,
    /// Target depth (m). Paper: 1000.
    pub target_depth_m: f64,
    /// Gravity g (m/s²).
    pub gravity_m_s2: f64,
    /// Initial oil overpressure Δp(0) = p_j(0) − p_w(0) (Pa). `None`: the surface equilibrium
    /// (k x₀ − m_c g)/S_r, i.e. the compensator is at rest when the dive starts.
    pub initial_overpressure_pa: Option<f64>,
    /// Usable piston stroke from the neutral position, either direction (m). The paper gives
    /// none; default 0.1 m (an assumption — set it from the compensator drawing).
    pub stroke_m: f64,
    /// Oil the compensator can still deliver into the joint, S_r × travel towards the joint (m³).
    /// The paper gives none; default 0.5e-3 m³ (an assumption).
    pub oil_reserve_m3: f64,
    /// Relative tolerance of the integrator (dimensionless). The convergence check reruns at half.
    pub rtol: f64,
}

impl Default for CompensatorParams {
    fn default() -> Self {
        Self {
            spring_stiffness_n_per_m: 2310.0,
            friction_ns_per_m: 13000.0,
            piston_mass_kg: 5.0,
            bulk_modulus_pa: 1034.25e6,
            oil_volume_m3: 3e-3,
            precompression_m: 0.32,
            diaphragm_area_m2: 0.035,
            thermal_expansion_per_c: 9.5e-4,
            heave_speed_m_s: 0.8,
            pressure_gradient_pa_per_m: 1e4,
            surface_temperature_c: 25.0,
            target_temperature_c: 2.0,
            target_depth_m: 1000.0,
            gravity_m_s2: 9.80665,
            initial_overpressure_pa: None,
            stroke_m: 0.1,
            oil_reserve_m3: 0.5e-3,
            rtol: 1e-6,
        }
    }
}

/// Invalid compensator parameters.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompensatorError {
    /// A parameter that must be finite and positive is not (its TOML key, its value).
    #[error("{0} must be finite and > 0 (got {1})")]
    NotPositive(&'static str, f64),
    /// The integrator failed.
    #[error(transparent)]
    Integrate(#[from] IntegrateError),
}

impl CompensatorParams {
    /// Checks every parameter that must be positive.
    ///
    /// # Errors
    /// [`CompensatorError::NotPositive`] naming the first offending key.
    pub fn validate(&self) -> Result<(), CompensatorError> {
        let positive = [
            ("spring_stiffness_n_per_m", self.spring_stiffness_n_per_m),
            ("friction_ns_per_m", self.friction_ns_per_m),
            ("piston_mass_kg", self.piston_mass_kg),
            ("bulk_modulus_pa", self.bulk_modulus_pa),
            ("oil_volume_m3", self.oil_volume_m3),
            ("diaphragm_area_m2", self.diaphragm_area_m2),
            ("heave_speed_m_s", self.heave_speed_m_s),
            ("pressure_gradient_pa_per_m", self.pressure_gradient_pa_per_m),
            ("target_depth_m", self.target_depth_m),
            ("stroke_m", self.stroke_m),
            ("oil_reserve_m3", self.oil_reserve_m3),
            ("rtol", self.rtol),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(CompensatorError::NotPositive(key, v));
            }
        }
        Ok(())
    }

    /// β = K S_r / V₀ (Pa/m): oil pressure per metre of piston travel.
    pub fn stiffness_pa_per_m(&self) -> f64 {
        self.bulk_modulus_pa * self.diaphragm_area_m2 / self.oil_volume_m3
    }

    /// Duration of the descent to the target depth (s).
    pub fn dive_duration_s(&self) -> f64 {
        self.target_depth_m / self.heave_speed_m_s
    }

    /// dp_w/dt during the descent (Pa/s).
    pub fn pressure_rate_pa_s(&self) -> f64 {
        self.pressure_gradient_pa_per_m * self.heave_speed_m_s
    }

    /// dT/dt during the descent (°C/s).
    pub fn temperature_rate_c_s(&self) -> f64 {
        -(self.surface_temperature_c - self.target_temperature_c) / self.target_depth_m * self.heave_speed_m_s
    }

    /// The steady overpressure with the piston at the neutral position (Pa): (k x₀ − m_c g)/S_r.
    pub fn neutral_overpressure_pa(&self) -> f64 {
        (self.spring_stiffness_n_per_m * self.precompression_m - self.piston_mass_kg * self.gravity_m_s2)
            / self.diaphragm_area_m2
    }

    fn initial_overpressure(&self) -> f64 {
        self.initial_overpressure_pa
            .unwrap_or_else(|| self.neutral_overpressure_pa())
    }
}

/// The ODE of Eqs. 5–6 in the state `[x (m), ẋ (m/s), Δp (Pa)]`.
#[derive(Clone, Copy, Debug)]
struct Dynamics<'a>(&'a CompensatorParams);

impl Dynamics<'_> {
    fn matrix(&self) -> Matrix3<f64> {
        let p = self.0;
        let m = p.piston_mass_kg;
        Matrix3::new(
            0.0,
            1.0,
            0.0,
            -p.spring_stiffness_n_per_m / m,
            -p.friction_ns_per_m / m,
            p.diaphragm_area_m2 / m,
            0.0,
            -p.stiffness_pa_per_m(),
            0.0,
        )
    }

    /// The constant forcing during the descent.
    fn forcing(&self) -> Vector3<f64> {
        let p = self.0;
        let accel = p.gravity_m_s2 - p.spring_stiffness_n_per_m * p.precompression_m / p.piston_mass_kg;
        let dp =
            p.bulk_modulus_pa * p.thermal_expansion_per_c * p.temperature_rate_c_s() - p.pressure_rate_pa_s();
        Vector3::new(0.0, accel, dp)
    }
}

impl StiffSystem for Dynamics<'_> {
    fn rhs(&self, _t: f64, y: &DVector<f64>) -> DVector<f64> {
        let y = Vector3::new(y[0], y[1], y[2]);
        DVector::from_column_slice((self.matrix() * y + self.forcing()).as_slice())
    }
    fn jacobian(&self, _t: f64, _y: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_column_slice(3, 3, self.matrix().as_slice())
    }
}

/// One point of the dive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DivePoint {
    /// Time since the start of the descent (s).
    pub t_s: f64,
    /// Depth (m).
    pub depth_m: f64,
    /// Piston displacement from the neutral position x (m).
    pub piston_m: f64,
    /// Oil pressure p_j (Pa, gauge).
    pub p_j_pa: f64,
    /// Overpressure Δp = p_j − p_w (Pa).
    pub delta_p_pa: f64,
}

/// A limit the compensator reached during the descent.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CompensatorWarning {
    /// |x| exceeded `stroke_m`.
    StrokeExhausted {
        /// Time of the first crossing (s).
        t_s: f64,
        /// Depth then (m).
        depth_m: f64,
    },
    /// The oil delivered, S_r · (−x) for x < 0, exceeded `oil_reserve_m3`.
    OilReserveExhausted {
        /// Time of the first crossing (s).
        t_s: f64,
        /// Depth then (m).
        depth_m: f64,
    },
    /// x₀ + x ≤ 0: the spring reached its free length and no longer pressurizes the oil.
    SpringSlack {
        /// Time of the first crossing (s).
        t_s: f64,
        /// Depth then (m).
        depth_m: f64,
    },
}

/// The quasi-static (particular) solution of the ramp: x = a t + b, Δp = e t + f.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct QuasiStatic {
    /// Piston velocity a (m/s).
    pub piston_rate_m_s: f64,
    /// Piston offset b (m).
    pub piston_offset_m: f64,
    /// dΔp/dt e (Pa/s).
    pub overpressure_rate_pa_s: f64,
    /// Δp at t = 0 of the particular solution, f (Pa).
    pub overpressure_offset_pa: f64,
}

impl QuasiStatic {
    /// Δp of the quasi-static solution at `t_s` (Pa).
    pub fn overpressure_at(&self, t_s: f64) -> f64 {
        self.overpressure_rate_pa_s * t_s + self.overpressure_offset_pa
    }
}

/// The model's version of the paper's Eq. 8:
/// `p_j(t) = slope·t + amplitude·e^(σt)[cos ωt + ratio·sin ωt] + offset` (fit exactly from
/// the linear model and the initial condition).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Eq8Form {
    /// Ramp slope (Pa/s). Paper: 8000.
    pub slope_pa_s: f64,
    /// Transient amplitude (Pa). Paper: 2.45e7.
    pub amplitude_pa: f64,
    /// Decay rate σ (1/s). Paper: −1300.
    pub sigma_per_s: f64,
    /// Oscillation ω (rad/s). Paper: 9098.
    pub omega_rad_s: f64,
    /// Sine-to-cosine ratio. Paper: 0.1429.
    pub sin_ratio: f64,
    /// Constant (Pa). Paper: 1.98e4.
    pub offset_pa: f64,
}

/// Result of one simulated descent.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Dive {
    /// Every accepted integrator step.
    pub points: Vec<DivePoint>,
    /// Integrator counters.
    pub stats: ode::Stats,
    /// Limits reached, in order.
    pub warnings: Vec<CompensatorWarning>,
}

impl Dive {
    /// The last point (at the target depth).
    pub fn end(&self) -> Option<&DivePoint> {
        self.points.last()
    }
}

/// Simulates the descent to the target depth with relative tolerance `rtol`.
///
/// # Errors
/// [`CompensatorError`] for invalid parameters or an integrator failure.
pub fn simulate(p: &CompensatorParams, rtol: f64) -> Result<Dive, CompensatorError> {
    p.validate()?;
    let sys = Dynamics(p);
    let y0 = DVector::from_column_slice(&[0.0, 0.0, p.initial_overpressure()]);
    let t_end = p.dive_duration_s();
    // Absolute floors: 1 µm, 1 µm/s, 1 Pa, scaled with the tolerance.
    let tol = Tolerance {
        rtol,
        atol: DVector::from_column_slice(&[1e-3, 1e-3, 1e3]) * rtol,
        max_step: t_end / 200.0,
        initial_step: 1e-6,
    };
    let traj = ode::integrate(&sys, 0.0, y0, t_end, &tol)?;
    let rate = p.pressure_rate_pa_s();
    let points: Vec<DivePoint> = traj
        .samples
        .iter()
        .map(|s| DivePoint {
            t_s: s.t,
            depth_m: p.heave_speed_m_s * s.t,
            piston_m: s.y[0],
            p_j_pa: s.y[2] + rate * s.t,
            delta_p_pa: s.y[2],
        })
        .collect();
    let warnings = limits(p, &points);
    Ok(Dive {
        points,
        stats: traj.stats,
        warnings,
    })
}

fn limits(p: &CompensatorParams, points: &[DivePoint]) -> Vec<CompensatorWarning> {
    let first =
        |pred: &dyn Fn(&DivePoint) -> bool| points.iter().find(|q| pred(q)).map(|q| (q.t_s, q.depth_m));
    let mut out = Vec::new();
    if let Some((t_s, depth_m)) = first(&|q| q.piston_m.abs() > p.stroke_m) {
        out.push(CompensatorWarning::StrokeExhausted { t_s, depth_m });
    }
    if let Some((t_s, depth_m)) = first(&|q| -q.piston_m * p.diaphragm_area_m2 > p.oil_reserve_m3) {
        out.push(CompensatorWarning::OilReserveExhausted { t_s, depth_m });
    }
    if let Some((t_s, depth_m)) = first(&|q| p.precompression_m + q.piston_m <= 0.0) {
        out.push(CompensatorWarning::SpringSlack { t_s, depth_m });
    }
    out.sort_by(|a, b| warning_time(a).total_cmp(&warning_time(b)));
    out
}

fn warning_time(w: &CompensatorWarning) -> f64 {
    match *w {
        CompensatorWarning::StrokeExhausted { t_s, .. }
        | CompensatorWarning::OilReserveExhausted { t_s, .. }
        | CompensatorWarning::SpringSlack { t_s, .. } => t_s,
    }
}

/// The closed-form particular solution of the descent (independent of the integrator).
///
/// From ẋ = a, 0 = g + (Δp S_r − k(x₀ + x) − c a)/m and dΔp/dt = u − β a with
/// u = Kα dT/dt − dp_w/dt, and the conserved `Δp + βx − u t = Δp(0)` (x(0) = 0).
pub fn quasi_static(p: &CompensatorParams) -> QuasiStatic {
    let beta = p.stiffness_pa_per_m();
    let (k, s, c) = (
        p.spring_stiffness_n_per_m,
        p.diaphragm_area_m2,
        p.friction_ns_per_m,
    );
    let u = p.bulk_modulus_pa * p.thermal_expansion_per_c * p.temperature_rate_c_s() - p.pressure_rate_pa_s();
    let a = u / (beta + k / s);
    let e = k * a / s;
    let mg = p.piston_mass_kg * p.gravity_m_s2;
    let b = (p.initial_overpressure() - (k * p.precompression_m + c * a - mg) / s) / (beta + k / s);
    let f = (k * (p.precompression_m + b) + c * a - mg) / s;
    QuasiStatic {
        piston_rate_m_s: a,
        piston_offset_m: b,
        overpressure_rate_pa_s: e,
        overpressure_offset_pa: f,
    }
}

/// The model's Eq. 8: slope and offset from [`quasi_static`], σ and ω from the oscillatory
/// eigenvalue pair, amplitude and ratio from the initial condition (x(0) = ẋ(0) = 0).
pub fn eq8_form(p: &CompensatorParams) -> Eq8Form {
    let qs = quasi_static(p);
    let m = p.piston_mass_kg;
    let sigma = -p.friction_ns_per_m / (2.0 * m);
    let w2 =
        p.spring_stiffness_n_per_m / m + p.stiffness_pa_per_m() * p.diaphragm_area_m2 / m - sigma * sigma;
    let omega = w2.max(0.0).sqrt();
    // Transient of Δp (and so of p_j): D(t) = Δp(t) − Δp_qs(t) = e^(σt)(A cos ωt + B sin ωt) + C0,
    // where C0 is the zero-eigenvalue part, which the conserved quantity fixes at zero.
    // D(0) = Δp(0) − f; Ḋ(0) = dΔp/dt(0) − e = (u − β ẋ(0)) − e = u − e.
    let u = p.bulk_modulus_pa * p.thermal_expansion_per_c * p.temperature_rate_c_s() - p.pressure_rate_pa_s();
    let d0 = p.initial_overpressure() - qs.overpressure_offset_pa;
    let dd0 = u - qs.overpressure_rate_pa_s;
    let a = d0;
    let b = if omega > 0.0 {
        (dd0 - sigma * a) / omega
    } else {
        0.0
    };
    let (amplitude, ratio) = if a != 0.0 { (a, b / a) } else { (b, f64::INFINITY) };
    Eq8Form {
        slope_pa_s: p.pressure_rate_pa_s() + qs.overpressure_rate_pa_s,
        amplitude_pa: amplitude,
        sigma_per_s: sigma,
        omega_rad_s: omega,
        sin_ratio: ratio,
        offset_pa: qs.overpressure_offset_pa,
    }
}

/// The convergence check: Δp at the target depth with `rtol` and `rtol / 2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Convergence {
    /// The tolerance of the reported run.
    pub rtol: f64,
    /// Δp at the target with `rtol` (Pa).
    pub delta_p_pa: f64,
    /// Δp at the target with `rtol / 2` (Pa).
    pub delta_p_half_tol_pa: f64,
    /// |difference| / |Δp(rtol/2)|.
    pub relative_change: f64,
    /// `relative_change < 1e-3` (the 0.1 % criterion).
    pub converged: bool,
}

/// The 0.1 % criterion of issue 7.
pub const CONVERGENCE_LIMIT: f64 = 1e-3;

/// Runs [`simulate`] at `rtol` and `rtol / 2` and compares Δp at the target depth.
///
/// # Errors
/// As [`simulate`].
pub fn convergence(p: &CompensatorParams) -> Result<(Dive, Convergence), CompensatorError> {
    let dive = simulate(p, p.rtol)?;
    let half = simulate(p, p.rtol / 2.0)?;
    let a = dive.end().map_or(f64::NAN, |e| e.delta_p_pa);
    let b = half.end().map_or(f64::NAN, |e| e.delta_p_pa);
    let rel = (a - b).abs() / b.abs();
    let conv = Convergence {
        rtol: p.rtol,
        delta_p_pa: a,
        delta_p_half_tol_pa: b,
        relative_change: rel,
        converged: rel < CONVERGENCE_LIMIT,
    };
    Ok((dive, conv))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    #[test]
    fn eigenvalues_match_the_papers_eq8() {
        let f = eq8_form(&CompensatorParams::default());
        assert!((f.sigma_per_s + 1300.0).abs() < 1e-9);
        assert!((f.omega_rad_s - 9098.0).abs() < 1.0, "{}", f.omega_rad_s);
        assert!((f.slope_pa_s - 8000.0).abs() < 1.0, "{}", f.slope_pa_s);
    }

    #[test]
    fn neutral_overpressure_is_the_closed_form() {
        let p = CompensatorParams::default();
        let expect = (2310.0 * 0.32 - 5.0 * 9.80665) / 0.035;
        assert!((p.neutral_overpressure_pa() - expect).abs() < 1e-9);
        assert!((expect - 19_719.0).abs() < 1.0, "{expect}");
    }

    #[test]
    fn steady_state_without_ramp_is_k_x0_minus_mg_over_sr() {
        // Constant ambient pressure and temperature, start at zero overpressure: the oil
        // pressure settles where Eq. 6 balances, shifted only by the piston travel βx = Δp.
        let p = CompensatorParams {
            pressure_gradient_pa_per_m: 1e-12,
            surface_temperature_c: 2.0,
            initial_overpressure_pa: Some(0.0),
            ..CompensatorParams::default()
        };
        let dive = simulate(&p, 1e-8).unwrap();
        let end = dive.end().unwrap();
        let closed = p.neutral_overpressure_pa();
        // Exact: S_r Δp = k(x₀ + x) − m g with x = −Δp/β.
        let exact =
            closed / (1.0 + p.spring_stiffness_n_per_m / (p.diaphragm_area_m2 * p.stiffness_pa_per_m()));
        assert!(
            (end.delta_p_pa - exact).abs() < 1e-3 * exact,
            "{} vs {exact}",
            end.delta_p_pa
        );
        assert!((end.delta_p_pa - closed).abs() / closed < 1e-5);
    }

    #[test]
    fn dive_matches_the_exact_linear_solution() {
        // Independent solution: the forced LTI system as an augmented matrix exponential.
        let p = CompensatorParams::default();
        let sys = Dynamics(&p);
        let mut aug = Matrix4::zeros();
        aug.fixed_view_mut::<3, 3>(0, 0).copy_from(&sys.matrix());
        aug.fixed_view_mut::<3, 1>(0, 3).copy_from(&sys.forcing());
        let t = p.dive_duration_s();
        let y0 = nalgebra::Vector4::new(0.0, 0.0, p.neutral_overpressure_pa(), 1.0);
        // exp(A t) by squaring from a small step, so the fast mode is resolved.
        let mut phi = (aug * (t / 1024.0)).exp();
        for _ in 0..10 {
            phi = phi * phi;
        }
        let exact = phi * y0;
        let (dive, conv) = convergence(&p).unwrap();
        let end = dive.end().unwrap();
        assert!(
            (end.delta_p_pa - exact[2]).abs() < 0.5,
            "{} vs {}",
            end.delta_p_pa,
            exact[2]
        );
        assert!((end.piston_m - exact[0]).abs() < 1e-7);
        assert!(conv.converged, "{conv:?}");
        // And the closed-form quasi-static solution agrees.
        let qs = quasi_static(&p).overpressure_at(t);
        assert!((qs - end.delta_p_pa).abs() < 0.5, "{qs} vs {}", end.delta_p_pa);
    }

    #[test]
    fn model_overpressure_at_1000_m_is_near_the_papers() {
        // Paper Eq. 9: 19.67 kPa. The printed model with the temperature profile gives
        // less, because the oil's thermal contraction pulls the piston in (spring extends).
        let (dive, _) = convergence(&CompensatorParams::default()).unwrap();
        let dp = dive.end().unwrap().delta_p_pa;
        assert!((19_000.0..19_800.0).contains(&dp), "{dp}");
        let no_thermal = CompensatorParams {
            thermal_expansion_per_c: 0.0,
            ..CompensatorParams::default()
        };
        let dp2 = simulate(&no_thermal, 1e-6).unwrap().end().unwrap().delta_p_pa;
        assert!((dp2 - 19_670.0).abs() < 20.0, "{dp2}");
        assert!(dp < dp2);
    }

    #[test]
    fn fast_transient_is_resolved_from_a_cold_start() {
        // From Δp(0) = 0 the fast mode rings; the integrator must still converge.
        let p = CompensatorParams {
            initial_overpressure_pa: Some(0.0),
            ..CompensatorParams::default()
        };
        let (dive, conv) = convergence(&p).unwrap();
        assert!(conv.converged, "{conv:?}");
        // Overshoot above the equilibrium within the first millisecond (underdamped mode).
        let peak = dive
            .points
            .iter()
            .take_while(|q| q.t_s < 2e-3)
            .map(|q| q.delta_p_pa)
            .fold(0.0, f64::max);
        assert!(peak > 1.2 * p.neutral_overpressure_pa(), "{peak}");
    }

    #[test]
    fn warns_when_the_oil_reserve_runs_out() {
        let p = CompensatorParams {
            oil_reserve_m3: 1e-5,
            ..CompensatorParams::default()
        };
        let dive = simulate(&p, 1e-6).unwrap();
        let w = dive
            .warnings
            .iter()
            .find(|w| matches!(w, CompensatorWarning::OilReserveExhausted { .. }));
        let Some(CompensatorWarning::OilReserveExhausted { depth_m, .. }) = w else {
            panic!("{:?}", dive.warnings)
        };
        assert!(*depth_m > 0.0 && *depth_m < 1000.0);
        let ok = simulate(&CompensatorParams::default(), 1e-6).unwrap();
        assert!(ok.warnings.is_empty(), "{:?}", ok.warnings);
    }

    #[test]
    fn warns_when_the_stroke_runs_out() {
        let p = CompensatorParams {
            stroke_m: 1e-3,
            ..CompensatorParams::default()
        };
        let dive = simulate(&p, 1e-6).unwrap();
        assert!(
            dive.warnings
                .iter()
                .any(|w| matches!(w, CompensatorWarning::StrokeExhausted { .. }))
        );
    }

    #[test]
    fn rejects_non_positive_parameters() {
        let p = CompensatorParams {
            oil_volume_m3: 0.0,
            ..CompensatorParams::default()
        };
        assert_eq!(
            simulate(&p, 1e-6).unwrap_err(),
            CompensatorError::NotPositive("oil_volume_m3", 0.0)
        );
    }
}
