//! The transfer function of a SISO realization, for controllers that come out of synthesis as state
//! space and go to rtd's `[joint.controller]` as coefficients. Low orders only (a reduced controller):
//! the polynomials come from eigenvalues, `det(sI − A)` and `det(sI − A + BC) = det(sI − A)(1 + C(sI − A)⁻¹B)`.

use super::{Domain, SsError, StateSpace};
use crate::poly::from_roots;
use crate::tf::TransferFunction;

impl StateSpace {
    /// `N(s)/D(s)` of a continuous SISO model: `D = det(sI − A)`, `N = det(sI − A + BC) − D + d·D`.
    ///
    /// # Errors
    /// [`SsError::Dimensions`] (not SISO), [`SsError::WrongDomain`] (discrete), [`SsError::NoConvergence`],
    /// [`SsError::Tf`] for coefficients rtd-control rejects.
    pub fn transfer_function(&self) -> Result<TransferFunction, SsError> {
        if self.inputs() != 1 || self.outputs() != 1 {
            return Err(SsError::Dimensions {
                what: "transfer_function needs a SISO model",
            });
        }
        if self.domain != Domain::Continuous {
            return Err(SsError::WrongDomain);
        }
        let d0 = self.d.get((0, 0)).copied().unwrap_or(0.0);
        let den = from_roots(&self.poles()?);
        let closed = Self {
            a: &self.a - &self.b * &self.c,
            ..self.clone()
        };
        let num_plus = from_roots(&closed.poles()?);
        let mut num: Vec<f64> = num_plus.iter().zip(&den).map(|(p, q)| p - q + d0 * q).collect();
        // The s^n coefficient is d exactly (both polynomials are monic); drop it when d = 0.
        while num.len() > 1 && num.first() == Some(&0.0) {
            num.remove(0);
        }
        Ok(TransferFunction::new(&num, &den)?)
    }
}
