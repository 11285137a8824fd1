//! SolveMpcStep as one real-time iteration (RTI, after Diehl's scheme and
//! acados's SQP-RTI; not MODEL.md's, which solves each step to
//! convergence): one SQP iteration from the previous solution moved to this
//! step. The NLP is linearised at the warm start (x̄, λ̄) — exact Hessian of
//! the Lagrangian, projected per knot onto eigenvalues ≥ 1e-8 — and its QP
//! solved by the `qp` crate's interior point on our LDLᵀ. x̂ enters the QP
//! only as the value of its fixed variables x_0 (and the grasp term's target
//! in q), so:
//! - when x̂ is the predicted state (x̄'s knot 0, the last step's x_1), the
//!   QP is solved there and moved to x̂ along its tangent at the final
//!   barrier parameter: one back-solve with the factor the solve left
//!   ([`qp::Solver::tangent`]; solved again from x̂ if the move leaves the
//!   active set). This split is what lets a caller prepare before x̂;
//! - otherwise (every closed-loop step) the QP is solved once, at x̂.
//!
//! Safeguards: no warm start with multipliers, a QP that fails, or a
//! constraint violation that grows past the warm start's, and the step falls
//! back to the full solve ([`RtiStats::fallback`] says why).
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
    /// The feedback solved the QP at x̂: x̂ was off the predicted state, or
    /// the tangent to it left the QP's active set.
    pub resolved: bool,
    /// Why the step was solved in full instead, if it was.
    pub fallback: Option<String>,
}

thread_local! {
    /// The QP solver keeps its structure's AMD ordering from step to step.
    static QP: RefCell<Option<qp::Solver>> = const { RefCell::new(None) };
}

/// The QP is one SQP iteration's model of the NLP: solving it past 1e-6
/// (scaled residuals and μ) buys nothing the linearisation keeps. On M2
/// (`bench solver`) 7.5 iterations a QP on average against 10.2 at the
/// crate's 1e-8, θ_O within 0.033° of the converged steps against 0.024°.
const QP_SETTINGS: qp::Settings = qp::Settings {
    tol: 1e-6,
    ..qp::Settings::DEFAULT
};

/// x̂ this close to the predicted state (rad) is reached by the tangent of
/// the QP solved at the prediction; farther, the QP is solved at x̂ alone.
/// In the closed loop x̂ is always farther, and its tangent always left the
/// active set (`sim --slip-deg 10 --rate 20`: 166 of 166 steps, by 1e-2 in
/// a bound or 0.1–3 in a multiplier): the QP at the prediction was wasted.
const TANGENT_RANGE: f64 = 1e-6;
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
    let x_hat = step.x_hat.to_array();
    let to_x_hat = |qp: &mut qp::Qp| move_to(qp, x_bar, &predicted, step, layout.knots);
    let off = x_hat
        .iter()
        .zip(predicted.to_array())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let (sol, qp_iterations, resolved, preparation_ms, fb) = if off <= TANGENT_RANGE {
        // The QP at the predicted state, then its tangent to x̂.
        let first = match with_qp(|s| s.solve(&qp)) {
            Ok(s) => s,
            Err(e) => return fallback(step, opts, started, None, &format!("the QP failed: {e}")),
        };
        let preparation_ms = ms(started);
        let fb = Instant::now();
        to_x_hat(&mut qp);
        let moved = with_qp(|s| {
            let t = s.tangent(&qp)?;
            if t.primal_violation <= ACTIVE_SET_TOL && t.dual_violation <= ACTIVE_SET_TOL {
                Ok((t.solution, false))
            } else {
                Ok((s.solve(&qp)?, true))
            }
        });
        match moved {
            Ok((sol, resolved)) => {
                let it = first.iterations + if resolved { sol.iterations } else { 0 };
                (sol, it, resolved, preparation_ms, fb)
            }
            Err(e) => {
                let why = format!("the feedback QP failed: {e}");
                return fallback(step, opts, started, Some(preparation_ms), &why);
            }
        }
    } else {
        // x̂ is off the prediction: one QP, at x̂.
        let preparation_ms = ms(started);
        let fb = Instant::now();
        to_x_hat(&mut qp);
        match with_qp(|s| s.solve(&qp)) {
            Ok(sol) => {
                let it = sol.iterations;
                (sol, it, true, preparation_ms, fb)
            }
            Err(e) => {
                let why = format!("the QP failed: {e}");
                return fallback(step, opts, started, Some(preparation_ms), &why);
            }
        }
    };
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

