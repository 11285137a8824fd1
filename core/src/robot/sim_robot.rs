//! The simulator as a robot: the physics of [`crate::sim`], the pads of
//! [`crate::tactile`], and a driver that moves the commanded pose linearly
//! over each command's duration (as an arm driver follows a segment).
use super::{GripperCommand, Reading, Robot, RobotError, SpeedLimits};
use crate::model::Scenario;
use crate::sim::{Push, Sim, SimConfig, Start, Truth};
use crate::tactile::{GelModel, Noise, TactileFrame};

/// What happens to the plant that the planner does not know.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbances {
    /// The grasp's slip and the object's pose at t = 0.
    pub start: Start,
    pub pushes: Vec<Push>,
    /// The object's mass in the plant, when it differs from the scenario's.
    pub plant_mass: Option<f64>,
    /// The plant's μ_A and μ_B as multiples of the scenario's.
    pub friction_scale: [f64; 2],
}

impl Default for Disturbances {
    fn default() -> Self {
        Self {
            start: Start::default(),
            pushes: Vec::new(),
            plant_mass: None,
            friction_scale: [1.0, 1.0],
        }
    }
}

/// A gripper pose: position and angle.
type Pose = ([f64; 2], f64);

/// The command segment being followed: from, to, start time, duration.
type Segment = (Pose, Pose, f64, f64);

/// The driver's interpolation step, which is also the ground truth's
/// sampling period (s).
const TICK: f64 = 0.01;

/// The gripper's workspace: its position within this distance of the world
/// origin (m), its angle within ±2π; a segment lasts at most
/// [`MAX_DURATION`]. The table scene spans about 0.3 m.
pub const WORKSPACE: f64 = 1.0;
pub const MAX_DURATION: f64 = 60.0;
/// The fastest a command may move the gripper (m/s) and turn it (rad/s),
/// from where the last command was taking it: ten times what the closed
/// loop asks on the paper's scenarios, and a jump across the workspace in
/// no time is refused.
pub const MAX_SPEED: f64 = 1.0;
pub const MAX_TURN: f64 = std::f64::consts::TAU;
const LIMITS: SpeedLimits = SpeedLimits {
    speed: MAX_SPEED,
    turn: MAX_TURN,
};
/// The standard deviation of the wrench the robot reports (N, each axis):
/// about what a Franka's estimated external force scatters by at rest
/// (its joint-torque sensors, mapped through the Jacobian, about
/// ±0.05 N peak-to-peak on a still arm), a fifth of the nominal push's
/// 0.2 N on R1.
pub const WRENCH_NOISE: f64 = 0.02;
/// The truth log keeps the newest hour of samples (at 100 a second).
pub const MAX_TRUTH: usize = 360_000;

pub struct SimRobot {
    sim: Sim,
    gel: GelModel,
    noise: Noise,
    /// The reported wrench's noise (its own stream: the pads' frames do not
    /// depend on how often the wrench is read).
    wrench_noise: Noise,
    reference: TactileFrame,
    frame: TactileFrame,
    frame_t: f64,
    frame_period: f64,
    next_frame: f64,
    segment: Segment,
    truth: std::collections::VecDeque<Truth>,
    /// Samples dropped from the log's front (past [`MAX_TRUTH`]).
    dropped: u64,
}

impl SimRobot {
    /// A scene at the scenario's start; `seed` drives the pads' noise.
    pub fn new(sc: &Scenario, d: &Disturbances, seed: u64, tactile_hz: f64) -> Self {
        let cfg = SimConfig {
            object_mass: d.plant_mass,
            friction_scale: d.friction_scale,
            ..SimConfig::default()
        };
        let mut sim = Sim::new(sc, cfg, d.start);
        d.pushes.iter().for_each(|p| sim.add_push(*p));
        let gel = GelModel::default();
        let mut noise = Noise::new(seed);
        // The pads' frame when the tool was grasped, before any slip.
        let reference = gel.frame(0.0, &mut noise);
        let start = sim.truth();
        let frame = gel.frame(start.theta_s, &mut noise);
        let now = sim.commanded();
        let truth = std::collections::VecDeque::from([start]);
        Self {
            sim,
            gel,
            noise,
            wrench_noise: Noise::new(seed ^ 0x57_52_45_4E_43_48),
            reference,
            frame,
            frame_t: 0.0,
            frame_period: 1.0 / tactile_hz.max(1e-3),
            next_frame: 0.0,
            segment: (now, now, 0.0, 0.0),
            truth,
            dropped: 0,
        }
    }

    pub fn tactile_hz(&self) -> f64 {
        1.0 / self.frame_period
    }

    /// The newest tactile frame and when the pads produced it.
    pub fn frame(&self) -> (f64, &TactileFrame) {
        (self.frame_t, &self.frame)
    }

