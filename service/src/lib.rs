//! tactool's wire: [`wire`] (the protobuf API, generated from `proto/`, and
//! every conversion to and from the core's types) and [`service`] (the gRPC
//! Planner server over worker processes, its clients, the robot over gRPC).
//! It depends on the core only.
#![forbid(unsafe_code)]
pub mod service;
pub mod wire;

// The core's modules under the names the code above uses (`crate::model`, …).
use tactool_core::{daemon, model, robot, sim, tactile};
