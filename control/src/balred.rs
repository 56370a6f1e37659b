//! Balanced truncation of a continuous system, by the square-root method, with its a-priori error bound.
//!
//! The system is split first into its stable and its antistable part by the spectral projector
//! `(I − sign A)/2` ([`crate::sign`]); only the stable part is reduced, the antistable part is kept whole.
//! For the stable part: Gramians from `A P + P Aᵀ + B Bᵀ = 0` and `Aᵀ Q + Q A + Cᵀ C = 0`
//! ([`crate::sign::lyapunov`]), their square roots `P = L_c L_cᵀ`, `Q = L_o L_oᵀ` (symmetric eigenvalue
//! decompositions, so semidefinite Gramians work), `L_oᵀ L_c = U Σ Vᵀ` (the Hankel singular values), and the
//! projection `T_r = L_c V_r Σ_r^(−1/2)`, `T_l = Σ_r^(−1/2) U_rᵀ L_oᵀ` (Laub, Heath, Paige & Ward 1987;
//! Tombs & Postlethwaite 1987). The truncation error obeys `‖G − G_r‖∞ ≤ 2 Σ_{i>r} σ_i` (Glover 1984).
//!
//! What it does not do: singular perturbation (DC matching), frequency weighting, discrete systems.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::sign::{SignError, lyapunov, sign};
use crate::ss::{Domain, SsError, StateSpace};

/// Why a reduction failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BalredError {
    /// The system is discrete.
    #[error("balanced truncation: continuous systems only")]
    Discrete,
    /// The requested order is below the number of antistable poles (kept whole) or above the order.
    #[error(
        "balanced truncation: order {order} is outside {min}..={max} (the antistable part, {min} states, is kept)"
    )]
    Order {
        /// Requested order.
        order: usize,
        /// Antistable states.
        min: usize,
        /// The system's order.
        max: usize,
    },
    /// A pole on (or numerically at) the imaginary axis: no stable/antistable split.
    #[error("balanced truncation: {0} (a pole on the imaginary axis cannot be split off)")]
    Sign(#[from] SignError),
    /// A state-space operation failed.
    #[error("balanced truncation: {0}")]
    Ss(#[from] SsError),
    /// The stable/antistable bases are singular.
    #[error("balanced truncation: the stable and antistable subspaces are not complementary")]
    Split,
}

/// A reduced model and what was discarded.
#[derive(Clone, Debug, PartialEq)]
pub struct Reduction {
    /// The reduced model (stable part truncated, antistable part appended).
    pub reduced: StateSpace,
    /// The Hankel singular values of the stable part, descending.
    pub hankel_singular_values: Vec<f64>,
    /// `2 Σ` of the discarded Hankel singular values: `‖G − G_r‖∞` is at most this.
    pub error_bound: f64,
    /// States of the antistable part (kept).
    pub antistable_states: usize,
}

/// An orthonormal basis of the range of the projector `p`. A projector's nonzero singular values are
/// at least 1, so the rank is the count above 1e-6 (the rest is rounding).
fn range(p: &DMatrix<f64>) -> DMatrix<f64> {
    if p.is_empty() {
        return p.clone();
    }
    let svd = p.clone().svd(true, false);
    let tol = 1e-6;
    let rank = svd.singular_values.iter().filter(|s| **s > tol).count();
    svd.u.map_or_else(
        || DMatrix::zeros(p.nrows(), 0),
        |u| u.columns(0, rank).into_owned(),
    )
}

/// Splits `sys` into `(stable, antistable)` with `sys = stable + antistable` (D on the stable part).
///
/// # Errors
/// [`BalredError::Sign`] for a pole on the axis, [`BalredError::Split`].
pub fn stable_antistable(sys: &StateSpace) -> Result<(StateSpace, StateSpace), BalredError> {
    let n = sys.states();
    let domain = sys.domain();
    let s = if n == 0 {
        DMatrix::zeros(0, 0)
    } else {
        sign(sys.a())?
    };
    let eye = DMatrix::<f64>::identity(n, n);
    let vs = range(&((&eye - &s) * 0.5));
    let vu = range(&((&eye + &s) * 0.5));
    let (ks, ku) = (vs.ncols(), vu.ncols());
    if ks + ku != n {
        return Err(BalredError::Split);
    }
    let mut t = DMatrix::zeros(n, n);
    t.view_mut((0, 0), (n, ks)).copy_from(&vs);
    t.view_mut((0, ks), (n, ku)).copy_from(&vu);
    let ti = t.clone().try_inverse().ok_or(BalredError::Split)?;
    let a = &ti * sys.a() * &t;
    let b = &ti * sys.b();
    let c = sys.c() * &t;
    let stable = StateSpace::new(
        a.view((0, 0), (ks, ks)).into_owned(),
        b.rows(0, ks).into_owned(),
        c.columns(0, ks).into_owned(),
        sys.d().clone(),
        domain,
    )?;
    let anti = StateSpace::new(
        a.view((ks, ks), (ku, ku)).into_owned(),
        b.rows(ks, ku).into_owned(),
        c.columns(ks, ku).into_owned(),
        DMatrix::zeros(sys.outputs(), sys.inputs()),
        domain,
    )?;
    Ok((stable, anti))
}

/// `L` with `L Lᵀ = m` for a symmetric positive semidefinite `m` (negative rounding clipped to 0).
fn sqrt_factor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = SymmetricEigen::new((m + m.transpose()) * 0.5);
    let roots = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    eig.eigenvectors * DMatrix::from_diagonal(&roots)
}

