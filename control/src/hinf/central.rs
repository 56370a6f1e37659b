//! The central H∞ controller at a given γ for the scaled plant (`D₁₂ = [0; I]`, `D₂₁ = [0, I]`, any
//! `D₁₁`): the X∞ and Y∞ Riccati equations with the `R`, `R̃` matrices of Glover & Doyle (1988), the
//! feasibility tests (`X∞ ≥ 0`, `Y∞ ≥ 0`, `ρ(X∞Y∞) < γ²`, γ above the `D₁₁` bound) and the controller
//! formulas of Zhou, Doyle & Glover, *Robust and Optimal Control*, Thm. 17.13 with `Q = 0`; then
//! `D₂₂` back into the loop (`K = K̃ (I + D₂₂ K̃)⁻¹`) and the scaling undone (`K = R₁₂ K R₂₁`).

use nalgebra::{Cholesky, DMatrix, DMatrixView, SymmetricEigen};

use super::check::{Scaled, checked_and_scaled};
use super::{GeneralizedPlant, HinfError, Infeasibility};
use crate::riccati::{self, eigenvalues};
use crate::ss::{Domain, StateSpace};

/// The central controller of `plant` at `gamma`.
///
/// # Errors
/// A failed assumption, or [`HinfError::Infeasible`] with the reason when γ is not achievable.
pub fn central_controller(plant: &GeneralizedPlant, gamma: f64) -> Result<StateSpace, HinfError> {
    let scaled = checked_and_scaled(plant)?;
    scaled.controller(gamma).map_err(|last| HinfError::Infeasible {
        gamma_max: gamma,
        last,
    })
}

fn inv(m: &DMatrix<f64>) -> Result<DMatrix<f64>, Infeasibility> {
    if m.nrows() == 0 {
        return Ok(m.clone());
    }
    m.clone().try_inverse().ok_or(Infeasibility::Singular)
}

fn sigma_max(m: DMatrixView<'_, f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    m.into_owned().singular_values().max()
}

fn min_eig(m: &DMatrix<f64>) -> f64 {
    if m.nrows() == 0 {
        return 0.0;
    }
    SymmetricEigen::new((m + m.transpose()) * 0.5).eigenvalues.min()
}

/// `diag(γ² I_k, 0_l)`.
fn gamma_block(gamma: f64, k: usize, l: usize) -> DMatrix<f64> {
    DMatrix::from_fn(
        k + l,
        k + l,
        |i, j| if i == j && i < k { gamma * gamma } else { 0.0 },
    )
}

impl Scaled {
    fn dims(&self) -> (usize, usize, usize, usize, usize) {
        (
            self.a.nrows(),
            self.b1.ncols(),
            self.b2.ncols(),
            self.c1.nrows(),
            self.c2.nrows(),
        )
    }

    /// γ must exceed max(σ̄[D₁₁₁₁ D₁₁₁₂], σ̄[D₁₁₁₁ᵀ D₁₁₂₁ᵀ]): the part of `D₁₁` no controller reaches.
    pub(super) fn d11_bound(&self) -> f64 {
        let (_, m1, m2, p1, p2) = self.dims();
        sigma_max(self.d11.rows(0, p1 - m2)).max(sigma_max(self.d11.columns(0, m1 - p2)))
    }

