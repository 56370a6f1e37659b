//! The text form of `synthesize`'s report: the design figures, the controller, the snippet, then
//! `analyze`'s report of the controller and of K_r.

use crate::cmd::Report;
use crate::plot::Panel;
use crate::table::{num, render};

use super::SynthesizeReport;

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
        s.push_str(&format!(
            "Generalized plant: w = [r, d], z = [W_e e, W_u u, W_y y], measurement e = r − y (rtd-control hinf::mixsens)\n\
             H∞ γ-iteration: γ = {:.6} (infeasible at {:.6}, {} steps)\n",
            self.gamma, self.gamma_infeasible, self.iterations
        ));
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
