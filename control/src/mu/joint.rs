//! The joint's structured uncertainty as an LFT, and the generalized plant of robust performance.
//!
//! The paper (Eq. 41) writes J, k_t and k_b as `x̄ (1 + r δ)` with `r = 0.2` and real `δ ∈ [−1, 1]`; K_d
//! (the oil loss) and I are known. The plant `J I θ̈ = k_t u − (k_b I + K_d) θ̇` (Eq. 38, `u` the plant's
//! i_q, `θ` joint side) is pulled apart into [`UncertainJoint::lft`]: a state-space model `G_Δ` from
//! `[w_J, w_kt, w_kb, u]` to `[z_J, z_kt, z_kb, θ]`, closed by `w = diag(δ_J, δ_kt, δ_kb) z`:
//!
//! - `θ̈ = v`, `v = τ/(J̄ I) − r_J w_J`, `z_J = v`: `1/(1 + r_J δ_J)` as a feedback, so J enters once;
//! - `τ = k̄_t (u + r_kt w_kt) − k̄_b I (θ̇ + r_kb w_kb) − K_d θ̇`, `z_kt = u`, `z_kb = θ̇`.
//!
//! At `Δ = 0` it is the nominal plant. The paper's Fig. 7 pulls δ_J out twice (J divides the damping and
//! the torque term separately, `Δ = diag(δ_J, δ_J, δ_kt, δ_kb)`); dividing the summed torque once gives the
//! same set of plants with one channel less, and a repeated scalar would only need a full 2×2 D-scaling
//! to come to the same bound. The blocks are real (they are physical parameters); the μ bounds treat them
//! as complex (`mu::upper`), a conservative bound on the real μ.
//!
//! [`UncertainJoint::generalized_plant`] adds the performance channels of the paper's Fig. 6: exogenous
//! `[r, d]` (reference, rad; disturbance at the plant input, A), errors `[W_e e, W_u u, W_y θ]`, and the
//! controller's `e = r − θ` and `u`. Not here: the μ computations (`mu::upper`, `mu::lower`), synthesis.

use nalgebra::DMatrix;
use rtd_model::params::JointParams;

pub use crate::hinf::mixsens::Weights;
use crate::ss::{Domain, SsError, StateSpace};

/// The paper's relative uncertainty on J, k_t and k_b (±20 %, Eq. 41).
pub const PAPER_RELATIVE_UNCERTAINTY: f64 = 0.2;

/// Number of uncertainty channels of [`UncertainJoint::lft`] (δ_J, δ_kt, δ_kb).
pub const UNCERTAIN_PARAMETERS: usize = 3;

/// The joint's nominal parameters and the relative ranges of J, k_t, k_b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UncertainJoint {
    /// Nominal J, k_t, k_b, I, K_d.
    pub nominal: JointParams,
    /// `r_J`, `r_kt`, `r_kb`: each parameter is `x̄ (1 + r δ)`, `|δ| ≤ 1`.
    pub relative: [f64; UNCERTAIN_PARAMETERS],
}

impl UncertainJoint {
    /// The paper's ±20 % on J, k_t, k_b around `nominal`.
    #[must_use]
    pub const fn paper(nominal: JointParams) -> Self {
        Self {
            nominal,
            relative: [PAPER_RELATIVE_UNCERTAINTY; UNCERTAIN_PARAMETERS],
        }
    }

    /// The plant at `δ` (J, k_t, k_b scaled by `1 + r δ`).
    #[must_use]
    pub fn at(&self, delta: [f64; UNCERTAIN_PARAMETERS]) -> JointParams {
        let [rj, rt, rb] = self.relative;
        let [dj, dt, db] = delta;
        JointParams {
            inertia_kgm2: self.nominal.inertia_kgm2 * (1.0 + rj * dj),
            torque_constant_nm_per_a: self.nominal.torque_constant_nm_per_a * (1.0 + rt * dt),
            viscous_damping_nms_per_rad: self.nominal.viscous_damping_nms_per_rad * (1.0 + rb * db),
            ..self.nominal
        }
    }

