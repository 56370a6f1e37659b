//! Small state-space toolkit on nalgebra, for analysis and tests (startup/offline code: allocates).
//!
//! Closed loops of K_r with the joint plant are built here by interconnecting state-space models, never by
//! multiplying polynomials: the products put clusters of poles next to `s = 0` / `z = 1` whose coefficients
//! no longer determine them (`paper-notes.md`). What it offers:
//! - realizations of a [`TransferFunction`] (controllable and observable canonical forms) and of a
//!   [`DiscreteController`] (exactly the realization that runs, as `z`-domain matrices),
//! - zero-order-hold discretization through the matrix exponential of the augmented matrix
//!   `[[A, B], [0, 0]]·T`,
//! - series and negative-feedback interconnection, and the unity-feedback loop with the loop signals as
//!   outputs,
//! - poles, frequency response `C (sI − A)⁻¹ B + D`, and simulation (step responses).
//!
//! It deliberately does not do design (no synthesis, no margins: the design tool computes those from these
//! pieces) and is not used per cycle.

use nalgebra::{DMatrix, DVector, Schur};
use num_complex::Complex64;

use crate::discrete::DiscreteController;
use crate::tf::TransferFunction;

/// Whether a model is continuous (`ẋ = Ax + Bu`) or discrete (`x[k+1] = Ax[k] + Bu[k]`, period in s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// Continuous time.
    Continuous,
    /// Discrete time with the given sample period.
    Discrete {
        /// Sample period, s (> 0).
        period_s: f64,
    },
}

/// Why a state-space operation failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SsError {
    /// Matrix dimensions do not fit together.
    #[error("matrix dimensions do not match ({what})")]
    Dimensions {
        /// Which check failed.
        what: &'static str,
    },
    /// The two systems are not in the same domain (or have different periods).
    #[error("systems are in different domains")]
    DomainMismatch,
    /// The operation needs a continuous (resp. discrete) system.
    #[error("wrong domain for this operation")]
    WrongDomain,
    /// The sample period is not finite and positive.
    #[error("sample period {period_s} s is not finite and positive")]
    InvalidPeriod {
        /// The rejected period, s.
        period_s: f64,
    },
    /// The feedback loop is algebraically ill-posed (`I + D1 D2` singular).
    #[error("feedback interconnection is ill-posed (I + D1 D2 is singular)")]
    IllPosed,
    /// The eigenvalue iteration did not converge.
    #[error("eigenvalue iteration did not converge")]
    NoConvergence,
    /// Input or output index out of range.
    #[error("channel index out of range")]
    Channel,
    /// The transfer function of a realization was rejected.
    #[error("transfer function: {0}")]
    Tf(#[from] crate::tf::TfError),
}

/// A linear time-invariant model `(A, B, C, D)` with `n` states, `m` inputs and `p` outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSpace {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    domain: Domain,
}

