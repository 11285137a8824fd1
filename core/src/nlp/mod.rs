//! The NLP layer: constraints and costs written once, per block, generic over
//! num-dual's [`DualNum`]; exact sparse Jacobians and Hessians of the
//! Lagrangian assembled from them (see [`Nlp`]).
//!
//! A *block* is a small function of a few variables (a knot's statics and
//! cones, the rate limit between two knots, a knot's cost). Evaluated with
//! `f64` it gives values, with `DualSVec64` a Jacobian in one pass, with
//! `HyperDualSVec64<NV, N>` up to four Hessian columns per pass.
mod assembly;
mod derivatives;
pub mod sqp;

pub use assembly::{Nlp, NlpBuilder};
pub use derivatives::{block_hessian, block_jacobian};
pub use num_dual::DualNum;

/// A scalar that blocks are generic over: `f64` or one of num-dual's duals.
pub trait Scalar: DualNum<Primitive = f64> + Copy {}
impl<D: DualNum<Primitive = f64> + Copy> Scalar for D {}

/// A vector function of `NV` local variables with [`Block::outputs`] values.
pub trait Block<const NV: usize> {
    /// Number of values (constraint rows; 1 for a cost term).
    fn outputs(&self) -> usize;
    /// Writes the block's values at `z` into `out` (length `outputs()`).
    fn eval<D: Scalar>(&self, z: &[D; NV], out: &mut [D]);
    /// Whether `other` has this block's sparsity, so that its structure need
    /// not be probed again (no by default).
    fn same_structure(&self, _other: &Self) -> bool
    where
        Self: Sized,
    {
        false
    }
}
