//! SolveMpcStep as one real-time iteration (RTI, after Diehl's scheme and
//! acados's SQP-RTI; not MODEL.md's, which solves each step to
//! convergence). One SQP iteration from the previous solution moved to this
//! step, split in two phases:
//! - **preparation**, before x̂ is needed: the NLP linearised at the warm
//!   start (x̄, λ̄) — exact Hessian of the Lagrangian, projected per knot
//!   onto eigenvalues ≥ 1e-8 — and its QP solved by the `qp` crate's
//!   interior point on our LDLᵀ, with x_0 at the *predicted* state (x̄'s
//!   knot 0: the last step's x_1);
//! - **feedback**, once x̂ is known: x̂ enters the QP only as the value of
//!   its fixed variables x_0 (and the grasp term's target in q), so the
//!   solution moves along its tangent at the final barrier parameter — one
//!   back-solve with the factor the preparation left ([`qp::Solver::tangent`]).
//!   If that move leaves the QP's active set, the QP is solved again from
//!   x̂ (counted: [`RtiStats::resolved`]).
//!
//! Safeguards: no warm start with multipliers, a QP that fails, or a
//! constraint violation that grows past the start's, and the step falls back
//! to the full solve ([`RtiStats::fallback`] says why).
use super::blocks::{z as var, NZ};
use super::mpc::{check, solve_full, step_nlp, MpcStep, WarmStart};
use super::solve::{ModelError, Outcome, Report, SolveOptions};
use super::trajectory::Trajectory;
use super::transcription::Layout;
use crate::model::State;
use crate::nlp::sqp::{constraint_violation, linearize, Iterate};
use ipopt_ffi::Status;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::time::Instant;

/// How an MPC step is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Ipopt to convergence (MODEL.md's SolveMpcStep).
    #[default]
    Full,
    /// One real-time iteration.
    Rti,
}

impl Scheme {
    pub fn name(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::Rti => "rti",
        }
    }
}

impl std::str::FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "rti" => Ok(Self::Rti),
            _ => Err(format!("{s}: expected full or rti")),
        }
    }
}

/// What a real-time iteration did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RtiStats {
    /// Linearisation and the QP at the predicted state.
    pub preparation_ms: f64,
    /// From x̂ to the step: the tangent (and the QP again if it was left).
    pub feedback_ms: f64,
    /// Interior-point iterations of the QP(s).
    pub qp_iterations: usize,
    /// x̂ moved the QP off its active set: the feedback solved it again.
    pub resolved: bool,
    /// Why the step was solved in full instead, if it was.
    pub fallback: Option<String>,
}

thread_local! {
    /// The QP solver keeps its structure's AMD ordering from step to step.
    static QP: RefCell<Option<qp::Solver>> = const { RefCell::new(None) };
}

/// A bound or multiplier crossed by less than this is still on its side.
const ACTIVE_SET_TOL: f64 = 1e-9;
/// A violation of g (N, N m) below this never counts as grown: one SQP
/// iteration from the shifted solution leaves O(‖d‖²) in the statics,
/// which the next steps contract (1e-3 N on M2 after a converged step).
const VIOLATION_FLOOR: f64 = 1e-2;

