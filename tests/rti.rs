//! SolveMpcStep's real-time iteration (`scheme = rti`, docs/MODEL.md
//! X-RTI) against the converged solve.
use tactool::model::mpc::{
    reference_from_plan, run_cases, solve_step, MpcStep, WarmStart, M1_KNOT, M1_SLIP_DEG,
};
use tactool::model::plan::plan;
use tactool::model::rti::Scheme;
use tactool::model::{Outcome, Scenario, SolveOptions, State};

fn rti() -> SolveOptions {
    SolveOptions {
        scheme: Scheme::Rti,
        ..SolveOptions::default()
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// MODEL.md's M2 (40 receding-horizon steps after M1 on a perfect plant),
/// each step one real-time iteration from the last: every step's predicted
/// θ_O stays within 0.2° of the converged step's, and none falls back.
#[test]
fn m2_in_rti_tracks_the_converged_steps_within_a_fifth_of_a_degree() {
    let sc = Scenario::r1().unwrap();
    let full = SolveOptions::default();
    let p = plan(&sc, &full).unwrap().report;
    let slip = M1_SLIP_DEG.to_radians();
    let conv = run_cases(&sc, &p.trajectory, &p.x, M1_KNOT, slip, 40, &full).unwrap();
    let rti = run_cases(&sc, &p.trajectory, &p.x, M1_KNOT, slip, 40, &rti()).unwrap();
    // M1 has the plan's primal warm start only: solved in full, and says so.
    let m1 = rti.m1.rti.as_ref().unwrap();
    assert_eq!(
        m1.fallback.as_deref(),
        Some("no warm start with multipliers")
    );
    assert_eq!(rti.m2.len(), 40);
    for (i, (a, b)) in conv.m2.iter().zip(&rti.m2).enumerate() {
        let s = b.rti.as_ref().unwrap();
        assert_eq!(s.fallback, None, "step {}", i + 1);
        assert_eq!(b.iterations, 1);
        let dev = max_diff(&a.trajectory.theta_o, &b.trajectory.theta_o);
        assert!(dev <= 0.2f64.to_radians(), "step {}: {dev} rad", i + 1);
    }
}

/// R1's plan and the MPC step at knot 30 solved to convergence from it
/// (W_S = 0.01): the step two tests start from.
struct AtKnot30 {
    sc: Scenario,
    plan: tactool::model::Report,
    conv: tactool::model::Report,
}

fn converged_at_knot_30() -> AtKnot30 {
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let plan = plan(&sc, &opts).unwrap().report;
    let layout = tactool::model::transcription::Layout::new(sc.horizon);
    let reference = reference_from_plan(&plan.trajectory.theta_o, 30, sc.horizon);
    let conv = solve_step(
        &MpcStep {
            scenario: &sc,
            x_hat: plan.trajectory.state(30),
            reference: &reference,
            warm: Some(WarmStart::shifted(layout, &plan.x, None, 30)),
            grasp_weight: 0.01,
        },
        &opts,
    )
    .unwrap();
    assert_eq!(conv.outcome, Outcome::Solved);
    AtKnot30 { sc, plan, conv }
}

/// At a converged step's solution the QP's step is zero: one RTI from it,
/// with the same x̂ and reference, stays there.
#[test]
fn rti_from_the_converged_solution_stays_there() {
    let AtKnot30 { sc, plan: p, conv } = converged_at_knot_30();
    let reference = reference_from_plan(&p.trajectory.theta_o, 30, sc.horizon);
    let step = |x_hat: State, warm| MpcStep {
        scenario: &sc,
        x_hat,
        reference: &reference,
        warm: Some(warm),
        grasp_weight: 0.01,
    };
    let x_hat = p.trajectory.state(30);
    let again = solve_step(
        &step(
            x_hat,
            WarmStart::at(conv.x.clone(), Some(conv.multipliers.clone())),
        ),
        &rti(),
    )
    .unwrap();
    assert_eq!(again.rti.as_ref().unwrap().fallback, None);
    // d = 0 solves the QP at a KKT point; what is left is the interior
    // point's tolerance on a degenerate QP (weakly active rate rows, θ_G
    // barely held), far inside the 0.2° the loop is judged on.
    let (ang, force) = (0..conv.x.len()).fold((0.0f64, 0.0f64), |(a, f), i| {
        let d = (again.x[i] - conv.x[i]).abs();
        if i % 9 < 3 {
            (a.max(d), f)
        } else {
            (a, f.max(d))
        }
    });
    let theta_o = max_diff(&again.trajectory.theta_o, &conv.trajectory.theta_o);
    assert!(theta_o < 1e-4, "θ_O moved {theta_o} rad");
    assert!(
        ang < 1e-3 && force < 1e-3,
        "angles {ang} rad, forces {force} N"
    );
}

/// x̂ with the tool slipped 15° at R1's start is one the model cannot hold
/// (the force at A would exceed F_max): the step's QP is infeasible, the
/// step falls back to the full solve, which finds it infeasible too, and
/// the report says why.
#[test]
fn an_infeasible_x_hat_falls_back_to_the_full_solve_and_says_so() {
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let p = plan(&sc, &opts).unwrap().report;
    let reference = reference_from_plan(&p.trajectory.theta_o, 0, sc.horizon);
    let layout = tactool::model::transcription::Layout::new(sc.horizon);
    let first = solve_step(
        &MpcStep {
            scenario: &sc,
            x_hat: sc.start,
            reference: &reference,
            warm: Some(WarmStart::shifted(layout, &p.x, None, 0)),
            grasp_weight: 0.0,
        },
        &opts,
    )
    .unwrap();
    let slipped = State {
        theta_t: sc.start.theta_t + 15f64.to_radians(),
        ..sc.start
    };
    let step = MpcStep {
        scenario: &sc,
        x_hat: slipped,
        reference: &reference,
        warm: Some(WarmStart::at(
            first.x.clone(),
            Some(first.multipliers.clone()),
        )),
        grasp_weight: 0.0,
    };
    let r = solve_step(&step, &rti()).unwrap();
    let why = r.rti.as_ref().and_then(|s| s.fallback.clone());
    assert!(why.is_some(), "no fallback reported");
    let full = solve_step(&step, &opts).unwrap();
    assert_ne!(full.outcome, Outcome::Solved);
    assert_eq!(r.outcome, full.outcome, "{why:?}");
}

/// x̂ off the predicted state (the tool slipped 1° since the last step): the
/// QP is solved once at x̂, and the step lands within 0.2° of the converged
/// step from the same x̂.
#[test]
fn an_x_hat_off_the_prediction_is_one_qp_at_x_hat_near_the_converged_step() {
    let AtKnot30 { sc, plan: p, conv } = converged_at_knot_30();
    let opts = SolveOptions::default();
    let layout = tactool::model::transcription::Layout::new(sc.horizon);
    let next_ref = reference_from_plan(&p.trajectory.theta_o, 31, sc.horizon);
    let predicted = conv.trajectory.state(1);
    let x_hat = State {
        theta_t: predicted.theta_t + 1f64.to_radians(),
        ..predicted
    };
    let step = MpcStep {
        scenario: &sc,
        x_hat,
        reference: &next_ref,
        warm: Some(WarmStart::shifted(
            layout,
            &conv.x,
            Some(&conv.multipliers),
            1,
        )),
        grasp_weight: 0.01,
    };
    let r = solve_step(&step, &rti()).unwrap();
    let s = r.rti.as_ref().unwrap();
    assert_eq!(s.fallback, None);
    assert!(s.resolved && s.qp_iterations > 0);
    assert_eq!(r.trajectory.state(0), x_hat);
    let full = solve_step(&step, &opts).unwrap();
    let dev = max_diff(&r.trajectory.theta_o, &full.trajectory.theta_o);
    assert!(
        dev <= 0.2f64.to_radians(),
        "{dev} rad from the converged step"
    );
}
