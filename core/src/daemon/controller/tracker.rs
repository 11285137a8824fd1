//! What the tracking phase carries from step to step, and what both of its
//! loops, the blocking and the asynchronous, do alike.
use super::blocking::Solved;
use super::{Action, MpcStats, Setup, Tick};
use crate::daemon::planner::Warm;
use crate::model::geometry::add;
use crate::model::mpc::WarmStart;

/// What the tracking phase carries from step to step.
pub(super) struct Tracker {
    /// The next MPC step's warm start, at knot `warm_knot` (as answers are
    /// stamped: [`Setup::knot_at`]).
    pub(super) warm: Warm,
    pub(super) warm_knot: usize,
    /// The force of the last MPC command, which [`Tracker::hold`] keeps.
    pub(super) held_force: [f64; 2],
    /// The blocking loop's last solved step.
    pub(super) solved: Option<Solved>,
    /// The integral action's offset of the blocking loop's commands (W, m;
    /// `command.integral`).
    pub(super) offset: [f64; 2],
    /// How long the blocking loop's steps took, asked to answered (s).
    pub(super) waits: Vec<f64>,
    pub(super) stats: MpcStats,
}

impl Tracker {
    /// At the start of tracking: warm-started from the plan, holding its
    /// first force.
    pub(super) fn new(s: &Setup) -> Self {
        Self {
            warm: Some(WarmStart::at(s.plan_x.to_vec(), None)),
            warm_knot: 0,
            held_force: s.plan.w_g[0],
            solved: None,
            offset: [0.0; 2],
            waits: Vec::new(),
            stats: MpcStats::default(),
        }
    }

    /// Moves the warm start from `warm_knot` to knot `k`.
    pub(super) fn move_warm_to(&mut self, s: &Setup, k: usize) {
        if let Some(w) = self.warm.take() {
            let by = k.saturating_sub(self.warm_knot);
            self.warm = Some(WarmStart::shifted(s.layout, w.x(), w.multipliers(), by));
        }
        self.warm_knot = k;
    }

    /// After a dropped answer for knot `k`, the next step starts from the
    /// plan at that knot, as M1 does (a stale warm start, shifted further at
    /// every miss, kept real-time runs from recovering).
    pub(super) fn restart_from_plan(&mut self, s: &Setup, k: usize) {
        self.warm = Some(WarmStart::shifted(s.layout, s.plan_x, None, k));
        self.warm_knot = k;
    }

    /// [`Action::toward`], the gripper moved by the integral action's offset.
    pub(super) fn toward(&self, s: &Setup, x: [f64; 3], w_g: [f64; 2], ref_knot: usize) -> Action {
        let a = Action::toward(s, x, w_g, ref_knot);
        Action {
            p_g: add(a.p_g, self.offset),
            ..a
        }
    }

    /// What either loop commands with no answer to apply: the gripper kept
    /// where it was sent, with the force last applied, and turned so that the
    /// grasp's angle θ_T − θ_G goes back towards the plan's at knot `k`, at
    /// the rate limit. Holding the last answer instead kept failing: after a
    /// contact the MPC had let the grasp turn to θ_T − θ_G ≈ 54° (the plan
    /// keeps it within 27°), where no step from x̂ could be solved, and the
    /// loop held a stale force until the end (measured on R1 with a 0.5 N
    /// contact for 1.5 s).
    pub(super) fn hold(&self, s: &Setup, tick: &Tick, k: usize) -> Action {
        let target = x_hat(tick)[1] - (s.plan.theta_t[k] - s.plan.theta_g[k]);
        let max_turn = s.sc.rate[2] * s.period / s.sc.dt;
        let turn = (target - tick.command.1).clamp(-max_turn, max_turn);
        Action::pivot(tick.command.0, tick.command.1 + turn, self.held_force, k)
    }
}

/// x̂ = (θ_O estimated, θ_T = θ_G + θ_S + δ, θ_G) from a tick.
pub(super) fn x_hat(tick: &Tick) -> [f64; 3] {
    let r = tick.reading;
    [
        tick.theta_o,
        r.theta_g + tick.obs.theta_s + tick.estimator.delta,
        r.theta_g,
    ]
}

/// What the next MPC step is expected to take, in `times`' unit: the
/// median of the last 9 (`None` before the first).
pub(super) fn expected(times: &[f64]) -> Option<f64> {
    let recent = &times[times.len().saturating_sub(9)..];
    (!recent.is_empty()).then(|| crate::stats::median(recent))
}
