//! The mixed-sensitivity generalized plant of a SISO loop, built by state-space interconnection:
//!
//! ```text
//!   w = [r, d]      u_p = u + d,  y = G u_p,  e = r − y
//!   z = [W_e e, W_u u, W_y y]     (W_y optional)
//!   measurement: e                (the controller is K: e → u, as rtd runs K_r)
//! ```
//!
//! This is the configuration of the paper's Fig. 11 as its text describes it (Section 4): W_e on the error
//! ("the steady-state error"), W_u on the control i_q ("the energy of the control signal"), W_y on the
//! joint position ("the overshooting"), and the disturbance `d` taken as a second exogenous input at the
//! plant input, in amperes ("as u stands for i_q, which is proportional to torque"). The figure itself is
//! not in the source, so where W_y sits is read from the text. With `d` left out (`disturbance = false`)
//! the plant is python-control's `augw(G, W_e, W_u, W_y)` (`mixsyn`), and a plant integrator then puts a
//! zero of `P₂₁` on the imaginary axis (no exogenous input drives it): the joint plant needs `d`.
//!
//! What it does not do: the uncertainty channels of μ-synthesis (module `mu` adds those).

use nalgebra::DMatrix;

use super::{GeneralizedPlant, HinfError};
use crate::ss::{Domain, StateSpace};
use crate::tf::TransferFunction;

/// The mixed-sensitivity weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// On the error e = r − y (performance).
    pub w_e: TransferFunction,
    /// On the control u (effort, roll-off).
    pub w_u: TransferFunction,
    /// On the output y (overshoot, complementary sensitivity); `None` leaves z₃ out.
    pub w_y: Option<TransferFunction>,
}

impl Weights {
    /// The paper's W_e, W_u, W_y ([`TransferFunction::paper_w_e`] …).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            w_e: TransferFunction::paper_w_e(),
            w_u: TransferFunction::paper_w_u(),
            w_y: Some(TransferFunction::paper_w_y()),
        }
    }
}

/// A row block over the columns `[x | w | u]` of the generalized plant.
type Rows = DMatrix<f64>;

/// The generalized plant of `plant` (SISO, continuous: the joint's `i_q → θ_j`) with `weights`; inputs
/// `[r, d, u]` (or `[r, u]` without `disturbance`), outputs `[z_e, z_u, z_y, e]` (`z_y` only with W_y).
/// States: the plant's, then W_e's, W_u's, W_y's (controllable canonical forms).
///
/// # Errors
/// [`HinfError::Plant`] for a plant that is not SISO and continuous; [`HinfError::Ss`].
pub fn generalized_plant(
    plant: &StateSpace,
    weights: &Weights,
    disturbance: bool,
) -> Result<GeneralizedPlant, HinfError> {
    if plant.inputs() != 1 || plant.outputs() != 1 || plant.domain() != Domain::Continuous {
        return Err(HinfError::Plant {
            what: "mixed sensitivity needs a SISO continuous plant",
        });
    }
    let we = StateSpace::controllable(&weights.w_e);
    let wu = StateSpace::controllable(&weights.w_u);
    let wy = weights.w_y.as_ref().map(StateSpace::controllable);
    let blocks: Vec<&StateSpace> = [Some(plant), Some(&we), Some(&wu), wy.as_ref()]
        .into_iter()
        .flatten()
        .collect();
    let n: usize = blocks.iter().map(|b| b.states()).sum();
    let nw = if disturbance { 2 } else { 1 };
    let cols = n + nw + 1;
    let unit = |col: usize| Rows::from_fn(1, cols, |_, j| if j == col { 1.0 } else { 0.0 });
    let r = unit(n);
    let u = unit(n + nw);
    let up = if disturbance { &u + unit(n + 1) } else { u.clone() };
    // Each block: its state rows (A on its own states + B·input) and its output row.
    let mut offset = 0;
    let mut block = |sys: &StateSpace, input: &Rows| -> (Rows, Rows) {
        let k = sys.states();
        let mut dx = sys.b() * input;
        let mut out = sys.d() * input;
        {
            let mut own = dx.view_mut((0, offset), (k, k));
            own += sys.a();
            let mut own = out.view_mut((0, offset), (1, k));
            own += sys.c();
        }
        offset += k;
        (dx, out)
    };
    let (dx_g, y) = block(plant, &up);
    let e = &r - &y;
    let (dx_e, z_e) = block(&we, &e);
    let (dx_u, z_u) = block(&wu, &u);
    let mut state_rows = vec![dx_g, dx_e, dx_u];
    let mut out_rows = vec![z_e, z_u];
    if let Some(wy) = &wy {
        let (dx_y, z_y) = block(wy, &y);
        state_rows.push(dx_y);
        out_rows.push(z_y);
    }
    out_rows.push(e);
    let stack = |rows: &[Rows]| {
        let total: usize = rows.iter().map(|r| r.nrows()).sum();
        let mut m = DMatrix::zeros(total, cols);
        let mut at = 0;
        for r in rows {
            m.view_mut((at, 0), (r.nrows(), cols)).copy_from(r);
            at += r.nrows();
        }
        m
    };
    let xs = stack(&state_rows);
    let outs = stack(&out_rows);
    let sys = StateSpace::new(
        xs.columns(0, n).into_owned(),
        xs.columns(n, nw + 1).into_owned(),
        outs.columns(0, n).into_owned(),
        outs.columns(n, nw + 1).into_owned(),
        Domain::Continuous,
    )?;
    GeneralizedPlant::new(sys, 1, 1)
}
