//! The rotary lip seal's indicators as functions of the interference δ (paper Section 3, Eqs. 10–26, Table 3).
//!
//! ```text
//! 1/E   = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂                                   composite modulus
//! p_c(δ) = (2√2/3) · ρ^(−1/2) · E/π · δ^(1/2)                           contact pressure (Greenwood–Williamson/Hertz)
//! q(δ)   = −π (2R₀ + δ) h_o³ F_x / (6 μ w²) · (tan²α − tan²β)/(tanα tanβ)   reverse pumping rate
//! Q(δ)   = √2 π² ρ^(1/2) f n E (2R₀ + δ) δ^(3/2) / 180                 frictional heat
//! ```
//!
//! μ is the oil's viscosity at the seal's pressure (from `rtd-model`, Barus), which is where the
//! μ₀ = 71.3e-3 Pa·s erratum shows: only that value reproduces the paper's normalization constants.
//! The normalization (Eq. 25) maps each indicator to [0, 1] over the feasible δ range.
//!
//! What it deliberately does not do: choose δ (that is [`crate::nsga2`] and [`crate::selection`]),
//! or model wear, temperature rise or the reciprocating velocity `u` (Eq. 17's `u h_o` term is
//! dropped by the paper's Eq. 18, so `u` does not enter).

use std::f64::consts::{PI, SQRT_2};

use rtd_model::oil::SiliconeOil;
use serde::{Deserialize, Serialize};

/// Mechanical parameters of the seal (defaults: paper Table 3) and the problem's bounds and constraints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SealParams {
    /// Young modulus of the seal lip E₁ (Pa). Paper: 5.54 MPa.
    pub lip_modulus_pa: f64,
    /// Young modulus of the shaft E₂ (Pa). Paper: 2.0e5 MPa.
    pub shaft_modulus_pa: f64,
    /// Poisson ratio of the lip ν₁. Paper: 0.4995.
    pub lip_poisson: f64,
    /// Poisson ratio of the shaft ν₂. Paper: 0.29.
    pub shaft_poisson: f64,
    /// Radius of curvature of an asperity ρ (m). Paper: 15 µm.
    pub asperity_radius_m: f64,
    /// Scraper angle α (rad). Paper: π/4.
    pub scraper_angle_rad: f64,
    /// Barrel angle β (rad). Paper: π/9.
    pub barrel_angle_rad: f64,
    /// Nominal shaft radius R₀ (m). Paper: 12 mm.
    pub shaft_radius_m: f64,
    /// Friction coefficient f. Paper: 0.4.
    pub friction: f64,
    /// Contact width of the lip w (m). Paper: 0.2 mm.
    pub lip_width_m: f64,
    /// Shaft speed n (rpm). Paper: 1750.
    pub shaft_speed_rpm: f64,
    /// Load per length of the film F_x (N/m). Paper: 300.
    pub film_load_n_per_m: f64,
    /// Oil film thickness h_o (m). Paper: 2 µm.
    pub film_thickness_m: f64,
    /// The oil (rtd-model's type; default: the paper's 50 cSt at 2 °C with μ₀ = 71.3e-3 Pa·s).
    pub oil: SiliconeOil,
    /// Gauge pressure at which μ is evaluated (Pa). Paper: 10 MPa (1000 m).
    pub oil_pressure_pa: f64,
    /// Lower bound of the feasible interference (m). Paper: 0.2 mm.
    pub delta_min_m: f64,
    /// Upper bound of the feasible interference (m). Paper: 1.2 mm.
    pub delta_max_m: f64,
    /// Static-seal constraint p_c > Δp (Pa). `None`: Δp at the target depth from the
    /// `compensator` model with its default parameters.
    pub overpressure_pa: Option<f64>,
    /// Dynamic-seal constraint |q| > this (m³/s). Paper: 4e-10.
    pub min_pumping_m3_s: f64,
}

impl Default for SealParams {
    fn default() -> Self {
        Self {
            lip_modulus_pa: 5.54e6,
            shaft_modulus_pa: 2.0e11,
            lip_poisson: 0.4995,
            shaft_poisson: 0.29,
            asperity_radius_m: 15e-6,
            scraper_angle_rad: PI / 4.0,
            barrel_angle_rad: PI / 9.0,
            shaft_radius_m: 12e-3,
            friction: 0.4,
            lip_width_m: 0.2e-3,
            shaft_speed_rpm: 1750.0,
            film_load_n_per_m: 300.0,
            film_thickness_m: 2e-6,
            oil: SiliconeOil::paper_50cst_2c(),
            oil_pressure_pa: 10e6,
            delta_min_m: 0.2e-3,
            delta_max_m: 1.2e-3,
            overpressure_pa: None,
            min_pumping_m3_s: 4e-10,
        }
    }
}

