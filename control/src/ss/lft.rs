//! The lower linear fractional transformation `F_l(P, K)`: a generalized plant `P` (inputs `[w; u]`,
//! outputs `[z; y]`) closed by a controller `K` from its last outputs `y` to its last inputs `u`. The
//! closed loop of every synthesis ([`crate::hinf`]) is built here, in the state-space style of the
//! parent module (each loop signal a row over `[x_P | x_K | w]`), never from transfer functions.

use nalgebra::{DMatrix, DMatrixView};

use super::{SsError, StateSpace};

impl StateSpace {
    /// `F_l(self, k)`: `self` with its last `k.inputs()` outputs (`y`) fed to `k` and `k`'s outputs fed to
    /// its last `k.outputs()` inputs (`u`). Inputs `w`, outputs `z`, states `[x_P; x_K]`.
    ///
    /// # Errors
    /// [`SsError::DomainMismatch`], [`SsError::Dimensions`] (K larger than P's channels),
    /// [`SsError::IllPosed`] (`I − D_K D₂₂` singular).
    pub fn lower_lft(&self, k: &Self) -> Result<Self, SsError> {
        if self.domain != k.domain {
            return Err(SsError::DomainMismatch);
        }
        let (ny, nu) = (k.inputs(), k.outputs());
        if ny > self.outputs() || nu > self.inputs() {
            return Err(SsError::Dimensions {
                what: "lower_lft: controller has more channels than the plant",
            });
        }
        let (nw, nz) = (self.inputs() - nu, self.outputs() - ny);
        let (n, nk) = (self.states(), k.states());
        let b1 = self.b.columns(0, nw);
        let b2 = self.b.columns(nw, nu);
        let c1 = self.c.rows(0, nz);
        let c2 = self.c.rows(nz, ny);
        let d11 = self.d.view((0, 0), (nz, nw));
        let d12 = self.d.view((0, nw), (nz, nu));
        let d21 = self.d.view((nz, 0), (ny, nw));
        let d22 = self.d.view((nz, nw), (ny, nu));
        // (I − D_K D₂₂) u = D_K C₂ x + C_K x_K + D_K D₂₁ w.
        let m = (DMatrix::identity(nu, nu) - &k.d * d22)
            .try_inverse()
            .ok_or(SsError::IllPosed)?;
        let cols = n + nk + nw;
        let mut u = DMatrix::zeros(nu, cols);
        u.view_mut((0, 0), (nu, n)).copy_from(&(&m * &k.d * c2));
        u.view_mut((0, n), (nu, nk)).copy_from(&(&m * &k.c));
        u.view_mut((0, n + nk), (nu, nw)).copy_from(&(&m * &k.d * d21));
        let mut y = d22 * &u;
        add_at(&mut y, (0, 0), c2);
        add_at(&mut y, (0, n + nk), d21);
        let mut dx = b2 * &u;
        add_at(&mut dx, (0, 0), self.a.as_view());
        add_at(&mut dx, (0, n + nk), b1);
        let mut dxk = &k.b * &y;
        add_at(&mut dxk, (0, n), k.a.as_view());
        let mut z = d12 * &u;
        add_at(&mut z, (0, 0), c1);
        add_at(&mut z, (0, n + nk), d11);
        let mut a = DMatrix::zeros(n + nk, n + nk);
        a.view_mut((0, 0), (n, n + nk)).copy_from(&dx.columns(0, n + nk));
        a.view_mut((n, 0), (nk, n + nk))
            .copy_from(&dxk.columns(0, n + nk));
        let mut b = DMatrix::zeros(n + nk, nw);
        b.view_mut((0, 0), (n, nw)).copy_from(&dx.columns(n + nk, nw));
        b.view_mut((n, 0), (nk, nw)).copy_from(&dxk.columns(n + nk, nw));
        Ok(Self {
            a,
            b,
            c: z.columns(0, n + nk).into_owned(),
            d: z.columns(n + nk, nw).into_owned(),
            domain: self.domain,
        })
    }
}

/// `m[r.., c..] += block`.
fn add_at(m: &mut DMatrix<f64>, (r, c): (usize, usize), block: DMatrixView<'_, f64>) {
    let mut v = m.view_mut((r, c), block.shape());
    v += block;
}
