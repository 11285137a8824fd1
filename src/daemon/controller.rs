//! The control laws, one type each: [`OpenLoop`] replays the plan;
//! [`ClosedLoop`] approaches B with a firm grip ([`Phase::Approaching`]),
//! then tracks the plan with the tactile MPC ([`Phase::Tracking`]).
use super::approach::Approach;
use super::planner::{Planner, Warm};
use crate::estimator::EstimatorConfig;
use crate::estimator::Observation;
use crate::model::geometry::{add, rot_c};
use crate::model::mpc::{reference_from_plan, MpcStep, WarmStart};
use crate::model::transcription::{kinematics, Layout};
use crate::model::{Scenario, Trajectory};
use crate::robot::Reading;
use crate::sim::Grip;
use std::time::{Duration, Instant};

/// Which control law an episode runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Open,
    Closed,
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
    /// The MPC's predicted state this many knots ahead is commanded.
    pub lead_knots: usize,
}

impl Setup<'_> {
    /// The plan's last knot.
    fn last(&self) -> usize {
        self.sc.horizon
    }

    /// The knot at `t` seconds.
    fn knot(&self, t: f64) -> usize {
        ((t / self.sc.dt).round() as usize).min(self.last())
    }

    /// The gripper position for a knot: p_S from the kinematics plus the
    /// planned force over the grasp stiffness (the paper's stiffness control).
    fn gripper_position(&self, x: [f64; 3], w_g: [f64; 2]) -> [f64; 2] {
        let f = rot_c(x[2], w_g);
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
    /// The last command: gripper position and angle.
    pub command: ([f64; 2], f64),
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
}

/// Statistics of the MPC steps a law made.
#[derive(Debug, Clone, Default)]
pub struct MpcStats {
    /// Times of the solved steps (ms).
    pub solve_ms: Vec<f64>,
    /// Wall-clock time of the first step.
    pub since: Option<Instant>,
}

/// A control law: one [`Action`] per control step.
pub trait Controller {
    fn kind(&self) -> ControllerKind;
    fn act(&mut self, setup: &Setup, tick: &Tick, planner: &mut dyn Planner) -> Action;
    fn mpc_stats(&self) -> MpcStats {
        MpcStats::default()
    }
}

/// The law for `kind`.
pub fn controller(kind: ControllerKind, setup: &Setup) -> Box<dyn Controller> {
    match kind {
        ControllerKind::Open => Box::new(OpenLoop),
        ControllerKind::Closed => Box::new(ClosedLoop::new(setup)),
    }
}

/// Replays the plan with the pivot grip, commanding the knot one control
/// step ahead.
pub struct OpenLoop;

impl Controller for OpenLoop {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Open
    }

    fn act(&mut self, s: &Setup, tick: &Tick, _: &mut dyn Planner) -> Action {
        let knot = s.knot(tick.t);
        let next = s.knot(tick.t + s.period);
        let x = s.plan.state(next);
        Action {
            p_g: s.gripper_position(x, s.plan.w_g[knot]),
            theta_g: s.plan.theta_g[next],
            w_g: s.plan.w_g[knot],
            grip: Grip::Pivot,
            ref_knot: knot,
            contact: true,
            solve_ms: 0.0,
            iterations: 0,
        }
    }
}

/// Where the closed loop is.
#[derive(Debug, Clone, Copy)]
pub enum Phase {
    /// B is not (yet) touched: re-approach along the tool's axis with a firm
    /// grip, the plan's reference held at its start.
    Approaching(Approach),
    /// B was touched at `since` (s): the MPC tracks the plan from then on.
    Tracking { since: f64 },
}

/// The tactile closed loop: estimator → MPC → command.
pub struct ClosedLoop {
    phase: Phase,
    /// The next MPC step's warm start, at knot `warm_knot`.
    warm: Warm,
    warm_knot: usize,
    /// The last MPC command (target state and force), held when a step fails.
    held: ([f64; 3], [f64; 2]),
    stats: MpcStats,
}

impl ClosedLoop {
    pub fn new(s: &Setup) -> Self {
        Self {
            phase: Phase::Approaching(Approach::default()),
            warm: Some(WarmStart::at(s.plan_x.to_vec(), None)),
            warm_knot: 0,
            held: (s.plan.state(0), s.plan.w_g[0]),
            stats: MpcStats::default(),
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// One MPC step at the plan's knot `k`.
    fn track(&mut self, s: &Setup, tick: &Tick, k: usize, planner: &mut dyn Planner) -> Action {
        let r = tick.reading;
        let x_hat = [
            tick.theta_o,
            r.theta_g + tick.obs.theta_s + tick.estimator.delta,
            r.theta_g,
        ];
        let reference = reference_from_plan(&s.plan.theta_o, k, s.last());
        // The warm start is at `warm_knot`: move it to this one.
        if let Some(w) = self.warm.take() {
            let by = k.saturating_sub(self.warm_knot);
            self.warm = Some(WarmStart::shifted(s.layout, w.x(), w.multipliers(), by));
        }
        self.warm_knot = k;
        self.stats.since.get_or_insert_with(Instant::now);
        let step = MpcStep {
            scenario: s.sc,
            x_hat,
            reference: &reference,
            warm: self.warm.clone(),
        };
        let answer = planner.step(step, s.budget);
        let (x, w_g, solve_ms, iterations) = match answer {
            Ok(step) if step.solved && s.layout.fits(&step.x, &step.multipliers) => {
                self.stats.solve_ms.push(step.solve_ms);
                self.warm = Some(WarmStart::at(step.x, Some(step.multipliers)));
                let x1 = step
                    .trajectory
                    .state(s.lead_knots.clamp(1, step.trajectory.knots() - 1));
                self.held = (x1, step.trajectory.w_g[0]);
                (x1, self.held.1, step.solve_ms, step.iterations)
            }
            // No answer within the step's budget: hold the last command; the
            // next step starts from the plan at its knot, as M1 does (a stale
            // warm start, shifted further at every miss, kept real-time runs
            // from recovering).
            other => {
                self.warm = Some(WarmStart::shifted(s.layout, s.plan_x, None, k));
                let (ms, its) = other.map_or((f64::NAN, 0), |s| (s.solve_ms, s.iterations));
                (self.held.0, self.held.1, ms, its)
            }
        };
        Action {
            p_g: s.gripper_position(x, w_g),
            theta_g: x[2],
            w_g,
            grip: Grip::Pivot,
            ref_knot: k,
            contact: true,
            solve_ms,
            iterations,
        }
    }
}

impl Controller for ClosedLoop {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Closed
    }

    fn act(&mut self, s: &Setup, tick: &Tick, planner: &mut dyn Planner) -> Action {
        if let (Phase::Approaching(_), true) = (self.phase, tick.estimate_valid) {
            self.phase = Phase::Tracking { since: tick.t };
        }
        match self.phase {
            // Only the approach grips firmly: the plan and the MPC assume a
            // pivoting grasp.
            Phase::Approaching(ref mut approach) => Action {
                p_g: approach.next(tick.estimator, tick.theta_o, tick.command.0, &tick.obs),
                theta_g: tick.command.1,
                w_g: [0.0; 2],
                grip: Grip::Firm,
                ref_knot: 0,
                contact: false,
                solve_ms: 0.0,
                iterations: 0,
            },
            // The closed loop's clock starts when B is touched.
            Phase::Tracking { since } => {
                let k = s.knot(tick.t - since);
                self.track(s, tick, k, planner)
            }
        }
    }

    fn mpc_stats(&self) -> MpcStats {
        self.stats.clone()
    }
}
