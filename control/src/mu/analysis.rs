//! μ over frequency for a closed loop: robust stability (the parameters' block) and robust performance
//! (the parameters plus a full performance block from the weighted errors to `[r, d]`).
//!
//! `M(jω) = F_l(P(jω), K(jω))` with `P` from `UncertainJoint::generalized_plant` (or any plant whose
//! first inputs and outputs are the uncertainty channels and whose last are the controller's) and `K` a
//! SISO controller `e ↦ u`. At each frequency: the D-scaled upper bound (`mu::upper`, started from the
//! previous frequency's scalings), the complex power-iteration lower bound (`mu::lower`) and, for robust
//! stability, the real-parameter lower bound. RS ⇔ μ_RS < 1 on the real parameters; RP (‖W·T‖∞ < 1 for
//! every plant in the set) ⇔ μ_RP < 1. Not here: synthesis, fitting of the scalings.

use num_complex::Complex64;

use super::joint::UNCERTAIN_PARAMETERS;
use super::lower::{lower_bound, real_lower_bound};
use super::structure::{BlockKind, CMatrix, MuError, Structure};
use super::upper::{sigma_max, upper_bound_from};
use crate::ss::{SsError, StateSpace};

/// Why a sweep failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// A frequency response or an interconnection failed.
    #[error("state space: {0}")]
    Ss(#[from] SsError),
    /// A μ bound failed.
    #[error("mu: {0}")]
    Mu(#[from] MuError),
    /// `I − P22 K` is singular at a frequency (the loop is ill-posed there).
    #[error("the loop is ill-posed at {omega_rad_s} rad/s")]
    IllPosed {
        /// The frequency, rad/s.
        omega_rad_s: f64,
    },
}

/// The lower LFT `P11 + P12 K (I − P22 K)⁻¹ P21` of a complex matrix `P` whose last `k.ncols()` inputs
/// are the controller's outputs and last `k.nrows()` outputs its inputs; `None` if `I − P22 K` is singular.
#[must_use]
pub fn lower_lft(p: &CMatrix, k: &CMatrix) -> Option<CMatrix> {
    let (ny, nu) = (k.ncols(), k.nrows());
    let (nz, nw) = (p.nrows().checked_sub(ny)?, p.ncols().checked_sub(nu)?);
    let p11 = p.view((0, 0), (nz, nw));
    let p12 = p.view((0, nw), (nz, nu));
    let p21 = p.view((nz, 0), (ny, nw));
    let p22 = p.view((nz, nw), (ny, nu));
    let inv = (CMatrix::identity(nu, nu) - k * p22).try_inverse()?;
    Some(p11 + p12 * inv * k * p21)
}

/// The upper LFT `M22 + M21 Δ (I − M11 Δ)⁻¹ M12`, `Δ` closing the first `delta.ncols()` outputs onto the
/// first `delta.nrows()` inputs (the lower LFT of `M` with its blocks swapped); `None` if `I − M11 Δ` is
/// singular.
#[must_use]
pub fn upper_lft(m: &CMatrix, delta: &CMatrix) -> Option<CMatrix> {
    let (nz, nw) = (delta.ncols(), delta.nrows());
    let (ny, nu) = (m.nrows().checked_sub(nz)?, m.ncols().checked_sub(nw)?);
    let mut swapped = CMatrix::zeros(m.nrows(), m.ncols());
    for (r_from, r_to, rows) in [(0, ny, nz), (nz, 0, ny)] {
        for (c_from, c_to, cols) in [(0, nu, nw), (nw, 0, nu)] {
            swapped
                .view_mut((r_to, c_to), (rows, cols))
                .copy_from(&m.view((r_from, c_from), (rows, cols)));
        }
    }
    lower_lft(&swapped, delta)
}

/// The structure of robust stability: one real scalar per uncertain parameter.
///
/// # Errors
/// Never (the structure is not empty).
pub fn rs_structure() -> Result<Structure, MuError> {
    Structure::new(vec![BlockKind::RealScalar; UNCERTAIN_PARAMETERS])
}

/// The structure of robust performance: the parameters and a full block from `perf_outputs` weighted
/// errors to `perf_inputs` exogenous inputs.
///
/// # Errors
/// [`MuError::EmptyStructure`] for a zero dimension.
pub fn rp_structure(perf_outputs: usize, perf_inputs: usize) -> Result<Structure, MuError> {
    let mut b = vec![BlockKind::RealScalar; UNCERTAIN_PARAMETERS];
    b.push(BlockKind::ComplexFull {
        outputs: perf_outputs,
        inputs: perf_inputs,
    });
    Structure::new(b)
}

/// μ bounds at one frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct MuPoint {
    /// ω, rad/s.
    pub omega_rad_s: f64,
    /// Robust stability: D-scaled upper bound (complex treatment of the real parameters).
    pub rs_upper: f64,
    /// Robust stability: complex power-iteration lower bound.
    pub rs_lower: f64,
    /// Robust stability: real-parameter lower bound (0 if no real δ was found).
    pub rs_real_lower: f64,
    /// Nominal performance: σ̄ of the performance channels at Δ = 0.
    pub nominal_performance: f64,
    /// Robust performance: D-scaled upper bound.
    pub rp_upper: f64,
    /// Robust performance: complex power-iteration lower bound.
    pub rp_lower: f64,
    /// The RS scalings `d` (per parameter; the last is 1).
    pub rs_d: Vec<f64>,
    /// The RP scalings `d` (per parameter, then the performance block's, which is 1).
    pub rp_d: Vec<f64>,
}

