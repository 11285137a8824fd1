//! SolveMpcStep: M1 and M2 of MODEL.md, checked independently.
mod common;
use std::process::Command;
use tactool::model::mpc::{reference_from_plan, run_cases, solve_step, MpcStep};
use tactool::model::plan::plan;
use tactool::model::{Outcome, Scenario, SolveOptions};

#[test]
fn m1_and_m2_solve_and_satisfy_the_model() {
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let p = plan(&sc, &opts).unwrap().report;
    let slip = 10f64.to_radians();
    let cases = run_cases(&sc, &p.trajectory, &p.x, 20, slip, 40, &opts).unwrap();

    // M1 starts at the slipped state x̂ = (θ_O,20, θ_T,20 + 10°, θ_G,20).
    let x_hat = [
        p.trajectory.theta_o[20],
        p.trajectory.theta_t[20] + slip,
        p.trajectory.theta_g[20],
    ];
    assert_eq!(
        cases.m1.outcome,
        Outcome::Solved,
        "{}",
        cases.m1.ipopt_status
    );
    let reference = reference_from_plan(&p.trajectory.theta_o, 20, sc.horizon);
    let res = common::residuals(&sc, &cases.m1.trajectory, x_hat, None);
    assert!(
        res.max_eq <= 1e-6 && res.min_ineq >= -1e-6,
        "M1 residuals {} {}",
        res.max_eq,
        res.min_ineq
    );
    let j = common::mpc_objective(&sc, &cases.m1.trajectory, &reference);
    assert!((j - cases.m1.objective).abs() <= 1e-9 * (1.0 + j));

    // M2: 40 steps, each from x_1 of the one before (a perfect plant).
    assert_eq!(cases.m2.len(), 40);
    let mut prev = &cases.m1;
    for (i, step) in cases.m2.iter().enumerate() {
        assert_eq!(
            step.ipopt_status.name(),
            "Solve_Succeeded",
            "step {}",
            i + 1
        );
        let x_hat = prev.trajectory.state(1);
        let res = common::residuals(&sc, &step.trajectory, x_hat, None);
        assert!(
            res.max_eq <= 1e-6 && res.min_ineq >= -1e-6,
            "step {}: {} {}",
            i + 1,
            res.max_eq,
            res.min_ineq
        );
        let reference = reference_from_plan(&p.trajectory.theta_o, 21 + i, sc.horizon);
        let j = common::mpc_objective(&sc, &step.trajectory, &reference);
        assert!(
            (j - step.objective).abs() <= 1e-9 * (1.0 + j),
            "step {}",
            i + 1
        );
        prev = step;
    }
    // The controller recovers the slip: the tool angle is re-planned, and the
    // object follows the reference (the slipped tool still pivots it).
    let last = cases.m2.last().unwrap();
    assert!((last.trajectory.theta_o[0] - p.trajectory.theta_o[60]).abs() < 2f64.to_radians());
}

#[test]
fn warm_started_step_reaches_the_cold_optimum() {
    // The same MPC problem solved cold (no warm start) and warm (from the
    // shifted previous solution with multipliers) has one optimum.
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let p = plan(&sc, &opts).unwrap().report;
    let cases = run_cases(&sc, &p.trajectory, &p.x, 20, 10f64.to_radians(), 1, &opts).unwrap();
    let warm = &cases.m2[0];
    let reference = reference_from_plan(&p.trajectory.theta_o, 21, sc.horizon);
    let cold = solve_step(
        &MpcStep {
            scenario: &sc,
            x_hat: cases.m1.trajectory.state(1),
            reference: &reference,
            warm: None,
            grasp_weight: 0.0,
        },
        &opts,
    )
    .unwrap();
    assert_eq!(cold.outcome, Outcome::Solved);
    assert!(
        (cold.objective - warm.objective).abs() <= 1e-6 * (1.0 + cold.objective),
        "{} vs {}",
        cold.objective,
        warm.objective
    );
    assert!(
        warm.iterations < cold.iterations,
        "warm {} cold {}",
        warm.iterations,
        cold.iterations
    );
}

#[test]
fn the_grasp_term_holds_the_grasp_angle_the_step_starts_from() {
    // M1 (a 10° slip at knot 20): MODEL.md's cost lets the grasp angle
    // θ_T − θ_G wander over the horizon; with w (θ_T − θ_G − s̄)² and a
    // weight far above the tracking term's, it stays at x̂'s s̄ while θ_O
    // still tracks. Without the weight (0) the step is MODEL.md's: the same
    // objective as M1's.
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let p = plan(&sc, &opts).unwrap().report;
    let m1 = run_cases(&sc, &p.trajectory, &p.x, 20, 10f64.to_radians(), 0, &opts)
        .unwrap()
        .m1;
    let x_hat = [
        p.trajectory.theta_o[20],
        p.trajectory.theta_t[20] + 10f64.to_radians(),
        p.trajectory.theta_g[20],
    ];
    let reference = reference_from_plan(&p.trajectory.theta_o, 20, sc.horizon);
    let step = |w: f64| {
        solve_step(
            &MpcStep {
                scenario: &sc,
                x_hat,
                reference: &reference,
                warm: None,
                grasp_weight: w,
            },
            &opts,
        )
        .unwrap()
    };
    let drift = |t: &tactool::model::Trajectory| {
        let s0 = x_hat[1] - x_hat[2];
        (0..t.knots())
            .map(|k| (t.theta_t[k] - t.theta_g[k] - s0).abs())
            .fold(0.0, f64::max)
            .to_degrees()
    };
    let free = step(0.0);
    assert!((free.objective - m1.objective).abs() <= 1e-6 * (1.0 + m1.objective));
    let held = step(100.0);
    assert_eq!(held.outcome, Outcome::Solved);
    assert!(drift(&free.trajectory) > 2.0, "{}", drift(&free.trajectory));
    assert!(drift(&held.trajectory) < 0.5, "{}", drift(&held.trajectory));
    // θ_O still follows the reference to within a degree at the horizon's end.
    let n = held.trajectory.knots() - 1;
    assert!((held.trajectory.theta_o[n] - reference[n - 1]).abs() < 1f64.to_radians());
    // Out of range: refused, naming the field.
    let bad = solve_step(
        &MpcStep {
            scenario: &sc,
            x_hat,
            reference: &reference,
            warm: None,
            grasp_weight: f64::NAN,
        },
        &opts,
    );
    assert!(format!("{:?}", bad.err()).contains("grasp_weight"));
}

#[test]
fn mpc_step_cli_reports_m1_and_m2() {
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["mpc-step", "--steps", "5", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["m1"]["status"], "solved");
    assert_eq!(
        v["m1"]["trajectory"]["theta_o"].as_array().unwrap().len(),
        161
    );
    let m2 = &v["m2"];
    assert_eq!(m2["steps"], 5);
    assert_eq!(m2["all_solved"], true);
    assert_eq!(m2["objectives"].as_array().unwrap().len(), 5);
    let its: Vec<f64> = m2["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i.as_f64().unwrap())
        .collect();
    let mut sorted = its.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(m2["median_iterations"].as_f64().unwrap(), sorted[2]);
}
