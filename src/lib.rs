//! tactool: planning and closed-loop control of tactile tool manipulation.
//!
//! Layers: `ipopt-ffi` (the solver) → [`nlp`] (blocks, exact sparse
//! derivatives) → [`model`] (MODEL.md) → [`service`] (the gRPC planner),
//! [`daemon`] (the control loop) over [`robot`] (the robot interface), with
//! [`sim`] (the physics plant), [`tactile`] and [`estimator`] → [`cli`]
//! (the binary's commands).
pub mod cli;
pub mod daemon;
pub mod estimator;
pub mod model;
pub mod nlp;
pub mod report;
pub mod robot;
pub mod service;
pub mod sim;
pub mod stats;
pub mod tactile;
