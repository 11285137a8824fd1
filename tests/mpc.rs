//! SolveMpcStep: M1 and M2 of MODEL.md, checked independently.
mod common;
use std::process::Command;
use tactool::model::holding::{holding, Inequality};
use tactool::model::mpc::{nearest_holdable, reference_from_plan, run_cases, solve_step, MpcStep};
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

/// One MPC step from `x_hat`, without a warm start.
fn cold_step(
    sc: &Scenario,
    x_hat: [f64; 3],
    reference: &[f64],
    grasp_weight: f64,
) -> tactool::model::Report {
    let step = MpcStep {
        scenario: sc,
        x_hat: x_hat.into(),
        reference,
        warm: None,
        grasp_weight,
    };
    solve_step(&step, &SolveOptions::default()).unwrap()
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
    let step = |w: f64| cold_step(&sc, x_hat, &reference, w);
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
            x_hat: x_hat.into(),
            reference: &reference,
            warm: None,
            grasp_weight: f64::NAN,
        },
        &opts,
    );
    assert!(format!("{:?}", bad.err()).contains("grasp_weight"));
}

/// The six forces (w_G, w_E, w_TO) that hold the angles `th` at rest,
/// found independently: E1–E6 are linear in them, solved by elimination.
fn holding_forces(sc: &Scenario, th: [f64; 3]) -> [f64; 6] {
    let f = |v: [f64; 6]| common::statics(sc, th, [v[0], v[1]], [v[2], v[3]], [v[4], v[5]]);
    let b0 = f([0.0; 6]);
    let mut a = [[0.0; 7]; 6];
    for j in 0..6 {
        let mut e = [0.0; 6];
        e[j] = 1.0;
        let col = f(e);
        for i in 0..6 {
            a[i][j] = col[i] - b0[i];
        }
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[6] = -b0[i];
    }
    for c in 0..6 {
        let p = (c..6)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, p);
        let pivot = a[c];
        for (i, row) in a.iter_mut().enumerate() {
            if i != c {
                let m = row[c] / pivot[c];
                for (x, p) in row.iter_mut().zip(pivot).skip(c) {
                    *x -= m * p;
                }
            }
        }
    }
    std::array::from_fn(|i| a[i][6] / a[i][i])
}

/// The least slack of the cones and F_max at the forces the elimination
/// gives, with the inequality it belongs to (MODEL.md's names).
fn binding(sc: &Scenario, th: [f64; 3]) -> (f64, &'static str) {
    let v = holding_forces(sc, th);
    let cones = common::cones(sc, th, [v[0], v[1]], [v[2], v[3]], [v[4], v[5]]);
    let names = ["cone A", "cone B", "cone C", "cone V"];
    let rows = cones.iter().enumerate().map(|(i, &c)| (c, names[i / 2]));
    rows.chain(v.iter().map(|f| (sc.f_max - f.abs(), "F_max")))
        .fold((f64::INFINITY, ""), |m, c| if c.0 < m.0 { c } else { m })
}

/// How far the angles `th` are inside the model's feasible set at rest
/// (negative: outside): [`holding_forces`] against the cones, F_max and the
/// bounds.
fn holding_margin(sc: &Scenario, th: [f64; 3]) -> f64 {
    let within = (0..3).map(|i| (th[i] - sc.bounds[i].lo).min(sc.bounds[i].hi - th[i]));
    within.fold(binding(sc, th).0, f64::min)
}

