//! Tactile sensing: GelSlim-like marker frames and the stiffness regression
//! from the pads' marker flow to the tool's rotation in the grasp θ_S.
mod gel;
mod regression;

pub use gel::{calibration_run, Calibration, GelModel, Noise, RecordedRun, TactileFrame};
pub use regression::{FitReport, SlipRegression};
