//! The robot interface of the control daemon: read the encoders and the
//! pads, command the gripper. Implementations: the simulator in this
//! process ([`SimRobot`]) and a robot served over gRPC by another process
//! (`service::robot::RemoteRobot`: `tactool mock-robot`, or a hardware
//! driver).
mod history;
mod sim_robot;

pub use history::EncoderHistory;
pub use sim_robot::{Disturbances, SimRobot};
pub use speed::SpeedLimits;

mod speed;

use crate::sim::{Grip, Truth};
use crate::tactile::TactileFrame;

/// What went wrong with a call to the robot, whatever carries it (the
/// service maps its transport's errors to these).
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// No connection, or none any more.
    #[error("cannot reach the robot: {0}")]
    Unreachable(String),
    /// The robot answered with an error (e.g. a command it refused).
    #[error("robot: {0}")]
    Refused(String),
    #[error("robot: {0}")]
    Io(#[from] std::io::Error),
    /// An answer that breaks the interface, or none in time.
    #[error("robot: {0}")]
    Protocol(String),
}

/// The simulated robot's settings, each within a range (the command line's
/// flags parse with these).
pub mod ranges {
    use crate::model::limits::Limit;

    const fn setting(fields: &'static str, lo: f64, hi: f64, unit: &'static str) -> Limit {
        Limit::new("simulated robot setting", fields, lo, hi, unit)
    }

    /// The grasp's slip at the start (the paper's Table I goes to 15°).
    pub const SLIP_DEG: Limit = setting("--slip-deg", -30.0, 30.0, "°");
    pub const PUSH_AT: Limit = setting("--push-at", 0.0, 3600.0, "s");
    pub const PUSH_DURATION: Limit = setting("--push-duration", 0.001, 60.0, "s");
    /// A contact on the object (the paper's Table I: 0.5 N; 20 N is forty
    /// times that, far beyond what holds a 100 g object).
    pub const PUSH_FORCE: Limit = setting("--push-force", -20.0, 20.0, "N");
    pub const TACTILE_HZ: Limit = setting("--tactile-hz", 1.0, 1000.0, "Hz");
}

/// What the robot reports at one instant.
#[derive(Debug, Clone)]
pub struct Reading {
    /// The robot's clock (s).
    pub t: f64,
    /// Encoders: the grasp centre S (where the stiffness-controlled gripper
    /// is, not where it was commanded) and the gripper angle θ_G.
    pub p_s: [f64; 2],
    pub theta_g: f64,
    /// The newest tactile frame and when the pads took it (robot clock, s;
    /// at most `t`).
    pub frame: TactileFrame,
    pub frame_t: f64,
    /// The force the gripper applies to the tool at S (W, N), where the
    /// robot reports it.
    pub wrench: Option<[f64; 2]>,
    /// Where the gripper's command is taking it now (p_G, θ_G: the point its
    /// driver has reached on the last command's line), where reported.
    pub commanded: Option<([f64; 2], f64)>,
    /// Ground truth, from a simulator only.
    pub truth: Option<Truth>,
}

/// A gripper command: reach (p_G, θ_G) linearly over `duration` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperCommand {
    pub p_g: [f64; 2],
    pub theta_g: f64,
    pub grip: Grip,
    pub duration: f64,
}

pub trait Robot {
    /// Whether the robot's time runs on its own (hardware, a real-time
    /// simulator), rather than only in [`Robot::wait`].
    fn real_time(&self) -> bool;
    /// The pads' frame at grasp time (θ_S = 0).
    fn tactile_reference(&mut self) -> Result<TactileFrame, RobotError>;
    /// The gripper's translational stiffness K (N/m).
    fn grasp_stiffness(&mut self) -> Result<f64, RobotError>;
    /// The fastest a command may move and turn the gripper.
    fn speed_limits(&mut self) -> Result<SpeedLimits, RobotError>;
    fn read(&mut self) -> Result<Reading, RobotError>;
    fn command(&mut self, c: &GripperCommand) -> Result<(), RobotError>;
    /// Lets `seconds` of the robot's time pass (a lockstep simulator steps
    /// its physics; a real-time robot is waited for).
    fn wait(&mut self, seconds: f64) -> Result<(), RobotError>;
    /// Everything a simulator recorded (empty from hardware).
    fn truth_log(&mut self) -> Result<Vec<Truth>, RobotError>;
}
