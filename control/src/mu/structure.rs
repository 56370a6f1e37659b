//! The block structure of Δ: which inputs and outputs of `M` each uncertainty block closes.
//!
//! `M` maps the loop's inputs `w` (what the blocks feed back) to its outputs `z` (what the blocks see):
//! `z = M w`, `w = Δ z`, `Δ = diag(Δ₁, …, Δ_k)`. Block `k` takes `outputs` rows of `z` and gives `inputs`
//! entries of `w`, in order; so `M` has Σ outputs rows and Σ inputs columns. Scalar blocks (real or
//! complex) are 1×1 and not repeated: the joint's LFT (`mu::joint`) needs each parameter once. Full blocks
//! are complex and may be non-square (the performance block of robust performance, from the weighted
//! errors to the exogenous inputs). No repeated scalars and no numerics here: the bounds live in
//! `mu::upper` and `mu::lower`.

use nalgebra::DMatrix;
use num_complex::Complex64;

/// A complex matrix (`M` at one frequency, or a Δ).
pub type CMatrix = DMatrix<Complex64>;

/// What one block of Δ is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockKind {
    /// A real scalar δ ∈ [−1, 1] (a physical parameter). The bounds of this module treat it as complex
    /// (an upper bound on the real μ; `mu::lower::real_lower_bound` bounds the real μ from below).
    RealScalar,
    /// A complex scalar δ, |δ| ≤ 1.
    ComplexScalar,
    /// A full complex block, σ̄(Δ_k) ≤ 1, mapping `outputs` entries of `z` to `inputs` entries of `w`.
    ComplexFull {
        /// Rows of `M` (entries of `z`) the block reads.
        outputs: usize,
        /// Columns of `M` (entries of `w`) the block drives.
        inputs: usize,
    },
}

/// Why a structure or a matrix was rejected.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MuError {
    /// The structure has no blocks, or a full block has a zero dimension.
    #[error("the block structure is empty or has a block of size zero")]
    EmptyStructure,
    /// `M`'s shape does not match the structure.
    #[error("M is {rows}x{cols}, the structure needs {want_rows}x{want_cols}")]
    Shape {
        /// Rows of M.
        rows: usize,
        /// Columns of M.
        cols: usize,
        /// Σ outputs of the blocks.
        want_rows: usize,
        /// Σ inputs of the blocks.
        want_cols: usize,
    },
    /// `M` has an entry that is not finite (a frequency on a pole).
    #[error("M has a non-finite entry")]
    NotFinite,
    /// A singular value decomposition or eigenvalue iteration did not converge.
    #[error("the decomposition did not converge")]
    NoConvergence,
}

/// The block structure of Δ, in the order the blocks sit on the diagonal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Structure {
    blocks: Vec<BlockKind>,
}

impl Structure {
    /// A structure from its blocks.
    ///
    /// # Errors
    /// [`MuError::EmptyStructure`] for no block or a full block with a zero dimension.
    pub fn new(blocks: Vec<BlockKind>) -> Result<Self, MuError> {
        let empty = blocks.is_empty()
            || blocks.iter().any(
                |b| matches!(b, BlockKind::ComplexFull { outputs, inputs } if *outputs == 0 || *inputs == 0),
            );
        if empty {
            return Err(MuError::EmptyStructure);
        }
        Ok(Self { blocks })
    }

    /// The blocks.
    #[must_use]
    pub fn blocks(&self) -> &[BlockKind] {
        &self.blocks
    }

    /// `(outputs, inputs)` of block `k`: the rows of `z` it reads, the entries of `w` it drives.
    #[must_use]
    pub fn dims(kind: BlockKind) -> (usize, usize) {
        match kind {
            BlockKind::RealScalar | BlockKind::ComplexScalar => (1, 1),
            BlockKind::ComplexFull { outputs, inputs } => (outputs, inputs),
        }
    }

    /// Row ranges (into `z`) and column ranges (into `w`) of every block, as `(row0, rows, col0, cols)`.
    #[must_use]
    pub fn ranges(&self) -> Vec<(usize, usize, usize, usize)> {
        let mut out = Vec::with_capacity(self.blocks.len());
        let (mut r, mut c) = (0, 0);
        for &b in &self.blocks {
            let (rows, cols) = Self::dims(b);
            out.push((r, rows, c, cols));
            r += rows;
            c += cols;
        }
        out
    }

    /// Σ outputs and Σ inputs: the shape `M` must have.
    #[must_use]
    pub fn shape(&self) -> (usize, usize) {
        self.blocks
            .iter()
            .map(|&b| Self::dims(b))
            .fold((0, 0), |(r, c), (br, bc)| (r + br, c + bc))
    }

    /// Checks `M` against the structure.
    ///
    /// # Errors
    /// [`MuError::Shape`] or [`MuError::NotFinite`].
    pub fn check(&self, m: &CMatrix) -> Result<(), MuError> {
        let (want_rows, want_cols) = self.shape();
        if m.nrows() != want_rows || m.ncols() != want_cols {
            return Err(MuError::Shape {
                rows: m.nrows(),
                cols: m.ncols(),
                want_rows,
                want_cols,
            });
        }
        if m.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(MuError::NotFinite);
        }
        Ok(())
    }

    /// Whether every block is a real scalar (robust stability against parameters only).
    #[must_use]
    pub fn all_real(&self) -> bool {
        self.blocks.iter().all(|b| *b == BlockKind::RealScalar)
    }
}
