//! tactool: planning and closed-loop control of tactile tool manipulation.
//!
//! The crates, from the solver up: `ipopt-ffi` (all `unsafe`), `kkt` (our
//! LDLᵀ), `tactool-core` (nlp → model → estimator, tactile, sim, robot →
//! daemon), `tactool-service` (wire, gRPC), `tactool-lab` (the paper's
//! experiments and benches); this crate is the `tactool` binary's commands
//! ([`cli`]) and re-exports the three under one name.
#![forbid(unsafe_code)]
pub mod cli;

pub use tactool_core::{daemon, estimator, model, nlp, report, robot, sim, stats, tactile};
pub use tactool_lab::{children, grpc_bench, paper, progress, realtime_bench, solver_bench, tools};
pub use tactool_service::{service, wire};
