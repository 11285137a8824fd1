//! The tool-pivoting model of MODEL.md: scenarios, blocks, the transcription,
//! and the two problems (PlanTrajectory, SolveMpcStep).
pub mod blocks;
pub mod geometry;
pub mod holding;
pub mod limits;
pub mod mpc;

pub mod plan;
pub mod rti;
pub mod scenario;
pub mod solve;
mod state;
mod trajectory;
pub mod transcription;

pub use scenario::{pivots, Scenario, ScenarioError};
pub use solve::{ModelError, Outcome, Report, SolveOptions};
pub use state::State;
pub use trajectory::Trajectory;
