//! PlanTrajectory: from x_s to θ_{O,g} over N knots (MODEL.md).
use super::blocks::KnotCost;
use super::holding::holding;
use super::pivots::Pivot;
use super::scenario::Scenario;
use super::solve::{solve, ModelError, Outcome, Report, SolveOptions};
use super::trajectory::Trajectory;
use super::transcription::{build, knot_guess, stitch, strip_handover, Ends, Layout};
use crate::model::State;
use ipopt_ffi::StartingPoint;

/// The per-knot costs of the plan: Q on knots 1..=N toward
/// x_g = (θ_{O,g}, θ_{T,s}, θ_{G,s}), R on inputs 0..N-1.
fn plan_costs(sc: &Scenario) -> Vec<KnotCost> {
    let n = sc.horizon;
    let target = [sc.goal, sc.start.theta_t, sc.start.theta_g];
    (0..=n)
        .map(|k| KnotCost {
            q: if k == 0 { [0.0; 3] } else { sc.q },
            target,
            r: if k == n { [0.0; 2] } else { sc.r },
            grasp: [0.0; 2],
        })
        .collect()
}

/// MODEL.md's fixed initial guess: θ_O linear from start to goal, θ_T and
/// θ_G at their start, forces from the statics at each knot.
pub fn initial_guess(sc: &Scenario) -> Vec<f64> {
    let n = sc.horizon as f64;
    (0..=sc.horizon)
        .flat_map(|k| {
            let th_o = sc.start.theta_o + (sc.goal - sc.start.theta_o) * k as f64 / n;
            knot_guess(sc, sc.start.with_theta_o(th_o))
        })
        .collect()
}

/// Knots θ_O needs at its rate limit to go from start to goal.
pub fn knots_needed(sc: &Scenario) -> usize {
    ((sc.goal - sc.start.theta_o).abs() / sc.rate[0] - 1e-9)
        .ceil()
        .max(0.0) as usize
}

/// A plan and, when it is infeasible, why.
pub struct Plan {
    pub report: Report,
    /// A human reason when not solved.
    pub reason: Option<String>,
    /// The pivot vertex (index into the polygon) of each knot: the
    /// scenario's A throughout unless the object hands it over.
    pub pivot: Vec<usize>,
}

/// Solves PlanTrajectory for `sc`: MODEL.md's problem when the object turns
/// about one pivot, else hierarchically ([`plan_segments`]).
pub fn plan(sc: &Scenario, opts: &SolveOptions) -> Result<Plan, ModelError> {
    if sc.pivots().len() > 1 {
        return plan_segments(sc, opts);
    }
    plan_one(sc, opts, None)
}

/// One PlanTrajectory about `sc`'s pivot; with `next`, its last knot is
/// also held by the next segment's pivot (see [`build`]).
fn plan_one(
    sc: &Scenario,
    opts: &SolveOptions,
    next: Option<&Scenario>,
) -> Result<Plan, ModelError> {
    let started = std::time::Instant::now();
    let layout = Layout::new(sc.horizon);
    let ends = Ends {
        x0: Some(sc.start),
        theta_o_final: Some(sc.goal),
    };
    let nlp = build(sc, layout, ends, &plan_costs(sc), next);
    let mut guess = initial_guess(sc);
    if let Some(next) = next {
        guess.extend(knot_guess(next, sc.start.with_theta_o(sc.goal)));
    }
    let mut report = solve(started, &nlp, &StartingPoint::primal(guess), opts, false)?;
    if next.is_some() {
        strip_handover(layout, &mut report.x, &mut report.multipliers);
        report.trajectory = Trajectory::from_x(&report.x);
    }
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
    Ok(Plan {
        reason,
        pivot: vec![sc.object.pivot; report.trajectory.knots()],
        report,
    })
}

/// The horizon split over the segments in proportion to the angle each
/// covers (largest remainders), each at least the knots its rate limit
/// needs when the whole horizon allows it.
pub fn split_horizon(sc: &Scenario) -> Vec<usize> {
    let (n, seq) = (sc.horizon, sc.pivots());
    let total: f64 = seq.iter().map(|p| (p.to - p.from).abs()).sum();
    let need: Vec<usize> = seq
        .iter()
        .map(|p| (((p.to - p.from).abs() / sc.rate[0] - 1e-9).ceil().max(1.0)) as usize)
        .collect();
    let share: Vec<f64> = seq
        .iter()
        .map(|p| n as f64 * (p.to - p.from).abs() / total.max(f64::MIN_POSITIVE))
        .collect();
    let mut out: Vec<usize> = share.iter().map(|s| s.floor() as usize).collect();
    let mut order: Vec<usize> = (0..seq.len()).collect();
    order.sort_by(|&a, &b| (share[b] - share[b].floor()).total_cmp(&(share[a] - share[a].floor())));
    for &i in order
        .iter()
        .cycle()
        .take(n.saturating_sub(out.iter().sum()))
    {
        out[i] += 1;
    }
    // Move knots to segments short of their need from those with spare.
    while let Some(i) = (0..out.len()).find(|&i| out[i] < need[i]) {
        match (0..out.len())
            .filter(|&j| out[j] > need[j])
            .max_by_key(|&j| out[j] - need[j])
        {
            Some(j) => (out[i], out[j]) = (out[i] + 1, out[j] - 1),
            None => break,
        }
    }
    out
}