/// `M(jω)` of the loop: the generalized plant `p` closed by the SISO controller `k`.
///
/// # Errors
/// [`AnalysisError`].
pub fn closed_loop_at(p: &StateSpace, k: &StateSpace, omega_rad_s: f64) -> Result<CMatrix, AnalysisError> {
    let s = Complex64::new(0.0, omega_rad_s);
    let pm = p.response(s)?;
    let km = k.response(s)?;
    lower_lft(&pm, &km).ok_or(AnalysisError::IllPosed { omega_rad_s })
}

/// μ for RS and RP at each of `omegas` (rad/s) for the loop of `p` and `k`; `real_grid` points per
/// coordinate for the real lower bound (0 skips it).
///
/// # Errors
/// [`AnalysisError`].
pub fn sweep(
    p: &StateSpace,
    k: &StateSpace,
    omegas: &[f64],
    real_grid: usize,
) -> Result<Vec<MuPoint>, AnalysisError> {
    let nd = UNCERTAIN_PARAMETERS;
    let mut out = Vec::with_capacity(omegas.len());
    let (mut rs_x, mut rp_x): (Option<Vec<f64>>, Option<Vec<f64>>) = (None, None);
    for &w in omegas {
        let m = closed_loop_at(p, k, w)?;
        let (nz, nw) = (m.nrows(), m.ncols());
        let rs = rs_structure()?;
        let rp = rp_structure(nz - nd, nw - nd)?;
        let m11 = m.view((0, 0), (nd, nd)).into_owned();
        let rs_up = upper_bound_from(&m11, &rs, rs_x.as_deref())?;
        let rp_up = upper_bound_from(&m, &rp, rp_x.as_deref())?;
        rs_x = Some(rs_up.d.iter().map(|v| v.ln()).collect());
        rp_x = Some(rp_up.d.iter().map(|v| v.ln()).collect());
        let rs_real = if real_grid > 0 {
            real_lower_bound(&m11, &rs, 1.0 / rs_up.mu.max(1e-12) * 4.0, real_grid)?
        } else {
            0.0
        };
        out.push(MuPoint {
            omega_rad_s: w,
            rs_upper: rs_up.mu,
            rs_lower: lower_bound(&m11, &rs)?.mu,
            rs_real_lower: rs_real,
            nominal_performance: sigma_max(&m.view((nd, nd), (nz - nd, nw - nd)).into_owned())?,
            rp_upper: rp_up.mu,
            rp_lower: lower_bound(&m, &rp)?.mu,
            rs_d: rs_up.d,
            rp_d: rp_up.d,
        });
    }
    Ok(out)
}

/// `n` frequencies spaced logarithmically from `lo` to `hi` rad/s.
#[must_use]
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..n)
        .map(|i| (a + (b - a) * i as f64 / (n.max(2) - 1) as f64).exp())
        .collect()
}