impl StateSpace {
    /// Builds a model after checking dimensions (`A` n×n, `B` n×m, `C` p×n, `D` p×m).
    ///
    /// # Errors
    /// [`SsError::Dimensions`] or [`SsError::InvalidPeriod`].
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        domain: Domain,
    ) -> Result<Self, SsError> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(SsError::Dimensions {
                what: "A is not square",
            });
        }
        if b.nrows() != n || c.ncols() != n {
            return Err(SsError::Dimensions {
                what: "B rows / C columns differ from the state dimension",
            });
        }
        if d.nrows() != c.nrows() || d.ncols() != b.ncols() {
            return Err(SsError::Dimensions {
                what: "D is not outputs × inputs",
            });
        }
        if let Domain::Discrete { period_s } = domain
            && !(period_s.is_finite() && period_s > 0.0)
        {
            return Err(SsError::InvalidPeriod { period_s });
        }
        Ok(Self { a, b, c, d, domain })
    }

    /// Controllable canonical form of a continuous SISO transfer function.
    #[must_use]
    pub fn controllable(tf: &TransferFunction) -> Self {
        let (r, d0) = strictly_proper_part(tf);
        let den = tf.den();
        let lead = den.first().copied().unwrap_or(1.0);
        let n = tf.order();
        let a = DMatrix::from_fn(n, n, |i, j| match i {
            0 => -den.get(j + 1).copied().unwrap_or(0.0) / lead,
            _ if j + 1 == i => 1.0,
            _ => 0.0,
        });
        let b = DMatrix::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
        let c = DMatrix::from_fn(1, n, |_, j| r.get(j).copied().unwrap_or(0.0));
        let d = DMatrix::from_element(1, 1, d0);
        Self {
            a,
            b,
            c,
            d,
            domain: Domain::Continuous,
        }
    }

    /// Observable canonical form (the dual of [`StateSpace::controllable`]).
    #[must_use]
    pub fn observable(tf: &TransferFunction) -> Self {
        let ctrb = Self::controllable(tf);
        Self {
            a: ctrb.a.transpose(),
            b: ctrb.c.transpose(),
            c: ctrb.b.transpose(),
            d: ctrb.d,
            domain: ctrb.domain,
        }
    }

    /// The realization that runs in [`DiscreteController::step`], as discrete matrices: each delta section
    /// (`A_δ`, `B_δ`) becomes `A = I + A_δ`, `B = B_δ`; sections in series; the gain on the output.
    #[must_use]
    pub fn from_controller(ctrl: &DiscreteController) -> Self {
        let period_s = ctrl.period_s();
        let mut sys = Self::gain_matrix(1.0, Domain::Discrete { period_s });
        for s in ctrl.sections() {
            let sec = if s.order == 2 {
                Self {
                    a: DMatrix::from_row_slice(2, 2, &[1.0 - s.a1, 1.0, -s.a0, 1.0]),
                    b: DMatrix::from_row_slice(2, 1, &[s.b1 - s.a1, s.b0 - s.a0]),
                    c: DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
                    d: DMatrix::from_element(1, 1, 1.0),
                    domain: Domain::Discrete { period_s },
                }
            } else {
                Self {
                    a: DMatrix::from_element(1, 1, 1.0 - s.a0),
                    b: DMatrix::from_element(1, 1, s.b0 - s.a0),
                    c: DMatrix::from_element(1, 1, 1.0),
                    d: DMatrix::from_element(1, 1, 1.0),
                    domain: Domain::Discrete { period_s },
                }
            };
            sys = Self::series_unchecked(&sys, &sec);
        }
        sys.c *= ctrl.gain();
        sys.d *= ctrl.gain();
        sys
    }

    /// A static SISO gain in the given domain (no states).
    #[must_use]
    pub fn gain_matrix(k: f64, domain: Domain) -> Self {
        Self {
            a: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, 1),
            c: DMatrix::zeros(1, 0),
            d: DMatrix::from_element(1, 1, k),
            domain,
        }
    }

    /// `A` (n×n).
    #[must_use]
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// `B` (n×m).
    #[must_use]
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }
    /// `C` (p×n).
    #[must_use]
    pub fn c(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// `D` (p×m).
    #[must_use]
    pub fn d(&self) -> &DMatrix<f64> {
        &self.d
    }
    /// Continuous or discrete (with period).
    #[must_use]
    pub fn domain(&self) -> Domain {
        self.domain
    }
    /// Number of states.
    #[must_use]
    pub fn states(&self) -> usize {
        self.a.nrows()
    }
    /// Number of inputs.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }
    /// Number of outputs.
    #[must_use]
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }

    /// Zero-order-hold discretization at `period_s`: `[[Ad, Bd], [0, I]] = exp([[A, B], [0, 0]]·T)`, exact
    /// for inputs held constant over each sample.
    ///
    /// # Errors
    /// [`SsError::WrongDomain`] for a discrete model, [`SsError::InvalidPeriod`].
    pub fn zoh(&self, period_s: f64) -> Result<Self, SsError> {
        if self.domain != Domain::Continuous {
            return Err(SsError::WrongDomain);
        }
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(SsError::InvalidPeriod { period_s });
        }
        let (n, m) = (self.states(), self.inputs());
        let mut aug = DMatrix::zeros(n + m, n + m);
        aug.view_mut((0, 0), (n, n)).copy_from(&(&self.a * period_s));
        aug.view_mut((0, n), (n, m)).copy_from(&(&self.b * period_s));
        let e = aug.exp();
        Ok(Self {
            a: e.view((0, 0), (n, n)).into_owned(),
            b: e.view((0, n), (n, m)).into_owned(),
            c: self.c.clone(),
            d: self.d.clone(),
            domain: Domain::Discrete { period_s },
        })
    }

    /// `next ∘ self`: the outputs of `self` drive the inputs of `next`.
    ///
    /// # Errors
    /// [`SsError::DomainMismatch`], or [`SsError::Dimensions`] if `self.outputs() != next.inputs()`.
    pub fn series(&self, next: &Self) -> Result<Self, SsError> {
        if self.domain != next.domain {
            return Err(SsError::DomainMismatch);
        }
        if self.outputs() != next.inputs() {
            return Err(SsError::Dimensions {
                what: "series: outputs of the first ≠ inputs of the second",
            });
        }
        Ok(Self::series_unchecked(self, next))
    }

    fn series_unchecked(first: &Self, next: &Self) -> Self {
        let (n1, n2) = (first.states(), next.states());
        let (m, p) = (first.inputs(), next.outputs());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&first.a);
        a.view_mut((n1, 0), (n2, n1)).copy_from(&(&next.b * &first.c));
        a.view_mut((n1, n1), (n2, n2)).copy_from(&next.a);
        let mut b = DMatrix::zeros(n1 + n2, m);
        b.view_mut((0, 0), (n1, m)).copy_from(&first.b);
        b.view_mut((n1, 0), (n2, m)).copy_from(&(&next.b * &first.d));
        let mut c = DMatrix::zeros(p, n1 + n2);
        c.view_mut((0, 0), (p, n1)).copy_from(&(&next.d * &first.c));
        c.view_mut((0, n1), (p, n2)).copy_from(&next.c);
        let d = &next.d * &first.d;
        Self {
            a,
            b,
            c,
            d,
            domain: first.domain,
        }
    }

    /// Negative feedback `u₁ = r − y₂`, `y₂ = back(y₁)`: input `r`, output `y₁` of `self`.
    ///
    /// # Errors
    /// [`SsError::DomainMismatch`], [`SsError::Dimensions`], [`SsError::IllPosed`].
    pub fn feedback(&self, back: &Self) -> Result<Self, SsError> {
        if self.domain != back.domain {
            return Err(SsError::DomainMismatch);
        }
        if self.outputs() != back.inputs() || back.outputs() != self.inputs() {
            return Err(SsError::Dimensions {
                what: "feedback: loop channels do not match",
            });
        }
        let (n1, n2) = (self.states(), back.states());
        let (m, p) = (self.inputs(), self.outputs());
        // y1 = E (C1 x1 − D1 C2 x2 + D1 r), E = (I + D1 D2)⁻¹;  u1 = r − C2 x2 − D2 y1.
        let e = (DMatrix::identity(p, p) + &self.d * &back.d)
            .try_inverse()
            .ok_or(SsError::IllPosed)?;
        let y_x1 = &e * &self.c;
        let y_x2 = -(&e * &self.d * &back.c);
        let y_r = &e * &self.d;
        let u_x1 = -(&back.d * &y_x1);
        let u_x2 = -(&back.c) - &back.d * &y_x2;
        let u_r = DMatrix::identity(m, m) - &back.d * &y_r;
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1))
            .copy_from(&(&self.a + &self.b * &u_x1));
        a.view_mut((0, n1), (n1, n2)).copy_from(&(&self.b * &u_x2));
        a.view_mut((n1, 0), (n2, n1)).copy_from(&(&back.b * &y_x1));
        a.view_mut((n1, n1), (n2, n2))
            .copy_from(&(&back.a + &back.b * &y_x2));
        let mut b = DMatrix::zeros(n1 + n2, m);
        b.view_mut((0, 0), (n1, m)).copy_from(&(&self.b * &u_r));
        b.view_mut((n1, 0), (n2, m)).copy_from(&(&back.b * &y_r));
        let mut c = DMatrix::zeros(p, n1 + n2);
        c.view_mut((0, 0), (p, n1)).copy_from(&y_x1);
        c.view_mut((0, n1), (p, n2)).copy_from(&y_x2);
        Ok(Self {
            a,
            b,
            c,
            d: y_r,
            domain: self.domain,
        })
    }

    /// The unity-feedback loop `e = r − y`, `u = K e`, `y = G (u + d)` of a SISO `plant` G and `controller`
    /// K. Inputs `[r, d]` (reference; disturbance added at the plant input, in plant-input units), outputs
    /// `[y, u, e]`. So `T_yr` is (0, 0), `T_ur` (1, 0), `T_ed` (2, 1) (= −G/(1 + KG)).
    ///
    /// # Errors
    /// [`SsError::DomainMismatch`], [`SsError::Dimensions`] (not SISO), [`SsError::IllPosed`].
    pub fn unity_feedback(plant: &Self, controller: &Self) -> Result<Self, SsError> {
        if plant.domain != controller.domain {
            return Err(SsError::DomainMismatch);
        }
        if [
            plant.inputs(),
            plant.outputs(),
            controller.inputs(),
            controller.outputs(),
        ] != [1; 4]
        {
            return Err(SsError::Dimensions {
                what: "unity_feedback needs SISO plant and controller",
            });
        }
        let (ng, nk) = (plant.states(), controller.states());
        let dg = plant.d.get((0, 0)).copied().unwrap_or(0.0);
        let dk = controller.d.get((0, 0)).copied().unwrap_or(0.0);
        // y = Cg xg + Dg (u + d), u = Ck xk + Dk (r − y)  ⇒  y (1 + Dg Dk) = Cg xg + Dg Ck xk + Dg Dk r + Dg
        // d.
        let den = 1.0 + dg * dk;
        if den == 0.0 {
            return Err(SsError::IllPosed);
        }
        let n = ng + nk;
        // Each loop signal as a row over [xg | xk | r d].
        let row = |xg: &DMatrix<f64>, xk: &DMatrix<f64>, r: f64, d: f64| {
            let mut out = DMatrix::zeros(1, n + 2);
            out.view_mut((0, 0), (1, ng)).copy_from(xg);
            out.view_mut((0, ng), (1, nk)).copy_from(xk);
            out.view_mut((0, n), (1, 2))
                .copy_from(&DMatrix::from_row_slice(1, 2, &[r, d]));
            out
        };
        let y_row = row(
            &(&plant.c / den),
            &(&controller.c * (dg / den)),
            dg * dk / den,
            dg / den,
        );
        let e_row = row(&DMatrix::zeros(1, ng), &DMatrix::zeros(1, nk), 1.0, 0.0) - &y_row;
        let u_row = &e_row * dk + row(&DMatrix::zeros(1, ng), &controller.c, 0.0, 0.0);
        // The plant's input is u + d.
        let up_row = &u_row + row(&DMatrix::zeros(1, ng), &DMatrix::zeros(1, nk), 0.0, 1.0);
        let mut full = DMatrix::zeros(n, n + 2);
        full.view_mut((0, 0), (ng, ng)).copy_from(&plant.a);
        full.view_mut((ng, ng), (nk, nk)).copy_from(&controller.a);
        let plant_part = full.view((0, 0), (ng, n + 2)) + &plant.b * &up_row;
        let ctrl_part = full.view((ng, 0), (nk, n + 2)) + &controller.b * &e_row;
        full.view_mut((0, 0), (ng, n + 2)).copy_from(&plant_part);
        full.view_mut((ng, 0), (nk, n + 2)).copy_from(&ctrl_part);
        let a = full.view((0, 0), (n, n)).into_owned();
        let b = full.view((0, n), (n, 2)).into_owned();
        let mut out = DMatrix::zeros(3, n + 2);
        out.row_mut(0).copy_from(&y_row);
        out.row_mut(1).copy_from(&u_row);
        out.row_mut(2).copy_from(&e_row);
        let c = out.view((0, 0), (3, n)).into_owned();
        let d = out.view((0, n), (3, 2)).into_owned();
        Ok(Self {
            a,
            b,
            c,
            d,
            domain: plant.domain,
        })
    }

    /// Eigenvalues of `A` (rad/s for continuous, `z` for discrete).
    ///
    /// # Errors
    /// [`SsError::NoConvergence`].
    pub fn poles(&self) -> Result<Vec<Complex64>, SsError> {
        if self.states() == 0 {
            return Ok(Vec::new());
        }
        let schur = Schur::try_new(self.a.clone(), f64::EPSILON, 10_000).ok_or(SsError::NoConvergence)?;
        Ok(schur.complex_eigenvalues().iter().copied().collect())
    }

    /// Transfer from `input` to `output` at the complex point `x` (`s` or `z`): `C (xI − A)⁻¹ B + D`.
    /// Non-finite at a pole.
    ///
    /// # Errors
    /// [`SsError::Channel`] for an index out of range.
    pub fn eval(&self, output: usize, input: usize, x: Complex64) -> Result<Complex64, SsError> {
        if output >= self.outputs() || input >= self.inputs() {
            return Err(SsError::Channel);
        }
        let d = Complex64::new(self.d.get((output, input)).copied().unwrap_or(0.0), 0.0);
        if self.states() == 0 {
            return Ok(d);
        }
        let to_c = |v: &f64| Complex64::new(*v, 0.0);
        let n = self.states();
        let m = DMatrix::<Complex64>::identity(n, n) * x - self.a.map(|v| Complex64::new(v, 0.0));
        let rhs: DVector<Complex64> = self.b.column(input).iter().map(to_c).collect::<Vec<_>>().into();
        let nan = Complex64::new(f64::NAN, f64::NAN);
        let Some(sol) = m.lu().solve(&rhs) else {
            return Ok(nan);
        };
        let y: Complex64 = sol
            .iter()
            .zip(self.c.row(output).iter())
            .map(|(s, c)| s * c)
            .sum();
        Ok(y + d)
    }

    /// Every transfer at the complex point `x` at once: `C (xI − A)⁻¹ B + D` (outputs × inputs). Non-finite
    /// at a pole.
    ///
    /// # Errors
    /// None today; `Result` like [`StateSpace::eval`].
    pub fn response(&self, x: Complex64) -> Result<DMatrix<Complex64>, SsError> {
        let to_c = |v: &f64| Complex64::new(*v, 0.0);
        let d = self.d.map(|v| to_c(&v));
        if self.states() == 0 {
            return Ok(d);
        }
        let n = self.states();
        let m = DMatrix::<Complex64>::identity(n, n) * x - self.a.map(|v| to_c(&v));
        let b = self.b.map(|v| to_c(&v));
        let Some(sol) = m.lu().solve(&b) else {
            return Ok(DMatrix::from_element(
                self.outputs(),
                self.inputs(),
                Complex64::new(f64::NAN, f64::NAN),
            ));
        };
        Ok(self.c.map(|v| to_c(&v)) * sol + d)
    }

    /// Simulates a discrete model from zero state; `inputs[k]` is the input vector at sample k. Returns the
    /// outputs at every sample.
    ///
    /// # Errors
    /// [`SsError::WrongDomain`] for a continuous model (discretize with [`StateSpace::zoh`] first),
    /// [`SsError::Dimensions`] for an input of the wrong length.
    pub fn simulate(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>, SsError> {
        if self.domain == Domain::Continuous {
            return Err(SsError::WrongDomain);
        }
        let mut x = DVector::zeros(self.states());
        let mut out = Vec::with_capacity(inputs.len());
        for u in inputs {
            if u.len() != self.inputs() {
                return Err(SsError::Dimensions {
                    what: "simulate: input length",
                });
            }
            out.push(&self.c * &x + &self.d * u);
            x = &self.a * &x + &self.b * u;
        }
        Ok(out)
    }

    /// Unit step on `input` for `samples` samples of a discrete model; returns every output at each sample.
    ///
    /// # Errors
    /// As [`StateSpace::simulate`], plus [`SsError::Channel`].
    pub fn step_response(&self, input: usize, samples: usize) -> Result<Vec<DVector<f64>>, SsError> {
        if input >= self.inputs() {
            return Err(SsError::Channel);
        }
        let u = DVector::from_fn(self.inputs(), |i, _| if i == input { 1.0 } else { 0.0 });
        self.simulate(&vec![u; samples])
    }
}

/// Splits `N/D` into `R/D + d0` with `deg R < deg D`; returns `R`'s coefficients (length `deg D`, descending,
/// for a monic `D`) and `d0`.
fn strictly_proper_part(tf: &TransferFunction) -> (Vec<f64>, f64) {
    let den = tf.den();
    let lead = den.first().copied().unwrap_or(1.0);
    let n = tf.order();
    let mut num = vec![0.0; n + 1 - tf.num().len().min(n + 1)];
    num.extend(tf.num().iter().map(|c| c / lead));
    let d0 = num.first().copied().unwrap_or(0.0);
    let r = num
        .iter()
        .zip(den)
        .skip(1)
        .map(|(nc, dc)| nc - d0 * dc / lead)
        .collect();
    (r, d0)
}

mod lft;
#[cfg(test)]
mod tests;
mod to_tf;