/// The paper's hierarchical plan (Remark 2): PlanTrajectory about the first
/// pivot up to its hand-over angle, then from there about the next, and so
/// on, each segment MODEL.md's problem with its own A and start; the segments are
/// stitched at their shared knot into one trajectory of the scenario's
/// horizon (so a segment's costs pull θ_T and θ_G to its own start, θ_O to
/// its end). The first segment that cannot be solved ends the plan,
/// and the reason names it.
pub fn plan_segments(sc: &Scenario, opts: &SolveOptions) -> Result<Plan, ModelError> {
    let started = std::time::Instant::now();
    let horizons = split_horizon(sc);
    let count = horizons.len();
    let mut start = sc.start;
    let mut reports = Vec::new();
    let mut pivot = vec![sc.object.pivot];
    for (i, &n) in horizons.iter().enumerate() {
        let seg = sc.segment(i, start, n)?;
        let next = match horizons.get(i + 1) {
            Some(&m) => Some(sc.segment(i + 1, start, m)?),
            None => None,
        };
        let p = plan_one(&seg, opts, next.as_ref())?;
        let what = |p: &Pivot| {
            format!(
                "segment {} of {count} (pivot vertex {}, θ_O {:.2}° → {:.2}°)",
                i + 1,
                p.vertex,
                p.from.to_degrees(),
                p.to.to_degrees()
            )
        };
        if let Some(r) = p.reason {
            let mut report = p.report;
            report.wall_ms = started.elapsed().as_secs_f64() * 1e3;
            let reason = Some(format!("{}: {r}", what(&seg.pivots()[0])));
            return Ok(Plan {
                report,
                reason,
                pivot: Vec::new(),
            });
        }
        start = p.report.trajectory.state(n);
        pivot.extend(std::iter::repeat_n(seg.object.pivot, n));
        reports.push((Layout::new(n), p.report));
    }
    let parts: Vec<_> = reports
        .iter()
        .map(|(l, r)| (*l, r.x.as_slice(), &r.multipliers))
        .collect();
    let (x, multipliers) = stitch(&parts);
    let last = reports.last().map(|(_, r)| r.clone());
    let Some(last) = last else {
        return Err(ModelError::Input("an empty pivot sequence".into()));
    };
    let sum = |f: fn(&Report) -> f64| reports.iter().map(|(_, r)| f(r)).sum::<f64>();
    let report = Report {
        iterations: reports.iter().map(|(_, r)| r.iterations).sum(),
        objective: sum(|r| r.objective),
        solve_ms: sum(|r| r.solve_ms),
        callback_ms: sum(|r| r.callback_ms),
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        trajectory: Trajectory::from_x(&x),
        x,
        multipliers,
        ..last
    };
    Ok(Plan {
        report,
        reason: None,
        pivot,
    })
}

/// How well the statics at angles `x` sit inside the cones and F_max
/// ([`holding`]'s margin, newtons) on the pivot of the segment x's θ_O is on.
/// Negative: nothing holds the bodies at `x` (no plan can start or end there).
pub fn hold_margin(sc: &Scenario, x: State) -> f64 {
    sc.segment_at(x.theta_o)
        .map_or(f64::NEG_INFINITY, |seg| holding(&seg, x).margin)
}

/// A start for objects that R1's tool angle cannot hold: the tool angle
/// θ_T = θ_G (a 0.5° grid within both bounds) whose statics hold the object
/// at its start angle with the largest [`hold_margin`] (the plan is free to
/// turn the tool after). `None` when no tool angle holds it.
pub fn holding_tool_angle(sc: &Scenario) -> Option<f64> {
    let (t, g) = (sc.bounds[1], sc.bounds[2]);
    let (lo, hi) = (t.lo.max(g.lo), t.hi.min(g.hi));
    let step = 0.5_f64.to_radians();
    (0..)
        .map(|i| lo + step * i as f64)
        .take_while(|&a| a <= hi)
        .map(|a| (hold_margin(sc, State::new(sc.start.theta_o, a, a)), a))
        .filter(|(m, _)| *m > 0.0)
        .max_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, a)| a)
}