/// The QP linearised with x̂ = `predicted` made the QP of `step`'s own x̂:
/// x̂ enters as x_0's value, and the grasp target s̄ = θ̂_T − θ̂_G moves with
/// it (the module's doc).
fn move_to(qp: &mut qp::Qp, x_bar: &[f64], predicted: &State, step: &MpcStep, knots: usize) {
    for (i, v) in step.x_hat.to_array().iter().enumerate() {
        qp.x_lo[i] = v - x_bar[i];
        qp.x_hi[i] = v - x_bar[i];
    }
    let shift = (step.x_hat.theta_t - step.x_hat.theta_g) - (predicted.theta_t - predicted.theta_g);
    for k in 1..knots {
        // ∂/∂θ_T of w (θ_T − θ_G − s̄)² moves by −2w Δs̄, ∂/∂θ_G by +2w Δs̄.
        qp.q[NZ * k + var::THETA_T] -= 2.0 * step.grasp_weight * shift;
        qp.q[NZ * k + var::THETA_G] += 2.0 * step.grasp_weight * shift;
    }
}

/// This thread's QP solver (made on first use).
fn with_qp<T>(f: impl FnOnce(&mut qp::Solver) -> Result<T, qp::Error>) -> Result<T, qp::Error> {
    QP.with(|cell| {
        let mut cell = cell.borrow_mut();
        let s = match &mut *cell {
            Some(s) => s,
            slot @ None => slot.insert(qp::Solver::new(QP_SETTINGS)?),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::mpc::reference_from_plan;
    use crate::model::plan::plan;
    use crate::model::Scenario;

    /// The QP at the predicted state moved to x̂ is the QP linearised with
    /// x̂ itself (a second route: the NLP's own bounds and gradient at x̂),
    /// entry for entry, the grasp term on.
    #[test]
    fn the_qp_moved_to_x_hat_is_the_qp_at_x_hat() {
        let sc = Scenario::r1().unwrap();
        let p = plan(&sc, &SolveOptions::default()).unwrap().report;
        let layout = Layout::new(sc.horizon);
        let x_bar = WarmStart::shifted(layout, &p.x, None, 30).0.x;
        let reference = reference_from_plan(&p.trajectory.theta_o, 30, sc.horizon);
        let predicted = p.trajectory.state(31);
        let at = |x_hat: State| MpcStep {
            scenario: &sc,
            x_hat,
            reference: &reference,
            warm: None,
            grasp_weight: 0.3,
        };
        // The tool slipped 4° in the grasp, the object turned 1°.
        let x_hat = State {
            theta_o: predicted.theta_o + 1f64.to_radians(),
            theta_t: predicted.theta_t + 4f64.to_radians(),
            ..predicted
        };
        let lambda: Vec<f64> = (0..step_nlp(&at(x_hat)).num_constraints())
            .map(|i| 0.1 * ((i % 7) as f64 - 3.0))
            .collect();
        let direct = linearize(&step_nlp(&at(x_hat)), &x_bar, &lambda).unwrap();
        let mut moved = linearize(&step_nlp(&at(predicted)), &x_bar, &lambda).unwrap();
        assert!(
            max_gap(&moved.q, &direct.q) > 1e-3,
            "the grasp target must move q for this test to test it"
        );
        move_to(&mut moved, &x_bar, &predicted, &at(x_hat), layout.knots);
        assert_eq!(
            (moved.h.len(), moved.a.len()),
            (direct.h.len(), direct.a.len())
        );
        let third = |t: &[(usize, usize, f64)]| t.iter().map(|e| e.2).collect::<Vec<_>>();
        for (what, a, b) in [
            ("q", moved.q.clone(), direct.q.clone()),
            ("h", third(&moved.h), third(&direct.h)),
            ("a", third(&moved.a), third(&direct.a)),
            ("a_lo", moved.a_lo.clone(), direct.a_lo.clone()),
            ("a_hi", moved.a_hi.clone(), direct.a_hi.clone()),
            ("x_lo", moved.x_lo.clone(), direct.x_lo.clone()),
            ("x_hi", moved.x_hi.clone(), direct.x_hi.clone()),
        ] {
            assert!(max_gap(&a, &b) < 1e-12, "{what}: {}", max_gap(&a, &b));
        }
    }

    fn max_gap(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).fold(
            0.0f64,
            |m, (x, y)| if x == y { m } else { m.max((x - y).abs()) },
        )
    }
}
