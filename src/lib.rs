//! tactool: planning and closed-loop control of tactile tool manipulation.
//!
//! Layers: `ipopt-ffi` (the solver) → [`nlp`] (blocks, exact sparse
//! derivatives) → [`model`] (MODEL.md) → [`daemon`] (the control loop) over
//! [`robot`] (the robot interface), with [`sim`] (the physics plant),
//! [`tactile`] and [`estimator`]; [`wire`] (protobuf ↔ domain) and
//! [`service`] (the gRPC planner, the robot over gRPC) at the edge → [`cli`]
//! (the binary's commands).
pub mod cli;
pub mod daemon;
pub mod estimator;
pub mod model;
pub mod nlp;
pub mod paper;
pub mod report;
pub mod robot;
pub mod service;
pub mod sim;
pub mod stats;
pub mod tactile;
pub mod tools;
pub mod wire;
