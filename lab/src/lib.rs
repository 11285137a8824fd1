//! tactool's lab: the experiments that judge the product, apart from it.
//! [`paper`] (the paper's Tables I–II and harder cells on the plant, the
//! figures, the library sweep, their reports), [`solver_bench`] (our solves
//! beside the CasADi peers), [`realtime_bench`] (planner, real-time robot
//! and daemon as three processes), [`grpc_bench`] (SolveMpcStep over gRPC
//! against in process, ghz throughput), [`children`] and [`progress`] (a
//! bench's items in child processes, its progress line) and [`tools`] (the
//! external programs they start). The core and the service do not depend on
//! it; the `tactool` binary's `bench` commands parse their flags and call it.
#![forbid(unsafe_code)]
pub mod children;
pub mod grpc_bench;
pub mod paper;
pub mod progress;
pub mod realtime_bench;
pub mod solver_bench;
pub mod tools;

// The modules the code above uses under `crate::` names.
use tactool_core::{daemon, model, report, robot, sim, stats, tactile};
use tactool_service::{service, wire};