/// One real-time iteration of `step` (see the module's doc).
pub fn step(step: &MpcStep, opts: &SolveOptions) -> Result<Report, ModelError> {
    let started = Instant::now();
    check(step)?;
    let layout = Layout::new(step.reference.len());
    let warm = match &step.warm {
        Some(WarmStart(w)) => w
            .multipliers
            .as_ref()
            .filter(|m| layout.fits(&w.x, m))
            .map(|m| (&w.x, m)),
        None => None,
    };
    let Some((x_bar, mult)) = warm else {
        return fallback(step, opts, started, None, "no warm start with multipliers");
    };
    // Preparation: the QP at the predicted state x̄_0.
    let predicted = State {
        theta_o: x_bar[var::THETA_O],
        theta_t: x_bar[var::THETA_T],
        theta_g: x_bar[var::THETA_G],
    };
    let prepared = MpcStep {
        x_hat: predicted,
        warm: None,
        ..*step
    };
    let nlp = step_nlp(&prepared);
    let Some(mut qp) = linearize(&nlp, x_bar, &mult.lambda) else {
        return fallback(
            step,
            opts,
            started,
            None,
            "the model is not finite at the warm start",
        );
    };
    let first = match with_qp(|s| s.solve(&qp)) {
        Ok(s) => s,
        Err(e) => return fallback(step, opts, started, None, &format!("the QP failed: {e}")),
    };
    let preparation_ms = ms(started);
    // Feedback: x̂ as x_0's value, the grasp target moved with it.
    let fb = Instant::now();
    let x_hat = step.x_hat.to_array();
    for (i, v) in x_hat.iter().enumerate() {
        qp.x_lo[i] = v - x_bar[i];
        qp.x_hi[i] = v - x_bar[i];
    }
    let shift = (step.x_hat.theta_t - step.x_hat.theta_g) - (predicted.theta_t - predicted.theta_g);
    for k in 1..layout.knots {
        // ∂/∂θ_T of w (θ_T − θ_G − s̄)² moves by −2w Δs̄, ∂/∂θ_G by +2w Δs̄.
        qp.q[NZ * k + var::THETA_T] -= 2.0 * step.grasp_weight * shift;
        qp.q[NZ * k + var::THETA_G] += 2.0 * step.grasp_weight * shift;
    }
    let mut qp_iterations = first.iterations;
    let moved = with_qp(|s| {
        let t = s.tangent(&qp)?;
        if t.primal_violation <= ACTIVE_SET_TOL && t.dual_violation <= ACTIVE_SET_TOL {
            Ok((t.solution, false))
        } else {
            Ok((s.solve(&qp)?, true))
        }
    });
    let (sol, resolved) = match moved {
        Ok(m) => m,
        Err(e) => {
            let why = format!("the feedback QP failed: {e}");
            return fallback(step, opts, started, Some(preparation_ms), &why);
        }
    };
    if resolved {
        qp_iterations += sol.iterations;
    }
    let next = Iterate::from_qp(x_bar, sol);
    let feedback_ms = ms(fb);
    // Against the warm start's own violation (the last step's residual):
    // an x̂ the model cannot hold leaves the linearised statics' error at
    // knot 0, however feasible the QP was.
    let (before, after) = (
        constraint_violation(&nlp, x_bar),
        constraint_violation(&nlp, &next.x),
    );
    if after.is_nan() || after > before.max(VIOLATION_FLOOR) {
        let why = format!("the constraint violation grew from {before:.1e} to {after:.1e}");
        return fallback(step, opts, started, Some(preparation_ms), &why);
    }
    let solve_ms = ms(started);
    Ok(Report {
        outcome: Outcome::IterationLimit,
        ipopt_status: Status::MaximumIterationsExceeded,
        stop: None,
        iterations: 1,
        objective: nlp.objective_value(&next.x),
        solve_ms,
        wall_ms: solve_ms,
        callback_ms: 0.0,
        trajectory: Trajectory::from_x(&next.x),
        x: next.x,
        multipliers: next.multipliers,
        rti: Some(RtiStats {
            preparation_ms,
            feedback_ms,
            qp_iterations,
            resolved,
            fallback: None,
        }),
    })
}

/// This thread's QP solver (made on first use).
fn with_qp<T>(f: impl FnOnce(&mut qp::Solver) -> Result<T, qp::Error>) -> Result<T, qp::Error> {
    QP.with(|cell| {
        let mut cell = cell.borrow_mut();
        let s = match &mut *cell {
            Some(s) => s,
            slot @ None => slot.insert(qp::Solver::new(qp::Settings::default())?),
        };
        f(s)
    })
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// The full solve, reporting why the real-time iteration gave way to it.
fn fallback(
    step: &MpcStep,
    opts: &SolveOptions,
    started: Instant,
    preparation_ms: Option<f64>,
    why: &str,
) -> Result<Report, ModelError> {
    let mut r = solve_full(step, opts)?;
    r.wall_ms = ms(started);
    r.rti = Some(RtiStats {
        preparation_ms: preparation_ms.unwrap_or(0.0),
        feedback_ms: r.solve_ms,
        qp_iterations: 0,
        resolved: false,
        fallback: Some(why.to_owned()),
    });
    Ok(r)
}