    /// The gripper's force on the tool as the arm reports it: the grasp
    /// spring's, with [`WRENCH_NOISE`].
    fn wrench(&mut self) -> [f64; 2] {
        let f = self.sim.mean_grip_force();
        let n = &mut self.wrench_noise;
        [
            f[0] + WRENCH_NOISE * n.gaussian(),
            f[1] + WRENCH_NOISE * n.gaussian(),
        ]
    }

    /// The ground truth now: the log's newest sample (recorded every tick).
    fn now(&self) -> Truth {
        self.truth
            .back()
            .copied()
            .unwrap_or_else(|| self.sim.truth())
    }

    /// One driver tick: the commanded pose along the segment, physics, and
    /// a tactile frame when one is due.
    fn tick(&mut self) {
        let t = self.now().t + TICK;
        let ((p0, a0), (p1, a1), t0, dur) = self.segment;
        let s = if dur > 0.0 {
            ((t - t0) / dur).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let p = [p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1])];
        self.sim.command(p, a0 + s * (a1 - a0));
        self.sim.advance(TICK);
        let now = self.sim.truth();
        if now.t + 1e-9 >= self.next_frame {
            self.frame = self.gel.frame(now.theta_s, &mut self.noise);
            self.frame_t = now.t;
            self.next_frame += self.frame_period;
        }
        if self.truth.len() == MAX_TRUTH {
            self.truth.pop_front();
            self.dropped += 1;
        }
        self.truth.push_back(now);
    }

    /// Up to `limit` truth samples from index `offset` (counted since the
    /// start), the number recorded, and the index of the first one returned
    /// (later than `offset` when older samples were dropped).
    pub fn truth_page(&self, offset: u64, limit: usize) -> (Vec<Truth>, u64, u64) {
        let total = self.dropped + self.truth.len() as u64;
        let first = offset.max(self.dropped);
        let skip = usize::try_from(first - self.dropped).unwrap_or(usize::MAX);
        let page = self.truth.iter().skip(skip).take(limit).copied().collect();
        (page, total, first)
    }
}

impl Robot for SimRobot {
    fn real_time(&self) -> bool {
        false
    }

    fn tactile_reference(&mut self) -> Result<TactileFrame, RobotError> {
        Ok(self.reference.clone())
    }

    fn grasp_stiffness(&mut self) -> Result<f64, RobotError> {
        Ok(self.sim.grasp_stiffness())
    }

    fn speed_limits(&mut self) -> Result<SpeedLimits, RobotError> {
        Ok(LIMITS)
    }

    fn read(&mut self) -> Result<Reading, RobotError> {
        let truth = self.now();
        Ok(Reading {
            t: truth.t,
            p_s: truth.p_s,
            theta_g: truth.theta_g,
            frame: self.frame.clone(),
            frame_t: self.frame_t,
            wrench: Some(self.wrench()),
            commanded: Some(self.sim.commanded()),
            truth: Some(truth),
        })
    }

    fn command(&mut self, c: &GripperCommand) -> Result<(), RobotError> {
        let show = crate::model::limits::show;
        let bad = |what: String| Err(RobotError::Protocol(format!("command: {what}")));
        if !c.p_g.iter().all(|v| v.is_finite()) || c.p_g[0].hypot(c.p_g[1]) > WORKSPACE {
            return bad(format!(
                "p_g = [{}, {}]: outside the workspace (within {WORKSPACE} m of the origin)",
                show(c.p_g[0]),
                show(c.p_g[1])
            ));
        }
        if !(c.theta_g.is_finite() && c.theta_g.abs() <= std::f64::consts::TAU) {
            return bad(format!(
                "theta_g = {}: must be within ±2π rad",
                show(c.theta_g)
            ));
        }
        if !(c.duration.is_finite() && (0.0..=MAX_DURATION).contains(&c.duration)) {
            return bad(format!(
                "duration = {}: must be within [0, {MAX_DURATION}] s",
                show(c.duration)
            ));
        }
        let from = self.sim.commanded();
        // Over at least a tick: a move asked in no time is made in one.
        let over = c.duration.max(TICK);
        if !LIMITS.allows(from, (c.p_g, c.theta_g), over) {
            return bad(format!(
                "from p_g = [{}, {}], θ_G = {} to [{}, {}], {} in {} s: faster than {MAX_SPEED} m/s or {MAX_TURN} rad/s",
                show(from.0[0]),
                show(from.0[1]),
                show(from.1),
                show(c.p_g[0]),
                show(c.p_g[1]),
                show(c.theta_g),
                show(c.duration)
            ));
        }
        self.sim.set_grip(c.grip);
        self.segment = (from, (c.p_g, c.theta_g), self.now().t, c.duration);
        Ok(())
    }

    fn wait(&mut self, seconds: f64) -> Result<(), RobotError> {
        let ticks = (seconds / TICK).round().max(0.0) as usize;
        for _ in 0..ticks {
            self.tick();
        }
        Ok(())
    }

    fn truth_log(&mut self) -> Result<Vec<Truth>, RobotError> {
        Ok(self.truth.iter().copied().collect())
    }
}
