//! A safe Rust wrapper over Ipopt's C interface (`IpStdCInterface.h`).
//!
//! All `unsafe` code of the project lives in this crate. The wrapper:
//! - takes a [`Problem`] (sizes, bounds, sparsity given once, callbacks);
//! - takes typed options and reports Ipopt's own message when one is rejected;
//! - warm-starts from primal *and* dual values ([`StartingPoint`]);
//! - can stop a solve between iterations (deadline, cancellation flag, or a
//!   user callback) and says why it stopped;
//! - catches panics in callbacks: the solve ends with [`StopReason::Panic`],
//!   nothing unwinds through C;
//! - factors the KKT systems with MUMPS or with our own LDLᵀ (crate `kkt`,
//!   plugged in through MA27's interface; [`LinearSolver`]);
//! - serialises solves process-wide. Ipopt 3.11 with Debian's sequential MUMPS
//!   is not thread-safe (two concurrent solves in one process crash), so a
//!   second thread calling [`Solver::solve`] waits for the first. For
//!   parallelism, run several processes.
//!
//! Builds against Ipopt 3.11 (Debian 12) and 3.14 (Debian 13).
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

mod hsllib;
mod ma27;
mod problem;
mod solver;
mod status;
mod sys;
mod trampolines;

/// MA27's four routines backed by our KKT solver, for the `tactool-hsl`
/// cdylib (an Ipopt that loads HSL routines from a library calls them), and
/// the two hooks an `ipopt-ffi` solve calls in that library.
#[doc(hidden)]
pub mod hsl {
    pub use crate::ma27::{
        ma27ad, ma27bd, ma27cd, ma27id, tactool_hsl_begin_solve_v1, tactool_hsl_end_solve_v1,
    };
}
pub use problem::{Multipliers, Problem, StartingPoint};
pub use solver::{Iteration, LinearSolver, OptionValue, Solution, SolveError, Solver, StopReason};
pub use status::Status;
