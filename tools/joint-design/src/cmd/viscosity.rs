//! `viscosity`: the Barus law of rtd-model at a depth, and a table over depth.
//!
//! A(T), B(T) are known only at the temperatures for which the parameter file lists an oil (the
//! paper gives 2 °C); this command selects one of them and never extrapolates in temperature.

use rtd_model::oil::{SiliconeOil, pressure_at_depth};
use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::plot::{Panel, Series};
use crate::table::{num, render};

/// Parameters of `joint-design viscosity`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViscosityParams {
    /// The oil at each temperature with known Barus coefficients (default: the paper's 50 cSt at 2 °C).
    pub oils: Vec<SiliconeOil>,
    /// Oil temperature (°C): selects the entry of `oils` at this temperature. Default: 2.
    pub temperature_c: f64,
    /// Depth of the single evaluation (m). Default: 1000.
    pub depth_m: f64,
    /// Table: deepest depth (m). Default: 1000.
    pub table_max_depth_m: f64,
    /// Table: depth step (m). Default: 100.
    pub table_step_m: f64,
}

impl Default for ViscosityParams {
    fn default() -> Self {
        Self {
            oils: vec![SiliconeOil::paper_50cst_2c()],
            temperature_c: 2.0,
            depth_m: 1000.0,
            table_max_depth_m: 1000.0,
            table_step_m: 100.0,
        }
    }
}

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ViscosityRow {
    /// Depth (m).
    pub depth_m: f64,
    /// Gauge pressure (Pa).
    pub pressure_pa: f64,
    /// Dynamic viscosity (Pa·s).
    pub viscosity_pa_s: f64,
    /// μ/μ₀.
    pub ratio: f64,
}

/// Result of `joint-design viscosity`.
#[derive(Debug, Serialize)]
pub struct ViscosityReport {
    /// The oil used.
    pub oil: SiliconeOil,
    /// The evaluation at `depth_m`.
    pub at_depth: ViscosityRow,
    /// The table over depth.
    pub table: Vec<ViscosityRow>,
}

/// Runs the command.
///
/// # Errors
/// No oil at the requested temperature, or a non-positive table step.
pub fn run(p: &ViscosityParams) -> anyhow::Result<ViscosityReport> {
    let oil = *p
        .oils
        .iter()
        .find(|o| (o.temperature_c - p.temperature_c).abs() < 1e-9)
        .ok_or_else(|| {
            let have: Vec<f64> = p.oils.iter().map(|o| o.temperature_c).collect();
            anyhow::anyhow!(
                "no Barus coefficients for {} °C (the parameter file has {:?} °C; add an [[oils]] entry)",
                p.temperature_c,
                have
            )
        })?;
    if !(p.table_step_m.is_finite() && p.table_step_m > 0.0 && p.table_max_depth_m.is_finite()) {
        anyhow::bail!("table_step_m must be > 0 and table_max_depth_m finite");
    }
    let row = |depth_m: f64| {
        let v = oil.viscosity_at_depth_pa_s(depth_m);
        ViscosityRow {
            depth_m,
            pressure_pa: pressure_at_depth(depth_m),
            viscosity_pa_s: v,
            ratio: v / oil.mu0_pa_s,
        }
    };
    let n = (p.table_max_depth_m / p.table_step_m).floor().max(0.0) as usize;
    let table = (0..=n).map(|i| row(i as f64 * p.table_step_m)).collect();
    Ok(ViscosityReport {
        oil,
        at_depth: row(p.depth_m),
        table,
    })
}

impl Report for ViscosityReport {
    fn text(&self) -> String {
        let o = &self.oil;
        let a = &self.at_depth;
        let mut s = format!(
            "Silicone oil {} cSt at {} °C: μ0 = {} Pa·s, A = {} Pa, B = {} (Barus, rtd-model)\n\
             At {} m ({} MPa): μ = {} Pa·s = {} × μ0\n\n",
            o.kinematic_viscosity_cst,
            o.temperature_c,
            num(o.mu0_pa_s, 4),
            num(o.barus_a_pa, 4),
            o.barus_b,
            a.depth_m,
            num(a.pressure_pa * 1e-6, 4),
            num(a.viscosity_pa_s, 4),
            num(a.ratio, 4)
        );
        let rows: Vec<Vec<String>> = self
            .table
            .iter()
            .map(|r| {
                vec![
                    num(r.depth_m, 4),
                    num(r.pressure_pa * 1e-6, 4),
                    num(r.viscosity_pa_s, 4),
                    num(r.ratio, 4),
                ]
            })
            .collect();
        s.push_str(&render(&["depth (m)", "p (MPa)", "μ (Pa·s)", "μ/μ0"], &rows));
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        Some(vec![Panel {
            title: format!(
                "Viscosity vs depth ({} cSt, {} °C)",
                self.oil.kinematic_viscosity_cst, self.oil.temperature_c
            ),
            x_label: "depth (m)".into(),
            y_label: "μ (Pa·s)".into(),
            series: vec![Series::line(
                "Barus",
                self.table.iter().map(|r| (r.depth_m, r.viscosity_pa_s)).collect(),
            )],
        }])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barus_at_10_mpa_is_the_paper_notes_value() {
        let r = run(&ViscosityParams::default()).unwrap();
        // μ = 71.3e-3 · exp(1e7 / (9.43e7 + 0.28e7)) = 0.0790 Pa·s.
        let closed = 71.3e-3 * (1e7_f64 / (9.43e7 + 0.28 * 1e7)).exp();
        assert!((r.at_depth.viscosity_pa_s - closed).abs() < 1e-12);
        assert!((r.at_depth.viscosity_pa_s - 0.0790).abs() < 5e-4);
        assert_eq!(r.table.len(), 11);
        assert_eq!(r.table[0].ratio, 1.0);
    }

    #[test]
    fn unknown_temperature_is_an_error_not_an_extrapolation() {
        let p = ViscosityParams {
            temperature_c: 25.0,
            ..ViscosityParams::default()
        };
        assert!(run(&p).is_err());
    }
}
