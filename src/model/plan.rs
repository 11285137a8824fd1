//! PlanTrajectory: from x_s to θ_{O,g} over N knots (MODEL.md).
use super::blocks::KnotCost;
use super::scenario::Scenario;
use super::solve::{solve, ModelError, Outcome, Report, SolveOptions};
use super::transcription::{build, knot_guess, Ends, Layout};
use ipopt_ffi::StartingPoint;

/// The per-knot costs of the plan: Q on knots 1..=N toward
/// x_g = (θ_{O,g}, θ_{T,s}, θ_{G,s}), R on inputs 0..N-1.
fn plan_costs(sc: &Scenario) -> Vec<KnotCost> {
    let n = sc.horizon;
    let target = [sc.goal, sc.start[1], sc.start[2]];
    (0..=n)
        .map(|k| KnotCost {
            q: if k == 0 { [0.0; 3] } else { sc.q },
            target,
            r: if k == n { [0.0; 2] } else { sc.r },
        })
        .collect()
}

/// MODEL.md's fixed initial guess: θ_O linear from start to goal, θ_T and
/// θ_G at their start, forces from the statics at each knot.
pub fn initial_guess(sc: &Scenario) -> Vec<f64> {
    let n = sc.horizon as f64;
    (0..=sc.horizon)
        .flat_map(|k| {
            let th_o = sc.start[0] + (sc.goal - sc.start[0]) * k as f64 / n;
            knot_guess(sc, [th_o, sc.start[1], sc.start[2]])
        })
        .collect()
}

/// Knots θ_O needs at its rate limit to go from start to goal.
pub fn knots_needed(sc: &Scenario) -> usize {
    ((sc.goal - sc.start[0]).abs() / sc.rate[0] - 1e-9)
        .ceil()
        .max(0.0) as usize
}

/// A plan and, when it is infeasible, why.
pub struct Plan {
    pub report: Report,
    /// A human reason when not solved.
    pub reason: Option<String>,
}

/// Solves PlanTrajectory for `sc`.
pub fn plan(sc: &Scenario, opts: &SolveOptions) -> Result<Plan, ModelError> {
    let started = std::time::Instant::now();
    let layout = Layout::new(sc.horizon);
    let ends = Ends {
        x0: sc.start,
        theta_o_final: Some(sc.goal),
    };
    let nlp = build(sc, layout, ends, &plan_costs(sc));
    let report = solve(
        started,
        &nlp,
        &StartingPoint::primal(initial_guess(sc)),
        opts,
        false,
    )?;
    let need = knots_needed(sc);
    let reason = match report.outcome {
        Outcome::Solved => None,
        Outcome::Infeasible if need > sc.horizon => Some(format!(
            "infeasible: θ_O needs at least {need} knots at {:.3}°/knot to reach {:.2}° but the horizon is {}",
            sc.rate[0].to_degrees(),
            sc.goal.to_degrees(),
            sc.horizon
        )),
        o => Some(format!("{} ({})", o.name(), report.ipopt_status)),
    };
    Ok(Plan { report, reason })
}