/// Invalid seal parameters.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SealError {
    /// A parameter that must be finite and positive is not (its TOML key, its value).
    #[error("{0} must be finite and > 0 (got {1})")]
    NotPositive(&'static str, f64),
    /// `delta_min_m` is not below `delta_max_m`.
    #[error("delta_min_m ({0} m) must be below delta_max_m ({1} m)")]
    EmptyRange(f64, f64),
    /// An indicator is not monotonic over the range, so its normalization is not min/max at the bounds
    /// (the name of the indicator).
    #[error("{0} is not monotonic over the feasible range")]
    NotMonotonic(&'static str),
}

/// The three indicators at one interference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Indicators {
    /// Interference δ (m).
    pub delta_m: f64,
    /// Contact pressure p_c (Pa).
    pub contact_pressure_pa: f64,
    /// Pumping rate q (m³/s; negative = from the air side to the oil side).
    pub pumping_m3_s: f64,
    /// Frictional heat Q (W).
    pub heat_w: f64,
}

/// Min and max of one indicator over the feasible range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Span {
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Span {
    /// Maps `v` to [0, 1] over the span (Eq. 25).
    pub fn normalize(&self, v: f64) -> f64 {
        (v - self.min) / (self.max - self.min)
    }
}

/// The normalization constants of Eq. 25.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Normalization {
    /// p_c (Pa).
    pub contact_pressure_pa: Span,
    /// |q| (m³/s).
    pub pumping_abs_m3_s: Span,
    /// Q (W).
    pub heat_w: Span,
}

/// The normalized indicators p'_c, |q'|, Q' (each in [0, 1] over the feasible range).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Normalized {
    /// p'_c.
    pub contact_pressure: f64,
    /// |q'|.
    pub pumping: f64,
    /// Q'.
    pub heat: f64,
}

/// The seal model with derived constants.
#[derive(Clone, Debug, PartialEq)]
pub struct Seal {
    params: SealParams,
    modulus_pa: f64,
    viscosity_pa_s: f64,
    overpressure_pa: f64,
}

