//! The control daemon's logic: who answers the controller ([`planner`]), the
//! control laws ([`controller`]) with contact re-acquisition
//! ([`approach`]), the robot's clock against ours ([`clock`]), the episode loop ([`episode`]) over any
//! [`crate::robot::Robot`], and its judge ([`verdict`]).
pub mod approach;
pub mod clock;
pub mod controller;
pub mod episode;
pub mod planner;
pub mod realtime;
pub mod verdict;

pub use controller::{ClosedLoop, Controller, ControllerKind, OpenLoop, Phase};
pub use episode::{
    calibrated_regression, run_episode, run_episode_with, EpisodeConfig, EpisodeResult, StepLog,
};
pub use planner::{InProcess, OffPaper, Planner, Step, Warm};
pub use verdict::{Cause, CauseKind, Verdict};
