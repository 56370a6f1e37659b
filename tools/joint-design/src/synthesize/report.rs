//! The text form of `synthesize`'s report: the design figures, the controller, the snippet, then
//! `analyze`'s report of the controller and of K_r.

use crate::cmd::Report;
use crate::plot::Panel;
use crate::table::{num, render};

use super::{DkReport, LoopMu, SynthesizeReport};

impl Report for SynthesizeReport {
    fn text(&self) -> String {
        let p = &self.params;
        let j = &p.joint;
        let mut s = format!(
            "Joint: J = {:e} kg·m², k_t = {} N·m/A, k_b = {:e} N·m·s/rad, I = {}, K_d = {:e} N·m·s/rad → G(s) = {}/(s(s + {}))\n",
            j.inertia_kgm2,
            j.torque_constant_nm_per_a,
            j.viscous_damping_nms_per_rad,
            j.gear_ratio,
            j.oil_damping_nms_per_rad,
            num(self.plant_a_b.1, 5),
            num(self.plant_a_b.0, 5)
        );
        if !self.ignored_joint_keys.is_empty() {
            s.push_str(&format!(
                "Ignored in --joint's file: {}\n",
                self.ignored_joint_keys.join(", ")
            ));
        }
        let w = &p.weights;
        s.push_str(&format!(
            "Weights: W_e = {:?}/{:?}, W_u = {:?}/{:?}, W_y = {}\n",
            w.w_e.numerator,
            w.w_e.denominator,
            w.w_u.numerator,
            w.w_u.denominator,
            w.w_y.as_ref().map_or("none".to_string(), |t| format!(
                "{:?}/{:?}",
                t.numerator, t.denominator
            ))
        ));
        s.push_str(
            "Generalized plant: w = [r, d], z = [W_e e, W_u u, W_y y], measurement e = r − y (rtd-control hinf::mixsens)\n",
        );
        match (&self.dk, self.gamma_infeasible, self.iterations) {
            (Some(dk), _, _) => s.push_str(&dk_text(dk)),
            (None, Some(lo), Some(n)) => s.push_str(&format!(
                "H∞ γ-iteration: γ = {:.6} (infeasible at {lo:.6}, {n} steps)\n",
                self.gamma
            )),
            _ => {}
        }
        let hsv: Vec<String> = self.hankel_singular_values.iter().map(|v| num(*v, 4)).collect();
        s.push_str(&format!(
            "Balanced truncation to order {}: Hankel singular values {}; bound 2Σ discarded = {}; ‖K − K_red‖∞ = {}\n\n",
            self.controller.denominator.len().saturating_sub(1),
            hsv.join(", "),
            num(self.reduction_bound, 4),
            self.reduction_error.map_or("– (K unstable)".to_string(), |v| num(v, 4))
        ));
        let rows: Vec<Vec<String>> = self
            .norms
            .iter()
            .map(|n| {
                vec![
                    n.controller.clone(),
                    n.order.to_string(),
                    n.closed_loop_norm.map_or("unstable".to_string(), |v| num(v, 6)),
                    n.peak_rad_s.map_or("–".to_string(), |v| num(v, 4)),
                ]
            })
            .collect();
        s.push_str("Closed loop on the generalized plant (H∞ norm, recomputed from the loop):\n");
        s.push_str(&render(
            &["controller", "order", "‖F_l(P,K)‖∞", "peak rad/s"],
            &rows,
        ));
        s.push_str(&format!(
            "\nμ against ±{} % on J, k_t, k_b (real, bounded as complex) and the weights, {} frequencies {}–{} rad/s:\n",
            p.uncertainty_rel * 100.0,
            p.mu.points,
            num(p.mu.band_rad_s.0, 3),
            num(p.mu.band_rad_s.1, 3)
        ));
        s.push_str(&mu_table(&self.mu));
        s.push_str(&format!(
            "\nController (continuous, e in rad → i_q in A): K(s) = {:?} / {:?}\n\n",
            self.controller.numerator, self.controller.denominator
        ));
        s.push_str(&self.discretize.text());
        s.push_str("\n== analyze: the synthesized controller ==\n");
        s.push_str(&self.analyze.text());
        s.push_str("\n== analyze: K_r (paper) on the same joint ==\n");
        s.push_str(&self.analyze_kr.text());
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        self.analyze.panels()
    }
}

fn dk_text(dk: &DkReport) -> String {
    let rows: Vec<Vec<String>> = dk
        .steps
        .iter()
        .map(|st| {
            vec![
                if st.iteration == 0 {
                    "0 (plain H∞)".to_string()
                } else {
                    st.iteration.to_string()
                },
                num(st.gamma, 6),
                st.order.to_string(),
                format!("{} at {}", num(st.rs.0, 4), num(st.rs.1, 3)),
                format!("{} at {}", num(st.rp.0, 5), num(st.rp.1, 3)),
                num(st.rp_lower, 5),
                if st.iteration == 0 {
                    "–".to_string()
                } else {
                    format!("{} -> {}", num(st.scaled_peak.0, 4), num(st.scaled_peak.1, 5))
                },
            ]
        })
        .collect();
    let mut s = String::from("D-K iteration (rtd-control mu::dk; μ upper bounds on the grid):\n");
    s.push_str(&render(
        &[
            "iteration",
            "γ",
            "order",
            "RS μ (at rad/s)",
            "RP μ (at rad/s)",
            "RP lower",
            "D step: scaled peak, log fit -> refined",
        ],
        &rows,
    ));
    s.push_str(&format!(
        "stopped: {}; the controller of iteration {} is used\n",
        dk.stop, dk.best
    ));
    s
}

fn mu_table(mu: &[LoopMu]) -> String {
    let cell = |v: Option<(f64, f64)>| {
        v.map_or("unstable".to_string(), |(m, w)| {
            format!("{} at {}", num(m, 5), num(w, 3))
        })
    };
    let rows: Vec<Vec<String>> = mu
        .iter()
        .map(|m| {
            vec![
                m.controller.clone(),
                m.order.to_string(),
                cell(m.rs),
                cell(m.rp),
                m.rp_lower.map_or("–".to_string(), |v| num(v, 5)),
            ]
        })
        .collect();
    render(
        &[
            "controller",
            "order",
            "RS μ (at rad/s)",
            "RP μ (at rad/s)",
            "RP lower",
        ],
        &rows,
    )
}