#[test]
fn the_nearest_holdable_state_is_the_nearest_point_of_the_models_feasible_set() {
    let sc = Scenario::r1().unwrap();
    let opts = SolveOptions::default();
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let toward = |a: [f64; 3], b: [f64; 3], t: f64| -> [f64; 3] {
        std::array::from_fn(|i| a[i] + t * (b[i] - a[i]))
    };
    // R1's start holds: it is its own nearest.
    let s = sc.start.to_array();
    assert!(holding_margin(&sc, s) >= -1e-9);
    let x = nearest_holdable(&sc, s.into(), &opts)
        .unwrap()
        .unwrap()
        .to_array();
    assert!(dist(x, s) < 1e-6, "{x:?}");
    // Table I's largest slip at the start: the model cannot hold it, so the
    // MPC step from it (knot 0 pinned to x̂) fails.
    let slipped = [s[0], s[1] + 15f64.to_radians(), s[2]];
    assert!(holding_margin(&sc, slipped) < 0.0);
    // Over F_max at A (w_E,y 5.8 N) and at B (w_TO,y 5.5 N), as `bench/PAPER.md` says.
    let f = holding_forces(&sc, slipped);
    assert!(
        (f[3] - 5.8).abs() < 0.05 && (f[5] - 5.5).abs() < 0.05,
        "{f:?}"
    );
    assert!(f[3] > sc.f_max && f[5] > sc.f_max);
    let plan = plan(&sc, &opts).unwrap().report;
    let reference = reference_from_plan(&plan.trajectory.theta_o, 0, sc.horizon);
    let step = |x_hat| cold_step(&sc, x_hat, &reference, 0.0);
    assert_ne!(step(slipped).outcome, Outcome::Solved);
    let x = nearest_holdable(&sc, slipped.into(), &opts)
        .unwrap()
        .unwrap()
        .to_array();
    assert!(
        holding_margin(&sc, x) >= -1e-7,
        "{}",
        holding_margin(&sc, x)
    );
    // On the edge of the set: a tenth of the way back to x̂ it does not hold.
    assert!(holding_margin(&sc, toward(x, slipped, 0.1)) < 0.0);
    // No farther than the first holding point on the line from x̂ to the
    // start (bisection on the independent margin).
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if holding_margin(&sc, toward(slipped, s, mid)) >= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let on_line = toward(slipped, s, hi);
    assert!(dist(x, slipped) <= dist(on_line, slipped) + 1e-6);
    assert!(dist(x, slipped) > 0.0);
    // From there the step is solved and its knot 0 is that state.
    let r = step(x);
    assert_eq!(r.outcome, Outcome::Solved, "{}", r.ipopt_status);
    let res = common::residuals(&sc, &r.trajectory, x, None);
    assert!(res.max_eq <= 1e-6 && res.min_ineq >= -1e-6);
}

#[test]
fn past_the_goal_with_the_grasp_turned_50_degrees_the_pads_cone_is_crossed_and_the_step_fails() {
    // A state R1's closed loop reaches on the plateau after the plan's end
    // (`tactool sim --slip-deg 0 --out DIR`: θ_T 155.19°, θ_G 105.73°, the
    // grasp turned to θ_S ≈ 49.5° by MODEL.md's free θ_G), at the goal and
    // 0.23° past it, where θ_O overshoots.
    let sc = Scenario::r1().unwrap();
    let (th_t, th_g) = (155.185f64.to_radians(), 105.734f64.to_radians());
    let at = |deg: f64| [deg.to_radians(), th_t, th_g];
    // Cone C (the pads' friction, μ_C g_y − g_x ≥ 0) at the forces the
    // statics fix, solved by elimination: a few mN inside at the goal, a few
    // outside past it, and the binding inequality there.
    let cone_c = |x| {
        let v = holding_forces(&sc, x);
        sc.friction.mu_c * v[1] - v[0]
    };
    let (goal, past) = (at(20.0), at(20.23));
    assert!(
        cone_c(goal) > 0.005 && cone_c(goal) < 0.02,
        "{}",
        cone_c(goal)
    );
    assert!(
        cone_c(past) < -0.002 && cone_c(past) > -0.02,
        "{}",
        cone_c(past)
    );
    assert_eq!(holding_margin(&sc, past), cone_c(past));
    let h = holding(&sc, past.into());
    assert!(!h.holds() && h.binding == Inequality::ConeC, "{h:?}");
    // A step pinned to the state past the goal cannot be solved; one from
    // the goal can.
    let reference = vec![sc.goal; 20];
    let r = cold_step(&sc, past, &reference, 0.0);
    assert_eq!(r.outcome, Outcome::Infeasible, "{}", r.ipopt_status);
    let r = cold_step(&sc, goal, &reference, 0.0);
    assert_eq!(r.outcome, Outcome::Solved, "{}", r.ipopt_status);
}

