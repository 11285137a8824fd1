//! The control daemon's logic: who answers the controller ([`planner`]), the
//! control laws ([`controller`]) and their settings ([`config`]) with contact re-acquisition
//! ([`approach`]), the robot's clock against ours ([`clock`]), the episode loop ([`episode`]) over any
//! [`crate::robot::Robot`], and its judge ([`verdict`]).
mod approach;
mod clock;
pub mod config;
mod controller;
mod episode;
mod planner;
mod realtime;
mod verdict;

pub use config::{ControllerConfig, MpcMode, Preset};
pub use controller::{ClosedLoop, Controller, ControllerKind, OpenLoop, Phase};
pub use episode::{
    calibrated_regression, fitted_regression, run_episode, run_episode_with, EpisodeConfig,
    EpisodeResult, Recovery, StepLog, Summary, CALIBRATION,
};
pub use planner::{InProcess, Planner, Step, Unreachable, Warm};
pub use verdict::{Cause, CauseKind, Verdict};
