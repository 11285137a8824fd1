//! What the tracking phase carries from step to step, and what both of its
//! loops, the blocking and the asynchronous, do alike: the warm start, the
//! held force, the statistics, and the one rule by which an answer is
//! applied or counted a miss ([`Tracker::take`]).
use super::adapt::Adapt;
use super::{Action, MpcStats, Setup, Tick};
use crate::daemon::planner::{Step, Unreachable, Warm};
use crate::model::mpc::WarmStart;
use crate::model::{State, Trajectory};
use std::time::Duration;

/// What the tracking phase carries from step to step.
pub(super) struct Tracker {
    /// The next MPC step's warm start, at knot `warm_knot` (as answers are
    /// stamped: [`Setup::knot_at`]).
    pub(super) warm: Warm,
    pub(super) warm_knot: usize,
    /// The force of the last MPC command, which [`Tracker::hold`] keeps.
    pub(super) held_force: [f64; 2],
    pub(super) stats: MpcStats,
    /// The mass the MPC steps with and the force gate.
    pub(super) adapt: Adapt,
}

/// What became of an MPC answer ([`Tracker::take`]).
pub(super) enum Taken {
    /// Applied: its trajectory is the one to follow.
    Applied {
        trajectory: Trajectory,
        solve_ms: f64,
        iterations: u32,
    },
    /// Dropped (late, failed or unusable) and counted; the next step starts
    /// from the plan. `unreachable`: the planner could not be reached.
    Missed {
        solve_ms: f64,
        iterations: u32,
        unreachable: bool,
    },
}

impl Tracker {
    /// At the start of tracking: warm-started from the plan, holding its
    /// first force.
    pub(super) fn new(s: &Setup) -> Self {
        Self {
            warm: Some(WarmStart::at(s.plan_x.to_vec(), None)),
            warm_knot: 0,
            held_force: s.plan.w_g[0],
            stats: MpcStats::default(),
            adapt: Adapt::new(s),
        }
    }

    /// Both loops' rule for an answer to the step asked for knot `knot`,
    /// `latency` after it was asked, solved on an object of `mass` (kg):
    /// solved, in time and of this layout's sizes, it is applied (the next
    /// warm start, its time counted, the force gate told its mass);
    /// otherwise it is a miss (counted, the next step from the plan).
    pub(super) fn take(
        &mut self,
        s: &Setup,
        answer: anyhow::Result<Step>,
        latency: Duration,
        knot: usize,
        mass: f64,
    ) -> Taken {
        let late = s.late(latency);
        match answer {
            Ok(step) if !late && s.usable(&step) => {
                self.adapt.applied(s, mass);
                self.stats.solve_ms.push(step.solve_ms);
                self.stats.qp_iterations.extend(step.qp_iterations);
                self.warm = Some(WarmStart::at(step.x, Some(step.multipliers)));
                self.warm_knot = knot;
                Taken::Applied {
                    trajectory: step.trajectory,
                    solve_ms: step.solve_ms,
                    iterations: step.iterations,
                }
            }
            other => {
                self.stats.miss(late);
                self.restart_from_plan(s, knot);
                if let Err(e) = &other {
                    tracing::warn!("the planner failed: {e:#}");
                }
                let unreachable = other.as_ref().is_err_and(|e| e.is::<Unreachable>());
                let (solve_ms, iterations) =
                    other.map_or((f64::NAN, 0), |s| (s.solve_ms, s.iterations));
                Taken::Missed {
                    solve_ms,
                    iterations,
                    unreachable,
                }
            }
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

    /// What either loop commands with no answer to apply: the gripper kept
    /// where it was sent, with the force last applied, and turned so that the
    /// grasp's angle θ_T − θ_G goes back towards the plan's at knot `k`, at
    /// the rate limit. Holding the last answer instead kept failing: after a
    /// contact the MPC had let the grasp turn to θ_T − θ_G ≈ 54° (the plan
    /// keeps it within 27°), where no step from x̂ could be solved, and the
    /// loop held a stale force until the end (measured on R1 with a 0.5 N
    /// contact for 1.5 s).
    pub(super) fn hold(&self, s: &Setup, tick: &Tick, k: usize) -> Action {
        let target = x_hat(tick).theta_t - (s.plan.theta_t[k] - s.plan.theta_g[k]);
        let max_turn = s.per_step(s.sc.rate[2]);
        let turn = (target - tick.command.1).clamp(-max_turn, max_turn);
        Action::pivot(tick.command.0, tick.command.1 + turn, self.held_force, k)
    }
}

/// x̂ = (θ_O estimated, θ_T = θ_G + θ_S + δ, θ_G) from a tick.
pub(super) fn x_hat(tick: &Tick) -> State {
    let r = tick.reading;
    State::new(
        tick.theta_o,
        r.theta_g + tick.obs.theta_s + tick.estimator.delta,
        r.theta_g,
    )
}

/// What the next MPC step is expected to take, in `times`' unit: the
/// median of the last 9 (`None` before the first).
pub(super) fn expected(times: &[f64]) -> Option<f64> {
    let recent = &times[times.len().saturating_sub(9)..];
    (!recent.is_empty()).then(|| crate::stats::median(recent))
}