#[test]
fn the_models_holding_is_the_one_the_statics_give_by_elimination() {
    // Over angles inside and outside R1's bounds, including its start and
    // the 15° slip, the model's holding (what `--mpc-nearest` checks before
    // a step, and `steps.csv`'s `asked_margin_n`, `asked_binding`) is the
    // independent one: its margin, the inequality that sets it, and whether
    // the state holds.
    let sc = Scenario::r1().unwrap();
    let (mut holds, mut not) = (0, 0);
    let mut named = std::collections::BTreeSet::new();
    for i in 0..8 {
        for j in 0..10 {
            for k in 0..10 {
                let x = [
                    (-2.0 + 4.5 * i as f64).to_radians(),
                    (85.0 + 10.5 * j as f64).to_radians(),
                    (85.0 + 10.5 * k as f64).to_radians(),
                ];
                let ours = holding(&sc, x.into());
                let (margin, name) = binding(&sc, x);
                assert!(
                    (ours.margin - margin).abs() <= 1e-9 * (1.0 + margin.abs()),
                    "{x:?}: {} vs {margin}",
                    ours.margin
                );
                assert_eq!(ours.holds(), holding_margin(&sc, x) >= 0.0, "{x:?}");
                let within = (0..3).all(|i| x[i] >= sc.bounds[i].lo && x[i] <= sc.bounds[i].hi);
                assert_eq!(ours.within_bounds, within, "{x:?}");
                let expected = if within { name } else { "bounds" };
                assert_eq!(ours.binding.name(), expected, "{x:?}");
                named.insert(expected);
                if ours.holds() {
                    holds += 1;
                } else {
                    not += 1;
                }
            }
        }
    }
    assert!(holds > 20 && not > 20, "{holds} hold, {not} do not");
    // The grid reaches more than one binding inequality, out of bounds too.
    assert!(named.len() >= 3 && named.contains("bounds"), "{named:?}");
    assert!(holding(&sc, sc.start).holds());
    // The 15° slip: over F_max at A (`bench/PAPER.md`'s 5.8 N).
    let slipped = [
        sc.start.theta_o,
        sc.start.theta_t + 15f64.to_radians(),
        sc.start.theta_g,
    ];
    let h = holding(&sc, slipped.into());
    assert!(!h.holds() && h.binding == Inequality::ForceLimit, "{h:?}");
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

/// Believing 200 g (Table II's planner: F_max 20 N, μ_C 1.0), the gripper
/// angles at which the model holds the object with the tool unturned in the
/// grasp (θ_T − θ_G 0.4°, where the plant's pads keep it until they slip)
/// start higher the further the object has turned: from θ_O 15° to 19°
/// their least rises from about 129° to 147°, over 1° a knot at R1's θ_O
/// rate, more than twice the gripper's rate limit (at 100 g it does not).
/// With the tool turned 14° in the grasp, as the plan has it on the plateau,
/// they start about 20° lower. An MPC that holds the grasp angle
/// (`--mpc-grasp-weight`) on a plant whose pads keep the tool from turning
/// therefore falls behind (`bench/PAPER.md`, "Off the paper"). Solved by elimination.
#[test]
fn believing_200_g_an_unturned_grasp_needs_the_gripper_to_turn_faster_than_it_may() {
    let sc = tactool::paper::trial::believed_mass(&Scenario::r1().unwrap(), 0.2).unwrap();
    // The least gripper angle (deg, over 90°–180° by 0.01°) that holds θ_O
    // with the tool turned `grasp` degrees in the grasp.
    let least = |theta_o: f64, grasp: f64| {
        (0..=9000).map(|i| 90.0 + 0.01 * i as f64).find(|&g| {
            let x = [theta_o, g + grasp, g].map(f64::to_radians);
            holding_margin(&sc, x) >= 0.0
        })
    };
    let (lo15, lo19) = (least(15.0, 0.4).unwrap(), least(19.0, 0.4).unwrap());
    let knots = 4f64.to_radians() / sc.rate[0];
    let per_knot = (lo19 - lo15) / knots;
    assert!(
        per_knot > 2.0 * sc.rate[2].to_degrees(),
        "{lo15}° → {lo19}°: {per_knot}°/knot"
    );
    // Trial 1's first miss (θ̂_O 18.55°, θ_S 0.36°, the gripper sent to
    // 144.8°) is outside cone C; with the plan's turn of the tool it holds.
    let at_miss = [18.55f64, 145.16, 144.8].map(f64::to_radians);
    assert_eq!(binding(&sc, at_miss).1, "cone C");
    assert!(holding_margin(&sc, at_miss) < 0.0);
    let turned = least(18.55, 14.0).unwrap();
    assert!((120.0..135.0).contains(&turned), "{turned}°");
    assert!(holding_margin(&sc, [18.55f64, 158.8, 144.8].map(f64::to_radians)) > 0.0);
}
