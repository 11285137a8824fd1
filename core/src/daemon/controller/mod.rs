//! The control laws, one type each: [`OpenLoop`] replays the plan;
//! [`ClosedLoop`] approaches B with a firm grip ([`Phase::Approaching`]),
//! then tracks the plan with the tactile MPC ([`Phase::Tracking`]): waiting
//! for each step (`blocking`) or posting it to a solver thread
//! (`asynchronous`), from what both carry (`tracker`).
mod adapt;
mod asynchronous;
mod blocking;
mod closed_loop;
mod open_loop;
mod tracker;

pub use asynchronous::AsyncMpc;
pub use closed_loop::{ClosedLoop, Phase};
pub use open_loop::OpenLoop;

use super::config::ControllerConfig;
use super::planner::{Planner, Step};
use crate::estimator::{EstimatorConfig, MassEstimate, Observation};
use crate::model::geometry::{add, rot_c};
use crate::model::holding::Holding;
use crate::model::pivots;
use crate::model::transcription::{kinematics, Layout};
use crate::model::{Scenario, State, Trajectory};
use crate::robot::Reading;
use crate::sim::Grip;
use std::time::{Duration, Instant};

/// Which control law an episode runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Open,
    Closed,
}

impl ControllerKind {
    /// As serialized: "open" or "closed".
    pub fn name(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Closed => "closed",
        }
    }
}

/// What every control law knows for the whole episode.
pub struct Setup<'a> {
    /// What the planner believes.
    pub sc: &'a Scenario,
    pub plan: &'a Trajectory,
    /// The plan's primal solution (the MPC's first warm start).
    pub plan_x: &'a [f64],
    pub layout: Layout,
    /// The gripper's translational stiffness K (N/m).
    pub k_grasp: f64,
    /// Seconds per control step.
    pub period: f64,
    /// The longest an MPC step may take (real-time robots only).
    pub budget: Option<Duration>,
    /// The controller's settings (the lead, the MPC's pace and terms).
    pub control: ControllerConfig,
}

impl Setup<'_> {
    /// Whether an MPC step is due `since_last` seconds after the last one
    /// (half a control step of slack: a loop at the knot rate solves at
    /// every step whatever its jitter).
    fn mpc_due(&self, since_last: f64) -> bool {
        since_last >= self.control.mpc.every_knots * self.sc.dt - self.period / 2.0
    }

    /// A limit of `per_knot` a knot as one control step's share of it: a
    /// loop faster than the knots moves as fast, not farther, each step.
    fn per_step(&self, per_knot: f64) -> f64 {
        per_knot * self.period / self.sc.dt
    }

    /// Which knot's force a command carries: the present one's (MODEL.md:
    /// f_0 with x_1), or with `command.lead_force` the lead's, whose
    /// state it is sent to.
    fn force_knot<T>(&self, present: T, lead: T) -> T {
        if self.control.command.lead_force {
            lead
        } else {
            present
        }
    }

    /// The MPC's predicted state this many knots ahead is commanded.
    fn lead_knots(&self) -> usize {
        self.control.command.lead_knots
    }

    /// The plan's last knot.
    fn last(&self) -> usize {
        self.sc.horizon
    }

    /// The knot at `t` seconds, counted on past the plan's end: what an MPC
    /// answer is stamped with, so that its age is the time since. (Stamped
    /// with the plan's last knot instead, every answer on the plateau after
    /// the plan's end was too old to apply after `--max-age-knots`.)
    fn knot_at(&self, t: f64) -> usize {
        (t / self.sc.dt).round() as usize
    }

    /// The plan's knot at `t` seconds (its last after the end).
    fn knot(&self, t: f64) -> usize {
        self.knot_at(t).min(self.last())
    }

    /// The segment of `base` (the planner's scenario, or it with the
    /// estimated mass) an MPC step from θ_O solves when the loop is on
    /// segment `current` (`None`: one pivot, `base` itself). A hand-over
    /// counts as reached a little before its angle
    /// ([`pivots::segment_tracked`]).
    fn segment(&self, base: &Scenario, current: usize, theta_o: f64) -> Option<Scenario> {
        if base.pivots().len() == 1 {
            return None;
        }
        let i = pivots::segment_tracked(base.pivots(), current, theta_o);
        base.segment_for(i, theta_o).ok()
    }

    /// Whether an answer `latency` after its step was asked came too late:
    /// past the step budget (never on a lockstep robot, which has none).
    fn late(&self, latency: Duration) -> bool {
        self.budget.is_some_and(|b| latency > b)
    }

    /// Whether an MPC answer can be used: solved, with this layout's sizes.
    fn usable(&self, step: &Step) -> bool {
        step.solved && self.layout.fits(&step.x, &step.multipliers)
    }

    /// The gripper position for a knot: p_S from the kinematics plus the
    /// planned force over the grasp stiffness (the paper's stiffness control).
    fn gripper_position(&self, x: State, w_g: [f64; 2]) -> [f64; 2] {
        let f = rot_c(x.theta_g, w_g);
        add(
            kinematics(self.sc, x).p_s,
            [f[0] / self.k_grasp, f[1] / self.k_grasp],
        )
    }
}

