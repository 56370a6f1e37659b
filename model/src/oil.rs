//! Silicone-oil viscosity at depth (Barus, paper Eq. 4 / Table 1) and the oil-stirring loss
//! coefficient `K_d` (paper Eqs. 30–39).
//!
//! The paper gives no dimensions for the motor and resolver clearances, so [`OilLossGeometry`] is
//! configuration; its [`Default`] is a documented, plausible set for the paper's ~57 mm frameless motor
//! (FMC05707) and its size-21 class resolver, not a measurement. Pressures are gauge pressures (above
//! the atmospheric pressure at which `μ₀` is rated). This module does not model the compensator or the
//! seal (Section 3); those belong to the design tool.

use core::f64::consts::PI;
use serde::{Deserialize, Serialize};

/// `ρ g` of sea water used to turn depth into ambient pressure, Pa/m.
///
/// The paper's compensator drive `p_w(t) = 1e4 · v · t` (Section 3) uses 1e4 Pa/m, i.e. 10 MPa at its
/// 1000 m rated depth; we keep the paper's value. (1025 kg/m³ · 9.80665 m/s² = 10 052 Pa/m would give
/// 0.5 % more pressure and about 0.05 % more viscosity at 1000 m.)
pub const SEAWATER_RHO_G_PA_PER_M: f64 = 1.0e4;

/// The paper's rated depth, m.
pub const RATED_DEPTH_M: f64 = 1000.0;

/// The ambient temperature at the rated depth, °C (paper Section 3).
pub const RATED_TEMPERATURE_C: f64 = 2.0;

/// Gauge pressure at `depth_m` metres of sea water, Pa (`SEAWATER_RHO_G_PA_PER_M · depth`).
#[must_use]
pub fn pressure_at_depth(depth_m: f64) -> f64 {
    SEAWATER_RHO_G_PA_PER_M * depth_m
}

/// The Barus-type law of the paper: `μ = μ₀ · exp(p / (A + B p))`.
///
/// `mu0_pa_s` in Pa·s, `pressure_pa` gauge in Pa, `a_pa` in Pa, `b` dimensionless. Returns Pa·s.
#[must_use]
pub fn barus_viscosity(mu0_pa_s: f64, a_pa: f64, b: f64, pressure_pa: f64) -> f64 {
    mu0_pa_s * (pressure_pa / (a_pa + b * pressure_pa)).exp()
}

/// One grade of silicone oil at one temperature: rated viscosity and its Barus coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiliconeOil {
    /// Rated kinematic viscosity (grade), cSt (mm²/s), for reference only.
    pub kinematic_viscosity_cst: f64,
    /// `μ₀`: dynamic viscosity at atmospheric pressure and [`Self::temperature_c`], Pa·s (> 0).
    pub mu0_pa_s: f64,
    /// `A(T)`: Barus coefficient, Pa (> 0).
    pub barus_a_pa: f64,
    /// `B(T)`: Barus coefficient, dimensionless (≥ 0).
    pub barus_b: f64,
    /// The temperature the coefficients hold at, °C.
    pub temperature_c: f64,
}

impl SiliconeOil {
    /// The paper's oil (Table 1, after Cai 2016): 50 cSt grade at 2 °C, A = 9.43e7, B = 0.28, and
    /// **μ₀ = 71.3e-3 Pa·s**: Table 1 prints 71.3e-4, which is an erratum (only 71.3e-3 reproduces the
    /// paper's own seal figures, see `shared/notes/paper-notes.md`; 50 cSt silicone oil is ≈ 48 mPa·s at
    /// 25 °C and thickens to ≈ 70 mPa·s near 2 °C).
    #[must_use]
    pub const fn paper_50cst_2c() -> Self {
        Self {
            kinematic_viscosity_cst: 50.0,
            mu0_pa_s: 71.3e-3,
            barus_a_pa: 9.43e7,
            barus_b: 0.28,
            temperature_c: RATED_TEMPERATURE_C,
        }
    }

    /// Dynamic viscosity at gauge pressure `pressure_pa`, Pa·s.
    #[must_use]
    pub fn viscosity_pa_s(&self, pressure_pa: f64) -> f64 {
        barus_viscosity(self.mu0_pa_s, self.barus_a_pa, self.barus_b, pressure_pa)
    }

    /// Dynamic viscosity at `depth_m` metres of sea water, Pa·s.
    #[must_use]
    pub fn viscosity_at_depth_pa_s(&self, depth_m: f64) -> f64 {
        self.viscosity_pa_s(pressure_at_depth(depth_m))
    }
}

impl Default for SiliconeOil {
    fn default() -> Self {
        Self::paper_50cst_2c()
    }
}

