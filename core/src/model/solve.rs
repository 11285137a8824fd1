//! Running one transcription through Ipopt and reporting the outcome.
use super::trajectory::Trajectory;
use crate::nlp::Nlp;
use ipopt_ffi::{
    LinearSolver, Multipliers, OptionValue, Solver, StartingPoint, Status, StopReason,
};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// Solver settings a caller may change. Defaults are MODEL.md's comparison
/// settings (exact Hessian, tol 1e-8) with our LDLᵀ as the KKT solver.
#[derive(Debug, Clone)]
pub struct SolveOptions {
    pub tol: f64,
    pub max_iter: Option<i32>,
    pub linear_solver: LinearSolver,
    pub deadline: Option<Instant>,
    pub cancel: Option<Arc<AtomicBool>>,
    /// Ipopt's print_level (0 = silent); the log goes to stdout.
    pub print_level: i32,
    /// Further raw Ipopt options.
    pub extra: Vec<(String, OptionValue)>,
    /// How an MPC step is solved: to convergence, or one real-time
    /// iteration ([`super::rti`]). Plans are always solved.
    pub scheme: super::rti::Scheme,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            tol: 1e-8,
            max_iter: None,
            linear_solver: LinearSolver::default(),
            deadline: None,
            cancel: None,
            print_level: 0,
            extra: Vec::new(),
            scheme: Default::default(),
        }
    }
}

/// How a solve ended, in the terms of the CLI and the service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Solved,
    Infeasible,
    Failed,
    Stopped,
    /// `max_iter` reached: the last iterate, not converged (what a
    /// real-time MPC step with a bounded iteration count returns).
    #[serde(rename = "iteration_limit")]
    IterationLimit,
}

impl Outcome {
    /// The CLI's exit status for it (README, "Commands"): 0 solved, 2
    /// infeasible, 1 otherwise. The gRPC codes follow from the same outcome
    /// in `wire::planner` (its `SolveStatus`).
    pub fn exit_code(self) -> i32 {
        match self {
            Self::Solved => 0,
            Self::Infeasible => 2,
            Self::Failed | Self::Stopped | Self::IterationLimit => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::Infeasible => "infeasible",
            Self::Failed => "failed",
            Self::Stopped => "stopped",
            Self::IterationLimit => "iteration_limit",
        }
    }
}

/// The result of a plan or an MPC step.
#[derive(Debug, Clone)]
pub struct Report {
    pub outcome: Outcome,
    pub ipopt_status: Status,
    /// Why the wrapper stopped it (deadline, cancel, panic), if it did.
    pub stop: Option<StopReason>,
    pub iterations: u32,
    pub objective: f64,
    pub solve_ms: f64,
    /// What the caller waited: building the NLP, the solve, the report.
    pub wall_ms: f64,
    /// Part of `solve_ms` spent evaluating the model and its derivatives.
    pub callback_ms: f64,
    pub trajectory: Trajectory,
    /// The primal-dual solution, for warm starts.
    pub x: Vec<f64>,
    pub multipliers: Multipliers,
    /// A real-time iteration's phases (an MPC step with that scheme).
    pub rti: Option<super::rti::RtiStats>,
}

/// Errors before a solve could run.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Scenario(#[from] super::scenario::ScenarioError),
    #[error(transparent)]
    Solver(#[from] ipopt_ffi::SolveError),
    #[error("{0}")]
    Input(String),
}

/// A request's value out of its range (the model's checks before a solve).
impl From<super::limits::OutOfRange> for ModelError {
    fn from(e: super::limits::OutOfRange) -> Self {
        ModelError::Input(e.to_string())
    }
}

/// Solves `nlp` from `start` with `opts`; `started` is when the caller
/// began building it (for [`Report::wall_ms`]).
pub fn solve(
    started: Instant,
    nlp: &Nlp,
    start: &StartingPoint,
    opts: &SolveOptions,
    warm: bool,
) -> Result<Report, ModelError> {
    let mut s = Solver::new();
    s.num_option("tol", opts.tol)
        .linear_solver(opts.linear_solver)
        .str_option("hessian_approximation", "exact")
        .int_option("print_level", opts.print_level);
    if let Some(m) = opts.max_iter {
        s.int_option("max_iter", m);
    }
    if warm {
        // Start near the previous solution: a small barrier parameter and
        // almost no push away from the bounds (measured on M2: 8 iterations
        // median with mu_init 1e-8, 11 with 1e-6, 19.5 with 1e-4).
        s.num_option("mu_init", 1e-8)
            .num_option("warm_start_bound_push", 1e-9)
            .num_option("warm_start_bound_frac", 1e-9)
            .num_option("warm_start_slack_bound_push", 1e-9)
            .num_option("warm_start_slack_bound_frac", 1e-9)
            .num_option("warm_start_mult_bound_push", 1e-9);
    }
    for (k, v) in &opts.extra {
        s.option(k, v.clone());
    }
    if let Some(d) = opts.deadline {
        s.deadline(d);
    }
    if let Some(c) = &opts.cancel {
        s.cancel_flag(c.clone());
    }
    let sol = s.solve(nlp, start)?;
    let outcome = match (&sol.stop, sol.status) {
        (Some(StopReason::Panic(_) | StopReason::LinearSolver(_)), _) => Outcome::Failed,
        (Some(_), _) => Outcome::Stopped,
        (None, st) if st.is_success() => Outcome::Solved,
        (None, Status::InfeasibleProblemDetected) => Outcome::Infeasible,
        (None, Status::MaximumIterationsExceeded) => Outcome::IterationLimit,
        _ => Outcome::Failed,
    };
    Ok(Report {
        outcome,
        ipopt_status: sol.status,
        stop: sol.stop,
        iterations: sol.iterations,
        objective: sol.objective,
        solve_ms: sol.solve_time.as_secs_f64() * 1e3,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        callback_ms: sol.callback_time.as_secs_f64() * 1e3,
        trajectory: Trajectory::from_x(&sol.x),
        x: sol.x,
        multipliers: sol.multipliers,
        rti: None,
    })
}