/// What a control law sees at one step.
pub struct Tick<'a> {
    /// Seconds since the episode started (robot clock).
    pub t: f64,
    pub reading: &'a Reading,
    /// Encoders and tactile θ_S.
    pub obs: Observation,
    /// θ_O the estimator gives (the last valid one when it is invalid).
    pub theta_o: f64,
    pub estimate_valid: bool,
    pub estimator: &'a EstimatorConfig,
    /// The pivot segment the loop is on (its estimator's model).
    pub segment: usize,
    /// The object's mass estimated so far (`estimator.mass`).
    pub mass: Option<MassEstimate>,
    /// The last command: gripper position and angle, and when it is to be
    /// reached (s since the episode started).
    pub command: ([f64; 2], f64),
    pub command_until: f64,
}

/// What a control law decides at one step.
#[derive(Debug, Clone, Copy)]
pub struct Action {
    pub p_g: [f64; 2],
    pub theta_g: f64,
    /// The force the command carries (frame G).
    pub w_g: [f64; 2],
    pub grip: Grip,
    /// The plan's knot the law follows now.
    pub ref_knot: usize,
    /// Whether the law believes B is touched.
    pub contact: bool,
    /// The MPC step's time and iterations (NaN / 0 without one).
    pub solve_ms: f64,
    pub iterations: u32,
    /// How the state an MPC step was asked from at this tick (x̂, or the
    /// asynchronous loop's prediction) sits against what the model can hold
    /// (None: no step asked).
    pub asked: Option<Holding>,
    pub rt: RealTimeLog,
}

impl Action {
    /// A pivot-grip command with B touched, following the plan's knot
    /// `ref_knot` (no MPC step in it, nothing asynchronous): what the open
    /// loop and tracking send.
    fn pivot(p_g: [f64; 2], theta_g: f64, w_g: [f64; 2], ref_knot: usize) -> Self {
        Self {
            p_g,
            theta_g,
            w_g,
            grip: Grip::Pivot,
            ref_knot,
            contact: true,
            solve_ms: f64::NAN,
            iterations: 0,
            asked: None,
            rt: RealTimeLog::default(),
        }
    }

    /// [`Action::pivot`] towards the state `x` carrying `w_g`.
    fn toward(s: &Setup, x: State, w_g: [f64; 2], ref_knot: usize) -> Self {
        Self::pivot(s.gripper_position(x, w_g), x.theta_g, w_g, ref_knot)
    }
}

/// What the asynchronous MPC did at one step (defaults: nothing).
#[derive(Debug, Clone, Copy)]
pub struct RealTimeLog {
    /// Latency of the answer that arrived at this step (ms; NaN: none).
    pub latency_ms: f64,
    /// Knots since the applied answer's knot 0 (NaN: none applied).
    pub age_knots: f64,
    /// Answers dropped so far (late or failed), and of them the late ones
    /// (past the step budget; the rest came in time, failed).
    pub misses: usize,
    pub late: usize,
    /// The loop holds a safe command (too many misses in a row, or no
    /// answer young enough).
    pub holding: bool,
    /// The planner could not be reached ([`Unreachable`](super::planner::Unreachable)):
    /// what the episode's watchdog counts.
    pub planner_failed: bool,
}

impl Default for RealTimeLog {
    fn default() -> Self {
        Self {
            latency_ms: f64::NAN,
            age_knots: f64::NAN,
            misses: 0,
            late: 0,
            holding: false,
            planner_failed: false,
        }
    }
}

/// Statistics of the MPC steps a law made.
#[derive(Debug, Clone, Default)]
pub struct MpcStats {
    /// Times of the solved steps (ms).
    pub solve_ms: Vec<f64>,
    /// Wall-clock time of the first step.
    pub since: Option<Instant>,
    /// Latencies of the asynchronous MPC's answers (ms), and its misses
    /// ([`RealTimeLog::misses`], [`RealTimeLog::late`]).
    pub latency_ms: Vec<f64>,
    pub misses: usize,
    pub late: usize,
    /// QP iterations of the applied real-time iterations.
    pub qp_iterations: Vec<u32>,
}

impl MpcStats {
    /// Counts a dropped answer.
    fn miss(&mut self, late: bool) {
        self.misses += 1;
        self.late += usize::from(late);
    }

    /// A step's log with the counts so far.
    fn counted(&self, rt: RealTimeLog) -> RealTimeLog {
        RealTimeLog {
            misses: self.misses,
            late: self.late,
            ..rt
        }
    }
}

/// A control law: one [`Action`] per control step.
pub trait Controller {
    fn kind(&self) -> ControllerKind;
    fn act(&mut self, setup: &Setup, tick: &Tick) -> Action;
    /// On a real-time robot, before [`act`](Self::act) blocks on an MPC
    /// step: a command to keep the gripper moving while the step is solved,
    /// and how long that is expected to take (s). `None`: no step is due, or
    /// nothing to follow.
    fn bridge(&self, _setup: &Setup, _tick: &Tick) -> Option<(Action, f64)> {
        None
    }
    fn mpc_stats(&self) -> MpcStats {
        MpcStats::default()
    }
}

/// How the closed loop reaches its MPC.
pub enum MpcLink<'p> {
    /// Waits for each step (a lockstep robot waits for the loop too).
    Blocking(&'p mut dyn Planner),
    /// Posts steps to a solver thread and goes on (a real-time robot).
    Async(Box<AsyncMpc>),
}

/// The law for `kind`; the closed loop asks `mpc`.
pub fn controller<'p>(
    kind: ControllerKind,
    setup: &Setup,
    mpc: MpcLink<'p>,
) -> Box<dyn Controller + 'p> {
    match kind {
        ControllerKind::Open => Box::new(OpenLoop::default()),
        ControllerKind::Closed => Box::new(ClosedLoop::new(setup, mpc)),
    }
}
