//! Sparse LDLᵀ for the KKT systems of an interior-point method.
//!
//! The matrix is symmetric, given once as a pattern of triplets (either
//! triangle, duplicates summed), then refactored with new values many times.
//! - [`Analysis`]: once per pattern — an AMD fill-reducing ordering (or the
//!   natural one when it fills less), the elimination tree, the factor's
//!   structure, where each triplet lands, and the factor's schedule: each
//!   column's Schur-complement updates as a flat list (our KKT systems'
//!   columns of L hold 2 to 3 entries, so loops per column and per row of
//!   L cost more than their arithmetic; the numeric phase walks no tree).
//! - [`Factor`]: per matrix — a right-looking LDLᵀ without pivoting of the
//!   *quasi-definite* matrix `A + diag(σ_i ε)`, where σ_i = +1 on primal rows
//!   and −1 on constraint rows (the [`Analysis`]'s signs). A quasi-definite
//!   matrix has an LDLᵀ for every symmetric ordering, so the ordering can be
//!   chosen for sparsity alone. The regularisation is undone by iterative
//!   refinement against `A` itself in [`Factor::solve`], unless the caller
//!   refines against its own system ([`Settings::check_residual`]: Ipopt
//!   and the `qp` crate both do).
//! - The inertia is read off D (Sylvester's law): exact for the regularised
//!   matrix, and so for `A` whenever no eigenvalue of `A` is within ε of 0.
//!   Pivots below the tolerance are reported as zero eigenvalues (singular).
//!
//! Safe Rust only; `ipopt-ffi` plugs it into Ipopt through MA27's interface.
#![forbid(unsafe_code)]
mod analysis;
mod factor;

pub use analysis::{Analysis, Ordering};
pub use factor::{Factor, Inertia, Refinement};

/// Numerical settings, validated by [`Settings::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// ε of the quasi-definite regularisation `A + diag(σ_i ε)` (default 1e-10).
    pub static_reg: f64,
    /// A pivot with |d| ≤ `pivot_tol` counts as a zero eigenvalue (default
    /// 1e-14). Absolute, not relative to max|A_ij|: interior-point systems
    /// carry huge barrier diagonals whose rows leave the others' pivots
    /// small but exact; a regularised pivot is at least ε in exact arithmetic
    /// while the primal block is positive semi-definite.
    pub pivot_tol: f64,
    /// At most this many refinement steps per solve (default 10).
    pub max_refine: usize,
    /// Whether a solve computes its residual at all (default true): without
    /// it there is no refinement and [`Refinement::residual`] is NaN. For a
    /// caller that recomputes its own residuals from scratch each time (an
    /// interior point's iterations; Ipopt's refinement of each solve against
    /// its whole primal-dual system), the check costs as much as the
    /// triangular solves and changes nothing.
    pub check_residual: bool,
    /// Refinement stops once ‖b − Ax‖∞ ≤ `refine_tol` · (‖A‖∞‖x‖∞ + ‖b‖∞)
    /// (default 1e-15).
    pub refine_tol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            static_reg: 1e-10,
            pivot_tol: 1e-14,
            max_refine: 10,
            refine_tol: 1e-15,
            check_residual: true,
        }
    }
}

impl Settings {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field: &'static str, value: f64| Error::Setting { field, value };
        if !(self.static_reg >= 0.0 && self.static_reg < 1.0) {
            return Err(bad("static_reg", self.static_reg));
        }
        if !(self.pivot_tol >= 0.0 && self.pivot_tol < 1.0) {
            return Err(bad("pivot_tol", self.pivot_tol));
        }
        if !(self.refine_tol >= 0.0 && self.refine_tol < 1.0) {
            return Err(bad("refine_tol", self.refine_tol));
        }
        Ok(())
    }
}

/// What can go wrong; each variant says where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error("settings: {field} = {value}: out of range")]
    Setting { field: &'static str, value: f64 },
    #[error("triplet {entry}: ({row}, {col}) is outside a {n}×{n} matrix")]
    IndexOutOfRange {
        entry: usize,
        row: usize,
        col: usize,
        n: usize,
    },
    #[error("{what} has length {got}, expected {expected}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("value {entry} of the matrix is not finite ({value})")]
    NotFinite { entry: usize, value: f64 },
    #[error("the right-hand side has a non-finite entry at {0}")]
    RhsNotFinite(usize),
    #[error("the matrix has not been factored")]
    NotFactored,
    #[error("AMD ordering failed ({0})")]
    Ordering(String),
    #[error("the matrix is too large ({0} non-zeros in the factor)")]
    TooLarge(usize),
    #[error("symbolic factorization: {0}")]
    Symbolic(String),
}
