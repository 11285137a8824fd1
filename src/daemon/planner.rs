//! Who answers the controller: the [`Planner`] trait, and the model in this
//! process ([`InProcess`]). Over gRPC (what a robot PC does) it is
//! `service::client::GrpcPlanner`.
use crate::model::mpc::{MpcStep, WarmStart};
use crate::model::{Outcome, Scenario, Trajectory};
use ipopt_ffi::{LinearSolver, Multipliers};
use std::time::Duration;

/// What the planner is asked: the plan, and MPC steps.
pub trait Planner {
    /// PlanTrajectory: the trajectory and its primal solution.
    fn plan(&mut self, sc: &Scenario) -> anyhow::Result<(Trajectory, Vec<f64>)>;
    /// SolveMpcStep (from x̂ with θ̄_O,1..=N and a warm start already moved
    /// to this step), stopped after `budget` if given.
    fn step(&mut self, step: MpcStep<'_>, budget: Option<Duration>) -> anyhow::Result<Step>;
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
    pub solved: bool,
}

/// Solves in this process (the model directly) with this KKT solver.
#[derive(Debug, Clone, Copy, Default)]
pub struct InProcess {
    pub linear_solver: LinearSolver,
    /// Bounds each MPC step's iterations (a real-time iteration scheme: the
    /// last iterate is used).
    pub mpc_max_iter: Option<u32>,
}

impl InProcess {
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
        })
    }
}
