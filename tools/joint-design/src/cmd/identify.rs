//! `joint-design identify RECORDING.mcap`: the joint's model fitted to a recording (see [`crate::identify`]).
//!
//! Parameters (`--params`, or the flags): the joint (name or index), the given `k_t` and `k_b`. Prints the
//! fitted values with their intervals and the `[joint]` snippet; `--snippet FILE` writes the snippet alone,
//! `--plot` draws the fit, its residual and the current loop's fit.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::identify::data::Series as Samples;
use crate::identify::estimate::{Given, Identification, identify};
use crate::identify::snippet::{Estimate, Snippet};
use crate::plot::{Panel, Series};

/// Parameters of `joint-design identify`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdentifyParams {
    /// The joint in the recording: its name or index (default: 0).
    pub joint: String,
    /// `k_t` of the motor, N·m/A (the data cannot separate it from J).
    pub torque_constant_nm_per_a: f64,
    /// `k_b` of the motor, N·m·s/rad (subtracted from the total viscous coefficient to give K_d).
    pub viscous_damping_nms_per_rad: f64,
}

impl Default for IdentifyParams {
    fn default() -> Self {
        let g = Given::default();
        Self {
            joint: "0".into(),
            torque_constant_nm_per_a: g.torque_constant_nm_per_a,
            viscous_damping_nms_per_rad: g.viscous_damping_nms_per_rad,
        }
    }
}

/// The report.
#[derive(Clone, Debug, Serialize)]
pub struct IdentifyReport {
    /// The recording.
    pub recording: String,
    /// The joint's name.
    pub joint: String,
    /// Runs of consecutive enabled cycles.
    pub runs: usize,
    /// The snippet.
    pub snippet: Snippet,
    /// The snippet as TOML.
    pub snippet_toml: String,
    /// RMS of the current loop's prediction error, A, and of the measured current.
    pub current_rms_a: (f64, f64),
    #[serde(skip)]
    id: Identification,
}

/// Runs the identification.
///
/// # Errors
/// The recording cannot be read, or a fit fails.
pub fn run(path: &Path, p: &IdentifyParams) -> anyhow::Result<IdentifyReport> {
    anyhow::ensure!(
        p.torque_constant_nm_per_a.is_finite() && p.torque_constant_nm_per_a > 0.0,
        "torque_constant_nm_per_a = {}: must be > 0 (the motor's datasheet value)",
        p.torque_constant_nm_per_a
    );
    anyhow::ensure!(
        p.viscous_damping_nms_per_rad.is_finite() && p.viscous_damping_nms_per_rad >= 0.0,
        "viscous_damping_nms_per_rad = {}: must be >= 0",
        p.viscous_damping_nms_per_rad
    );
    let samples = Samples::from_recording(path, &p.joint)?;
    let id = identify(
        &samples,
        Given {
            torque_constant_nm_per_a: p.torque_constant_nm_per_a,
            viscous_damping_nms_per_rad: p.viscous_damping_nms_per_rad,
        },
    )?;
    let header = format!(
        "joint-design identify {}: joint {:?}, {} samples fitted in {} run(s); k_t and k_b given",
        path.display(),
        samples.joint,
        id.snippet.identified.samples,
        samples.runs.len()
    );
    Ok(IdentifyReport {
        recording: path.display().to_string(),
        joint: samples.joint.clone(),
        runs: samples.runs.len(),
        snippet_toml: id.snippet.to_toml(&header)?,
        snippet: id.snippet.clone(),
        current_rms_a: (id.current.rms_a, id.current.measured_rms_a),
        id,
    })
}

fn row(out: &mut String, name: &str, unit: &str, e: &Estimate) {
    let _ = writeln!(
        out,
        "{name:<28} {:>12.5e} [{:>12.5e}, {:>12.5e}] {unit}",
        e.value, e.low, e.high
    );
}

impl Report for IdentifyReport {
    fn text(&self) -> String {
        let s = &self.snippet.identified;
        let mut out = format!(
            "{}: joint {:?}, {} samples in {} run(s); 95 % intervals (Newey-West)\n",
            self.recording, self.joint, s.samples, self.runs
        );
        row(&mut out, "J", "kg·m²", &s.inertia_kgm2);
        row(
            &mut out,
            "k_b·I + K_d (viscous total)",
            "N·m·s/rad",
            &s.viscous_total_nms_per_rad,
        );
        row(
            &mut out,
            "K_d (total − given k_b·I)",
            "N·m·s/rad",
            &s.oil_damping_nms_per_rad,
        );
        row(&mut out, "Coulomb friction", "N·m", &s.coulomb_nm);
        row(&mut out, "constant torque", "N·m", &s.offset_nm);
        row(&mut out, "a = (k_b·I + K_d)/(J·I)", "1/s", &s.a_per_s);
        row(&mut out, "b = k_t/(J·I)", "rad/s²/A", &s.b_rad_s2_per_a);
        row(&mut out, "current dead time", "s", &s.current_delay_s);
        row(&mut out, "current lag", "s", &s.current_lag_s);
        let _ = writeln!(
            out,
            "residual {:.4} rad/s² RMS; current loop predicts i_q to {:.2} mA RMS (i_q {:.1} mA RMS)\n",
            s.residual_rms_rad_s2,
            1e3 * self.current_rms_a.0,
            1e3 * self.current_rms_a.1
        );
        out.push_str(&self.snippet_toml);
        out
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        let m = &self.id.mechanics;
        let model: Vec<f64> = m
            .acc
            .iter()
            .zip(m.fit.residual.iter())
            .map(|(y, r)| y - r)
            .collect();
        // At most 20 000 points per line (a plot of a minute at 1 kHz).
        let step = (m.t_s.len() / 20_000).max(1);
        let pts = |v: &[f64]| -> Vec<(f64, f64)> {
            m.t_s.iter().zip(v).step_by(step).map(|(t, y)| (*t, *y)).collect()
        };
        let residual: Vec<f64> = m.fit.residual.iter().copied().collect();
        Some(vec![
            Panel {
                title: "joint acceleration: measured (weighted, smoothed) and the fitted model".into(),
                x_label: "t (s)".into(),
                y_label: "rad/s²".into(),
                series: vec![
                    Series::line("measured", pts(&m.acc)),
                    Series::line("model", pts(&model)),
                ],
            },
            Panel {
                title: "residual".into(),
                x_label: "t (s)".into(),
                y_label: "rad/s²".into(),
                series: vec![Series::line("measured − model", pts(&residual))],
            },
        ])
    }
}
