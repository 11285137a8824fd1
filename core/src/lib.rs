//! tactool's core: everything between the solver and the wire.
//!
//! Layers: `ipopt-ffi` (the solver) → [`nlp`] (blocks, exact sparse
//! derivatives) → [`model`] (MODEL.md: PlanTrajectory, SolveMpcStep) →
//! [`daemon`] (the control loop and its [`daemon::ControllerConfig`]) over
//! [`robot`] (the robot interface), with [`sim`] (the rapier2d plant),
//! [`tactile`] (the pads and θ_S) and [`estimator`] (θ_O from the history);
//! [`report`] draws what they produce.
#![forbid(unsafe_code)]
pub mod daemon;
pub mod estimator;
pub mod model;
pub mod nlp;
pub mod report;
pub mod robot;
pub mod sim;
pub mod stats;
pub mod tactile;
