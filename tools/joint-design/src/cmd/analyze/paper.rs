//! The paper's words about the closed loop (Sections 4.3 and 5), each next to what the model gives.
//!
//! One reason to change: the list of statements compared. The figures come from the parent module.

use super::{Comparison, PlantResult};
use crate::table::num;

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "not reached".to_string(), |x| format!("{} {unit}", num(x, 3)))
}

fn range(rs: &[PlantResult], f: &dyn Fn(&PlantResult) -> Option<f64>, unit: &str) -> String {
    let v: Vec<f64> = rs.iter().filter(|r| r.index.is_some()).filter_map(f).collect();
    let missing = rs.iter().filter(|r| r.index.is_some()).count() - v.len();
    if v.is_empty() {
        return if missing > 0 {
            "none reached".into()
        } else {
            String::new()
        };
    }
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let extra = if missing > 0 {
        format!(", {missing} not reached")
    } else {
        String::new()
    };
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    format!("[{} … {}{unit}{extra}]", num(lo, 3), num(hi, 3))
}

/// The paper's statements (Sections 4.3 and 5) next to the nominal plant's figures and the range over the
/// random plants.
pub(super) fn compare(rs: &[PlantResult]) -> Vec<Comparison> {
    let Some(n) = rs.iter().find(|r| r.index.is_none()) else {
        return Vec::new();
    };
    let err_at = |r: &PlantResult, t: f64| {
        r.tracking_error
            .iter()
            .find(|(tt, _)| (*tt - t).abs() < 1e-12)
            .map(|x| x.1)
    };
    let mut out = vec![
        Comparison {
            quantity: "T_yr rise time (10–90 %)".into(),
            paper: "\"around 0.5 s\" (Sec. 4.3)".into(),
            model: format!(
                "{} {}",
                opt(n.t_yr.rise_time_s, "s"),
                range(rs, &|r| r.t_yr.rise_time_s, "s")
            ),
        },
        Comparison {
            quantity: "T_yr overshoot".into(),
            paper: "\"without overshooting\" (Sec. 4.3)".into(),
            model: format!(
                "{} % {}",
                num(n.t_yr.overshoot_pct, 3),
                range(rs, &|r| Some(r.t_yr.overshoot_pct), "%")
            ),
        },
        Comparison {
            quantity: "T_yr 2 % settling time".into(),
            paper: "experiment: \"settling time of 0.76 s without overshooting\" (Sec. 5, 3π/2 step)".into(),
            model: format!(
                "{} {}",
                opt(n.t_yr.settling_time_s, "s"),
                range(rs, &|r| r.t_yr.settling_time_s, "s")
            ),
        },
    ];
    for t in [1.0, 2.0, 5.0] {
        if let Some(e) = err_at(n, t) {
            out.push(Comparison {
                quantity: format!("tracking error 1 − y at {t} s"),
                paper: "\"around 0.03\" in the steady state (Sec. 4.3)".into(),
                model: format!("{} {}", num(e, 3), range(rs, &|r| err_at(r, t), "")),
            });
        }
    }
    out.push(Comparison {
        quantity: "steady-state error (t → ∞)".into(),
        paper: "\"around 0.03\"".into(),
        model: format!(
            "{} (plant integrator: T_yr(0) = {})",
            num(1.0 - n.t_yr.final_value, 3),
            num(n.t_yr.final_value, 6)
        ),
    });
    out.push(Comparison {
        quantity: "T_ur peak (A per rad)".into(),
        paper: "\"peaks at 1.75\" (Sec. 4.3)".into(),
        model: format!(
            "{} at {} s {}",
            num(n.t_ur.peak_abs, 3),
            num(n.t_ur.peak_time_s, 3),
            range(rs, &|r| Some(r.t_ur.peak_abs), "")
        ),
    });
    out.push(Comparison {
        quantity: "i_q peak for the 3π/2 rad experiment".into(),
        paper: "\"within the acceptable range\" (Sec. 5)".into(),
        model: format!(
            "{} A (linear, no saturation)",
            num(n.t_ur.peak_abs * 1.5 * std::f64::consts::PI, 3)
        ),
    });
    out.push(Comparison {
        quantity: "T_ed (disturbance → error)".into(),
        paper: "\"attenuate the disturbance input within a reasonable time\"".into(),
        model: format!(
            "peak {} rad/A at {} s, final {}",
            num(n.t_ed.peak_abs, 3),
            num(n.t_ed.peak_time_s, 3),
            num(n.t_ed.final_value, 3)
        ),
    });
    out
}
