//! tactool: planning and closed-loop control of tactile tool manipulation.
//!
//! Layers: `ipopt-ffi` (the solver) → [`nlp`] (blocks, exact sparse
//! derivatives) → [`model`] (MODEL.md) → [`cli`] (the binary's commands).
pub mod cli;
pub mod estimator;
pub mod model;
pub mod nlp;
pub mod report;
pub mod service;
pub mod sim;
pub mod stats;
pub mod tactile;