/// Clearance geometry of the motor (index 1) and the resolver (index 2), symbols as in paper Eq. 37.
/// All lengths in metres and > 0; every `d_b` < its `d_r`.
///
/// Defaults (the paper gives no numbers; chosen for a 57 mm-OD frameless torque motor of the FMC05707
/// class and a size-21 class brushless resolver such as the TS2640N321E64, both inner-rotor, hollow
/// shaft): motor rotor Ø32 mm × 20 mm with a 0.4 mm air gap, on a Ø20 mm hollow shaft, 2 mm from the
/// bearings at both ends; resolver rotor Ø26 mm × 8 mm with a 0.3 mm gap on the same shaft, 2 mm from
/// its bearing. Frameless motors of this size have 0.3–0.5 mm radial gaps and rotors about half the
/// stator OD; the 2 mm axial gaps are typical shims/spacers. With the paper's oil at 1000 m these give
/// K_d ≈ 0.011 N·m·s/rad, about 7× the motor's own `k_b I`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OilLossGeometry {
    /// `l_r1`: motor rotor axial length, m.
    pub motor_rotor_length_m: f64,
    /// `d_r1`: motor rotor outer diameter, m.
    pub motor_rotor_diameter_m: f64,
    /// `l_rs1`: radial clearance motor rotor–stator, m.
    pub motor_radial_gap_m: f64,
    /// `d_b1`: shaft diameter between motor rotor and the first bearing, m.
    pub motor_shaft_diameter_m: f64,
    /// `l_rh1`: axial distance motor rotor–first bearing, m.
    pub motor_axial_gap_m: f64,
    /// `d'_b1`: shaft diameter between motor rotor and the second bearing, m.
    pub motor_shaft_diameter_2_m: f64,
    /// `l'_rh1`: axial distance motor rotor–second bearing, m.
    pub motor_axial_gap_2_m: f64,
    /// `l_r2`: resolver rotor axial length, m.
    pub resolver_rotor_length_m: f64,
    /// `d_r2`: resolver rotor outer diameter, m.
    pub resolver_rotor_diameter_m: f64,
    /// `l_rs2`: radial clearance resolver rotor–stator, m.
    pub resolver_radial_gap_m: f64,
    /// `d_b2`: shaft diameter between resolver rotor and its bearing, m.
    pub resolver_shaft_diameter_m: f64,
    /// `l_rh2`: axial distance resolver rotor–bearing, m (the end-cap side is neglected, as in the paper).
    pub resolver_axial_gap_m: f64,
}

impl Default for OilLossGeometry {
    fn default() -> Self {
        Self {
            motor_rotor_length_m: 20e-3,
            motor_rotor_diameter_m: 32e-3,
            motor_radial_gap_m: 0.4e-3,
            motor_shaft_diameter_m: 20e-3,
            motor_axial_gap_m: 2e-3,
            motor_shaft_diameter_2_m: 20e-3,
            motor_axial_gap_2_m: 2e-3,
            resolver_rotor_length_m: 8e-3,
            resolver_rotor_diameter_m: 26e-3,
            resolver_radial_gap_m: 0.3e-3,
            resolver_shaft_diameter_m: 20e-3,
            resolver_axial_gap_m: 2e-3,
        }
    }
}

/// A geometry that cannot be evaluated.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// A length is not a finite number > 0.
    #[error("{name} must be finite and > 0 m, got {value}")]
    NotPositive {
        /// Field name in [`OilLossGeometry`].
        name: &'static str,
        /// The offending value, m.
        value: f64,
    },
    /// A shaft is not thinner than the rotor it carries.
    #[error("{shaft} ({shaft_m} m) must be smaller than the rotor diameter ({rotor_m} m)")]
    ShaftNotInsideRotor {
        /// Field name of the shaft diameter.
        shaft: &'static str,
        /// The shaft diameter, m.
        shaft_m: f64,
        /// The rotor diameter, m.
        rotor_m: f64,
    },
}