impl Seal {
    /// Builds the model; `overpressure_pa` is the static-seal threshold Δp (Pa).
    ///
    /// # Errors
    /// [`SealError`] for non-positive parameters or an empty δ range.
    pub fn new(params: SealParams, overpressure_pa: f64) -> Result<Self, SealError> {
        let positive = [
            ("lip_modulus_pa", params.lip_modulus_pa),
            ("shaft_modulus_pa", params.shaft_modulus_pa),
            ("asperity_radius_m", params.asperity_radius_m),
            ("scraper_angle_rad", params.scraper_angle_rad),
            ("barrel_angle_rad", params.barrel_angle_rad),
            ("shaft_radius_m", params.shaft_radius_m),
            ("friction", params.friction),
            ("lip_width_m", params.lip_width_m),
            ("shaft_speed_rpm", params.shaft_speed_rpm),
            ("film_load_n_per_m", params.film_load_n_per_m),
            ("film_thickness_m", params.film_thickness_m),
            ("oil.mu0_pa_s", params.oil.mu0_pa_s),
            ("delta_min_m", params.delta_min_m),
            ("min_pumping_m3_s", params.min_pumping_m3_s),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SealError::NotPositive(key, v));
            }
        }
        if params.delta_min_m.partial_cmp(&params.delta_max_m) != Some(std::cmp::Ordering::Less) {
            return Err(SealError::EmptyRange(params.delta_min_m, params.delta_max_m));
        }
        let modulus_pa = 1.0
            / ((1.0 - params.lip_poisson.powi(2)) / params.lip_modulus_pa
                + (1.0 - params.shaft_poisson.powi(2)) / params.shaft_modulus_pa);
        let viscosity_pa_s = params.oil.viscosity_pa_s(params.oil_pressure_pa);
        Ok(Self {
            params,
            modulus_pa,
            viscosity_pa_s,
            overpressure_pa,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SealParams {
        &self.params
    }

    /// Composite modulus E (Pa).
    pub fn modulus_pa(&self) -> f64 {
        self.modulus_pa
    }

    /// Oil viscosity at the seal (Pa·s).
    pub fn viscosity_pa_s(&self) -> f64 {
        self.viscosity_pa_s
    }

    /// The static-seal threshold Δp (Pa).
    pub fn overpressure_pa(&self) -> f64 {
        self.overpressure_pa
    }

    /// p_c(δ) (Pa).
    pub fn contact_pressure_pa(&self, delta_m: f64) -> f64 {
        let p = &self.params;
        2.0 * SQRT_2 / 3.0 * p.asperity_radius_m.powf(-0.5) * self.modulus_pa / PI * delta_m.sqrt()
    }

    /// q(δ) (m³/s), negative: pumped from the air side back to the oil side.
    pub fn pumping_m3_s(&self, delta_m: f64) -> f64 {
        let p = &self.params;
        let (ta, tb) = (p.scraper_angle_rad.tan(), p.barrel_angle_rad.tan());
        -PI * (2.0 * p.shaft_radius_m + delta_m) * p.film_thickness_m.powi(3) * p.film_load_n_per_m
            / (6.0 * self.viscosity_pa_s * p.lip_width_m.powi(2))
            * ((ta * ta - tb * tb) / (ta * tb))
    }

    /// Q(δ) (W).
    pub fn heat_w(&self, delta_m: f64) -> f64 {
        let p = &self.params;
        SQRT_2
            * PI
            * PI
            * p.asperity_radius_m.sqrt()
            * p.friction
            * p.shaft_speed_rpm
            * self.modulus_pa
            * (2.0 * p.shaft_radius_m + delta_m)
            * delta_m.powf(1.5)
            / 180.0
    }

    /// All three indicators at δ.
    pub fn indicators(&self, delta_m: f64) -> Indicators {
        Indicators {
            delta_m,
            contact_pressure_pa: self.contact_pressure_pa(delta_m),
            pumping_m3_s: self.pumping_m3_s(delta_m),
            heat_w: self.heat_w(delta_m),
        }
    }

    /// Constraint violations at δ, each ≥ 0 and 0 when met, relative to its threshold:
    /// `[ (Δp − p_c)/Δp, (q_min − |q|)/q_min ]` clipped at 0. Out-of-range δ adds its distance
    /// to the range relative to the range width.
    pub fn violations(&self, delta_m: f64) -> [f64; 3] {
        let p = &self.params;
        let ind = self.indicators(delta_m);
        let dp = self.overpressure_pa.abs().max(f64::MIN_POSITIVE);
        let width = p.delta_max_m - p.delta_min_m;
        [
            ((self.overpressure_pa - ind.contact_pressure_pa) / dp).max(0.0),
            ((p.min_pumping_m3_s - ind.pumping_m3_s.abs()) / p.min_pumping_m3_s).max(0.0),
            ((p.delta_min_m - delta_m).max(delta_m - p.delta_max_m) / width).max(0.0),
        ]
    }

    /// Whether both constraints of Eq. 26 hold at δ (and δ is in range).
    pub fn feasible(&self, delta_m: f64) -> bool {
        self.violations(delta_m).iter().all(|v| *v == 0.0)
    }

    /// The normalization constants over the range, from a dense grid (2001 points); checks that
    /// each indicator is monotonic there, as the paper's Eq. 25 assumes.
    ///
    /// # Errors
    /// [`SealError::NotMonotonic`] naming an indicator that is not.
    pub fn normalization(&self) -> Result<Normalization, SealError> {
        const N: usize = 2001;
        let p = &self.params;
        let grid: Vec<Indicators> = (0..N)
            .map(|i| {
                self.indicators(p.delta_min_m + (p.delta_max_m - p.delta_min_m) * i as f64 / (N - 1) as f64)
            })
            .collect();
        let span = |name: &'static str, f: &dyn Fn(&Indicators) -> f64| -> Result<Span, SealError> {
            let v: Vec<f64> = grid.iter().map(f).collect();
            let up = v.windows(2).all(|w| w[1] >= w[0]);
            let down = v.windows(2).all(|w| w[1] <= w[0]);
            if !(up || down) {
                return Err(SealError::NotMonotonic(name));
            }
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Ok(Span { min, max })
        };
        Ok(Normalization {
            contact_pressure_pa: span("contact pressure", &|i| i.contact_pressure_pa)?,
            pumping_abs_m3_s: span("pumping rate", &|i| i.pumping_m3_s.abs())?,
            heat_w: span("frictional heat", &|i| i.heat_w)?,
        })
    }

    /// Normalized indicators at δ.
    pub fn normalized(&self, norm: &Normalization, delta_m: f64) -> Normalized {
        let i = self.indicators(delta_m);
        Normalized {
            contact_pressure: norm.contact_pressure_pa.normalize(i.contact_pressure_pa),
            pumping: norm.pumping_abs_m3_s.normalize(i.pumping_m3_s.abs()),
            heat: norm.heat_w.normalize(i.heat_w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seal() -> Seal {
        Seal::new(SealParams::default(), 19_670.0).unwrap()
    }

    #[test]
    fn composite_modulus_and_viscosity_match_paper_notes() {
        let s = seal();
        assert!((s.modulus_pa() - 7.38e6).abs() < 0.01e6, "{}", s.modulus_pa());
        assert!(
            (s.viscosity_pa_s() - 0.0790).abs() < 0.0005,
            "{}",
            s.viscosity_pa_s()
        );
    }

    #[test]
    fn normalization_constants_match_the_paper() {
        // Paper Eq. 25 (with μ0 = 71.3e-3): p_c 0.81e7..1.98e7 Pa, |q| 2.29e-8..2.39e-8 m³/s,
        // Q 0.11..1.63 W; paper-notes: 0.809e7..1.981e7, 2.293e-8..2.388e-8, 0.106..1.626.
        let n = seal().normalization().unwrap();
        let close = |a: f64, b: f64, rel: f64| (a - b).abs() <= rel * b.abs();
        assert!(
            close(n.contact_pressure_pa.min, 0.809e7, 2e-3),
            "{:?}",
            n.contact_pressure_pa
        );
        assert!(
            close(n.contact_pressure_pa.max, 1.981e7, 2e-3),
            "{:?}",
            n.contact_pressure_pa
        );
        assert!(
            close(n.pumping_abs_m3_s.min, 2.293e-8, 2e-3),
            "{:?}",
            n.pumping_abs_m3_s
        );
        assert!(
            close(n.pumping_abs_m3_s.max, 2.388e-8, 2e-3),
            "{:?}",
            n.pumping_abs_m3_s
        );
        assert!(close(n.heat_w.min, 0.106, 5e-3), "{:?}", n.heat_w);
        assert!(close(n.heat_w.max, 1.626, 2e-3), "{:?}", n.heat_w);
        // The paper's printed spans: 1.17e7, 0.095e-8, 1.52.
        assert!(close(
            n.contact_pressure_pa.max - n.contact_pressure_pa.min,
            1.17e7,
            1e-2
        ));
        assert!(close(
            n.pumping_abs_m3_s.max - n.pumping_abs_m3_s.min,
            0.095e-8,
            1e-2
        ));
        assert!(close(n.heat_w.max - n.heat_w.min, 1.52, 1e-2));
    }

    #[test]
    fn the_printed_mu0_does_not_reproduce_the_paper() {
        let mut p = SealParams::default();
        p.oil.mu0_pa_s = 71.3e-4;
        let n = Seal::new(p, 19_670.0).unwrap().normalization().unwrap();
        assert!(n.pumping_abs_m3_s.min > 2.0e-7, "{:?}", n.pumping_abs_m3_s);
    }

    #[test]
    fn indicators_have_the_expected_direction() {
        let s = seal();
        let (a, b) = (s.indicators(0.3e-3), s.indicators(1.0e-3));
        assert!(b.contact_pressure_pa > a.contact_pressure_pa);
        assert!(b.heat_w > a.heat_w);
        assert!(b.pumping_m3_s.abs() > a.pumping_m3_s.abs());
        assert!(a.pumping_m3_s < 0.0);
    }

    #[test]
    fn constraints_detect_violations() {
        let s = seal();
        assert!(s.feasible(0.627e-3));
        assert!(!s.feasible(1.3e-3));
        let strict = Seal::new(
            SealParams {
                min_pumping_m3_s: 2.35e-8,
                ..SealParams::default()
            },
            19_670.0,
        )
        .unwrap();
        assert!(!strict.feasible(0.2e-3));
        assert!(strict.feasible(1.2e-3));
        let high = Seal::new(SealParams::default(), 1.5e7).unwrap();
        assert!(!high.feasible(0.3e-3));
        assert!(high.feasible(1.0e-3));
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = SealParams {
            delta_min_m: 1e-3,
            delta_max_m: 1e-3,
            ..SealParams::default()
        };
        assert_eq!(Seal::new(p, 1.0).unwrap_err(), SealError::EmptyRange(1e-3, 1e-3));
        let p = SealParams {
            lip_width_m: -1.0,
            ..SealParams::default()
        };
        assert_eq!(
            Seal::new(p, 1.0).unwrap_err(),
            SealError::NotPositive("lip_width_m", -1.0)
        );
    }
}
