//! Who answers the controller: the [`Planner`] trait, and the model in this
//! process ([`InProcess`]). Over gRPC (what a robot PC does) it is
//! `service::client::GrpcPlanner`.
use crate::model::holding::Holding;
use crate::model::mpc::{nearest_holdable, MpcStep, WarmStart};
use crate::model::{Outcome, Scenario, Trajectory};
use ipopt_ffi::{LinearSolver, Multipliers};
use std::time::{Duration, Instant};

/// What the planner is asked: the plan, and MPC steps.
pub trait Planner {
    /// PlanTrajectory: the trajectory and its primal solution.
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)>;
    /// SolveMpcStep (from x̂ with θ̄_O,1..=N and a warm start already moved
    /// to this step), stopped after `budget` if given.
    fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step>;
}

/// The planner could not be reached: no answer in time, or no connection
/// to any replica. What the episode's watchdog counts
/// (`safety.planner_lost_ms`); an answer that is an error (a refused
/// request, a failed solve) is not.
#[derive(Debug, thiserror::Error)]
#[error("the planner is unreachable: {0}")]
pub struct Unreachable(pub String);

/// A step from x̂ or, when `nearest` (x̂ does not hold and the flag asks for
/// it: [`from_nearest`], decided by the caller from the x̂'s holding it
/// already has), from the state nearest x̂ that does ([`nearest_holdable`],
/// solved here, within `budget`).
///
/// A step is infeasible whenever x̂ is (its knot 0 is x̂): after a grasp
/// slip the model cannot hold (R1: 15°, where the force at A would exceed
/// F_max) every step failed and the loop lost B. Checked before the step, not
/// after it fails: an infeasible step costs as much as a solved one (it
/// would leave the real-time loop less time for the step that counts), and
/// an iteration-limited step from such an x̂ returns an iterate whose first
/// forces do not hold. Off the paper's controller and opt-in: with MODEL.md's
/// free θ_G it loses cells that it wins with the grasp term (README, "The
/// paper's experiments").
pub fn mpc_step(
    planner: &mut dyn Planner,
    step: MpcStep<'_>,
    budget: Option<Duration>,
    nearest: bool,
) -> anyhow::Result<Step> {
    if !nearest {
        return planner.step(step, budget);
    }
    let started = Instant::now();
    let opts = crate::model::SolveOptions {
        deadline: budget.map(|b| started + b),
        ..Default::default()
    };
    let x_hat = match nearest_holdable(step.scenario, step.x_hat, &opts) {
        Ok(Some(x)) => x,
        _ => step.x_hat, // nothing holds near it: the step fails as the paper's would
    };
    let left = budget.map(|b| b.saturating_sub(started.elapsed()));
    planner.step(MpcStep { x_hat, ..step }, left)
}

/// Whether [`mpc_step`] with `nearest` steps from the nearest holdable state,
/// not from x̂, given x̂'s [`holding`](crate::model::holding::holding) (x̂
/// does not hold).
pub fn from_nearest(x_hat: &Holding, nearest: bool) -> bool {
    nearest && !x_hat.holds()
}

/// A warm start (primal values and, after the first step, the duals), if any.
pub type Warm = Option<WarmStart>;

/// One MPC answer.
pub struct Step {
    pub trajectory: Trajectory,
    pub x: Vec<f64>,
    pub multipliers: Multipliers,
    pub solve_ms: f64,
    pub iterations: u32,
    /// The QP's interior-point iterations of a real-time iteration (None:
    /// a full solve, or one that fell back to it).
    pub qp_iterations: Option<u32>,
    pub solved: bool,
}

/// A real-time iteration's QP iterations, unless it fell back to the full
/// solve.
fn qp_iterations(r: &crate::model::rti::RtiStats) -> Option<u32> {
    r.fallback
        .is_none()
        .then(|| r.qp_iterations.min(u32::MAX as usize) as u32)
}

/// Solves in this process (the model directly) with this KKT solver.
#[derive(Debug, Clone, Copy, Default)]
pub struct InProcess {
    pub linear_solver: LinearSolver,
    /// Bounds each MPC step's iterations (a real-time iteration scheme: the
    /// last iterate is used).
    pub mpc_max_iter: Option<u32>,
    /// How each MPC step is solved (`mpc.scheme`).
    pub mpc_scheme: crate::model::rti::Scheme,
}