    /// `G_Δ`: states `[θ, θ̇]`, inputs `[w_J, w_kt, w_kb, u]`, outputs `[z_J, z_kt, z_kb, θ]` (module docs).
    ///
    /// # Errors
    /// [`SsError`] never (the dimensions are fixed); kept from [`StateSpace::new`]'s checks.
    pub fn lft(&self) -> Result<StateSpace, SsError> {
        let p = &self.nominal;
        let [rj, rt, rb] = self.relative;
        let ji = p.inertia_kgm2 * p.gear_ratio;
        let a0 = (p.viscous_damping_nms_per_rad * p.gear_ratio + p.oil_damping_nms_per_rad) / ji;
        let b0 = p.torque_constant_nm_per_a / ji;
        // v = θ̈ over [θ, θ̇ | w_J, w_kt, w_kb, u].
        let v_x = [0.0, -a0];
        let v_u = [
            -rj,
            b0 * rt,
            -p.viscous_damping_nms_per_rad * p.gear_ratio * rb / ji,
            b0,
        ];
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, v_x[0], v_x[1]]);
        let mut b = DMatrix::zeros(2, 4);
        b.row_mut(1).copy_from_slice(&v_u);
        let c = DMatrix::from_row_slice(4, 2, &[v_x[0], v_x[1], 0.0, 0.0, 0.0, 1.0, 1.0, 0.0]);
        let mut d = DMatrix::zeros(4, 4);
        d.row_mut(0).copy_from_slice(&v_u);
        if let Some(v) = d.get_mut((1, 3)) {
            *v = 1.0;
        }
        StateSpace::new(a, b, c, d, Domain::Continuous)
    }

    /// The generalized plant of robust performance: inputs `[w_J, w_kt, w_kb, r, d, u]`, outputs
    /// `[z_J, z_kt, z_kb, W_e e, W_u u, W_y θ, e]`, `e = r − θ`, the plant driven by `u + d`. States: the
    /// plant's two, then one per weight's order (W_e, W_u, W_y).
    ///
    /// # Errors
    /// [`SsError`] never for proper weights; kept for the interconnection's checks.
    pub fn generalized_plant(&self, weights: &Weights) -> Result<StateSpace, SsError> {
        let g = self.lft()?;
        let we = StateSpace::controllable(&weights.w_e);
        let wu = StateSpace::controllable(&weights.w_u);
        // Without W_y the error W_y θ is 0 (kept, so the performance block keeps its shape).
        let wy = weights.w_y.as_ref().map_or_else(
            || StateSpace::gain_matrix(0.0, Domain::Continuous),
            StateSpace::controllable,
        );
        let (ng, ne, nu, ny) = (g.states(), we.states(), wu.states(), wy.states());
        let n = ng + ne + nu + ny;
        let m = UNCERTAIN_PARAMETERS + 3; // w, r, d, u
        let (ir, id, iu) = (
            UNCERTAIN_PARAMETERS,
            UNCERTAIN_PARAMETERS + 1,
            UNCERTAIN_PARAMETERS + 2,
        );
        // Rows over [x (n) | inputs (m)].
        let zero = || DMatrix::<f64>::zeros(1, n + m);
        let unit = |col: usize| {
            let mut r = zero();
            if let Some(v) = r.get_mut((0, n + col)) {
                *v = 1.0;
            }
            r
        };
        // The plant's input u + d, and its input vector [w, u + d].
        let up = unit(iu) + unit(id);
        let mut g_in = DMatrix::zeros(g.inputs(), n + m);
        for k in 0..UNCERTAIN_PARAMETERS {
            g_in.row_mut(k).copy_from(&unit(k));
        }
        g_in.row_mut(UNCERTAIN_PARAMETERS).copy_from(&up);
        let mut g_state = DMatrix::zeros(ng, n + m);
        g_state
            .view_mut((0, 0), (ng, ng))
            .copy_from(&DMatrix::identity(ng, ng));
        let g_out = g.c() * &g_state + g.d() * &g_in; // [z_J, z_kt, z_kb, θ]
        let theta = g_out.rows(UNCERTAIN_PARAMETERS, 1).into_owned();
        let e = unit(ir) - &theta;
        let u = unit(iu);
        let mut a = DMatrix::zeros(n, n + m);
        a.view_mut((0, 0), (ng, n + m))
            .copy_from(&(g.a() * &g_state + g.b() * &g_in));
        let mut outputs = Vec::new();
        for k in 0..UNCERTAIN_PARAMETERS {
            outputs.push(g_out.rows(k, 1).into_owned());
        }
        let mut off = ng;
        for (w, sig) in [(&we, &e), (&wu, &u), (&wy, &theta)] {
            let k = w.states();
            let mut sel = DMatrix::zeros(k, n + m);
            sel.view_mut((0, off), (k, k)).copy_from(&DMatrix::identity(k, k));
            a.view_mut((off, 0), (k, n + m))
                .copy_from(&(w.a() * &sel + w.b() * sig));
            outputs.push(w.c() * &sel + w.d() * sig);
            off += k;
        }
        outputs.push(e.clone());
        let rows: Vec<_> = outputs.iter().map(|r| r.row(0).into_owned()).collect();
        let out = DMatrix::from_rows(&rows);
        StateSpace::new(
            a.columns(0, n).into_owned(),
            a.columns(n, m).into_owned(),
            out.columns(0, n).into_owned(),
            out.columns(n, m).into_owned(),
            Domain::Continuous,
        )
    }
}