    /// The central controller at γ, or why γ is infeasible.
    pub(super) fn controller(&self, gamma: f64) -> Result<StateSpace, Infeasibility> {
        let (n, m1, m2, p1, p2) = self.dims();
        let (t, l) = (p1 - m2, m1 - p2);
        let bound = self.d11_bound();
        if gamma.partial_cmp(&(bound * (1.0 + 1e-12))) != Some(std::cmp::Ordering::Greater) {
            return Err(Infeasibility::D11Bound { bound });
        }
        let g2 = gamma * gamma;
        // D₁• = [D₁₁ D₁₂], D•₁ = [D₁₁; D₂₁] with D₁₂ = [0; I], D₂₁ = [0, I].
        let mut d1_ = DMatrix::zeros(p1, m1 + m2);
        d1_.view_mut((0, 0), (p1, m1)).copy_from(&self.d11);
        d1_.view_mut((t, m1), (m2, m2)).fill_with_identity();
        let mut d_1 = DMatrix::zeros(p1 + p2, m1);
        d_1.view_mut((0, 0), (p1, m1)).copy_from(&self.d11);
        d_1.view_mut((p1, l), (p2, p2)).fill_with_identity();
        let mut b = DMatrix::zeros(n, m1 + m2);
        b.view_mut((0, 0), (n, m1)).copy_from(&self.b1);
        b.view_mut((0, m1), (n, m2)).copy_from(&self.b2);
        let mut c = DMatrix::zeros(p1 + p2, n);
        c.view_mut((0, 0), (p1, n)).copy_from(&self.c1);
        c.view_mut((p1, 0), (p2, n)).copy_from(&self.c2);

        let ri = inv(&(d1_.transpose() * &d1_ - gamma_block(gamma, m1, m2)))?;
        let ax = &self.a - &b * &ri * d1_.transpose() * &self.c1;
        let qx = self.c1.transpose() * (DMatrix::identity(p1, p1) - &d1_ * &ri * d1_.transpose()) * &self.c1;
        let x = riccati::solve(&ax, &(&b * &ri * b.transpose()), &qx)
            .map_err(Infeasibility::X)?
            .x;
        let rti = inv(&(&d_1 * d_1.transpose() - gamma_block(gamma, p1, p2)))?;
        let ay = &self.a - &self.b1 * d_1.transpose() * &rti * &c;
        let qy = &self.b1 * (DMatrix::identity(m1, m1) - d_1.transpose() * &rti * &d_1) * self.b1.transpose();
        let y = riccati::solve(&ay.transpose(), &(c.transpose() * &rti * &c), &qy)
            .map_err(Infeasibility::Y)?
            .x;
        let (ex, ey) = (min_eig(&x), min_eig(&y));
        if ex < -1e-9 * x.norm().max(1e-12) {
            return Err(Infeasibility::XIndefinite { min_eig: ex });
        }
        if ey < -1e-9 * y.norm().max(1e-12) {
            return Err(Infeasibility::YIndefinite { min_eig: ey });
        }
        let rho = eigenvalues(&(&x * &y))
            .map_err(|_| Infeasibility::Singular)?
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        if rho.is_nan() || rho >= g2 {
            return Err(Infeasibility::Coupling { rho, gamma_sq: g2 });
        }

        let f = -(&ri * (d1_.transpose() * &self.c1 + b.transpose() * &x));
        let lg = -((&self.b1 * d_1.transpose() + &y * c.transpose()) * &rti);
        let f12 = f.rows(l, p2);
        let f2 = f.rows(m1, m2);
        let l12 = lg.columns(t, m2);
        let l2 = lg.columns(p1, p2);
        let d1111 = self.d11.view((0, 0), (t, l));
        let d1112 = self.d11.view((0, l), (t, p2));
        let d1121 = self.d11.view((t, 0), (m2, l));
        let d1122 = self.d11.view((t, l), (m2, p2));
        let top = inv(&(DMatrix::identity(t, t) * g2 - d1111 * d1111.transpose()))?;
        let left = inv(&(DMatrix::identity(l, l) * g2 - d1111.transpose() * d1111))?;
        let dh11 = -(d1121 * d1111.transpose() * &top * d1112) - d1122;
        let dh12 = Cholesky::new(DMatrix::identity(m2, m2) - d1121 * &left * d1121.transpose())
            .ok_or(Infeasibility::Singular)?
            .l();
        let dh21 = Cholesky::new(DMatrix::identity(p2, p2) - d1112.transpose() * &top * d1112)
            .ok_or(Infeasibility::Singular)?
            .l()
            .transpose();
        let z = inv(&(DMatrix::identity(n, n) - &y * &x / g2))?;
        let bh2 = &z * (&self.b2 + l12) * &dh12;
        let ch2 = -(&dh21 * (&self.c2 + f12));
        let dh12i = inv(&dh12)?;
        let dh21i = inv(&dh21)?;
        let bh1 = -(&z * l2) + &bh2 * &dh12i * &dh11;
        let ch1 = f2 + &dh11 * &dh21i * &ch2;
        let ah = &self.a + &b * &f + &bh1 * &dh21i * &ch2;
        let k =
            StateSpace::new(ah, bh1, ch1, dh11, Domain::Continuous).map_err(|_| Infeasibility::Singular)?;
        self.unscaled(k)
    }

    /// `D₂₂` back into the loop, then `K = R₁₂ K R₂₁`.
    fn unscaled(&self, k: StateSpace) -> Result<StateSpace, Infeasibility> {
        let k = if self.d22.iter().any(|v| *v != 0.0) {
            let d22 = StateSpace::new(
                DMatrix::zeros(0, 0),
                DMatrix::zeros(0, self.d22.nrows()),
                DMatrix::zeros(self.d22.ncols(), 0),
                self.d22.clone(),
                Domain::Continuous,
            )
            .map_err(|_| Infeasibility::Singular)?;
            k.feedback(&d22).map_err(|_| Infeasibility::Singular)?
        } else {
            k
        };
        StateSpace::new(
            k.a().clone(),
            k.b() * &self.r21,
            &self.r12 * k.c(),
            &self.r12 * k.d() * &self.r21,
            Domain::Continuous,
        )
        .map_err(|_| Infeasibility::Singular)
    }
}
