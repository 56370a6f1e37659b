//! `oil-loss`: K_d (rtd-model, Eq. 39) from the motor and resolver geometry and the viscosity at
//! depth, and what it does to the plant pole −a = −(k_b I + K_d)/(J I).

use rtd_model::oil::{OilLossGeometry, SiliconeOil};
use rtd_model::params::JointParams;
use rtd_model::plant::LinearCoefficients;
use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::plot::{Panel, Series};
use crate::table::{num, render};

/// Parameters of `joint-design oil-loss`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OilLossParams {
    /// Clearance geometry (rtd-model's documented defaults; the paper gives no dimensions).
    pub geometry: OilLossGeometry,
    /// The oil (default: the paper's 50 cSt at 2 °C).
    pub oil: SiliconeOil,
    /// The joint (its `oil_damping_nms_per_rad` is ignored: this command computes it).
    pub joint: JointParams,
    /// Depth (m). Default: 1000.
    pub depth_m: f64,
    /// Deepest depth of the plot/table (m). Default: 1000.
    pub table_max_depth_m: f64,
}

impl Default for OilLossParams {
    fn default() -> Self {
        Self {
            geometry: OilLossGeometry::default(),
            oil: SiliconeOil::paper_50cst_2c(),
            joint: JointParams::paper_nominal(),
            depth_m: 1000.0,
            table_max_depth_m: 1000.0,
        }
    }
}

/// K_d and the plant at one depth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OilLossPoint {
    /// Depth (m).
    pub depth_m: f64,
    /// Viscosity (Pa·s).
    pub viscosity_pa_s: f64,
    /// K_d (N·m·s/rad, motor torque per joint rad/s).
    pub oil_damping_nms_per_rad: f64,
    /// The plant pole magnitude a (1/s).
    pub pole_per_s: f64,
}

/// Result of `joint-design oil-loss`.
#[derive(Debug, Serialize)]
pub struct OilLossReport {
    /// The parameters used.
    pub params: OilLossParams,
    /// The bracket of Eq. 39 (m³).
    pub loss_factor_m3: f64,
    /// k_b I, the motor's own damping in the same units as K_d.
    pub motor_damping_nms_per_rad: f64,
    /// The dry plant's pole magnitude (K_d = 0), 1/s.
    pub dry_pole_per_s: f64,
    /// The plant gain b = k_t/(J I) (rad/s² per A).
    pub gain_rad_s2_per_a: f64,
    /// At `depth_m`.
    pub at_depth: OilLossPoint,
    /// Over depth (every 100 m).
    pub table: Vec<OilLossPoint>,
}

/// Runs the command.
///
/// # Errors
/// Invalid geometry or joint parameters.
pub fn run(params: OilLossParams) -> anyhow::Result<OilLossReport> {
    params.geometry.validate()?;
    params.joint.validate()?;
    let point = |depth_m: f64| {
        let mu = params.oil.viscosity_at_depth_pa_s(depth_m);
        let kd = params.geometry.damping(mu, params.joint.gear_ratio);
        let c = LinearCoefficients::from_params(&params.joint.with_oil_damping(kd));
        OilLossPoint {
            depth_m,
            viscosity_pa_s: mu,
            oil_damping_nms_per_rad: kd,
            pole_per_s: c.a_per_s,
        }
    };
    let dry = LinearCoefficients::from_params(&params.joint.with_oil_damping(0.0));
    let n = (params.table_max_depth_m / 100.0).floor().max(0.0) as usize;
    Ok(OilLossReport {
        loss_factor_m3: params.geometry.loss_factor_m3(),
        motor_damping_nms_per_rad: params.joint.viscous_damping_nms_per_rad * params.joint.gear_ratio,
        dry_pole_per_s: dry.a_per_s,
        gain_rad_s2_per_a: dry.b_rad_s2_per_a,
        at_depth: point(params.depth_m),
        table: (0..=n).map(|i| point(i as f64 * 100.0)).collect(),
        params,
    })
}

impl Report for OilLossReport {
    fn text(&self) -> String {
        let a = &self.at_depth;
        let mut s = format!(
            "Oil-stirring loss (Eq. 39, rtd-model): bracket = {} m³, I = {}\n\
             At {} m: μ = {} Pa·s, K_d = {} N·m·s/rad ({} × k_b I = {})\n\
             Plant G(s) = b/(s(s + a)), b = {} rad/s²/A: a = {} 1/s dry, {} 1/s oil-filled (time constant {} s → {} s)\n\n",
            num(self.loss_factor_m3, 4),
            self.params.joint.gear_ratio,
            a.depth_m,
            num(a.viscosity_pa_s, 4),
            num(a.oil_damping_nms_per_rad, 4),
            num(a.oil_damping_nms_per_rad / self.motor_damping_nms_per_rad, 3),
            num(self.motor_damping_nms_per_rad, 3),
            num(self.gain_rad_s2_per_a, 4),
            num(self.dry_pole_per_s, 4),
            num(a.pole_per_s, 4),
            num(1.0 / self.dry_pole_per_s, 4),
            num(1.0 / a.pole_per_s, 4),
        );
        let rows: Vec<Vec<String>> = self
            .table
            .iter()
            .map(|r| {
                vec![
                    num(r.depth_m, 4),
                    num(r.viscosity_pa_s, 4),
                    num(r.oil_damping_nms_per_rad, 4),
                    num(r.pole_per_s, 4),
                ]
            })
            .collect();
        s.push_str(&render(
            &["depth (m)", "μ (Pa·s)", "K_d (N·m·s/rad)", "a (1/s)"],
            &rows,
        ));
        s.push_str(
            "(geometry defaults are rtd-model's documented assumptions: the paper gives no dimensions)\n",
        );
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        Some(vec![
            Panel {
                title: "Oil-stirring damping K_d vs depth".into(),
                x_label: "depth (m)".into(),
                y_label: "K_d (N·m·s/rad)".into(),
                series: vec![Series::line(
                    "K_d",
                    self.table
                        .iter()
                        .map(|r| (r.depth_m, r.oil_damping_nms_per_rad))
                        .collect(),
                )],
            },
            Panel {
                title: "Plant pole a = (k_b I + K_d)/(J I)".into(),
                x_label: "depth (m)".into(),
                y_label: "a (1/s)".into(),
                series: vec![Series::line(
                    "a",
                    self.table.iter().map(|r| (r.depth_m, r.pole_per_s)).collect(),
                )],
            },
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kd_is_bracket_times_ratio_times_viscosity_and_moves_the_pole() {
        let r = run(OilLossParams::default()).unwrap();
        let mu = 71.3e-3 * (1e7_f64 / (9.43e7 + 0.28 * 1e7)).exp();
        let kd = r.loss_factor_m3 * 80.0 * mu;
        assert!((r.at_depth.oil_damping_nms_per_rad - kd).abs() < 1e-12 * kd.max(1.0));
        // a = (k_b I + K_d)/(J I): dry 2e-5·80/(9.6e-6·80) = 2.083 1/s.
        assert!((r.dry_pole_per_s - 2e-5 / 9.6e-6).abs() < 1e-9);
        let a = (2e-5 * 80.0 + kd) / (9.6e-6 * 80.0);
        assert!((r.at_depth.pole_per_s - a).abs() < 1e-9 * a);
        assert!(r.at_depth.pole_per_s > r.dry_pole_per_s);
        assert!(
            r.table
                .windows(2)
                .all(|w| w[1].oil_damping_nms_per_rad > w[0].oil_damping_nms_per_rad)
        );
    }
}