impl OilLossGeometry {
    /// Checks ranges: every length finite and > 0, every shaft thinner than its rotor.
    ///
    /// # Errors
    /// The first violation found.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let lengths = [
            ("motor_rotor_length_m", self.motor_rotor_length_m),
            ("motor_rotor_diameter_m", self.motor_rotor_diameter_m),
            ("motor_radial_gap_m", self.motor_radial_gap_m),
            ("motor_shaft_diameter_m", self.motor_shaft_diameter_m),
            ("motor_axial_gap_m", self.motor_axial_gap_m),
            ("motor_shaft_diameter_2_m", self.motor_shaft_diameter_2_m),
            ("motor_axial_gap_2_m", self.motor_axial_gap_2_m),
            ("resolver_rotor_length_m", self.resolver_rotor_length_m),
            ("resolver_rotor_diameter_m", self.resolver_rotor_diameter_m),
            ("resolver_radial_gap_m", self.resolver_radial_gap_m),
            ("resolver_shaft_diameter_m", self.resolver_shaft_diameter_m),
            ("resolver_axial_gap_m", self.resolver_axial_gap_m),
        ];
        for (name, value) in lengths {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeometryError::NotPositive { name, value });
            }
        }
        let shafts = [
            (
                "motor_shaft_diameter_m",
                self.motor_shaft_diameter_m,
                self.motor_rotor_diameter_m,
            ),
            (
                "motor_shaft_diameter_2_m",
                self.motor_shaft_diameter_2_m,
                self.motor_rotor_diameter_m,
            ),
            (
                "resolver_shaft_diameter_m",
                self.resolver_shaft_diameter_m,
                self.resolver_rotor_diameter_m,
            ),
        ];
        for (shaft, shaft_m, rotor_m) in shafts {
            if shaft_m >= rotor_m {
                return Err(GeometryError::ShaftNotInsideRotor {
                    shaft,
                    shaft_m,
                    rotor_m,
                });
            }
        }
        Ok(())
    }

    /// The bracket of Eq. 39, m³: motor-shaft loss torque per unit viscosity per motor rad/s.
    ///
    /// Sum of the disk (gap) torques `π l_r d_r³ / (4 l_rs)` of motor and resolver (Eq. 33) and the flank
    /// torques `π (d_r⁴ − d_b⁴) / (32 l_rh)` of both motor end faces and the resolver's bearing side
    /// (Eq. 36).
    #[must_use]
    pub fn loss_factor_m3(&self) -> f64 {
        let disk = |l: f64, d: f64, gap: f64| PI * l * d.powi(3) / (4.0 * gap);
        let flank = |d_r: f64, d_b: f64, gap: f64| PI * (d_r.powi(4) - d_b.powi(4)) / (32.0 * gap);
        disk(
            self.motor_rotor_length_m,
            self.motor_rotor_diameter_m,
            self.motor_radial_gap_m,
        ) + disk(
            self.resolver_rotor_length_m,
            self.resolver_rotor_diameter_m,
            self.resolver_radial_gap_m,
        ) + flank(
            self.motor_rotor_diameter_m,
            self.motor_shaft_diameter_m,
            self.motor_axial_gap_m,
        ) + flank(
            self.motor_rotor_diameter_m,
            self.motor_shaft_diameter_2_m,
            self.motor_axial_gap_2_m,
        ) + flank(
            self.resolver_rotor_diameter_m,
            self.resolver_shaft_diameter_m,
            self.resolver_axial_gap_m,
        )
    }

    /// `K_d` of Eq. 39 = bracket · I · μ, N·m·s/rad: the oil-stirring torque on the motor shaft per
    /// joint-side rad/s (`T_o = K_d θ̇_j`). `viscosity_pa_s` in Pa·s, `gear_ratio` = `I`.
    #[must_use]
    pub fn damping(&self, viscosity_pa_s: f64, gear_ratio: f64) -> f64 {
        self.loss_factor_m3() * gear_ratio * viscosity_pa_s
    }
}

/// The operating point of an oil-filled joint: oil, depth and clearances, from which `K_d` follows.
///
/// Temperature enters through the oil's coefficients (`μ₀`, `A(T)`, `B(T)` hold at
/// [`SiliconeOil::temperature_c`]); the paper tabulates them only at 2 °C.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OilCondition {
    /// Depth of sea water, m (≥ 0; default [`RATED_DEPTH_M`]).
    pub depth_m: f64,
    /// The oil (default [`SiliconeOil::paper_50cst_2c`]).
    pub oil: SiliconeOil,
    /// The clearances (default [`OilLossGeometry::default`]).
    pub geometry: OilLossGeometry,
}

impl Default for OilCondition {
    fn default() -> Self {
        Self {
            depth_m: RATED_DEPTH_M,
            oil: SiliconeOil::paper_50cst_2c(),
            geometry: OilLossGeometry::default(),
        }
    }
}

impl OilCondition {
    /// Dynamic viscosity at this depth, Pa·s.
    #[must_use]
    pub fn viscosity_pa_s(&self) -> f64 {
        self.oil.viscosity_at_depth_pa_s(self.depth_m)
    }

    /// `K_d` (Eq. 39) at this condition for reduction `gear_ratio`, N·m·s/rad.
    #[must_use]
    pub fn damping(&self, gear_ratio: f64) -> f64 {
        self.geometry.damping(self.viscosity_pa_s(), gear_ratio)
    }
}