impl InProcess {
    /// With the MPC's `max_iter` and `scheme` from the controller's settings.
    pub fn new(linear_solver: LinearSolver, mpc: &super::config::MpcConfig) -> Self {
        Self {
            linear_solver,
            mpc_max_iter: mpc.max_iter,
            mpc_scheme: mpc.scheme,
        }
    }

    fn options(&self) -> crate::model::SolveOptions {
        crate::model::SolveOptions {
            linear_solver: self.linear_solver,
            ..Default::default()
        }
    }
}

impl Planner for InProcess {
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
        let p = crate::model::plan::plan(sc, &self.options())?;
        anyhow::ensure!(
            p.report.outcome == Outcome::Solved,
            "plan: {}",
            p.reason.unwrap_or_default()
        );
        Ok((p.report.trajectory, p.report.x))
    }
    fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step> {
        let r = crate::model::mpc::solve_step(
            &step,
            &crate::model::SolveOptions {
                deadline: budget.map(|b| std::time::Instant::now() + b),
                max_iter: self.mpc_max_iter.map(|m| m.min(i32::MAX as u32) as i32),
                scheme: self.mpc_scheme,
                ..self.options()
            },
        )?;
        Ok(Step {
            solved: matches!(r.outcome, Outcome::Solved | Outcome::IterationLimit),
            trajectory: r.trajectory,
            x: r.x,
            multipliers: r.multipliers,
            solve_ms: r.solve_ms,
            iterations: r.iterations,
            qp_iterations: r.rti.as_ref().and_then(qp_iterations),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::holding::holding;
    use crate::model::mpc::reference_from_plan;
    use crate::model::State;

    /// Records the x̂ of every step it is asked and answers with the model,
    /// or as failed when `fail_first`.
    struct Recording {
        asked: Vec<State>,
        fail_first: bool,
    }

    impl Planner for Recording {
        fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)> {
            InProcess::default().plan(sc)
        }
        fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step> {
            self.asked.push(step.x_hat);
            let mut s = InProcess::default().step(step, budget)?;
            s.solved &= !(self.fail_first && self.asked.len() == 1);
            Ok(s)
        }
    }

    #[test]
    fn a_step_from_a_state_the_model_cannot_hold_is_asked_from_the_nearest_one_instead() {
        let sc = Scenario::r1().unwrap();
        let reference = reference_from_plan(&[0.0, sc.goal], 0, 20);
        let step = |x_hat| MpcStep {
            scenario: &sc,
            x_hat,
            reference: &reference,
            warm: None,
            grasp_weight: 0.0,
        };
        // 15° of slip at R1's start: the model cannot hold it.
        let slipped = State {
            theta_t: sc.start.theta_t + 15f64.to_radians(),
            ..sc.start
        };
        let mut p = Recording {
            asked: Vec::new(),
            fail_first: false,
        };
        // What the loops pass: whether to step from the nearest state.
        let near = |x_hat| from_nearest(&holding(&sc, x_hat), true);
        let s = mpc_step(&mut p, step(slipped), None, near(slipped)).unwrap();
        let nearest = nearest_holdable(&sc, slipped, &Default::default())
            .unwrap()
            .unwrap();
        assert!(s.solved);
        assert_eq!(p.asked, vec![nearest]);
        assert_eq!(s.trajectory.state(0), nearest);
        // R1's start holds: one step from it, solved.
        p.asked.clear();
        assert!(
            mpc_step(&mut p, step(sc.start), None, near(sc.start))
                .unwrap()
                .solved
        );
        assert_eq!(p.asked, vec![sc.start]);
        // A step that fails where x̂ holds is not asked again from elsewhere.
        let mut p = Recording {
            asked: Vec::new(),
            fail_first: true,
        };
        assert!(
            !mpc_step(&mut p, step(sc.start), None, near(sc.start))
                .unwrap()
                .solved
        );
        assert_eq!(p.asked, vec![sc.start]);
        // Not asked for: one step from x̂, failed.
        p.asked.clear();
        assert!(!mpc_step(&mut p, step(slipped), None, false).unwrap().solved);
        assert_eq!(p.asked, vec![slipped]);
        // No budget to find the nearest state: one step from x̂, failed.
        let mut p = Recording {
            asked: Vec::new(),
            fail_first: false,
        };
        let r = mpc_step(&mut p, step(slipped), Some(Duration::ZERO), near(slipped)).unwrap();
        assert!(!r.solved);
        assert_eq!(p.asked, vec![slipped]);
    }
}
