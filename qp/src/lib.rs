//! Sparse convex quadratic programs
//!
//! ```text
//! min ½ xᵀHx + qᵀx   s.t.   a_lo ≤ A x ≤ a_hi,   x_lo ≤ x ≤ x_hi
//! ```
//!
//! by a primal-dual interior point (Mehrotra's predictor-corrector) on
//! [`kkt`]'s LDLᵀ: the reduced KKT system is quasi-definite, so one AMD
//! ordering serves every iteration and every later QP of the same structure.
//! - Fixed variables (`x_lo = x_hi`) are eliminated: they are the QP's
//!   parameters. [`Solver::tangent`] moves a solved QP's primal-dual solution
//!   to new parameter values and a new q along the tangent of the solution
//!   at the final barrier parameter — one back-solve with the factor the
//!   solve left: the feedback of a real-time iteration.
//! - H need not be convex: each connected component of H's free block is
//!   projected onto eigenvalues ≥ [`Settings::min_curvature`] (the QP of an
//!   SQP step needs a positive definite reduced Hessian; a per-knot block is
//!   what a transcription's Hessian of the Lagrangian is made of).
//!
//! Multipliers follow Ipopt's signs: `H x + q + Aᵀy − z_lo + z_hi = 0`.
#![forbid(unsafe_code)]
// Parallel arrays indexed by one item or row number read clearer as loops.
#![allow(clippy::needless_range_loop)]
mod ipm;
mod project;
mod structure;

pub use ipm::{Solver, Tangent};
pub use structure::MAX_COMPONENT;

/// A bound with |value| at or beyond this is no bound (Ipopt's convention).
pub const INFINITY: f64 = 1e19;

/// The QP's data; checked by [`Qp::validate`] before every solve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Qp {
    pub n: usize,
    /// H's lower triangle (row ≥ col) as triplets; duplicates are summed.
    pub h: Vec<(usize, usize, f64)>,
    pub q: Vec<f64>,
    /// A (`a_lo.len()` rows) as triplets; duplicates are summed.
    pub a: Vec<(usize, usize, f64)>,
    pub a_lo: Vec<f64>,
    pub a_hi: Vec<f64>,
    pub x_lo: Vec<f64>,
    pub x_hi: Vec<f64>,
}

impl Qp {
    pub fn rows(&self) -> usize {
        self.a_lo.len()
    }

    /// Sizes, indices, finiteness and `lo ≤ hi`; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        let m = self.rows();
        let dim = |what, expected: usize, got: usize| {
            (expected != got).then_some(Error::Dimension {
                what,
                expected,
                got,
            })
        };
        if let Some(e) = dim("q", self.n, self.q.len())
            .or_else(|| dim("a_hi", m, self.a_hi.len()))
            .or_else(|| dim("x_lo", self.n, self.x_lo.len()))
            .or_else(|| dim("x_hi", self.n, self.x_hi.len()))
        {
            return Err(e);
        }
        for (field, t, rows) in [("h", &self.h, self.n), ("a", &self.a, m)] {
            for (entry, &(r, c, v)) in t.iter().enumerate() {
                if r >= rows || c >= self.n || (field == "h" && r < c) {
                    return Err(Error::Index { field, entry, r, c });
                }
                if !v.is_finite() {
                    return Err(Error::NotFinite { field, entry });
                }
            }
        }
        if let Some(entry) = self.q.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotFinite { field: "q", entry });
        }
        for (field, lo, hi) in [
            ("a_lo", &self.a_lo, &self.a_hi),
            ("x_lo", &self.x_lo, &self.x_hi),
        ] {
            for (entry, (l, h)) in lo.iter().zip(hi).enumerate() {
                if l.is_nan() || h.is_nan() || l > h || *l >= INFINITY || *h <= -INFINITY {
                    return Err(Error::Bounds { field, entry });
                }
            }
        }
        Ok(())
    }
}

/// How the interior point runs; checked by [`Settings::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Converged when the scaled residuals and the barrier μ are below it
    /// (default 1e-8).
    pub tol: f64,
    pub max_iter: usize,
    /// Eigenvalue floor of H's free block (default 1e-8).
    pub min_curvature: f64,
    /// Fraction of the way to the boundary a step may go (default 0.995).
    pub to_boundary: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Settings {
    /// The defaults, for a `const` that changes one field.
    pub const DEFAULT: Self = Self {
        tol: 1e-8,
        max_iter: 60,
        min_curvature: 1e-8,
        to_boundary: 0.995,
    };

    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value| Err(Error::Setting { field, value });
        if !(self.tol > 0.0 && self.tol < 1.0) {
            return bad("tol", self.tol);
        }
        if self.max_iter == 0 {
            return bad("max_iter", 0.0);
        }
        if !(self.min_curvature > 0.0 && self.min_curvature < 1.0) {
            return bad("min_curvature", self.min_curvature);
        }
        if !(self.to_boundary > 0.5 && self.to_boundary < 1.0) {
            return bad("to_boundary", self.to_boundary);
        }
        Ok(())
    }
}

/// A solved QP.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Solution {
    pub x: Vec<f64>,
    /// Row multipliers (Ipopt's signs, see the crate's doc).
    pub y: Vec<f64>,
    pub z_lo: Vec<f64>,
    pub z_hi: Vec<f64>,
    pub iterations: usize,
    /// Components of H's free block that had an eigenvalue raised.
    pub projected: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error("settings: {field} = {value}: out of range")]
    Setting { field: &'static str, value: f64 },
    #[error("{what} has length {got}, expected {expected}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{field}[{entry}] = ({r}, {c}) is outside the QP (or above H's diagonal)")]
    Index {
        field: &'static str,
        entry: usize,
        r: usize,
        c: usize,
    },
    #[error("{field}[{entry}] is not finite")]
    NotFinite { field: &'static str, entry: usize },
    #[error("{field}[{entry}]: the bounds are crossed, NaN or both infinite on one side")]
    Bounds { field: &'static str, entry: usize },
    #[error("a component of H's free block couples {0} variables (at most {MAX_COMPONENT})")]
    Component(usize),
    #[error("no convergence in {0} iterations")]
    MaxIterations(usize),
    #[error("the step vanished at iteration {0} (infeasible or degenerate)")]
    Stalled(usize),
    #[error("tangent: {0}")]
    Tangent(&'static str),
    #[error("internal: {0}")]
    Internal(&'static str),
    #[error(transparent)]
    Kkt(#[from] kkt::Error),
}
