//! The control daemon's logic: who answers the controller ([`planner`]),
//! contact re-acquisition ([`approach`]) and the episode loop
//! ([`episode`]) over any [`crate::robot::Robot`].
pub mod approach;
pub mod episode;
pub mod planner;

pub use episode::{run, run_with, Controller, EpisodeConfig, EpisodeResult, StepLog};
pub use planner::{InProcess, Planner, Step, Warm};