/// `a + b` (`sign = 1`) or `a − b` (`sign = −1`): the parallel connection on shared inputs and outputs.
///
/// # Errors
/// [`SsError::DomainMismatch`], [`SsError::Dimensions`].
pub fn parallel(a: &StateSpace, b: &StateSpace, sign: f64) -> Result<StateSpace, SsError> {
    if a.domain() != b.domain() {
        return Err(SsError::DomainMismatch);
    }
    if a.inputs() != b.inputs() || a.outputs() != b.outputs() {
        return Err(SsError::Dimensions {
            what: "parallel: inputs or outputs differ",
        });
    }
    let (na, nb) = (a.states(), b.states());
    let mut am = DMatrix::zeros(na + nb, na + nb);
    am.view_mut((0, 0), (na, na)).copy_from(a.a());
    am.view_mut((na, na), (nb, nb)).copy_from(b.a());
    let mut bm = DMatrix::zeros(na + nb, a.inputs());
    bm.view_mut((0, 0), (na, a.inputs())).copy_from(a.b());
    bm.view_mut((na, 0), (nb, a.inputs())).copy_from(b.b());
    let mut cm = DMatrix::zeros(a.outputs(), na + nb);
    cm.view_mut((0, 0), (a.outputs(), na)).copy_from(a.c());
    cm.view_mut((0, na), (a.outputs(), nb)).copy_from(&(b.c() * sign));
    StateSpace::new(am, bm, cm, a.d() + b.d() * sign, a.domain())
}

/// Balanced truncation of `sys` to `order` states (the antistable part kept whole).
///
/// # Errors
/// [`BalredError`]: discrete, an order outside the range, a pole on the imaginary axis.
pub fn balanced_truncation(sys: &StateSpace, order: usize) -> Result<Reduction, BalredError> {
    if sys.domain() != Domain::Continuous {
        return Err(BalredError::Discrete);
    }
    let (stable, anti) = stable_antistable(sys)?;
    let ku = anti.states();
    if order < ku || order > sys.states() {
        return Err(BalredError::Order {
            order,
            min: ku,
            max: sys.states(),
        });
    }
    let r = order - ku;
    let (a, b, c) = (stable.a(), stable.b(), stable.c());
    let (hsv, reduced_stable) = if stable.states() == 0 {
        (Vec::new(), stable.clone())
    } else {
        let p = lyapunov(a, &(b * b.transpose()))?;
        let q = lyapunov(&a.transpose(), &(c.transpose() * c))?;
        let lc = sqrt_factor(&p);
        let lo = sqrt_factor(&q);
        let svd = (lo.transpose() * &lc).svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            return Err(BalredError::Split);
        };
        // Descending order (nalgebra's SVD is not sorted).
        let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
        let sv = svd.singular_values;
        idx.sort_by(|i, j| {
            sv.get(*j)
                .copied()
                .unwrap_or(0.0)
                .total_cmp(&sv.get(*i).copied().unwrap_or(0.0))
        });
        let hsv: Vec<f64> = idx.iter().map(|i| sv.get(*i).copied().unwrap_or(0.0)).collect();
        let keep: Vec<usize> = idx.iter().copied().take(r).collect();
        let scale = DMatrix::from_fn(r, r, |i, j| {
            if i == j {
                hsv.get(i).map_or(0.0, |s| 1.0 / s.sqrt())
            } else {
                0.0
            }
        });
        let ur = u.select_columns(keep.iter());
        let vr = vt.transpose().select_columns(keep.iter());
        let tr = &lc * vr * &scale;
        let tl = &scale * ur.transpose() * lo.transpose();
        let red = StateSpace::new(
            &tl * a * &tr,
            &tl * b,
            c * &tr,
            stable.d().clone(),
            Domain::Continuous,
        )?;
        (hsv, red)
    };
    let error_bound = 2.0 * hsv.iter().skip(r).sum::<f64>();
    let reduced = if ku == 0 {
        reduced_stable
    } else {
        parallel(&reduced_stable, &anti, 1.0)?
    };
    Ok(Reduction {
        reduced,
        hankel_singular_values: hsv,
        error_bound,
        antistable_states: ku,
    })
}

#[cfg(test)]
mod tests;
