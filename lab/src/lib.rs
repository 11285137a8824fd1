//! tactool's lab: the experiments that judge the product, apart from it.
//! [`paper`] (the paper's Tables I–II and harder cells on the plant, the
//! figures, the library sweep), [`grpc_bench`] (SolveMpcStep over gRPC
//! against in process, ghz throughput) and [`tools`] (the external programs
//! and child processes they start). The core and the service do not depend
//! on it.
#![forbid(unsafe_code)]
pub mod grpc_bench;
pub mod paper;
pub mod tools;

// The modules the code above uses under `crate::` names.
use tactool_core::{daemon, model, report, robot, sim, stats, tactile};
use tactool_service::{service, wire};