/// `K_d` for the paper's "oil-loss" case: default geometry, the paper's oil ([`SiliconeOil::paper_50cst_2c`])
/// at the rated 1000 m / 2 °C, and the given gear ratio. N·m·s/rad.
#[must_use]
pub fn rated_depth_oil_damping(gear_ratio: f64) -> f64 {
    OilCondition::default().damping(gear_ratio)
}

/// The two oil cases of the paper's experiment and of a simulated joint (`[joint.sim] oil_loss`): the one
/// definition the daemon's configuration, the experiment rig and the tools share.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OilCase {
    /// K_d = 0 (the paper's nominal model).
    Dry,
    /// K_d at the rated depth ([`rated_depth_oil_damping`]: 50 cSt silicone oil at 1000 m, 2 °C).
    RatedDepth,
}

impl OilCase {
    /// K_d of this case for gear ratio `gear_ratio`, N·m·s/rad.
    #[must_use]
    pub fn oil_damping(self, gear_ratio: f64) -> f64 {
        match self {
            Self::Dry => 0.0,
            Self::RatedDepth => rated_depth_oil_damping(gear_ratio),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barus_reproduces_the_paper_value_at_10_mpa() {
        let oil = SiliconeOil::paper_50cst_2c();
        let mu = oil.viscosity_pa_s(10e6);
        assert!((mu - 0.0790).abs() < 0.5e-4, "mu = {mu}");
        assert_eq!(oil.viscosity_at_depth_pa_s(RATED_DEPTH_M), mu);
        assert_eq!(oil.viscosity_pa_s(0.0), 71.3e-3);
    }

    #[test]
    fn viscosity_rises_with_pressure() {
        let oil = SiliconeOil::default();
        let mut last = 0.0;
        for depth in [0.0, 100.0, 500.0, 1000.0, 3000.0, 7000.0] {
            let mu = oil.viscosity_at_depth_pa_s(depth);
            assert!(mu > last);
            last = mu;
        }
    }

    #[test]
    fn loss_factor_matches_a_hand_evaluation_of_eq_39() {
        // Default geometry, each term evaluated by hand (mm -> m):
        // motor disk π·0.02·0.032³/(4·0.0004) = 1.28680e-3; resolver disk π·0.008·0.026³/(4·0.0003)
        // = 3.68111e-4; motor flanks 2·π(0.032⁴−0.02⁴)/(32·0.002) = 8.72357e-5; resolver flank
        // π(0.026⁴−0.02⁴)/(32·0.002) = 1.45778e-5.
        let expected = 1.286_796e-3 + 3.681_109e-4 + 8.723_574e-5 + 1.457_778e-5;
        let got = OilLossGeometry::default().loss_factor_m3();
        assert!((got / expected - 1.0).abs() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn damping_is_linear_in_viscosity_and_gear_ratio() {
        let g = OilLossGeometry::default();
        let k = g.damping(0.079, 80.0);
        assert!((g.damping(2.0 * 0.079, 80.0) / k - 2.0).abs() < 1e-12);
        assert!((g.damping(0.079, 40.0) / k - 0.5).abs() < 1e-12);
        let rated = rated_depth_oil_damping(80.0);
        assert!((0.010..0.012).contains(&rated), "rated K_d = {rated}");
    }

    #[test]
    fn shallower_water_means_less_damping() {
        let rated = OilCondition::default();
        let surface = OilCondition {
            depth_m: 0.0,
            ..rated
        };
        assert!(surface.damping(80.0) < rated.damping(80.0));
        assert_eq!(surface.viscosity_pa_s(), 71.3e-3);
        // Barus: 1000 m raises the viscosity by e^{1e7/(9.43e7 + 0.28e7)} ≈ 10.8 %.
        assert!((rated.damping(80.0) / surface.damping(80.0) - 1.1085).abs() < 1e-3);
    }

    #[test]
    fn validate_catches_bad_geometry() {
        assert!(OilLossGeometry::default().validate().is_ok());
        let g = OilLossGeometry {
            motor_radial_gap_m: 0.0,
            ..OilLossGeometry::default()
        };
        assert!(matches!(
            g.validate(),
            Err(GeometryError::NotPositive {
                name: "motor_radial_gap_m",
                ..
            })
        ));
        let g = OilLossGeometry {
            resolver_shaft_diameter_m: 0.03,
            ..OilLossGeometry::default()
        };
        assert!(matches!(
            g.validate(),
            Err(GeometryError::ShaftNotInsideRotor { .. })
        ));
    }
}
